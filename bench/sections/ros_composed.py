"""ros_composed: the composed graph (``run --composed``: recorder, road, controller and plant in one
process and one executor) beside the separate processes, in the same run.

Lock-step: 10 s ``fl_lqr`` with the recorder (``--quick``: 2 s), three runs of each mode (one),
interleaved (separate first in even rounds, composed first in odd ones) so that both see the same
load; the real-time factor of each mode is the median run's, the speed-up their ratio. Every run's
graph processes are sampled for their total RSS (the peak of the sum over the run). Realtime at
1 kHz, composed, recorder on, the plant on its spin clock (``--clock spin``: its process never
sleeps): 60 s (``--quick``: 3 s): commands in time, p99 latency, missed ticks; beside it the same
on the timer clock (20 s; ``--quick``: 3 s); then the spin clock at 2 and 4 kHz (20 s each;
``--quick`` leaves them out) while each holds its rate (:func:`held`: >= 99.5 % of commands in
time and of ticks on time): the highest rate that does is the headline figure (0 if none).
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
from pathlib import Path

from susp_ros.apps.config_edit import update_params_file
from susp_ros.model.params import default_config_path

from .common import Output
from .rosgraph import GraphRss, drops, graph_run, kept_bag

NAME = "ros_composed"
FIGURES = (
    "composed_lockstep_rtf",
    "composed_lockstep_speedup",
    "composed_rss_mb",
    "separate_rss_mb",
    "composed_realtime_in_time_fraction",
    "composed_realtime_latency_p99_ms",
    "composed_realtime_missed_steps",
    "composed_max_rate_hz_995",
)
MODES = ("separate", "composed")
IN_TIME_TARGET = 0.995
HIGHER_RATES_HZ = (2000.0, 4000.0)


def held(entry: dict) -> bool:
    """A realtime run holds its rate: >= 99.5 % of its commands in time and >= 99.5 % of its
    periods run on their tick (on the spin clock every command is in time by construction: a
    rate the loop cannot keep shows as missed ticks instead)."""
    ticks = 1.0 - entry["missed_ticks"] / max(entry["steps"], 1)
    return entry["in_time_fraction"] >= IN_TIME_TARGET and ticks >= IN_TIME_TARGET


def _lockstep(duration: float, repeats: int) -> dict:
    runs: dict[str, list[dict]] = {mode: [] for mode in MODES}
    for i in range(repeats):
        for mode in MODES if i % 2 == 0 else reversed(MODES):
            bag = kept_bag(f"ros_composed_lockstep_{mode}_{i}")
            with GraphRss() as rss:
                diag, counts = graph_run("lockstep", duration, keep_bag=bag, composed=mode == "composed")
            wall = float(diag["wall_s"])
            entry = {"wall_s": wall, "rtf": duration / wall, "drops": drops(diag, counts), "rss_mb": rss.peak_mb,
                     "processes": rss.processes, "diagnostic": diag}
            if bag is not None:
                entry["bag"] = str(bag)
            runs[mode].append(entry)
    return runs


def _realtime(rate: float, duration: float, tmp: Path, name: str, clock: str = "spin") -> dict:
    config = tmp / f"params_{rate:g}hz.yaml"
    shutil.copyfile(default_config_path(), config)
    update_params_file(config, {"sim.control_rate": rate})
    bag = kept_bag(name)
    diag, counts = graph_run("realtime", duration, config=config, keep_bag=bag, composed=True, clock=clock,
                             timeout_s=90.0 + 3.0 * duration)
    entry = {
        "rate_hz": rate, "clock": clock, "duration_s": duration,
        "steps": int(diag["steps"]), "wall_s": float(diag["wall_s"]),
        "in_time_fraction": float(diag["in_time_fraction"]),
        "latency_p50_ms": float(diag.get("latency_p50_ms", "nan")),
        "latency_p99_ms": float(diag.get("latency_p99_ms", "nan")),
        "latency_max_ms": float(diag.get("latency_max_ms", "nan")),
        "missed_ticks": int(diag["missed_ticks"]), "drops": drops(diag, counts), "diagnostic": diag,
    }
    if bag is not None:
        entry["bag"] = str(bag)
    return entry


def run(quick: bool, out: Output) -> dict:
    duration, repeats = (2.0, 1) if quick else (10.0, 3)
    runs = _lockstep(duration, repeats)
    rtf = {mode: statistics.median(r["rtf"] for r in runs[mode]) for mode in MODES}
    rss = {mode: max(r["rss_mb"] for r in runs[mode]) for mode in MODES}
    speedup = rtf["composed"] / rtf["separate"]
    out.figure("composed_lockstep_rtf", rtf["composed"])
    out.figure("composed_lockstep_speedup", speedup)
    out.figure("composed_rss_mb", rss["composed"])
    out.figure("separate_rss_mb", rss["separate"])
    out.row(f"lock-step RTF, {duration:g} s fl_lqr + recorder, separate / composed (median of {repeats})",
            f"{rtf['separate']:.3f} / {rtf['composed']:.3f}", "x")
    for mode in MODES:
        out.row(f"  {mode}: RTF of each run", " / ".join(f"{r['rtf']:.3f}" for r in runs[mode]), "x")
    out.row("composed / separate (lock-step RTF)", speedup, "x")
    out.row("graph RSS, all its processes: separate / composed",
            f"{rss['separate']:.0f} ({runs['separate'][0]['processes']} processes) / {rss['composed']:.0f} "
            f"({runs['composed'][0]['processes']})", "MB")
    lockstep_drops = sum(r["drops"] for mode in MODES for r in runs[mode])
    out.row("messages missing from the lock-step bags", lockstep_drops)

    tmp = Path(tempfile.mkdtemp(prefix="bench_composed_"))
    rates = []
    try:
        realtime = _realtime(1000.0, 3.0 if quick else 60.0, tmp, "ros_composed_realtime")
        rates.append(realtime)
        out.figure("composed_realtime_in_time_fraction", realtime["in_time_fraction"])
        out.figure("composed_realtime_latency_p99_ms", realtime["latency_p99_ms"])
        out.figure("composed_realtime_missed_steps", realtime["missed_ticks"])
        out.row(f"composed realtime 1 kHz, spin clock, {realtime['duration_s']:g} s: in time / p99 / missed ticks",
                f"{realtime['in_time_fraction']:.4f} / {realtime['latency_p99_ms']:.3g} ms / "
                f"{realtime['missed_ticks']}")
        timer = _realtime(1000.0, 3.0 if quick else 20.0, tmp, "ros_composed_realtime_timer", clock="timer")
        out.row(f"  the same on the timer clock, {timer['duration_s']:g} s: in time / p99 / missed ticks",
                f"{timer['in_time_fraction']:.4f} / {timer['latency_p99_ms']:.3g} ms / {timer['missed_ticks']}")
        for rate in HIGHER_RATES_HZ:
            if quick:
                out.skip(f"rate_{rate:g}hz")
                continue
            if not held(rates[-1]):  # a higher rate holds less: not run
                out.skip(f"rate_{rate:g}hz")
                continue
            entry = _realtime(rate, 20.0, tmp, f"ros_composed_{rate:g}hz")
            rates.append(entry)
            out.row(f"composed {rate:g} Hz, spin clock, 20 s: in time / p99 / missed ticks",
                    f"{entry['in_time_fraction']:.4f} / {entry['latency_p99_ms']:.3g} ms / {entry['missed_ticks']}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    best = max((r["rate_hz"] for r in rates if held(r)), default=0.0)
    out.figure("composed_max_rate_hz_995", best)
    out.row(f"composed: highest rate with >= {100 * IN_TIME_TARGET:g} % of commands in time and of ticks on time",
            best, "Hz")
    realtime_drops = sum(r["drops"] for r in rates) + timer["drops"]
    out.row("messages missing from the realtime bags", realtime_drops)
    return {
        "duration_s": duration, "repeats": repeats, "runs": runs, "rtf": rtf, "speedup": speedup, "rss_mb": rss,
        "drops": lockstep_drops + realtime_drops, "in_time_target": IN_TIME_TARGET, "realtime": rates,
        "max_rate_hz_995": best, "realtime_timer": timer,
    }
