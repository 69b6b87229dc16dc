"""python_control: ``control.input_output_response`` against the engine.

A ``NonlinearIOSystem`` of the plant (inputs: areas and road heights), passive, on the rtol
ladder of the scipy section; and the fl_lqr closed loop as a discrete-time interconnection
(python-control cannot simulate a continuous plant with a discrete controller together).
"""

from __future__ import annotations

import time

import numpy as np

from susp_ros.control import make_controller
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant

from .common import Output
from .reference import engine_time, ladder, one_shot_solve, reference_window

NAME = "python_control"
FIGURES = ("engine_vs_python_control",)


def _plant_iosystem(plant: Plant):
    import control

    def updfcn(t, x, u, params):
        return plant.derivative(x, (u[0], u[1]), (u[2], u[3]))

    return control.NonlinearIOSystem(
        updfcn, None, inputs=["area_l", "area_r", "z_lr", "z_rr"], states=8, outputs=8, name="half_vehicle"
    )


def _discrete_closed_loop(plant: Plant, ctl, period: float):
    """Plant as a discrete system (the engine's RK4 period step) closed with fl_lqr: same numbers as the engine."""
    import control

    def plant_step(t, x, u, params):
        return plant.step(x, (u[0], u[1]), (u[2], u[3]), (u[4], u[5]))

    def ctl_out(t, x, u, params):
        cmd = ctl.command(np.asarray(u, float))
        return np.array(cmd.areas_m2)

    psys = control.NonlinearIOSystem(
        plant_step, lambda t, x, u, params: x, inputs=["al", "ar", "l0", "r0", "l1", "r1"],
        outputs=[f"x{i}" for i in range(8)], states=8, dt=period, name="plant_d",
    )
    csys = control.NonlinearIOSystem(
        None, ctl_out, inputs=[f"x{i}" for i in range(8)], outputs=["al", "ar"], dt=period, name="fl_lqr",
    )
    return control.interconnect(
        [psys, csys], inplist=["plant_d.l0", "plant_d.r0", "plant_d.l1", "plant_d.r1"],
        outlist=[f"plant_d.x{i}" for i in range(8)],
        connections=[["plant_d.al", "fl_lqr.al"], ["plant_d.ar", "fl_lqr.ar"]]
        + [[f"fl_lqr.x{i}", f"plant_d.x{i}"] for i in range(8)],
        dt=period,
    )


def run(quick: bool, out: Output) -> dict:
    import control

    plant, runs, window = reference_window(quick)
    passive = runs["passive"]
    ref_one = one_shot_solve(plant, passive, "DOP853", 1e-10, 1e-13)
    sys_ = _plant_iosystem(plant)
    t = passive["t"]
    U = np.vstack([passive["area_l"], passive["area_r"], passive["z_lr"], passive["z_rr"]])

    def solve(method, rtol, atol):
        resp = control.input_output_response(
            sys_, t, U, np.zeros(8), solve_ivp_method=method,
            solve_ivp_kwargs={"rtol": rtol, "atol": atol, "max_step": t[1] - t[0]},  # see one_shot_solve
        )
        return np.asarray(resp.states).T

    res = {m: ladder(lambda rtol, atol, m=m: solve(m, rtol, atol), ref_one[:, 4]) for m in ("LSODA", "RK45")}
    eng = engine_time("passive", window)
    for m, r in res.items():
        if r["wall_s"] is not None:
            r["ratio_vs_engine"] = r["wall_s"] / eng
            out.row(f"input_output_response passive {m} rtol {r['rtol']:.0e}",
                    r["wall_s"] / window * 1e3, "ms/sim s")
    best = min((r["wall_s"] for r in res.values() if r["wall_s"] is not None), default=None)
    ratio = best / eng if best is not None else None
    out.figure("engine_vs_python_control", ratio)
    out.row("engine vs best input_output_response (passive)", ratio, "x faster")

    # Closed loop: a continuous plant with a discrete fl_lqr cannot be simulated together by
    # python-control (interconnect needs one timebase); the plant is discretized with the
    # engine's own RK4 period step instead, so the loop is exact and measures the overhead.
    closed: dict = {}
    try:
        p = load_params()
        fl = runs["fl_lqr"]
        ctl = make_controller("fl_lqr", p, plant)
        loop = _discrete_closed_loop(plant, ctl, plant.period_s)
        zl, zr = fl["z_lr"], fl["z_rr"]
        Ud = np.vstack([zl, zr, np.append(zl[1:], zl[-1]), np.append(zr[1:], zr[-1])])
        t0 = time.perf_counter()
        resp = control.input_output_response(loop, t, Ud, np.zeros(8))
        wall = time.perf_counter() - t0
        zb = np.asarray(resp.outputs)[4]
        eng_fl = engine_time("fl_lqr", window)
        closed = {
            "setup": "discrete interconnect: plant = engine RK4 period step, controller = FlLqrController.command",
            "wall_s": wall,
            "max_zb_diff_vs_engine_m": float(np.max(np.abs(zb - fl["z_b"]))),
            "ratio_vs_engine": wall / eng_fl,
        }
        out.row("closed loop fl_lqr (discrete interconnect)", wall / window * 1e3, "ms/sim s")
        out.row("engine vs discrete closed loop", wall / eng_fl, "x faster")
    except Exception as exc:  # noqa: BLE001 - record why, keep the benchmark going
        closed = {"error": f"{type(exc).__name__}: {exc}"}
    try:  # document the continuous-plant + discrete-controller case
        csys = control.NonlinearIOSystem(None, lambda t, x, u, params: u[:2], inputs=8, outputs=2, dt=plant.period_s)
        control.interconnect([sys_, csys], inplist=[], outlist=[])
        mixed = "accepted"
    except Exception as exc:  # noqa: BLE001
        mixed = f"refused: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    closed["continuous_plant_with_discrete_controller"] = mixed
    return {
        "window_s": window,
        "reference": "solve_ivp DOP853 rtol 1e-10 one-shot passive",
        "engine_passive_wall_s": eng,
        "passive": res,
        "best_wall_s": best,
        "engine_vs_best": ratio,
        "closed_loop_fl_lqr": closed,
    }

