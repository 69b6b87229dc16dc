"""The bound of one case: ``python -m susp_ros.bound --scenario S [sim's options] [--commands-out FILE]``.

The best sequence of commanded orifice areas this optimiser finds, knowing the whole road, on
the full nonlinear model (:mod:`susp_ros.studies.bound`): the least Wk-weighted RMS body
acceleration whose dynamic tire load RMS (either tire) and peak strut travel are no worse than
passive's on the same case. It is solved from several starts (``--starts``: passive, skyhook and
``best``, the shipped law with the least J among those that keep the constraints), and every
solution is replayed through the engine (``sim --commands``); the bound is the best replayed
sequence that keeps the constraints, and that replayed run is what is printed and written:
``--csv`` (sim's columns), ``--metrics-json`` (sim's metrics plus a ``bound`` block: each start's
predicted and replayed J, each law's J, whether it keeps the constraints, and its gap closure
G = (J_passive - J_law) / (J_passive - J_bound)), ``--commands-out`` (the sequence: ``t, area_l,
area_r``, CSV, or Parquet for a ``.parquet`` name). A start law's own sequence is a candidate too
when it keeps the constraints. ``--start-from FILE`` (repeatable) adds a sequence of commanded
areas as one more start and candidate (for example a ``bound preview`` sequence, which can land
below the bound's own starts); a file ``sim --commands`` would refuse is refused the same way.
``--hold N`` solves the starts with each command held over N control periods (for a valve that
lags, 4 converges where a command per period often does not); ``--refine`` then solves once more
with a command per period from the best held sequence.

A local optimiser: the best sequence found, not a proof of optimality. A case IPOPT cannot solve
from any start, or whose solutions all break the constraints when replayed, is one ``error:``
line and exit 2 (never a passive sequence in its place); so is everything sim refuses.

``python -m susp_ros.bound bumps ...`` is the bump feasibility bound (:mod:`susp_ros.apps.bound_bumps`):
the least worst margin of the paper's 16 bump targets any command sequence reaches.
``python -m susp_ros.bound preview --scenario S ... --out DIR`` is the value of the road ahead
(:mod:`susp_ros.apps.bound_preview`): the bound with only h seconds of road known at each step.
``python -m susp_ros.bound study FILE --out DIR ...`` is the bound study (:mod:`susp_ros.apps.bound_study`):
every law against the bound on every case of a study file. ``python -m susp_ros.bound designs --tuning
FILE --out DIR`` scores a tuned law's designs against a bound study folder
(:mod:`susp_ros.apps.bound_designs`): the measured front of worst bump margin, mean Wk and worst G.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from susp_ros.apps import sim
from susp_ros.apps.cli import UserError, user_errors, warn
from susp_ros.control import CONTROLLERS
from susp_ros.control.replay import check_commands, commands_csv, read_commands
from susp_ros.files import check_writable, write_atomic
from susp_ros.studies.bound import DEFAULT_STARTS, solve_case

#: The starts ``--starts`` takes; ``best`` is the shipped law (other than passive and skyhook) with
#: the least J among those that keep the constraints (the least J of all when none does).
START_CHOICES = ("passive", "skyhook", "best", *sorted(c for c in CONTROLLERS if c not in ("passive", "skyhook")))


def build_parser():
    ap = sim.build_parser()
    ap.prog = "python -m susp_ros.bound"
    ap.description = __doc__.splitlines()[0]
    # sim's --controller and --commands have no meaning here
    for action in list(ap._actions):
        if action.dest in ("controller", "commands"):
            ap._remove_action(action)
            for opt in action.option_strings:
                ap._option_string_actions.pop(opt, None)
    ap.add_argument("--commands-out", help="write the bound's sequence here (t, area_l, area_r; .parquet or CSV)")
    ap.add_argument("--starts", nargs="+", default=list(DEFAULT_STARTS), choices=START_CHOICES,
                    help="the laws whose runs start the optimiser (default: passive skyhook best)")
    ap.add_argument("--start-from", action="append", default=[], metavar="FILE",
                    help="one more start: a commanded-area sequence (t, area_l, area_r, as sim --commands reads; "
                         "for example a bound preview commands_h<h>.csv); repeatable")
    ap.add_argument("--max-iter", type=int, default=1500, help="IPOPT's iteration limit per start (default 1500)")
    ap.add_argument("--hold", type=int, default=1, metavar="N",
                    help="the starts solve with each command held over N control periods (default 1: a command "
                         "per period); for a valve that lags, 4 converges where 1 often does not (docs/bound.md)")
    ap.add_argument("--refine", action="store_true",
                    help="with --hold N > 1: then solve with a command per period from the best held sequence")
    return ap


def _write_commands(path, times: np.ndarray, areas: np.ndarray) -> None:
    if str(path).lower().endswith((".parquet", ".pq")):
        import pyarrow as pa
        import pyarrow.parquet as pq

        tmp = f"{path}.tmp{os.getpid()}"
        pq.write_table(pa.table({"t": times, "area_l": areas[:, 0], "area_r": areas[:, 1]}), tmp)
        os.replace(tmp, path)
    else:
        write_atomic(path, commands_csv(times, areas))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bumps"]:  # the bump feasibility bound (susp_ros.apps.bound_bumps)
        from susp_ros.apps import bound_bumps

        return bound_bumps.main(argv[1:])
    if argv[:1] == ["preview"]:  # the value of the road ahead (susp_ros.apps.bound_preview)
        from susp_ros.apps import bound_preview

        return bound_preview.main(argv[1:])
    if argv[:1] == ["designs"]:  # a tuned law's designs against the bound (susp_ros.apps.bound_designs)
        from susp_ros.apps import bound_designs

        return bound_designs.main(argv[1:])
    if argv[:1] == ["study"]:  # the bound study (susp_ros.apps.bound_study)
        from susp_ros.apps import bound_study

        return bound_study.main(argv[1:])
    args = build_parser().parse_args(argv)
    with user_errors():
        args.controller = args.commands = None
        params, duration, outputs = sim.check_request(args)
        if args.commands_out is not None:
            outputs["--commands-out"] = check_writable(args.commands_out, "--commands-out")
            if len({os.path.realpath(p) for p in outputs.values()}) < len(outputs):
                raise UserError(f"--commands-out {args.commands_out}: same file as another output")
        if args.max_iter < 1:
            raise UserError(f"--max-iter {args.max_iter}: must be >= 1")
        if args.hold < 1:
            raise UserError(f"--hold {args.hold}: must be >= 1")
        if args.refine and args.hold == 1:
            raise UserError("--refine: needs --hold N with N > 1 (it refines the held starts' best sequence)")
        if params.sim.control_rate < 400.0:
            raise UserError(f"sim.control_rate {params.sim.control_rate:g} Hz: bound needs >= 400 Hz "
                            "(its cost is the Wk filter at the control rate)")
        n_periods = int(round(duration / params.control_period_s))
        sequences = {os.path.basename(path): check_commands(read_commands(path, "--start-from"), params, n_periods,
                                                            f"--start-from {path}")
                     for path in args.start_from}
        if len(sequences) < len(args.start_from):
            raise UserError("--start-from: two files of the same name (each start is labelled by its file's name)")
        tty = sys.stderr.isatty()
        case = solve_case(params, args.scenario, duration, starts=args.starts, max_iter=args.max_iter,
                          hold=args.hold, refine=args.refine,
                          on_start=(lambda line: print(line, file=sys.stderr, flush=True)) if tty else None,
                          sequences=sequences)
        result, metrics, areas, block = case.result, case.metrics, case.areas, case.block
        scenario, j_bound, table = args.scenario, block["j_bound"], block["laws"]
        for name, row in table.items():
            if row["keeps_constraints"] and row["j"] < j_bound * (1.0 - 1e-9):
                warn(f"law {name} keeps the constraints with J {row['j']:.6g} < the bound's {j_bound:.6g}: "
                     "the optimiser's sequence is not the best")
        doc = sim.metrics_document(metrics, result)
        doc["run"]["controller"] = "bound"
        doc["bound"] = block
        if not tty:
            print("\n".join(case.lines), file=sys.stderr)
        print(f"bound {scenario}: J {j_bound:.6g} m/s^2 ({block['source']}); passive {block['j_passive']:.6g}",
              file=sys.stderr)
        for name, row in table.items():
            g = "-" if row["gap_closure"] is None else f"{row['gap_closure']:.3f}"
            print(f"  {name:15s} J {row['j']:.6g}  G {g}" + ("" if row["keeps_constraints"] else
                                                            "  (breaks the constraints)"), file=sys.stderr)
        if "--csv" in outputs:
            write_atomic(outputs["--csv"], sim.csv_text(result))
        if "--metrics-json" in outputs:
            write_atomic(outputs["--metrics-json"], json.dumps(doc, indent=2) + "\n")
        if "--commands-out" in outputs:
            _write_commands(outputs["--commands-out"], result["t"], areas)
        if not outputs:
            json.dump(doc, sys.stdout, indent=2)
            sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
