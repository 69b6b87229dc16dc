"""ros_realtime: the realtime graph as a user runs it by default (separate processes, the plant's
default timer clock with its CPU kept awake, real-time practice as the machine permits it), at the
configured control rate (1 kHz), recorder on; then the same on the spin clock.

Fraction of commands in time, latency p50/p99/max, missed plant ticks (wall-clock periods the
plant did not step in) and recorder drops, from the plant's ``run complete`` diagnostic and
the bag: 60 s on the default clock (``--quick``: 3 s), 20 s on the spin clock (``--quick``: 3 s).
Then each law of :data:`PREVIEW_LAWS` (the road ahead read from ``/suspension/road``) on the default
clock, 20 s each (``--quick``: 3 s), its controller under :mod:`budget_probe`: one command of the law
in the controller node (its ``command``, thread CPU time per call) and the node's whole answer to a
state (decode, road window, command, publish), p50 / p99 / max, beside the run's fraction in time and
latency (target: a command p99 <= 0.2 ms, :data:`PREVIEW_COMMAND_P99_MS`).
The realtime bounds of :data:`BOUNDS` are checked here (not in the test suite: they depend on the
machine and its load), each run's result under ``bounds`` in the JSON and as a table row.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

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
#: The realtime targets of the default configuration at 1 kHz for 60 s: (what, test of a run's entry).
BOUNDS = {
    "commands in time >= 99.5 %": lambda e: e["in_time_fraction"] >= 0.995,
    "latency p99 <= 1 ms": lambda e: e["latency_p99_ms"] <= 1.0,
    "missed ticks <= 100 per 60 s": lambda e: e["missed_ticks"] <= 100 * e["duration_s"] / 60.0,
    "no fallback period": lambda e: e["fallback_periods"] == 0,
    "no road held": lambda e: e["road_held_periods"] == 0,
    "no message missing from the bag": lambda e: e["drops"] == 0,
}


PROBE = Path(__file__).resolve().parent / "budget_probe.py"
#: One command of a preview law in the controller node, p99 [ms]: the target of the preview law's issue.
PREVIEW_COMMAND_P99_MS = 0.2
#: The laws that read the road ahead, each timed in its own run.
PREVIEW_LAWS = ("preview_lqr", "preview_mpc")
#: The controller's answer to a state, timed per call under the probe (with the law's command in it).
ANSWER = "controller takes /suspension/joint_states"


def _quantiles_ms(values: list[float]) -> dict:
    a = 1e3 * np.asarray(values, dtype=float)
    return {"n": int(a.size), "p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max())}


def preview_run(duration: float, law: str = "preview_lqr") -> dict:
    """A realtime run of ``law`` (one of :data:`PREVIEW_LAWS`) with its controller probed: the run's
    entry, and per call the law's command and the controller's answer (thread CPU and wall time,
    quantiles in ms)."""
    command = f"{law} command"
    out_dir = Path(tempfile.mkdtemp(prefix="bench_preview_"))
    try:
        diag, counts = graph_run("realtime", duration, controller=law, python=(
            sys.executable, str(PROBE), str(out_dir), "--samples", f"{ANSWER},{command}", "-m"))
        data = json.loads((out_dir / "controller.json").read_text())
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    entry = _entry(diag, counts, duration, "timer")
    for key, name in ((command, "command"), (ANSWER, "answer")):
        got = data["samples"][key]
        entry[name] = {"cpu": _quantiles_ms(got["cpu_s"]), "wall": _quantiles_ms(got["wall_s"])}
    return entry


def _entry(diag: dict, counts: dict, duration: float, clock: str) -> dict:
    return {
        "clock": clock, "duration_s": duration, "steps": int(diag["steps"]),
        "in_time_fraction": float(diag["in_time_fraction"]),
        "latency_p50_ms": float(diag.get("latency_p50_ms", "nan")),
        "latency_p99_ms": float(diag.get("latency_p99_ms", "nan")),
        "latency_max_ms": float(diag.get("latency_max_ms", "nan")),
        "missed_ticks": int(diag["missed_ticks"]), "late_commands": int(diag["late_commands"]),
        "fallback_periods": int(diag["fallback_periods"]), "road_held_periods": int(diag["road_held_periods"]),
        "drops": drops(diag, counts), "diagnostic": diag,
    }


def bounds(entry: dict) -> dict[str, bool]:
    """Which of :data:`BOUNDS` a run's entry meets."""
    return {what: bool(test(entry)) for what, test in BOUNDS.items()}


def run(quick: bool, out: Output) -> dict:
    duration = 3.0 if quick else 60.0
    bag = kept_bag("ros_realtime")
    diag, counts = graph_run("realtime", duration, keep_bag=bag)
    main = _entry(diag, counts, duration, "timer")
    out.figure("realtime_in_time_fraction", main["in_time_fraction"])
    out.figure("realtime_latency_p50_ms", main["latency_p50_ms"])
    out.figure("realtime_latency_p99_ms", main["latency_p99_ms"])
    out.figure("realtime_latency_max_ms", main["latency_max_ms"])
    out.figure("realtime_missed_steps", main["missed_ticks"])
    out.figure("recorder_drops_1khz", main["drops"])
    out.row(f"commands in time, {duration:g} s at 1 kHz, separate, default clock", main["in_time_fraction"])
    out.row("latency p50 / p99 / max", f"{main['latency_p50_ms']} / {main['latency_p99_ms']} / "
            f"{main['latency_max_ms']}", "ms")
    out.row("missed plant ticks / late commands / fallback periods",
            f"{main['missed_ticks']} / {main['late_commands']} / {main['fallback_periods']}")
    out.row("recorder drops at 1 kHz (all topics)", main["drops"])
    main["bounds"] = bounds(main)
    out.row("realtime bounds met (default clock)", ", ".join(k for k, ok in main["bounds"].items() if ok) or "none")
    unmet = [k for k, ok in main["bounds"].items() if not ok]
    out.row("realtime bounds NOT met (default clock)", ", ".join(unmet) or "none")
    spin_s = 3.0 if quick else 20.0
    diag, counts = graph_run("realtime", spin_s, clock="spin")
    spin = _entry(diag, counts, spin_s, "spin")
    spin["bounds"] = bounds(spin)
    out.row(f"  the same on the spin clock, {spin_s:g} s: in time / p99 / missed ticks / fallback",
            f"{spin['in_time_fraction']:.4f} / {spin['latency_p99_ms']:.3g} ms / {spin['missed_ticks']} / "
            f"{spin['fallback_periods']}")
    details = {"duration_s": duration, "diagnostic": main["diagnostic"], "drops": main["drops"], "default": main,
               "spin": spin}
    preview_s = 3.0 if quick else 20.0
    for law in PREVIEW_LAWS:
        preview = preview_run(preview_s, law)
        preview["bounds"] = bounds(preview)
        cmd, answer = preview["command"], preview["answer"]
        preview["command_p99_target_ms"] = PREVIEW_COMMAND_P99_MS
        preview["command_p99_met"] = cmd["cpu"]["p99_ms"] <= PREVIEW_COMMAND_P99_MS
        out.row(f"{law} realtime {preview_s:g} s: one command in the controller node, CPU p50 / p99 / max "
                f"({cmd['cpu']['n']} calls; target p99 <= {PREVIEW_COMMAND_P99_MS:g} ms)",
                f"{cmd['cpu']['p50_ms']:.4f} / {cmd['cpu']['p99_ms']:.4f} / {cmd['cpu']['max_ms']:.3f}", "ms")
        out.row("  the same, wall time / the node's whole answer to a state, CPU p99 and wall p99",
                f"{cmd['wall']['p99_ms']:.4f} / {answer['cpu']['p99_ms']:.4f} / {answer['wall']['p99_ms']:.4f}", "ms")
        out.row(f"  {law}: in time / latency p99 / missed ticks / fallback periods",
                f"{preview['in_time_fraction']:.4f} / {preview['latency_p99_ms']:.3g} ms / {preview['missed_ticks']} / "
                f"{preview['fallback_periods']}")
        details[law] = preview
    if bag is not None:
        details["bag"] = str(bag)
    return details
