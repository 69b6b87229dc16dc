"""Offline closed-loop run: controller at the control rate, plant integrated in between.

The same loop order is used by the ROS plant node in lock-step mode, so both give
the same numbers: at each period start t_k the controller sees x_k, its areas are
held over [t_k, t_k+1), and the row recorded for t_k holds x_k, the applied areas,
the accelerations they produce at t_k and the road heights at t_k.

Controllers with a compiled kernel (``controller.kernel is not None``: the
built-in laws) run in the compiled twin of this loop, :mod:`.fastloop`, which
gives the same numbers about 100x faster; ``engine="python"`` forces the loop
below, which every other controller uses.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .plant import STATE_NAMES, Plant

CSV_COLUMNS = (
    "t",
    *STATE_NAMES,
    "ddz_b",
    "ddtheta",
    "s_l",
    "s_r",
    "z_lr",
    "z_rr",
    "area_l",
    "area_r",
    "p_l",
    "p_r",
    "f_l",
    "f_r",
)
EXTRA_COLUMNS = ("u1", "u2", "ddz_lw", "ddz_rw", "ds_l", "ds_r", "fd_l", "fd_r", "fallback")


@dataclass
class RunResult:
    """Time series of one run, one row per control period, plus run facts."""

    columns: dict[str, np.ndarray]
    scenario: str
    controller: str
    period_s: float
    impact_starts_s: tuple[float, ...]
    nonfinite_states: int = 0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]


def row_values(plant: Plant, t: float, x: np.ndarray, command, road: tuple[float, float]) -> dict[str, float]:
    """All columns of one row (CSV + extras) for state ``x`` under ``command`` at time ``t``."""
    out = plant.outputs(x, command.areas_m2, road)
    row = {"t": t}
    row.update(zip(STATE_NAMES, (float(v) for v in x), strict=True))
    row.update(out)
    row["z_lr"], row["z_rr"] = road
    row["area_l"], row["area_r"] = command.areas_m2
    row["u1"], row["u2"] = command.u
    row["fallback"] = float(command.fallback)
    return row


def road_on_grid(road, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Road heights (z_lr, z_rr) [m] at every time of ``times`` [s], as float arrays of its shape.

    Uses the road's vectorized ``heights_on_grid`` when it has one, else ``heights(times)``.
    """
    grid = getattr(road, "heights_on_grid", None)
    zl, zr = grid(times) if grid is not None else road.heights(times)
    zl = np.ascontiguousarray(np.broadcast_to(np.asarray(zl, float), times.shape))
    zr = np.ascontiguousarray(np.broadcast_to(np.asarray(zr, float), times.shape))
    return zl, zr


ENGINES = ("auto", "python", "compiled")


def check_duration_s(duration_s) -> float:
    """``duration_s`` as a float; InputError (a ValueError) unless it is a finite number > 0."""
    try:
        value = float(duration_s)
    except (TypeError, ValueError, OverflowError):
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(f"duration_s must be a finite number > 0 (got {duration_s!r})")
    return value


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
        ``python`` (always the Python loop, the reference) or ``compiled`` (the compiled
        loop; ValueError for a controller without a kernel).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)} (got {engine!r})")
    check_duration_s(duration_s)
    if engine == "compiled" or (engine == "auto" and getattr(controller, "kernel", None) is not None):
        from .fastloop import simulate_fast  # compiled twin; imports the controller kernels

        return simulate_fast(plant, controller, road, duration_s, x0, scenario=scenario, progress=progress)
    period = plant.period_s
    n_steps = int(round(duration_s / period))
    times = np.arange(n_steps + 1) * period
    zl, zr = road_on_grid(road, times)
    x = plant.initial_state() if x0 is None else np.asarray(x0, float).copy()
    names = CSV_COLUMNS + EXTRA_COLUMNS
    data = np.empty((n_steps + 1, len(names)))
    every = max(1, n_steps // 100)
    for k in range(n_steps + 1):
        cmd = controller.command(x)
        row = row_values(plant, float(times[k]), x, cmd, (float(zl[k]), float(zr[k])))
        data[k] = [row[n] for n in names]
        if k == n_steps:
            break
        x = plant.step(x, cmd.areas_m2, (zl[k], zr[k]), (zl[k + 1], zr[k + 1]))
        if progress is not None and k % every == 0:
            progress(k / n_steps)
    if progress is not None:
        progress(1.0)
    return RunResult(
        columns={n: data[:, i] for i, n in enumerate(names)},
        scenario=scenario,
        controller=getattr(controller, "name", type(controller).__name__),
        period_s=period,
        impact_starts_s=tuple(getattr(road, "impact_starts_s", ())),
        nonfinite_states=getattr(controller, "nonfinite_states", 0),
    )
