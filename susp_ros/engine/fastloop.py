"""Compiled closed loop: the built-in laws' kernels and :func:`.period.period_step`, no Python per period.

The loop order and every number are those of the Python loop in :mod:`.simulate`: both
call :func:`.period.period_step`, and the controller kernels of
:mod:`susp_ros.control.kernels` give the Python classes' numbers to the last bit
(``test_fastloop.py`` checks both).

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

from ..control import kernels as ck
from ..core.plant import Plant
from .period import RunResult, check_duration_s, period_outputs, period_step, run_result, start_run

__all__ = ["run_periods", "simulate_fast", "supports"]


@njit(cache=True, error_model="numpy")
def run_periods(
    kind: int,
    kp: np.ndarray,
    gain: np.ndarray,
    c: np.ndarray,
    x: np.ndarray,
    times: np.ndarray,
    zl: np.ndarray,
    zr: np.ndarray,
    period: float,
    substeps: int,
    k0: int,
    k1: int,
    data: np.ndarray,
) -> tuple:
    """Rows k0 .. k1-1 of a run starting from state ``x`` at row k0; returns (x at row k1, non-finite count).

    ``times``, ``zl``, ``zr`` have one entry per row (n_steps + 1); the last row gets no step.
    """
    n_rows = times.shape[0]
    nonfinite = 0
    for k in range(k0, k1):
        area_l, area_r, u1, u2, fallback = ck.command(kind, x, c, kp, gain)
        if fallback:
            nonfinite += 1
        if k + 1 < n_rows:
            x = period_step(
                x, area_l, area_r, u1, u2, fallback, zl[k], zr[k], zl[k + 1], zr[k + 1], times[k], period, substeps,
                c, data[k],
            )  # fmt: skip
        else:
            period_outputs(x, area_l, area_r, u1, u2, fallback, zl[k], zr[k], times[k], c, data[k])
    return x, nonfinite


def supports(controller) -> bool:
    """True when ``controller`` has a compiled kernel (runs in :func:`simulate_fast`)."""
    return getattr(controller, "kernel", None) is not None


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
    if spec is None:
        raise ValueError(f"controller {getattr(controller, 'name', controller)!r} has no compiled kernel")
    period = plant.period_s
    times, zl, zr, x, data = start_run(plant, road, duration_s, x0)
    n_rows = len(times)
    n_steps = n_rows - 1
    # With a progress callback, run in about 100 chunks (the state carries over exactly).
    chunk = n_rows if progress is None else max(1, n_steps // 100)
    nonfinite = 0
    for k0 in range(0, n_rows, chunk):
        k1 = min(k0 + chunk, n_rows)
        x, bad = run_periods(spec.kind, spec.kp, spec.gain, plant.c, x, times, zl, zr, period, plant.substeps, k0, k1,
                             data)  # fmt: skip
        nonfinite += bad
        if progress is not None:
            progress(min(k1, n_steps) / n_steps if n_steps else 1.0)
    if hasattr(controller, "nonfinite_states"):
        controller.nonfinite_states += nonfinite
    return run_result(data, plant, controller, road, scenario, nonfinite)
