"""Offline simulation: ``python -m susp_ros.sim --scenario S --controller C [...]``.

Writes the time series as CSV (one row per control period; columns in
:data:`susp_ros.core.simulate.CSV_COLUMNS`) and the MODEL.md 9 metrics as JSON.
"""

from __future__ import annotations

import argparse
import io
import json
import sys

import numpy as np

from .cli import check_writable, progress_printer, user_errors, write_atomic
from .control import CONTROLLERS
from .core.experiment import make_road, run
from .core.params import load_params
from .core.simulate import CSV_COLUMNS, RunResult


def csv_text(result: RunResult) -> str:
    """The CSV of a run: header line, then one row per control period, 17 significant digits."""
    table = np.column_stack([result.columns[name] for name in CSV_COLUMNS])
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.17g")
    return buf.getvalue()


def metrics_document(metrics: dict, result: RunResult) -> dict:
    """The metrics JSON: MODEL.md 9 metrics plus a ``run`` block saying what was run."""
    doc = dict(metrics)
    doc["run"] = {
        "scenario": result.scenario,
        "controller": result.controller,
        "duration_s": float(result.columns["t"][-1]),
        "period_s": result.period_s,
        "nonfinite_states": result.nonfinite_states,
        "fallback_periods": int(result.columns["fallback"].sum()),
    }
    return doc


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m susp_ros.sim", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario", required=True, help="same_time | different_time | iso8608:<A-H>:<seed>[:tracks] | step:<h>"
    )
    ap.add_argument("--controller", default="passive", choices=sorted(CONTROLLERS))
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--duration", type=float, help="run length [s] (default: road.duration)")
    ap.add_argument("--csv", help="write the time series here")
    ap.add_argument("--metrics-json", help="write the metrics here")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        params = load_params(args.config)
        if args.duration is not None and not args.duration > 0:
            raise ValueError(f"--duration: must be > 0 (got {args.duration})")
        make_road(params, args.scenario)  # reject a bad scenario before any work
        outputs = [check_writable(p) for p in (args.csv, args.metrics_json) if p]
        result, metrics = run(
            params,
            args.scenario,
            args.controller,
            duration_s=args.duration,
            progress=progress_printer(f"{args.scenario}/{args.controller}"),
        )
        doc = metrics_document(metrics, result)
        if args.csv:
            write_atomic(outputs[0], csv_text(result))
        if args.metrics_json:
            write_atomic(outputs[-1], json.dumps(doc, indent=2) + "\n")
        if not (args.csv or args.metrics_json):
            json.dump(doc, sys.stdout, indent=2)
            sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
