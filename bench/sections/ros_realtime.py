"""ros_realtime: a realtime graph run at the configured control rate (1 kHz), recorder on.

Fraction of commands in time, latency p50/p99/max, missed plant ticks (wall-clock periods the
plant did not step in) and recorder drops, from the plant's ``run complete`` diagnostic and
the bag.
"""

from __future__ import annotations

from .common import Output
from .rosgraph import drops, graph_run, kept_bag

NAME = "ros_realtime"
FIGURES = (
    "realtime_in_time_fraction",
    "realtime_latency_p50_ms",
    "realtime_latency_p99_ms",
    "realtime_latency_max_ms",
    "realtime_missed_steps",
    "recorder_drops_1khz",
)


def run(quick: bool, out: Output) -> dict:
    duration = 3.0 if quick else 60.0
    bag = kept_bag("ros_realtime")
    diag, counts = graph_run("realtime", duration, keep_bag=bag)
    fraction = float(diag["in_time_fraction"])
    p99 = float(diag.get("latency_p99_ms", "nan"))
    missed = int(diag["missed_ticks"])
    lost = drops(diag, counts)
    out.figure("realtime_in_time_fraction", fraction)
    out.figure("realtime_latency_p50_ms", float(diag.get("latency_p50_ms", "nan")))
    out.figure("realtime_latency_p99_ms", p99)
    out.figure("realtime_latency_max_ms", float(diag.get("latency_max_ms", "nan")))
    out.figure("realtime_missed_steps", missed)
    out.figure("recorder_drops_1khz", lost)
    out.row(f"commands in time, {duration:g} s at 1 kHz", fraction)
    out.row("latency p50 / p99 / max", f"{diag.get('latency_p50_ms')} / {p99} / "
            f"{diag.get('latency_max_ms')}", "ms")
    out.row("missed plant ticks", missed)
    out.row("recorder drops at 1 kHz (all topics)", lost)
    details = {"duration_s": duration, "diagnostic": diag, "drops": lost}
    if bag is not None:
        details["bag"] = str(bag)
    return details
