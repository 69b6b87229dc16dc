#!/usr/bin/env python3
"""Benchmark of the simulation engine and of the ROS graph.

Usage::

    python bench/run.py [--quick] [--out bench/results/latest.json] [--only engine,scipy,...]

The benchmark is a list of sections run in order (:data:`SECTIONS`); each gets
the shared :class:`Context`, returns a dict of detail figures stored under its
name in the JSON, may set headline keys in ``ctx.summary`` and adds rows to the
printed table. Sections register themselves with :func:`section`.

The headline figures (:data:`FIGURES`, top-level keys of the JSON) are present only when
measured: a figure whose section was left out (``--only``) is listed in ``"skipped"``, one its
section failed to produce (an error, no rtol of the ladder met, a NaN) in ``"unmeasured"``
with the reason, and detail figures left out on purpose (the cold compile in ``--quick``) are
listed in ``"skipped"`` as ``section.key``.  So no key of the JSON is ever a placeholder.

Engine sections
---------------
engine
    Wall time and real-time factor of 10 s of ``different_time`` with ``fl_lqr``
    at 1 kHz (warm, best of N), first-call time with a cold and a warm numba
    cache (fresh subprocesses), the Python reference loop, and a profile of
    where the compiled loop spends its time.
scipy
    The same model with ``scipy.integrate.solve_ivp`` (LSODA, RK45, DOP853):
    period by period with the engine's fl_lqr commands held (the fair closed-loop
    setup), and one-shot passive. For each method the loosest rtol of a ladder
    (1e-3 .. 1e-10) whose max |z_b error| against a DOP853 rtol 1e-10 reference
    stays below 1e-6 m, and its time per simulated second.
python_control
    ``control.input_output_response`` on a ``NonlinearIOSystem`` of the plant
    (inputs: areas and road heights), passive, same ladder; and the fl_lqr closed
    loop as a discrete-time interconnection.
scaling
    Engine time for long ISO 8608 runs (time per simulated second, road synthesis
    reported apart) and a batch of seeded random roads, serial vs a process pool.

ROS sections
------------
Each graph run leases a ROS_DOMAIN_ID of its own from :mod:`susp_ros.ros.domains` (released
after the run), so the benchmark never shares a domain with a test or another benchmark.

ros_lockstep
    Real-time factor of a lock-step graph run (recorder, road, controller, plant as separate
    processes), state -> command latency, messages missing from the bag.
ros_realtime
    A realtime run at 1 kHz: fraction of commands in time, latency p50/p99/max, missed plant
    ticks, recorder drops.
recorder
    ``bench/flood.py`` publishes JointState as fast as the recorder takes it: sustained msg/s
    and MB/s into MCAP.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import multiprocessing as mp
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from susp_ros.control import make_controller  # noqa: E402
from susp_ros.core.params import Params, load_params  # noqa: E402
from susp_ros.core.plant import Plant  # noqa: E402
from susp_ros.core.scenarios import make_road  # noqa: E402
from susp_ros.engine.period import road_on_grid  # noqa: E402
from susp_ros.engine.simulate import simulate  # noqa: E402
from susp_ros.ros.domains import DomainLease  # noqa: E402

DEFAULT_OUT = ROOT / "bench" / "results" / "latest.json"
ACCURACY_M = 1e-6  # MODEL.md 10: body displacement error vs solve_ivp at rtol 1e-10
RTOL_LADDER = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
ATOL_PER_RTOL = 1e-3  # atol = 1e-3 rtol: positions are ~1e-2 m, velocities ~1e-1 m/s
# Headline figures (top-level JSON keys, read by scripts/update_readme.py) -> the section setting them.
FIGURES = {
    "engine_rtf": "engine",
    "engine_vs_best_scipy": "scipy",
    "engine_vs_python_control": "python_control",
    "ros_lockstep_rtf": "ros_lockstep",
    "realtime_in_time_fraction": "ros_realtime",
    "realtime_latency_p50_ms": "ros_realtime",
    "realtime_latency_p99_ms": "ros_realtime",
    "realtime_latency_max_ms": "ros_realtime",
    "realtime_missed_steps": "ros_realtime",
    "recorder_drops_1khz": "ros_realtime",
    "recorder_max_msgs_per_s": "recorder",
}


# --------------------------------------------------------------------------- framework


@dataclass
class Context:
    """What every section sees: options, parameters, headline keys, table rows, earlier results."""

    quick: bool
    params: Params
    summary: dict = field(default_factory=dict)
    details: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)
    skipped: list = field(default_factory=list)

    def row(self, section: str, name: str, value, unit: str = "") -> None:
        self.rows.append((section, name, value, unit))

    def skip(self, section: str, key: str) -> None:
        """Record that detail ``key`` of ``section`` is left out on purpose (listed in ``"skipped"``)."""
        self.skipped.append(f"{section}.{key}")


SECTIONS: list[tuple[str, Callable[[Context], dict]]] = []


def section(name: str):
    """Register ``func(ctx) -> dict`` as benchmark section ``name`` (run in registration order)."""

    def register(func):
        SECTIONS.append((name, func))
        return func

    return register


def best_of(func: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Smallest wall time of ``repeats`` calls [s] and the last result."""
    best = float("inf")
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t0)
    return best, out


def machine_info() -> dict:
    import numba
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    ram_gb = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                ram_gb = round(int(line.split()[1]) / 1024**2, 2)
    except OSError:
        pass
    try:
        import control

        control_version = control.__version__
    except ImportError:
        control_version = None
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "cpu_model": cpu,
        "cores": os.cpu_count(),
        "ram_gb": ram_gb,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "control": control_version,
        "load_average_at_start": load,
    }


# --------------------------------------------------------------------------- engine


_FIRST_CALL_SNIPPET = """
import time, json
t0 = time.perf_counter()
from susp_ros.core.params import load_params
from susp_ros.core.plant import Plant
from susp_ros.core.scenarios import make_road
from susp_ros.engine.simulate import simulate
from susp_ros.control import make_controller
p = load_params(); plant = Plant(p); ctl = make_controller('fl_lqr', p, plant)
road = make_road(p, 'different_time')
t1 = time.perf_counter()
simulate(plant, ctl, road, 10.0)
t2 = time.perf_counter()
simulate(plant, ctl, road, 10.0)
t3 = time.perf_counter()
print(json.dumps({'imports_and_setup_s': t1 - t0, 'first_call_s': t2 - t1, 'second_call_s': t3 - t2}))
"""


def _first_call(cache_dir: str | None) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    proc = subprocess.run(
        [sys.executable, "-c", _FIRST_CALL_SNIPPET], env=env, capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "failed"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _profile_compiled_loop(plant: Plant, ctl, n_periods: int) -> dict:
    """Time per period of the loop's parts, each in a compiled loop of its own."""
    from numba import njit

    from susp_ros.control import kernels as ck
    from susp_ros.core.plant import derivative_into, rk4_period

    @njit
    def steps(x, c, n, area, substeps):
        for _ in range(n):
            x = rk4_period(x, area, area, 0.0, 0.0, 0.0, 0.0, 1e-3, substeps, c)
        return x

    @njit
    def derivs(x, c, n, area):
        out = np.empty(8)
        s = 0.0
        for k in range(n):
            x[0] = 1e-3 + 1e-12 * k
            derivative_into(x, area, area, 0.0, 0.0, c, out)
            s += out[5]
        return s

    @njit
    def commands(kind, states, c, kp, gain):
        s = 0.0
        for i in range(states.shape[0]):
            s += ck.command(kind, states[i], c, kp, gain)[0]
        return s

    area = plant.params.valve.nominal_orifice_area
    x = np.array([0.001, 0.05, -0.001, -0.05, 0.0005, 0.01, 0.0002, 0.01])
    substeps = plant.substeps
    steps(x.copy(), plant.c, 10, area, substeps)
    derivs(x.copy(), plant.c, 10, area)
    rng = np.random.default_rng(1)
    states = rng.normal(size=(n_periods, 8)) * np.array([0.01, 0.3, 0.01, 0.3, 0.01, 0.2, 0.005, 0.1])
    spec = ctl.kernel
    commands(spec.kind, states[:10], plant.c, spec.kp, spec.gain)
    t_step, _ = best_of(lambda: steps(x.copy(), plant.c, n_periods, area, substeps), 3)
    n_der = n_periods * 4 * substeps
    t_der, _ = best_of(lambda: derivs(x.copy(), plant.c, n_der, area), 3)
    t_cmd, _ = best_of(lambda: commands(spec.kind, states, plant.c, spec.kp, spec.gain), 3)
    return {
        "rk4_period_us": 1e6 * t_step / n_periods,
        "derivative_ns": 1e9 * t_der / n_der,
        "derivatives_per_period": 4 * substeps,
        "fl_lqr_command_us": 1e6 * t_cmd / n_periods,
    }


@section("engine")
def bench_engine(ctx: Context) -> dict:
    p = ctx.params
    duration = 10.0
    repeats = 3 if ctx.quick else 10
    plant = Plant(p)
    ctl = make_controller("fl_lqr", p, plant)
    road = make_road(p, "different_time")
    simulate(plant, ctl, road, 0.01)  # load or compile the kernels
    warm, _ = best_of(lambda: simulate(plant, ctl, road, duration), repeats)
    passive = make_controller("passive", p, plant)
    warm_passive, _ = best_of(lambda: simulate(plant, passive, road, duration), repeats)
    py_duration = 2.0 if ctx.quick else duration
    t_py, _ = best_of(lambda: simulate(plant, ctl, road, py_duration, engine="python"), 1)
    t_py_per_s = t_py / py_duration
    from susp_ros.engine.experiment import run

    t_run, _ = best_of(lambda: run(p, "different_time", "fl_lqr", duration_s=duration), 1 if ctx.quick else 3)
    t_road, _ = best_of(lambda: road_on_grid(road, np.arange(10001) * plant.period_s), repeats)
    cached = _first_call(None)
    if ctx.quick:  # a cold numba compile alone takes ~10 s
        cold = None
        ctx.skip("engine", "first_call_cold_compile")
    else:
        with tempfile.TemporaryDirectory() as cache_dir:
            cold = _first_call(cache_dir)
    profile = _profile_compiled_loop(plant, ctl, 2000 if ctx.quick else 10000)
    periods = duration / plant.period_s
    per_period_us = 1e6 * warm / periods
    profile["loop_per_period_us"] = per_period_us
    profile["rk4_share"] = profile["rk4_period_us"] / per_period_us
    profile["command_share"] = profile["fl_lqr_command_us"] / per_period_us
    rtf = duration / warm
    ctx.summary["engine_rtf"] = rtf
    ctx.row("engine", "fl_lqr different_time 10 s (warm, best)", warm * 1e3, "ms")
    ctx.row("engine", "real-time factor", rtf, "x")
    ctx.row("engine", "passive 10 s (warm, best)", warm_passive * 1e3, "ms")
    ctx.row("engine", "python loop (per simulated s)", t_py_per_s * 1e3, "ms")
    ctx.row("engine", "speed-up vs python loop", t_py_per_s * duration / warm, "x")
    ctx.row("engine", "experiment.run 10 s (incl. metrics)", t_run * 1e3, "ms")
    ctx.row("engine", "first call, numba cache warm", cached.get("first_call_s", float("nan")), "s")
    if cold is not None and "first_call_s" in cold:
        ctx.row("engine", "first call, cold compile", cold["first_call_s"], "s")
    ctx.row("engine", "per period: loop / rk4 / command", f"{per_period_us:.2f} / {profile['rk4_period_us']:.2f} / "
            f"{profile['fl_lqr_command_us']:.2f}", "us")
    out = {
        "scenario": "different_time",
        "controller": "fl_lqr",
        "duration_s": duration,
        "control_rate_hz": p.sim.control_rate,
        "substeps": p.sim.substeps,
        "repeats": repeats,
        "wall_s": warm,
        "rtf": rtf,
        "passive_wall_s": warm_passive,
        "passive_rtf": duration / warm_passive,
        "python_loop_s_per_sim_s": t_py_per_s,
        "speedup_vs_python_loop": t_py_per_s * duration / warm,
        "experiment_run_s": t_run,
        "road_grid_s": t_road,
        "first_call_cached": cached,
        "first_call_cold_compile": cold,
        "profile": profile,
    }
    if cold is None:
        del out["first_call_cold_compile"]
    return out


# --------------------------------------------------------------------------- scipy


def _reference_window(ctx: Context) -> tuple[Plant, dict, float]:
    """Engine fl_lqr run over the comparison window (both impacts of different_time in full mode)."""
    window = 0.8 if ctx.quick else 2.0
    p = ctx.params
    plant = Plant(p)
    result = simulate(plant, make_controller("fl_lqr", p, plant), make_road(p, "different_time"), window)
    passive = simulate(plant, make_controller("passive", p, plant), make_road(p, "different_time"), window)
    return plant, {"fl_lqr": result, "passive": passive}, window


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


def _one_shot_solve(plant: Plant, result, method: str, rtol: float, atol: float) -> np.ndarray:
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


def _ladder(solve: Callable[[float, float], np.ndarray], reference_zb: np.ndarray) -> dict:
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


def _engine_time(ctx: Context, name: str, window: float) -> float:
    p = ctx.params
    plant = Plant(p)
    ctl = make_controller(name, p, plant)
    road = make_road(p, "different_time")
    simulate(plant, ctl, road, 0.01)
    wall, _ = best_of(lambda: simulate(plant, ctl, road, window), 5)
    return wall


@section("scipy")
def bench_scipy(ctx: Context) -> dict:
    plant, runs, window = _reference_window(ctx)
    t0 = time.perf_counter()
    ref_held = _held_solve(plant, runs["fl_lqr"], "DOP853", 1e-10, 1e-13)
    t_ref_held = time.perf_counter() - t0
    ref_one = _one_shot_solve(plant, runs["passive"], "DOP853", 1e-10, 1e-13)
    engine_err_held = float(np.max(np.abs(runs["fl_lqr"]["z_b"] - ref_held[:, 4])))
    engine_err_one = float(np.max(np.abs(runs["passive"]["z_b"] - ref_one[:, 4])))
    eng_fl = _engine_time(ctx, "fl_lqr", window)
    eng_passive = _engine_time(ctx, "passive", window)
    held, one_shot = {}, {}
    for method in ("LSODA", "RK45", "DOP853"):
        held[method] = _ladder(
            lambda rtol, atol, m=method: _held_solve(plant, runs["fl_lqr"], m, rtol, atol), ref_held[:, 4]
        )
        one_shot[method] = _ladder(
            lambda rtol, atol, m=method: _one_shot_solve(plant, runs["passive"], m, rtol, atol), ref_one[:, 4]
        )
    for kind, res, eng in (("held fl_lqr", held, eng_fl), ("one-shot passive", one_shot, eng_passive)):
        for method, r in res.items():
            if r["wall_s"] is None:
                ctx.row("scipy", f"{kind} {method}", "no rtol met 1e-6 m", "")
                continue
            r["ratio_vs_engine"] = r["wall_s"] / eng
            ctx.row("scipy", f"{kind} {method} rtol {r['rtol']:.0e}", r["wall_s"] / window * 1e3, "ms/sim s")
    best_held = min((r["wall_s"] for r in held.values() if r["wall_s"] is not None), default=None)
    best_one = min((r["wall_s"] for r in one_shot.values() if r["wall_s"] is not None), default=None)
    ratio = best_held / eng_fl if best_held is not None else None
    ctx.summary["engine_vs_best_scipy"] = ratio
    ctx.row("scipy", "engine vs best held-command solve_ivp", ratio, "x faster")
    if best_one is not None:
        ctx.row("scipy", "engine passive vs best one-shot solve_ivp", best_one / eng_passive, "x faster")
    ctx.row("scipy", "engine max |z_b error| (fl_lqr, passive)", f"{engine_err_held:.1e}, {engine_err_one:.1e}", "m")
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


# --------------------------------------------------------------------------- python-control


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


@section("python_control")
def bench_python_control(ctx: Context) -> dict:
    import control

    plant, runs, window = _reference_window(ctx)
    passive = runs["passive"]
    ref_one = _one_shot_solve(plant, passive, "DOP853", 1e-10, 1e-13)
    sys_ = _plant_iosystem(plant)
    t = passive["t"]
    U = np.vstack([passive["area_l"], passive["area_r"], passive["z_lr"], passive["z_rr"]])

    def solve(method, rtol, atol):
        resp = control.input_output_response(
            sys_, t, U, np.zeros(8), solve_ivp_method=method,
            solve_ivp_kwargs={"rtol": rtol, "atol": atol, "max_step": t[1] - t[0]},  # see _one_shot_solve
        )
        return np.asarray(resp.states).T

    res = {m: _ladder(lambda rtol, atol, m=m: solve(m, rtol, atol), ref_one[:, 4]) for m in ("LSODA", "RK45")}
    eng = _engine_time(ctx, "passive", window)
    for m, r in res.items():
        if r["wall_s"] is not None:
            r["ratio_vs_engine"] = r["wall_s"] / eng
            ctx.row("python_control", f"input_output_response passive {m} rtol {r['rtol']:.0e}",
                    r["wall_s"] / window * 1e3, "ms/sim s")
    best = min((r["wall_s"] for r in res.values() if r["wall_s"] is not None), default=None)
    ratio = best / eng if best is not None else None
    ctx.summary["engine_vs_python_control"] = ratio
    ctx.row("python_control", "engine vs best input_output_response (passive)", ratio, "x faster")

    # Closed loop: a continuous plant with a discrete fl_lqr cannot be simulated together by
    # python-control (interconnect needs one timebase); the plant is discretized with the
    # engine's own RK4 period step instead, so the loop is exact and measures the overhead.
    closed: dict = {}
    try:
        p = ctx.params
        fl = runs["fl_lqr"]
        ctl = make_controller("fl_lqr", p, plant)
        loop = _discrete_closed_loop(plant, ctl, plant.period_s)
        zl, zr = fl["z_lr"], fl["z_rr"]
        Ud = np.vstack([zl, zr, np.append(zl[1:], zl[-1]), np.append(zr[1:], zr[-1])])
        t0 = time.perf_counter()
        resp = control.input_output_response(loop, t, Ud, np.zeros(8))
        wall = time.perf_counter() - t0
        zb = np.asarray(resp.outputs)[4]
        eng_fl = _engine_time(ctx, "fl_lqr", window)
        closed = {
            "setup": "discrete interconnect: plant = engine RK4 period step, controller = FlLqrController.command",
            "wall_s": wall,
            "max_zb_diff_vs_engine_m": float(np.max(np.abs(zb - fl["z_b"]))),
            "ratio_vs_engine": wall / eng_fl,
        }
        ctx.row("python_control", "closed loop fl_lqr (discrete interconnect)", wall / window * 1e3, "ms/sim s")
        ctx.row("python_control", "engine vs discrete closed loop", wall / eng_fl, "x faster")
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


# --------------------------------------------------------------------------- scaling


class _GridRoad:
    """A road whose samples on the run's time grid were computed beforehand (engine-only timing)."""

    def __init__(self, road, times: np.ndarray) -> None:
        self.impact_starts_s = road.impact_starts_s
        self._times = times
        self._z = road_on_grid(road, times)

    def heights_on_grid(self, t):
        assert len(t) == len(self._times)
        return self._z


_WORKER: dict = {}


def _worker_init() -> None:
    p = load_params()
    plant = Plant(p)
    _WORKER.update(params=p, plant=plant, ctl=make_controller("fl_lqr", p, plant))
    simulate(plant, _WORKER["ctl"], make_road(p, "different_time"), 0.01)


def _worker_run(job: tuple[int, float]) -> tuple[int, float, float, float]:
    seed, duration = job
    w = _WORKER
    t0 = time.perf_counter()
    road = make_road(w["params"], f"iso8608:C:{seed}")
    times = np.arange(int(round(duration / w["plant"].period_s)) + 1) * w["plant"].period_s
    grid = _GridRoad(road, times)
    t1 = time.perf_counter()
    result = simulate(w["plant"], w["ctl"], grid, duration)
    t2 = time.perf_counter()
    return seed, float(np.sqrt(np.mean(result["z_b"] ** 2))), t1 - t0, t2 - t1


@section("scaling")
def bench_scaling(ctx: Context) -> dict:
    p = ctx.params
    plant = Plant(p)
    ctl = make_controller("fl_lqr", p, plant)
    simulate(plant, ctl, make_road(p, "different_time"), 0.01)
    durations = (5.0, 20.0) if ctx.quick else (10.0, 100.0, 1000.0)
    long_runs = []
    for duration in durations:
        road = make_road(p, "iso8608:C:1")
        times = np.arange(int(round(duration / plant.period_s)) + 1) * plant.period_s
        t0 = time.perf_counter()
        grid = _GridRoad(road, times)
        t_road = time.perf_counter() - t0
        wall, _ = best_of(lambda g=grid, d=duration: simulate(plant, ctl, g, d), 1 if duration > 100 else 3)
        long_runs.append(
            {
                "duration_s": duration,
                "engine_wall_s": wall,
                "engine_ms_per_sim_s": 1e3 * wall / duration,
                "rtf": duration / wall,
                "road_synthesis_s": t_road,
                "road_ms_per_sim_s": 1e3 * t_road / duration,
            }
        )
        ctx.row("scaling", f"iso8608:C:1 {duration:g} s engine / road", f"{1e3 * wall / duration:.2f} / "
                f"{1e3 * t_road / duration:.1f}", "ms per sim s")
    n_roads, road_s = (8, 5.0) if ctx.quick else (100, 20.0)
    jobs = [(seed, road_s) for seed in range(n_roads)]
    _worker_init()
    t0 = time.perf_counter()
    serial = [_worker_run(j) for j in jobs]
    t_serial = time.perf_counter() - t0
    cores = os.cpu_count() or 1
    ctx_mp = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx_mp.Pool(cores, initializer=_worker_init) as pool:
        pool.map(_worker_run, [(0, 0.01)] * cores)  # start and warm every worker
        t0 = time.perf_counter()
        parallel = pool.map(_worker_run, jobs, chunksize=1)
        t_parallel = time.perf_counter() - t0
    same = all(abs(a[1] - b[1]) == 0.0 for a, b in zip(serial, parallel, strict=True))
    road_total = sum(r[2] for r in serial)
    engine_total = sum(r[3] for r in serial)
    ctx.row("scaling", f"batch {n_roads} x {road_s:g} s serial / parallel ({cores} procs)",
            f"{t_serial:.2f} / {t_parallel:.2f}", "s")
    ctx.row("scaling", "batch speed-up", t_serial / t_parallel, "x")
    ctx.row("scaling", "batch serial: road synthesis / engine", f"{road_total:.2f} / {engine_total:.2f}", "s")
    return {
        "scenario": "iso8608:C:<seed>, fl_lqr",
        "long_runs": long_runs,
        "batch": {
            "roads": n_roads,
            "road_duration_s": road_s,
            "processes": cores,
            "serial_s": t_serial,
            "parallel_s": t_parallel,
            "speedup": t_serial / t_parallel,
            "efficiency": t_serial / t_parallel / cores,
            "serial_road_synthesis_s": road_total,
            "serial_engine_s": engine_total,
            "same_results": same,
        },
    }


# --------------------------------------------------------------------------- ROS graph


def _final_diag(bag: Path) -> dict:
    from susp_ros.bag.reader import read_bag

    for m in reversed(read_bag(bag)["/diagnostics"]):
        for st in m.msg.status:
            if st.name == "susp_ros: plant" and st.message == "run complete":
                return {kv.key: kv.value for kv in st.values}
    raise RuntimeError(f"{bag}: no 'run complete' diagnostic")


def _graph_run(mode: str, duration: float) -> tuple[dict, dict]:
    """One recorded graph run; (final plant diagnostic, recorded counts per topic).

    The bag is deleted once read (a failed run keeps it, with the node logs, for a look).
    """
    from susp_ros.bag.reader import read_bag
    from susp_ros.run import run_graph

    bag = Path(tempfile.mkdtemp(prefix="bench_ros_")) / f"{mode}"
    with DomainLease() as lease:  # a domain of its own for this one graph
        status = run_graph("different_time", "fl_lqr", bag, mode=mode, duration_s=duration,
                           domain_id=lease.domain_id, quiet=True)  # fmt: skip
    if status != 0:
        raise RuntimeError(f"graph run ({mode}) failed; bag in {bag}")
    diag, counts = _final_diag(bag), read_bag(bag).counts
    shutil.rmtree(bag.parent, ignore_errors=True)
    return diag, counts


def _drops(diag: dict, counts: dict) -> int:
    """Messages the plant published or took in that the bag does not hold."""
    lost = 0
    for key, value in diag.items():
        if key.startswith(("published ", "received ")):
            topic = key.split(" ", 1)[1]
            lost += max(0, int(value) - counts.get(topic, 0))
    return lost


@section("ros_lockstep")
def bench_ros_lockstep(ctx: Context) -> dict:
    duration = 2.0 if ctx.quick else 10.0
    diag, counts = _graph_run("lockstep", duration)
    wall = float(diag["wall_s"])
    rtf = duration / wall
    ctx.summary["ros_lockstep_rtf"] = rtf
    ctx.row("ros_lockstep", f"lock-step RTF, {duration:g} s fl_lqr, 4 nodes + recorder", rtf, "x")
    ctx.row("ros_lockstep", "state -> command latency p50", float(diag.get("latency_p50_ms", "nan")), "ms")
    drops = _drops(diag, counts)
    ctx.row("ros_lockstep", "messages missing from the bag", drops)
    return {"duration_s": duration, "wall_s": wall, "rtf": rtf, "drops": drops, "diagnostic": diag}


@section("ros_realtime")
def bench_ros_realtime(ctx: Context) -> dict:
    duration = 3.0 if ctx.quick else 60.0
    diag, counts = _graph_run("realtime", duration)
    fraction = float(diag["in_time_fraction"])
    p99 = float(diag.get("latency_p99_ms", "nan"))
    missed = int(diag["missed_ticks"])
    drops = _drops(diag, counts)
    ctx.summary.update(
        realtime_in_time_fraction=fraction,
        realtime_latency_p99_ms=p99,
        realtime_latency_p50_ms=float(diag.get("latency_p50_ms", "nan")),
        realtime_latency_max_ms=float(diag.get("latency_max_ms", "nan")),
        realtime_missed_steps=missed,
        recorder_drops_1khz=drops,
    )
    ctx.row("ros_realtime", f"commands in time, {duration:g} s at 1 kHz", fraction)
    ctx.row("ros_realtime", "latency p50 / p99 / max", f"{diag.get('latency_p50_ms')} / {p99} / "
            f"{diag.get('latency_max_ms')}", "ms")  # fmt: skip
    ctx.row("ros_realtime", "missed plant ticks", missed)
    ctx.row("ros_realtime", "recorder drops at 1 kHz (all topics)", drops)
    return {"duration_s": duration, "diagnostic": diag, "drops": drops}


@section("recorder")
def bench_recorder(ctx: Context) -> dict:
    """Flood one topic into the recorder: the rate it sustains with reliable keep-all QoS (no drops:
    the publisher is held back instead), and MB/s into MCAP."""
    from susp_ros.bag.reader import read_bag
    from susp_ros.core.params import default_config_path
    from susp_ros.ros.env import ros_env
    from susp_ros.run import node_command

    seconds = 2.0 if ctx.quick else 10.0
    bag = Path(tempfile.mkdtemp(prefix="bench_rec_")) / "flood"
    with DomainLease() as lease:  # held until both processes are gone
        env = ros_env(lease.domain_id)
        env["PYTHONPATH"] = str(ROOT)
        rec = subprocess.Popen(node_command("recorder", default_config_path(), {"bag": str(bag)}), env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        try:
            out = subprocess.run([sys.executable, str(ROOT / "bench" / "flood.py"), str(seconds)], env=env,
                                 capture_output=True, text=True, timeout=120)  # fmt: skip
            if out.returncode != 0:
                raise RuntimeError(out.stderr[-500:])
            sent = json.loads(out.stdout)
        finally:
            rec.send_signal(2)
            try:
                rec.wait(timeout=30)
            except subprocess.TimeoutExpired:
                rec.kill()
                rec.wait(timeout=10)
    recorded = read_bag(bag).counts.get("/suspension/joint_states", 0)
    size_mb = sum(f.stat().st_size for f in bag.glob("*.mcap")) / 1e6
    shutil.rmtree(bag.parent, ignore_errors=True)
    rate = recorded / sent["seconds"]
    ctx.summary["recorder_max_msgs_per_s"] = rate
    ctx.row("recorder", "sustained into MCAP (JointState, keep-all)", rate, "msg/s")
    ctx.row("recorder", "throughput", size_mb / sent["seconds"], "MB/s")
    ctx.row("recorder", "dropped in the flood", sent["sent"] - recorded)
    return {"sent": sent["sent"], "recorded": recorded, "seconds": sent["seconds"], "mb": size_mb,
            "msgs_per_s": rate, "mb_per_s": size_mb / sent["seconds"], "dropped": sent["sent"] - recorded}  # fmt: skip


# --------------------------------------------------------------------------- main


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.3e}"
    return "-" if value is None else str(value)


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` (parent created), via a temporary file so readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    tmp.replace(path)


def check_figures(ctx: Context) -> tuple[dict, dict]:
    """(headline figures that were measured, {figure: why not} for those of sections that ran).

    A figure is measured when its section set it to a finite number; ``None`` or NaN is not.
    Figures of sections that did not run are already in ``ctx.skipped``.
    """
    figures, unmeasured = {}, {}
    unknown = set(ctx.summary) - set(FIGURES)
    if unknown:
        raise RuntimeError(f"section set headline keys missing from FIGURES: {sorted(unknown)}")
    for key, sec in FIGURES.items():
        if key in ctx.skipped:
            continue
        value = ctx.summary.get(key)
        error = ctx.details.get(sec, {}).get("error")
        if error:  # whatever it set before failing is not trusted
            unmeasured[key] = f"section {sec} failed: {error}"
        elif isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
            unmeasured[key] = f"section {sec} gave {value!r}"
        else:
            figures[key] = value
    return figures, unmeasured


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="CI size: fewer repeats, shorter runs (about 50 s)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    parser.add_argument("--only", default="", help="comma-separated sections to run (default all)")
    args = parser.parse_args(argv)
    only = {s for s in args.only.split(",") if s}
    unknown = only - {name for name, _ in SECTIONS}
    if unknown:
        parser.error(f"unknown section(s) {', '.join(sorted(unknown))}; known: {', '.join(n for n, _ in SECTIONS)}")
    ctx = Context(quick=args.quick, params=load_params())
    started = time.perf_counter()
    data = {
        "machine": machine_info(),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "quick": args.quick,
    }
    for name, func in SECTIONS:
        if only and name not in only:
            ctx.skipped += [key for key, sec in FIGURES.items() if sec == name]
            continue
        t0 = time.perf_counter()
        try:
            ctx.details[name] = func(ctx)
        except Exception as exc:  # noqa: BLE001 - one broken section must not hide the others
            ctx.details[name] = {"error": f"{type(exc).__name__}: {exc}"}
            ctx.row(name, "ERROR", f"{type(exc).__name__}: {exc}")
        ctx.details[name]["section_wall_s"] = time.perf_counter() - t0
    figures, unmeasured = check_figures(ctx)
    data.update(figures)
    data["skipped"] = ctx.skipped
    data["unmeasured"] = unmeasured
    data.update(ctx.details)
    data["total_wall_s"] = time.perf_counter() - started
    width = max((len(r[1]) for r in ctx.rows), default=10)
    print(f"{'section':<15} {'measure':<{width}}  value")
    for sec, name, value, unit in ctx.rows:
        print(f"{sec:<15} {name:<{width}}  {_fmt(value)} {unit}")
    print(f"total {data['total_wall_s']:.1f} s -> {args.out}")
    write_json(args.out, data)
    if unmeasured:
        print("not measured: " + "; ".join(f"{k} ({v})" for k, v in unmeasured.items()))
    errors = [n for n, d in ctx.details.items() if "error" in d]
    return 1 if errors or unmeasured else 0


if __name__ == "__main__":
    sys.exit(main())
