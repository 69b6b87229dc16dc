"""ros_lockstep: a lock-step graph run (recorder, road, controller, plant as separate processes).

Real-time factor (simulated / wall time of the plant's run), state -> command latency and the
messages missing from the bag.
"""

from __future__ import annotations

from .common import Output
from .rosgraph import drops, graph_run

NAME = "ros_lockstep"
FIGURES = ("ros_lockstep_rtf",)


def run(quick: bool, out: Output) -> dict:
    duration = 2.0 if quick else 10.0
    diag, counts = graph_run("lockstep", duration)
    wall = float(diag["wall_s"])
    rtf = duration / wall
    out.figure("ros_lockstep_rtf", rtf)
    out.row(f"lock-step RTF, {duration:g} s fl_lqr, 4 nodes + recorder", rtf, "x")
    out.row("state -> command latency p50", float(diag.get("latency_p50_ms", "nan")), "ms")
    lost = drops(diag, counts)
    out.row("messages missing from the bag", lost)
    return {"duration_s": duration, "wall_s": wall, "rtf": rtf, "drops": lost, "diagnostic": diag}
