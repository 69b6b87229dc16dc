"""scipy: the same model with ``scipy.integrate.solve_ivp`` (LSODA, RK45, DOP853).

Period by period with the engine's fl_lqr commands held (the fair closed-loop setup), and
one-shot passive. For each method the loosest rtol of a ladder (1e-3 .. 1e-10) whose max
|z_b error| against a DOP853 rtol 1e-10 reference stays below 1e-6 m, and its time per
simulated second. (Module ``scipy_cmp``, not ``scipy``, so that it never shadows the library.)
"""

from __future__ import annotations

import time

import numpy as np

from susp_ros.model.plant import Plant

from .common import Output
from .reference import ACCURACY_M, ATOL_PER_RTOL, engine_time, ladder, one_shot_solve, reference_window

NAME = "scipy"
FIGURES = ("engine_vs_best_scipy",)


def _held_solve(plant: Plant, result, method: str, rtol: float, atol: float) -> np.ndarray:
    """solve_ivp period by period with the run's areas held and its road ramped: states at the row times."""
    from scipy.integrate import solve_ivp

    t = result["t"]
    zl, zr = result["z_lr"], result["z_rr"]
    al, ar = result["area_l"], result["area_r"]
    period = t[1] - t[0]
    x = np.zeros(8)
    out = np.empty((len(t), 8))
    out[0] = x
    for k in range(len(t) - 1):
        areas = (al[k], ar[k])
        r0l, r0r, t0 = zl[k], zr[k], t[k]
        sl, sr = (zl[k + 1] - r0l) / period, (zr[k + 1] - r0r) / period

        def rhs(tt, y, areas=areas, r0l=r0l, r0r=r0r, sl=sl, sr=sr, t0=t0):
            d = tt - t0
            return plant.derivative(y, areas, (r0l + sl * d, r0r + sr * d))

        sol = solve_ivp(rhs, (t[k], t[k + 1]), x, method=method, rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        out[k + 1] = x
    return out



def run(quick: bool, out: Output) -> dict:
    plant, runs, window = reference_window(quick)
    t0 = time.perf_counter()
    ref_held = _held_solve(plant, runs["fl_lqr"], "DOP853", 1e-10, 1e-13)
    t_ref_held = time.perf_counter() - t0
    ref_one = one_shot_solve(plant, runs["passive"], "DOP853", 1e-10, 1e-13)
    engine_err_held = float(np.max(np.abs(runs["fl_lqr"]["z_b"] - ref_held[:, 4])))
    engine_err_one = float(np.max(np.abs(runs["passive"]["z_b"] - ref_one[:, 4])))
    eng_fl = engine_time("fl_lqr", window)
    eng_passive = engine_time("passive", window)
    held, one_shot = {}, {}
    for method in ("LSODA", "RK45", "DOP853"):
        held[method] = ladder(
            lambda rtol, atol, m=method: _held_solve(plant, runs["fl_lqr"], m, rtol, atol), ref_held[:, 4]
        )
        one_shot[method] = ladder(
            lambda rtol, atol, m=method: one_shot_solve(plant, runs["passive"], m, rtol, atol), ref_one[:, 4]
        )
    for kind, res, eng in (("held fl_lqr", held, eng_fl), ("one-shot passive", one_shot, eng_passive)):
        for method, r in res.items():
            if r["wall_s"] is None:
                out.row(f"{kind} {method}", "no rtol met 1e-6 m", "")
                continue
            r["ratio_vs_engine"] = r["wall_s"] / eng
            out.row(f"{kind} {method} rtol {r['rtol']:.0e}", r["wall_s"] / window * 1e3, "ms/sim s")
    best_held = min((r["wall_s"] for r in held.values() if r["wall_s"] is not None), default=None)
    best_one = min((r["wall_s"] for r in one_shot.values() if r["wall_s"] is not None), default=None)
    ratio = best_held / eng_fl if best_held is not None else None
    out.figure("engine_vs_best_scipy", ratio)
    out.row("engine vs best held-command solve_ivp", ratio, "x faster")
    if best_one is not None:
        out.row("engine passive vs best one-shot solve_ivp", best_one / eng_passive, "x faster")
    out.row("engine max |z_b error| (fl_lqr, passive)", f"{engine_err_held:.1e}, {engine_err_one:.1e}", "m")
    return {
        "window_s": window,
        "accuracy_m": ACCURACY_M,
        "atol_per_rtol": ATOL_PER_RTOL,
        "reference": "DOP853 rtol 1e-10 atol 1e-13",
        "reference_held_wall_s": t_ref_held,
        "engine_fl_lqr_wall_s": eng_fl,
        "engine_passive_wall_s": eng_passive,
        "engine_max_zb_error_m": {"fl_lqr_held": engine_err_held, "passive_one_shot": engine_err_one},
        "held_fl_lqr": held,
        "one_shot_passive": one_shot,
        "best_held_wall_s": best_held,
        "best_one_shot_wall_s": best_one,
        "engine_vs_best_held": ratio,
        "engine_passive_vs_best_one_shot": best_one / eng_passive if best_one is not None else None,
    }

