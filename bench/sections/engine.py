"""engine: the compiled 1 kHz loop on 10 s of ``different_time`` with ``fl_lqr``.

Warm wall time (best of N) and real-time factor, passive, the Python reference loop,
``experiment.run`` (with metrics), road sampling on the grid, first call in a fresh process with
a warm numba cache (and, full run only, a cold compile), a profile of where the compiled loop
spends its time (RK4 period, one plant derivative, one fl_lqr command, each in a loop of its own),
and one ISO 8608 road evaluated at one time after the other, as the road node does once per period
(``road_scalar_us``: 10 000 calls of ``Iso8608Road.heights``, class C, 20 m/s).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from susp_ros.control import make_controller
from susp_ros.engine.simulate import simulate
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant
from susp_ros.model.road import Iso8608Road, road_on_grid
from susp_ros.model.scenarios import make_road

from .common import ROOT, Output, best_of

NAME = "engine"
FIGURES = ("engine_rtf",)

_FIRST_CALL_SNIPPET = """
import time, json
t0 = time.perf_counter()
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant
from susp_ros.model.scenarios import make_road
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
    from susp_ros.model.plant import derivative_into, rk4_period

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


def run(quick: bool, out: Output) -> dict:
    p = load_params()
    duration = 10.0
    repeats = 3 if quick else 10
    plant = Plant(p)
    ctl = make_controller("fl_lqr", p, plant)
    road = make_road(p, "different_time")
    simulate(plant, ctl, road, 0.01)  # load or compile the kernels
    warm, _ = best_of(lambda: simulate(plant, ctl, road, duration), repeats)
    passive = make_controller("passive", p, plant)
    warm_passive, _ = best_of(lambda: simulate(plant, passive, road, duration), repeats)
    py_duration = 2.0 if quick else duration
    t_py, _ = best_of(lambda: simulate(plant, ctl, road, py_duration, engine="python"), 1)
    t_py_per_s = t_py / py_duration
    from susp_ros.engine.experiment import run

    t_run, _ = best_of(lambda: run(p, "different_time", "fl_lqr", duration_s=duration), 1 if quick else 3)
    t_road, _ = best_of(lambda: road_on_grid(road, np.arange(10001) * plant.period_s), repeats)
    iso = Iso8608Road("C", 7, 20.0)
    times = [float(t) for t in np.arange(0.0, 10.0, 1e-3)]
    t_scalar, _ = best_of(lambda: [iso.heights(t) for t in times], 1 if quick else 3)
    road_scalar_us = 1e6 * t_scalar / len(times)
    cached = _first_call(None)
    if quick:  # a cold numba compile alone takes ~10 s
        cold = None
        out.skip("first_call_cold_compile")
    else:
        with tempfile.TemporaryDirectory() as cache_dir:
            cold = _first_call(cache_dir)
    profile = _profile_compiled_loop(plant, ctl, 2000 if quick else 10000)
    periods = duration / plant.period_s
    per_period_us = 1e6 * warm / periods
    profile["loop_per_period_us"] = per_period_us
    profile["rk4_share"] = profile["rk4_period_us"] / per_period_us
    profile["command_share"] = profile["fl_lqr_command_us"] / per_period_us
    rtf = duration / warm
    out.figure("engine_rtf", rtf)
    out.row("fl_lqr different_time 10 s (warm, best)", warm * 1e3, "ms")
    out.row("real-time factor", rtf, "x")
    out.row("passive 10 s (warm, best)", warm_passive * 1e3, "ms")
    out.row("python loop (per simulated s)", t_py_per_s * 1e3, "ms")
    out.row("speed-up vs python loop", t_py_per_s * duration / warm, "x")
    out.row("experiment.run 10 s (incl. metrics)", t_run * 1e3, "ms")
    out.row("road heights at one time (ISO 8608 C, per call)", road_scalar_us, "us")
    out.row("first call, numba cache warm", cached.get("first_call_s", float("nan")), "s")
    if cold is not None and "first_call_s" in cold:
        out.row("first call, cold compile", cold["first_call_s"], "s")
    out.row("per period: loop / rk4 / command", f"{per_period_us:.2f} / {profile['rk4_period_us']:.2f} / "
            f"{profile['fl_lqr_command_us']:.2f}", "us")
    details = {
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
        "road_scalar_us": road_scalar_us,
        "road_scalar_calls": len(times),
        "first_call_cached": cached,
        "first_call_cold_compile": cold,
        "profile": profile,
    }
    if cold is None:
        del details["first_call_cold_compile"]
    return details

