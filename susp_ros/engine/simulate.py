"""Offline closed-loop run: controller at the control rate, plant integrated in between.

Each period is :func:`susp_ros.engine.period.period_step` (the order the ROS plant node
uses too, so a lock-step graph run equals an offline run). Controllers with a compiled
kernel (``controller.kernel is not None``: the built-in laws) run in the compiled loop of
:mod:`.fastloop`, about 100x faster with the same numbers; any other controller (one a
user writes in Python) is asked for its command here, once per period.
``engine="python"`` forces this loop for every controller (the reference the compiled
loop is tested against).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..core.plant import Plant
from .fastloop import simulate_fast
from .period import RunResult, check_duration_s, period_outputs, period_step, run_result, start_run

ENGINES = ("auto", "python", "compiled")


def simulate(
    plant: Plant,
    controller,
    road,
    duration_s: float,
    *,
    x0: np.ndarray | None = None,
    scenario: str = "",
    progress: Callable[[float], None] | None = None,
    engine: str = "auto",
) -> RunResult:
    """Run ``controller`` on ``plant`` over ``road`` for ``duration_s``.

    Parameters
    ----------
    plant : the model.
    controller : object with ``command(x) -> Command`` and ``name``.
    road : object with ``heights(t) -> (z_l, z_r)`` [m] and ``impact_starts_s``.
    duration_s : run length [s]; rows at t = 0, T, ..., duration.
    x0 : initial state (equilibrium coordinates); default the plant's initial condition.
    progress : called with the fraction done, about 100 times per run.
    engine : ``auto`` (compiled loop when the controller has a kernel, else Python),
        ``python`` (the controller's Python ``command`` every period, the reference) or
        ``compiled`` (the compiled loop; ValueError for a controller without a kernel).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)} (got {engine!r})")
    check_duration_s(duration_s)
    if engine == "compiled" or (engine == "auto" and getattr(controller, "kernel", None) is not None):
        return simulate_fast(plant, controller, road, duration_s, x0, scenario=scenario, progress=progress)
    period = plant.period_s
    times, zl, zr, x, data = start_run(plant, road, duration_s, x0)
    n_steps = len(times) - 1
    every = max(1, n_steps // 100)
    for k in range(n_steps + 1):
        cmd = controller.command(x)
        (a_l, a_r), (u1, u2) = cmd.areas_m2, cmd.u
        if k == n_steps:
            period_outputs(x, a_l, a_r, u1, u2, cmd.fallback, zl[k], zr[k], times[k], plant.c, data[k])
            break
        x = period_step(
            x, a_l, a_r, u1, u2, cmd.fallback, zl[k], zr[k], zl[k + 1], zr[k + 1], times[k], period, plant.substeps,
            plant.c, data[k],
        )  # fmt: skip
        if progress is not None and k % every == 0:
            progress(k / n_steps)
    if progress is not None:
        progress(1.0)
    return run_result(data, plant, controller, road, scenario)
