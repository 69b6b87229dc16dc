"""ros_floor: the rclpy floor beside the lock-step graph, in the same run, and where a period's time goes.

The floor is the ping-pong of :mod:`pingpong` (one ``Float64MultiArray`` each way, ``EventsExecutor``,
the loopback profile): round trips/s between two processes and within one process (5 s each,
three of each interleaved, the median; ``--quick``: 2 s, one). A lock-step period is at least one
such round trip (state out, command back) plus the plant's step, its telemetry and the recorder's
takes: the graph's periods/s (10 s ``fl_lqr`` with the recorder, ``--quick`` 2 s; the plant's
``steps`` over its ``wall_s``) is reported as a fraction of the floor, the separate graph's of the
two-process floor, the composed one's of the one-process floor (the target: 0.5).

The per-period budget: one more lock-step run of each graph (5 s, ``--quick`` 1 s) with every node
under :mod:`budget_probe`, which times the plant's step, each publish, each subscription callback
(the controller's answer, the recorder's writes, the plant's and the road's takes) and the
process's CPU time; per process, each part in µs per period and what is left of its CPU time
(the executor's and DDS's share). The probe costs about a µs per timed call.
"""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from susp_ros.testing.domains import DomainLease

from .common import Output
from .rosgraph import graph_run, node_env

NAME = "ros_floor"
FIGURES = (
    "rclpy_floor_two_process_per_s",
    "rclpy_floor_one_process_per_s",
    "separate_lockstep_periods_per_s",
    "composed_lockstep_periods_per_s",
    "separate_lockstep_floor_fraction",
    "composed_lockstep_floor_fraction",
)
FLOOR_TARGET = 0.5
PINGPONG = Path(__file__).resolve().parent / "pingpong.py"
PROBE = Path(__file__).resolve().parent / "budget_probe.py"


def _ping(role: str, seconds: float) -> float:
    """Round trips/s of one ping-pong: ``two`` processes or ``one``."""
    with DomainLease() as lease:
        env = node_env(lease.domain_id)
        pong = None
        if role == "two":
            pong = subprocess.Popen([sys.executable, str(PINGPONG), "pong"], env=env, stdout=subprocess.DEVNULL)
        try:
            out = subprocess.run([sys.executable, str(PINGPONG), "ping" if role == "two" else "both",
                                  "--seconds", str(seconds)], env=env, capture_output=True, text=True,
                                 timeout=120 + seconds)
        finally:
            if pong is not None:
                pong.terminate()
                pong.wait(timeout=30)
    result = json.loads(out.stdout.strip().splitlines()[-1]) if out.stdout.strip() else {"error": out.stderr[-500:]}
    if "error" in result:
        raise RuntimeError(f"ping-pong ({role}): {result['error']}")
    return float(result["per_s"])


def floor(seconds: float, repeats: int) -> dict[str, list[float]]:
    """Round trips/s, ``repeats`` of each, the two kinds interleaved."""
    runs: dict[str, list[float]] = {"two": [], "one": []}
    for i in range(repeats):
        for role in ("two", "one") if i % 2 == 0 else ("one", "two"):
            runs[role].append(_ping(role, seconds))
    return runs


def budget(composed: bool, duration: float) -> dict:
    """One probed lock-step run: per process, µs per period of each timed part, its CPU and the rest."""
    out_dir = Path(tempfile.mkdtemp(prefix="bench_budget_"))
    try:
        diag, _ = graph_run("lockstep", duration, composed=composed,
                            python=(sys.executable, str(PROBE), str(out_dir), "-m"))
        periods = int(diag["steps"])
        processes = {}
        for path in sorted(out_dir.glob("*.json")):
            data = json.loads(path.read_text())
            parts = {k: 1e6 * v["s"] / periods for k, v in data["parts"].items() if v["n"]}
            cpu = 1e6 * data["cpu_s"] / periods
            processes[path.stem] = {"parts_us": dict(sorted(parts.items(), key=lambda kv: -kv[1])), "cpu_us": cpu,
                                    "executor_and_dds_us": cpu - sum(parts.values())}
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    return {"periods": periods, "wall_us_per_period": 1e6 * float(diag["wall_s"]) / periods, "processes": processes}


def run(quick: bool, out: Output) -> dict:
    seconds, repeats = (2.0, 1) if quick else (5.0, 3)
    t0 = time.perf_counter()
    runs = floor(seconds, repeats)
    floors = {role: statistics.median(v) for role, v in runs.items()}
    out.figure("rclpy_floor_two_process_per_s", floors["two"])
    out.figure("rclpy_floor_one_process_per_s", floors["one"])
    out.row(f"rclpy floor: ping-pong round trips/s, two processes / one (median of {repeats})",
            f"{floors['two']:.0f} / {floors['one']:.0f}", "/s")
    duration = 2.0 if quick else 10.0
    graph = {}
    for mode, composed in (("separate", False), ("composed", True)):
        diag, _ = graph_run("lockstep", duration, composed=composed)
        graph[mode] = {"steps": int(diag["steps"]), "wall_s": float(diag["wall_s"]),
                       "periods_per_s": int(diag["steps"]) / float(diag["wall_s"])}
    fractions = {"separate": graph["separate"]["periods_per_s"] / floors["two"],
                 "composed": graph["composed"]["periods_per_s"] / floors["one"]}
    for mode in ("separate", "composed"):
        out.figure(f"{mode}_lockstep_periods_per_s", graph[mode]["periods_per_s"])
        out.figure(f"{mode}_lockstep_floor_fraction", fractions[mode])
    out.row(f"lock-step periods/s, {duration:g} s fl_lqr + recorder: separate / composed",
            f"{graph['separate']['periods_per_s']:.0f} / {graph['composed']['periods_per_s']:.0f}", "/s")
    out.row(f"  as a fraction of the floor (two-process / one-process; target {FLOOR_TARGET:g})",
            f"{fractions['separate']:.3f} / {fractions['composed']:.3f}")
    budgets = {}
    for mode, composed in (("separate", False), ("composed", True)):
        budgets[mode] = b = budget(composed, 1.0 if quick else 5.0)
        out.row(f"per-period budget, {mode} (probed): wall per period", b["wall_us_per_period"], "µs")
        for proc, entry in b["processes"].items():
            out.row(f"  {proc}: CPU per period / of it executor and DDS", f"{entry['cpu_us']:.0f} / "
                    f"{entry['executor_and_dds_us']:.0f}", "µs")
            top = ", ".join(f"{k} {v:.0f}" for k, v in list(entry["parts_us"].items())[:6])
            out.row(f"  {proc}: the largest timed parts", top, "µs")
    return {"floor_runs": runs, "floor": floors, "floor_seconds": seconds, "graph": graph, "fractions": fractions,
            "target": FLOOR_TARGET, "budget": budgets, "section_floor_s": time.perf_counter() - t0}
