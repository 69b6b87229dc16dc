"""rate_sweep: the realtime graph at 250, 500 and 1000 Hz control rate, recorder on.

Each rate runs for a fixed wall duration (realtime: simulated = wall time; 20 s, ``--quick``
3 s) on a copy of the params file with ``sim.control_rate`` changed (every node reads the same
file). Per rate: fraction of commands in time, p99 latency, missed plant ticks, recorder drops,
from the plant's ``run complete`` diagnostic and the bag. Headline figure:
``realtime_max_rate_hz_998`` = the highest rate with >= 99.8 % of the commands in time (0 if none).
A failed rate is recorded with its error; the section then fails (the figure is unmeasured, the
other rates stay in the details). A rate the parameter rules refuse (``sim.control_rate`` must
be >= 200 Hz) is recorded as ``refused`` with the reason, listed in ``skipped`` as ``rate_sweep.rate_<r>hz``,
and not run; the headline figure is then the highest of the rates that ran.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from susp_ros.apps.config_edit import update_params_file
from susp_ros.errors import SuspRosError
from susp_ros.model.params import default_config_path

from .common import Output
from .rosgraph import drops, graph_run

NAME = "rate_sweep"
FIGURES = ("realtime_max_rate_hz_998",)
RATES_HZ = (250.0, 500.0, 1000.0)
IN_TIME_TARGET = 0.998


def run(quick: bool, out: Output) -> dict:
    duration = 3.0 if quick else 20.0
    tmp = Path(tempfile.mkdtemp(prefix="bench_rates_"))
    runs = []
    try:
        for rate in RATES_HZ:
            config = tmp / f"params_{rate:g}hz.yaml"
            shutil.copyfile(default_config_path(), config)
            try:
                update_params_file(config, {"sim.control_rate": rate})
            except SuspRosError as exc:  # a rate the parameter rules refuse: no node would start with it
                runs.append({"rate_hz": rate, "refused": str(exc)})
                out.skip(f"rate_{rate:g}hz")
                out.row(f"{rate:g} Hz: refused by the parameter rules", str(exc))
                continue
            try:
                # bounded: graph start-up and shutdown under load take well under a minute
                diag, counts = graph_run("realtime", duration, config=config, timeout_s=90.0 + 3.0 * duration)
            except Exception as exc:  # noqa: BLE001 - keep the other rates, fail the section below
                runs.append({"rate_hz": rate, "error": f"{type(exc).__name__}: {exc}"})
                out.row(f"{rate:g} Hz: ERROR", f"{type(exc).__name__}: {exc}")
                continue
            entry = {
                "rate_hz": rate,
                "steps": int(diag["steps"]),
                "wall_s": float(diag["wall_s"]),
                "in_time_fraction": float(diag["in_time_fraction"]),
                "latency_p50_ms": float(diag.get("latency_p50_ms", "nan")),
                "latency_p99_ms": float(diag.get("latency_p99_ms", "nan")),
                "latency_max_ms": float(diag.get("latency_max_ms", "nan")),
                "missed_ticks": int(diag["missed_ticks"]),
                "drops": drops(diag, counts),
            }
            runs.append(entry)
            out.row(f"{rate:g} Hz: in time / p99 / missed ticks",
                    f"{entry['in_time_fraction']:.4f} / {entry['latency_p99_ms']:.3g} ms / {entry['missed_ticks']}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    details: dict = {"duration_s": duration, "in_time_target": IN_TIME_TARGET, "runs": runs}
    failed = [r for r in runs if "error" in r]
    if failed:
        details["error"] = "; ".join(f"{r['rate_hz']:g} Hz: {r['error']}" for r in failed)
        return details
    best = max((r["rate_hz"] for r in runs if r.get("in_time_fraction", 0.0) >= IN_TIME_TARGET), default=0.0)
    details["max_rate_hz_998"] = best
    out.figure("realtime_max_rate_hz_998", best)
    out.row(f"highest rate with >= {100 * IN_TIME_TARGET:g} % in time", best, "Hz")
    return details
