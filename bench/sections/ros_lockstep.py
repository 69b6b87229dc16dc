"""ros_lockstep: lock-step graph runs (recorder, road, controller, plant as separate processes).

Real-time factor (simulated / wall time of the plant's run), state -> command latency and the
messages missing from the bag. Three runs (one with --quick); the figure is their median,
because one run on this 2-core VM varies by about +-10 % with what the host does.
"""

from __future__ import annotations

import statistics

from .common import Output
from .rosgraph import drops, graph_run, kept_bag

NAME = "ros_lockstep"
FIGURES = ("ros_lockstep_rtf",)


def run(quick: bool, out: Output) -> dict:
    duration, repeats = (2.0, 1) if quick else (10.0, 3)
    runs = []
    for i in range(repeats):
        bag = kept_bag(f"ros_lockstep_{i}")
        diag, counts = graph_run("lockstep", duration, keep_bag=bag)
        wall = float(diag["wall_s"])
        runs.append({"wall_s": wall, "rtf": duration / wall, "drops": drops(diag, counts), "diagnostic": diag})
        if bag is not None:
            runs[-1]["bag"] = str(bag)
    rtf = statistics.median(r["rtf"] for r in runs)
    lost = sum(r["drops"] for r in runs)
    out.figure("ros_lockstep_rtf", rtf)
    out.row(f"lock-step RTF, {duration:g} s fl_lqr, 4 nodes + recorder (median of {repeats})", rtf, "x")
    out.row("lock-step RTF of each run", " / ".join(f"{r['rtf']:.3f}" for r in runs), "x")
    p50 = statistics.median(float(r["diagnostic"].get("latency_p50_ms", "nan")) for r in runs)
    out.row("state -> command latency p50", p50, "ms")
    out.row("messages missing from the bags", lost)
    return {"duration_s": duration, "repeats": repeats, "rtf": rtf, "drops": lost, "runs": runs,
            "wall_s": statistics.median(r["wall_s"] for r in runs), "diagnostic": runs[-1]["diagnostic"]}
