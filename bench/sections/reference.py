"""Shared by the scipy and python_control sections: the engine's reference window and the rtol ladder."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from susp_ros.control import make_controller
from susp_ros.engine.simulate import simulate
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant
from susp_ros.model.scenarios import make_road

from .common import best_of

ACCURACY_M = 1e-6  # docs/model.md 10: body displacement error vs solve_ivp at rtol 1e-10
RTOL_LADDER = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
ATOL_PER_RTOL = 1e-3  # atol = 1e-3 rtol: positions are ~1e-2 m, velocities ~1e-1 m/s


def reference_window(quick: bool) -> tuple[Plant, dict, float]:
    """Engine fl_lqr run over the comparison window (both impacts of different_time in full mode)."""
    window = 0.8 if quick else 2.0
    p = load_params()
    plant = Plant(p)
    result = simulate(plant, make_controller("fl_lqr", p, plant), make_road(p, "different_time"), window)
    passive = simulate(plant, make_controller("passive", p, plant), make_road(p, "different_time"), window)
    return plant, {"fl_lqr": result, "passive": passive}, window


def one_shot_solve(plant: Plant, result, method: str, rtol: float, atol: float) -> np.ndarray:
    """One solve_ivp over the window, passive areas, road linear between its samples (the engine's model).

    ``max_step`` = one control period: the road input is piecewise linear on that grid, and
    from rest on a flat road the step-size control otherwise grows the step past the whole
    33 ms bump and never sees it (z_b error = the full response, at any rtol).
    """
    from scipy.integrate import solve_ivp

    t = result["t"]
    zl, zr = result["z_lr"], result["z_rr"]
    area = (result["area_l"][0], result["area_r"][0])

    def rhs(tt, y):
        return plant.derivative(y, area, (np.interp(tt, t, zl), np.interp(tt, t, zr)))

    sol = solve_ivp(
        rhs, (t[0], t[-1]), np.zeros(8), method=method, rtol=rtol, atol=atol, t_eval=t, max_step=t[1] - t[0]
    )
    return sol.y.T


def ladder(solve: Callable[[float, float], np.ndarray], reference_zb: np.ndarray) -> dict:
    """Loosest rtol of the ladder meeting ACCURACY_M on z_b; every step tried is reported."""
    tried = []
    for rtol in RTOL_LADDER:
        atol = ATOL_PER_RTOL * rtol
        t0 = time.perf_counter()
        try:
            states = solve(rtol, atol)
            err = float(np.max(np.abs(states[:, 4] - reference_zb)))
        except Exception as exc:  # noqa: BLE001 - a failing solver is a benchmark result
            tried.append({"rtol": rtol, "error": f"{type(exc).__name__}: {exc}"})
            continue
        wall = time.perf_counter() - t0
        tried.append({"rtol": rtol, "atol": atol, "wall_s": wall, "max_zb_error_m": err})
        if err < ACCURACY_M:
            return {"rtol": rtol, "atol": atol, "wall_s": wall, "max_zb_error_m": err, "ladder": tried}
    return {"rtol": None, "wall_s": None, "ladder": tried}


def engine_time(name: str, window: float) -> float:
    p = load_params()
    plant = Plant(p)
    ctl = make_controller(name, p, plant)
    road = make_road(p, "different_time")
    simulate(plant, ctl, road, 0.01)
    wall, _ = best_of(lambda: simulate(plant, ctl, road, window), 5)
    return wall


