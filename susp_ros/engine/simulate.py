"""Offline closed-loop run: controller at the control rate, plant integrated in between.

Each period follows the rules of :mod:`.stepper` (the ROS plant and controller nodes follow
them too, so a lock-step graph run equals an offline run). Controllers with a compiled
kernel (the built-in laws, :func:`.fastloop.supports`) run in the compiled loop of
:mod:`.fastloop`, with the same numbers and no Python call per period; any other controller (one a user
writes in Python) is asked for its command here, once per period. ``engine="python"``
runs this loop for every controller.

A controller that reads the road ahead says how far with ``road_ahead_periods`` = N > 0; its
``command`` then gets ``road_ahead`` = (z_lr, z_rr), the road heights [m] at t_k, t_k + T, ...,
t_k + N T (past the run's end, the scenario's road), and nothing of the road beyond.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from susp_ros.engine.fastloop import simulate_fast, supports
from susp_ros.engine.period import RunResult, check_duration_s
from susp_ros.engine.stepper import measured, run_result, start_run
from susp_ros.model.plant import Plant
from susp_ros.model.road import road_on_grid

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
    x0 : initial state (equilibrium coordinates, finite); default the plant's initial condition.
    progress : called with the fraction done, about 100 times per run.
    engine : ``auto`` (compiled loop when the controller has a kernel, else Python),
        ``python`` (the controller's ``command`` every period) or ``compiled`` (the compiled
        loop; ValueError for a controller without a kernel).

    Returns
    -------
    RunResult
        Its ``error`` is set when the state had to be held (:mod:`.stepper`, rule 3).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)} (got {engine!r})")
    check_duration_s(duration_s)
    if engine == "compiled" or (engine == "auto" and supports(controller)):
        return simulate_fast(plant, controller, road, duration_s, x0, scenario=scenario, progress=progress)
    stepper, times, zl, zr, s, data = start_run(plant, road, duration_s, x0)
    n_steps = len(times) - 1
    every = max(1, n_steps // 100)
    ahead = int(getattr(controller, "road_ahead_periods", 0))
    if ahead > 0:  # the road past the run's end is the scenario's road
        zl_ahead, zr_ahead = road_on_grid(road, np.arange(n_steps + 1 + ahead) * plant.period_s)
    for k in range(n_steps + 1):
        if ahead > 0:
            cmd = controller.command(measured(s), road_ahead=(zl_ahead[k:k + ahead + 1], zr_ahead[k:k + ahead + 1]))
        else:
            cmd = controller.command(measured(s))
        j = min(k + 1, n_steps)
        s, _ = stepper.advance(
            k, times[k], s, cmd.areas_m2, cmd.fallback, (zl[k], zr[k]), (zl[j], zr[j]), k == n_steps, data[k]
        )
        if progress is not None and k % every == 0:
            progress(k / n_steps if n_steps else 1.0)
    if progress is not None:
        progress(1.0)
    return run_result(data, stepper, plant, controller, road, scenario)
