"""Offline simulation: ``python -m susp_ros.sim --scenario S --controller C [...]``.

Writes the time series as CSV (one row per control period; columns :data:`SIM_CSV_COLUMNS`:
:data:`susp_ros.engine.period.CSV_COLUMNS` with the commanded areas beside the applied ones) and
the docs/model.md 9 metrics as JSON. ``--commands FILE`` (``t, area_l, area_r``, one row per
control period, :mod:`susp_ros.control.replay`) drives the plant with a given sequence of
commanded orifice areas instead of a law.

An impossible request is refused before any work (one ``error:`` line, exit 2, nothing
written): a bad config or scenario, a road beyond the limits of
:mod:`susp_ros.model.road`, a duration that is not a finite number > 0 or whose arrays
do not fit in the memory available, an output file whose directory is missing or
cannot be written. A road the model can run but that exceeds the suspension travel
gets one ``warning:`` line (:func:`susp_ros.model.scenarios.road_warnings`).
"""

from __future__ import annotations

import io
import json
import os
import sys

import numpy as np

from susp_ros.apps.cli import (
    CSV_BYTES_PER_ROW,
    ArgumentParser,
    UserError,
    check_run_size,
    progress_printer,
    user_errors,
    warn,
)
from susp_ros.control import CONTROLLERS
from susp_ros.control.replay import ReplayController, check_commands, read_commands
from susp_ros.engine.experiment import run
from susp_ros.engine.period import RunResult
from susp_ros.engine.study import parse_sets
from susp_ros.files import check_writable, write_atomic
from susp_ros.model.layout import SIM_CSV_COLUMNS
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.rules import check_duration
from susp_ros.model.scenarios import make_road, road_warnings


def csv_text(result: RunResult) -> str:
    """The CSV of a run: header line, then one row per control period, 17 significant digits."""
    table = np.column_stack([result.columns[name] for name in SIM_CSV_COLUMNS])
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(SIM_CSV_COLUMNS), comments="", fmt="%.17g")
    return buf.getvalue()


def metrics_document(metrics: dict, result: RunResult) -> dict:
    """The metrics JSON: docs/model.md 9 metrics plus a ``run`` block saying what was run."""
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


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog="python -m susp_ros.sim", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario", required=True, help="same_time | different_time | iso8608:<A-H>:<seed>[:tracks] | step:<h>"
    )
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), help="the control law (default: passive)")
    ap.add_argument("--commands", metavar="FILE",
                    help="CSV or Parquet of t, area_l, area_r (commanded areas, one row per control period): "
                         "drives the plant instead of a law")
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--duration", type=float, help="run length [s] (default: road.duration)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a params value, checked like the file (repeatable), e.g. road.speed=15")
    ap.add_argument("--csv", help="write the time series here")
    ap.add_argument("--metrics-json", help="write the metrics here")
    return ap


def check_request(args) -> tuple:
    """Everything that can be refused, before any work: (params, duration_s, {option: output path}).

    Config, scenario (and its physical limits), duration (finite, > 0, arrays that fit in
    memory), the commands file (:func:`susp_ros.control.replay.check_commands`; not with
    ``--controller``) and output files (directory exists and takes a new file; not both the same
    file). Road warnings are printed here, once. With ``--commands`` the checked areas are left in
    ``args.command_areas``.
    """
    params = load_params(args.config)
    sets = parse_sets(args.set, params, single=True)
    if sets:
        params = with_overrides(params, {k: v[0] for k, v in sets.items()})
    what = "--duration" if args.duration is not None else f"road.duration of {args.config or 'config/params.yaml'}"
    duration = check_duration(args.duration if args.duration is not None else params.road.duration, what)
    road = make_road(params, args.scenario)  # a bad scenario or an absurd road: InputError
    outputs = {opt: check_writable(p, opt) for opt, p in (("--csv", args.csv), ("--metrics-json", args.metrics_json))
               if p is not None}
    if len(outputs) == 2 and os.path.realpath(outputs["--csv"]) == os.path.realpath(outputs["--metrics-json"]):
        raise UserError(f"--metrics-json {outputs['--metrics-json']}: same file as --csv")
    check_run_size(
        duration,
        params.sim.control_rate,
        what,
        extra_bytes_per_row=CSV_BYTES_PER_ROW if "--csv" in outputs else 0.0,
    )
    args.command_areas = None
    if getattr(args, "commands", None) is not None:
        if getattr(args, "controller", None) is not None:
            raise UserError("--commands: drives the plant instead of a law; give it without --controller")
        n_periods = int(round(duration / params.control_period_s))
        args.command_areas = check_commands(read_commands(args.commands), params, n_periods,
                                            f"--commands {args.commands}")
    for message in road_warnings(params, road):
        warn(message)
    return params, duration, outputs


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        params, duration, outputs = check_request(args)
        if args.command_areas is not None:
            controller = ReplayController(params, areas=args.command_areas)
        else:
            controller = args.controller or "passive"
        result, metrics = run(
            params,
            args.scenario,
            controller,
            duration_s=duration,
            progress=progress_printer(f"{args.scenario}/{getattr(controller, 'name', controller)}"),
        )
        doc = metrics_document(metrics, result)
        if args.command_areas is not None:
            doc["run"]["commands"] = str(args.commands)
        if "--csv" in outputs:
            write_atomic(outputs["--csv"], csv_text(result))
        if "--metrics-json" in outputs:
            write_atomic(outputs["--metrics-json"], json.dumps(doc, indent=2) + "\n")
        if not outputs:
            json.dump(doc, sys.stdout, indent=2)
            sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
