"""Compiled closed loop: the built-in laws' kernels and the period stepper, no Python per period.

The loop follows :mod:`.stepper` (rules 1-3) like the Python loop of :mod:`.simulate`: per
period the controller's kernel (:func:`susp_ros.control.kernels.command_areas`, the one
:meth:`~susp_ros.control.base.Controller.command` dispatches to) and
:func:`.stepper.plant_period`.

numba's own cache check of :func:`run_periods` looks at this file only, not at the
kernels it inlines, so ``susp_ros/__init__.py`` points ``NUMBA_CACHE_DIR`` at
``~/.cache/susp_ros/numba/<hash>`` (``$XDG_CACHE_HOME`` if set), the hash taken over
every compiled source (``_COMPILED_SOURCES`` there): an edit of any of them starts a fresh
cache. A new compiled source file must be added to that list; a ``NUMBA_CACHE_DIR`` set by
the user is used as is, without that protection.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from susp_ros.control import kernels as ck
from susp_ros.control.preview_hybrid import preview_hybrid_command
from susp_ros.engine.period import RunResult, check_duration_s
from susp_ros.engine.stepper import measured, plant_period, run_result, start_run
from susp_ros.model.plant import Plant
from susp_ros.model.road import road_on_grid

__all__ = ["run_periods", "run_periods_preview_hybrid", "simulate_fast", "supports"]


@njit(cache=True, error_model="numpy")
def run_periods(
    kind: int,
    kp: np.ndarray,
    gain: np.ndarray,
    c: np.ndarray,
    s: np.ndarray,
    times: np.ndarray,
    zl: np.ndarray,
    zr: np.ndarray,
    period: float,
    substeps: int,
    area_nominal: float,
    k0: int,
    k1: int,
    data: np.ndarray,
    counts: np.ndarray,
) -> np.ndarray:
    """Rows k0 .. k1-1 of a run starting from carried state ``s`` at row k0; returns s at row k1.

    ``times``, ``zl``, ``zr`` have one entry per row (n_steps + 1); the last row gets no step.
    ``counts`` is the run's :class:`.stepper.PeriodStepper` counts vector (updated).
    """
    last = times.shape[0] - 1
    for k in range(k0, k1):
        area_l, area_r = ck.command_areas(kind, measured(s), c, kp, gain)
        j = min(k + 1, last)
        s, _ = plant_period(
            s, area_l, area_r, False, zl[k], zr[k], zl[j], zr[j], k, times[k], k == last, period, substeps, c,
            area_nominal, data[k], counts,
        )
    return s


@njit(cache=True, error_model="numpy")
def run_periods_preview_hybrid(
    kp: np.ndarray,
    sched: np.ndarray,
    memory: np.ndarray,
    n_ahead: int,
    c: np.ndarray,
    s: np.ndarray,
    times: np.ndarray,
    zl: np.ndarray,
    zr: np.ndarray,
    zl_ahead: np.ndarray,
    zr_ahead: np.ndarray,
    period: float,
    substeps: int,
    area_nominal: float,
    k0: int,
    k1: int,
    data: np.ndarray,
    counts: np.ndarray,
) -> np.ndarray:
    """:func:`run_periods` for preview_hybrid (:mod:`susp_ros.control.preview_hybrid`): per period its
    kernel on the road ahead ``zl_ahead[k:k + n_ahead + 1]`` (an empty window when ``n_ahead`` = 0, its
    no-preview form, as the Python loop), ``memory`` carried (updated in place)."""
    last = times.shape[0] - 1
    for k in range(k0, k1):
        if n_ahead > 0:
            wl, wr = zl_ahead[k:k + n_ahead + 1], zr_ahead[k:k + n_ahead + 1]
        else:
            wl, wr = zl_ahead[0:0], zr_ahead[0:0]
        area_l, area_r, _, _, _ = preview_hybrid_command(measured(s), c, kp, sched, wl, wr, memory)
        j = min(k + 1, last)
        s, _ = plant_period(
            s, area_l, area_r, False, zl[k], zr[k], zl[j], zr[j], k, times[k], k == last, period, substeps, c,
            area_nominal, data[k], counts,
        )
    return s


def supports(controller) -> bool:
    """True when ``controller`` has a compiled kernel (runs in :func:`simulate_fast`): a state-feedback
    law's ``kernel``, or preview_hybrid's ``road_ahead_kernel``."""
    return getattr(controller, "kernel", None) is not None or getattr(controller, "road_ahead_kernel", None) is not None


def simulate_fast(
    plant: Plant,
    controller,
    road,
    duration_s: float,
    x0: np.ndarray | None = None,
    *,
    scenario: str = "",
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Compiled twin of :func:`susp_ros.engine.simulate.simulate` (same arguments, same :class:`RunResult`).

    Raises
    ------
    InputError
        ``duration_s`` not a finite number > 0 (a ``ValueError``).
    ValueError
        A controller without a kernel.
    """
    check_duration_s(duration_s)
    spec = getattr(controller, "kernel", None)
    ahead = getattr(controller, "road_ahead_kernel", None) if spec is None else None
    if spec is None and ahead is None:
        raise ValueError(f"controller {getattr(controller, 'name', controller)!r} has no compiled kernel")
    stepper, times, zl, zr, s, data = start_run(plant, road, duration_s, x0)
    if ahead is not None:
        n_ahead = int(controller.road_ahead_periods)
        # the road past the run's end is the scenario's road (as the Python loop's)
        zl_ahead, zr_ahead = road_on_grid(road, np.arange(len(times) + n_ahead) * plant.period_s)
    n_rows = len(times)
    n_steps = n_rows - 1
    # With a progress callback, run in about 100 chunks (the state carries over exactly).
    chunk = n_rows if progress is None else max(1, n_steps // 100)
    for k0 in range(0, n_rows, chunk):
        k1 = min(k0 + chunk, n_rows)
        if ahead is None:
            s = run_periods(spec.kind, spec.kp, spec.gain, stepper.c, s, times, zl, zr, stepper.period_s,
                            stepper.substeps, stepper.area_nominal_m2, k0, k1, data, stepper.counts)
        else:
            s = run_periods_preview_hybrid(ahead.kp, ahead.schedule, ahead.memory, n_ahead, stepper.c, s, times, zl, zr,
                                           zl_ahead, zr_ahead, stepper.period_s, stepper.substeps,
                                           stepper.area_nominal_m2, k0, k1, data, stepper.counts)
        if progress is not None:
            progress(min(k1, n_steps) / n_steps if n_steps else 1.0)
    return run_result(data, stepper, plant, controller, road, scenario)
