"""scaling: engine time for long ISO 8608 runs and a batch of seeded random roads.

Long runs report the engine's time per simulated second with the road synthesis apart (the
road is sampled on the run's grid beforehand); the batch runs the same roads serially and on a
process pool of one worker per core (same results required).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np

from susp_ros.control import make_controller
from susp_ros.engine.simulate import simulate
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant
from susp_ros.model.road import road_on_grid
from susp_ros.model.scenarios import make_road

from .common import Output, best_of

NAME = "scaling"
FIGURES = ()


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


def run(quick: bool, out: Output) -> dict:
    p = load_params()
    plant = Plant(p)
    ctl = make_controller("fl_lqr", p, plant)
    simulate(plant, ctl, make_road(p, "different_time"), 0.01)
    durations = (5.0, 20.0) if quick else (10.0, 100.0, 1000.0)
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
        out.row(f"iso8608:C:1 {duration:g} s engine / road", f"{1e3 * wall / duration:.2f} / "
                f"{1e3 * t_road / duration:.1f}", "ms per sim s")
    n_roads, road_s = (8, 5.0) if quick else (100, 20.0)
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
    out.row(f"batch {n_roads} x {road_s:g} s serial / parallel ({cores} procs)",
            f"{t_serial:.2f} / {t_parallel:.2f}", "s")
    out.row("batch speed-up", t_serial / t_parallel, "x")
    out.row("batch serial: road synthesis / engine", f"{road_total:.2f} / {engine_total:.2f}", "s")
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

