"""sweep: a study of seeded ISO 8608 roads, serially in this process vs ``susp_ros.sweep`` on Dask.

The same runs (class C roads, seeds 0..n/2-1, passive and fl_lqr: 200 runs of 20 s; 20 of 5 s
with --quick) through :func:`susp_ros.engine.study.run_one` one after the other, then through
:func:`susp_ros.studies.cluster.map_runs` on a local cluster of 2 worker processes (127.0.0.1, one thread
each), started and warmed up (both laws once on every worker: numba's cache) before the clock starts;
the start-up is reported apart. Headline: the sweep's speed-up (ideal 2x on two cores). The two
sets of rows must be equal.
"""

from __future__ import annotations

import time

from susp_ros.engine import study
from susp_ros.model.params import load_params

from .common import Output

NAME = "sweep"
FIGURES = ("sweep_speedup_2_workers",)
WORKERS = 2


def run(quick: bool, out: Output) -> dict:
    from distributed import Client

    from susp_ros.studies.cluster import local_cluster, map_runs

    n_runs, duration = (20, 5.0) if quick else (200, 20.0)
    params = load_params()
    specs = study.grid([f"iso8608:C:{seed}" for seed in range(n_runs // 2)], ["passive", "fl_lqr"], {})
    study.run_one(params, specs[0], 0.5)  # numba's cache into this process
    t0 = time.perf_counter()
    serial = [study.run_one(params, s, duration) for s in specs]
    t_serial = time.perf_counter() - t0

    t0 = time.perf_counter()
    cluster = local_cluster(WORKERS)
    client = Client(cluster)
    try:
        client.wait_for_workers(WORKERS, timeout=120)
        client.run(study.run_batch, params, specs[:2], 0.5)  # warm-up: both laws on every worker
        t_start = time.perf_counter() - t0
        batch = study.default_batch_size(len(specs), WORKERS)
        t0 = time.perf_counter()
        rows = map_runs(client, params, specs, duration, batch)
        t_sweep = time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()
    same = all(
        {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}
        for a, b in zip(serial, rows, strict=True)
    )
    failed = sum(r["error"] is not None for r in rows)
    if not same or failed:
        return {"error": f"sweep rows differ from the serial ones (same={same}, failed={failed})"}
    speedup = t_serial / t_sweep
    out.figure("sweep_speedup_2_workers", speedup)
    out.row(f"{len(specs)} runs of {duration:g} s iso8608:C, serial", t_serial, "s")
    out.row(f"same on Dask, {WORKERS} workers, tasks of {batch} runs", t_sweep, "s")
    out.row("sweep speed-up (ideal 2x)", speedup, "x")
    out.row("local cluster start + warm-up (not in the sweep time)", t_start, "s")
    per_task_ms = 1e3 * max(0.0, t_sweep - t_serial / WORKERS) / max(1, -(-len(specs) // batch))
    out.row("overhead per task (sweep - serial/workers, per task)", per_task_ms, "ms")
    return {"runs": len(specs), "duration_s": duration, "workers": WORKERS, "batch": batch, "serial_s": t_serial,
            "sweep_s": t_sweep, "speedup": speedup, "cluster_start_s": t_start, "same_results": same}
