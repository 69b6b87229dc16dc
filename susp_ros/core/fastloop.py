"""Compiled closed loop: :func:`susp_ros.core.simulate.simulate` without Python per period.

The loop order, the row layout and every number are those of the Python loop in
:mod:`.simulate` (controller at t_k sees x_k, its areas are held over
[t_k, t_k+1), the row of t_k holds x_k, the applied command, the accelerations
it produces at t_k and the road at t_k). Both loops call the same compiled
kernels (plant: :mod:`.plant`, controllers: :mod:`susp_ros.control.kernels`)
and the same road samples, so they agree to the last bit; ``test_fastloop.py``
checks that.

Only controllers whose ``kernel`` attribute is not None run here (the
built-in laws, unless a subclass overrides one of their methods).

numba's own cache check of :func:`run_periods` looks at this file only, not at the
kernels it inlines, so ``susp_ros/__init__.py`` points ``NUMBA_CACHE_DIR`` at
``~/.cache/susp_ros/numba/<hash>`` (``$XDG_CACHE_HOME`` if set), the hash taken over
every compiled source (core/hydraulics.py, core/plant.py, core/fastloop.py,
control/kernels.py): an edit of any of them, e.g. a new ``KIND_*`` law in
:mod:`susp_ros.control.kernels`, starts a fresh cache with no edit here. A new
compiled source file must be added to ``_COMPILED_SOURCES`` there; a
``NUMBA_CACHE_DIR`` set by the user is used as is, without that protection.
Laws: passive, fl_lqr, skyhook, groundhook, hybrid, clipped_lqr, bounded_hybrid
(``kernels.KIND_NAMES``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from ..control import kernels as ck
from .plant import STATE_NAMES, Plant, dynamics_into, rk4_period, strut_forces, strut_kinematics
from .simulate import CSV_COLUMNS, EXTRA_COLUMNS, RunResult, check_duration_s, road_on_grid

__all__ = ["KERNEL_COLUMNS", "run_periods", "simulate_fast", "supports"]

#: Order in which :func:`run_periods` computes the quantities of one row; ``col`` maps
#: each to its column in the data array.
KERNEL_COLUMNS = (
    "t",
    *STATE_NAMES,
    "ddz_b",
    "ddtheta",
    "ddz_lw",
    "ddz_rw",
    "s_l",
    "s_r",
    "ds_l",
    "ds_r",
    "p_l",
    "p_r",
    "f_l",
    "f_r",
    "fd_l",
    "fd_r",
    "z_lr",
    "z_rr",
    "area_l",
    "area_r",
    "u1",
    "u2",
    "fallback",
)
assert sorted(KERNEL_COLUMNS) == sorted(CSV_COLUMNS + EXTRA_COLUMNS)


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
    col: np.ndarray,
    data: np.ndarray,
) -> tuple:
    """Rows k0 .. k1-1 of a run starting from state ``x`` at row k0; returns (x at row k1, non-finite count).

    ``times``, ``zl``, ``zr`` have one entry per row (n_steps + 1); the last row gets no step.
    """
    n_rows = times.shape[0]
    out = np.empty(8)
    nonfinite = 0
    for k in range(k0, k1):
        area_l, area_r, u1, u2, fallback = ck.command(kind, x, c, kp, gain)
        if fallback:
            nonfinite += 1
        road_l = zl[k]
        road_r = zr[k]
        e_l, e_r, sd_l, sd_r = strut_kinematics(x, c)
        p_l, p_r, fs_l, fs_r, fd_l, fd_r = strut_forces(x, area_l, area_r, c)
        # derivative_into is exactly strut_forces + dynamics_into; reuse the forces.
        dynamics_into(x, fs_l + fd_l, fs_r + fd_r, road_l, road_r, c, out)
        row = data[k]
        row[col[0]] = times[k]
        for j in range(8):
            row[col[1 + j]] = x[j]
        row[col[9]] = out[5]
        row[col[10]] = out[7]
        row[col[11]] = out[1]
        row[col[12]] = out[3]
        row[col[13]] = e_l
        row[col[14]] = e_r
        row[col[15]] = sd_l
        row[col[16]] = sd_r
        row[col[17]] = p_l
        row[col[18]] = p_r
        row[col[19]] = fs_l + fd_l
        row[col[20]] = fs_r + fd_r
        row[col[21]] = fd_l
        row[col[22]] = fd_r
        row[col[23]] = road_l
        row[col[24]] = road_r
        row[col[25]] = area_l
        row[col[26]] = area_r
        row[col[27]] = u1
        row[col[28]] = u2
        row[col[29]] = 1.0 if fallback else 0.0
        if k + 1 < n_rows:
            x = rk4_period(x, area_l, area_r, road_l, road_r, zl[k + 1], zr[k + 1], period, substeps, c)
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
    """Compiled twin of :func:`susp_ros.core.simulate.simulate` (same arguments, same :class:`RunResult`).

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
    n_steps = int(round(duration_s / period))
    times = np.arange(n_steps + 1) * period
    zl, zr = road_on_grid(road, times)
    x = plant.initial_state() if x0 is None else np.asarray(x0, float).copy()
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != (8,):
        raise ValueError(f"x0 must have 8 entries (got shape {x.shape})")
    names = CSV_COLUMNS + EXTRA_COLUMNS
    col = np.array([names.index(n) for n in KERNEL_COLUMNS], dtype=np.int64)
    data = np.empty((n_steps + 1, len(names)))
    n_rows = n_steps + 1
    # With a progress callback, run in about 100 chunks (the state carries over exactly).
    chunk = n_rows if progress is None else max(1, n_steps // 100)
    nonfinite = 0
    for k0 in range(0, n_rows, chunk):
        k1 = min(k0 + chunk, n_rows)
        x, bad = run_periods(
            spec.kind, spec.kp, spec.gain, plant.c, x, times, zl, zr, period, plant.substeps, k0, k1, col, data
        )
        nonfinite += bad
        if progress is not None:
            progress(min(k1, n_steps) / n_steps if n_steps else 1.0)
    if hasattr(controller, "nonfinite_states"):
        controller.nonfinite_states += nonfinite
    return RunResult(
        columns={n: data[:, i] for i, n in enumerate(names)},
        scenario=scenario,
        controller=getattr(controller, "name", type(controller).__name__),
        period_s=period,
        impact_starts_s=tuple(getattr(road, "impact_starts_s", ())),
        nonfinite_states=getattr(controller, "nonfinite_states", nonfinite),
    )
