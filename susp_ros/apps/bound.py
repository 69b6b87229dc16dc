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
when it keeps the constraints.

A local optimiser: the best sequence found, not a proof of optimality. A case IPOPT cannot solve
from any start, or whose solutions all break the constraints when replayed, is one ``error:``
line and exit 2 (never a passive sequence in its place); so is everything sim refuses.

``python -m susp_ros.bound bumps ...`` is the bump feasibility bound (:mod:`susp_ros.apps.bound_bumps`):
the least worst margin of the paper's 16 bump targets any command sequence reaches.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from susp_ros.apps import sim
from susp_ros.apps.cli import UserError, user_errors, warn
from susp_ros.control import CONTROLLERS
from susp_ros.control.replay import COMMAND_COLUMNS, ReplayController
from susp_ros.engine.experiment import run
from susp_ros.files import check_writable, write_atomic
from susp_ros.model.layout import STATE_NAMES
from susp_ros.studies.bound import BoundProblem, Limits
from susp_ros.studies.bound_model import BoundModel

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
    ap.add_argument("--starts", nargs="+", default=["passive", "skyhook", "best"], choices=START_CHOICES,
                    help="the laws whose runs start the optimiser (default: passive skyhook best)")
    ap.add_argument("--max-iter", type=int, default=300, help="IPOPT's iteration limit per start (default 300)")
    return ap


def _commands_text(times: np.ndarray, areas: np.ndarray) -> str:
    lines = [",".join(COMMAND_COLUMNS)]
    lines += [f"{t!r},{a_l!r},{a_r!r}" for t, (a_l, a_r) in zip(times.tolist(), areas.tolist(), strict=True)]
    return "\n".join(lines) + "\n"


def _write_commands(path, times: np.ndarray, areas: np.ndarray) -> None:
    if str(path).lower().endswith((".parquet", ".pq")):
        import pyarrow as pa
        import pyarrow.parquet as pq

        tmp = f"{path}.tmp{os.getpid()}"
        pq.write_table(pa.table({"t": times, "area_l": areas[:, 0], "area_r": areas[:, 1]}), tmp)
        os.replace(tmp, path)
    else:
        write_atomic(path, _commands_text(times, areas))


def _j(metrics: dict) -> float:
    return float(metrics["wk_rms_body_acceleration"])


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bumps"]:  # the bump feasibility bound (susp_ros.apps.bound_bumps)
        from susp_ros.apps import bound_bumps

        return bound_bumps.main(argv[1:])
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
        if params.sim.control_rate < 400.0:
            raise UserError(f"sim.control_rate {params.sim.control_rate:g} Hz: bound needs >= 400 Hz "
                            "(its cost is the Wk filter at the control rate)")
        model = BoundModel(params)  # refuses what it has no smooth model for
        scenario = args.scenario
        laws = {}
        for name in CONTROLLERS:
            laws[name] = run(params, scenario, name, duration_s=duration)
        passive_run, passive_metrics = laws["passive"]
        limits = Limits.of(passive_metrics)
        j_passive = _j(passive_metrics)
        keeps = {name: limits.kept_by(m) for name, (_, m) in laws.items()}
        starts = []
        for s in args.starts:
            if s == "best":
                pool = [n for n in CONTROLLERS if n not in ("passive", "skyhook")]
                kept = [n for n in pool if keeps[n]] or pool
                s = min(kept, key=lambda n: _j(laws[n][1]))
            if s not in starts:
                starts.append(s)
        n_periods = len(passive_run["t"]) - 1
        t0 = time.perf_counter()
        x0 = np.array([passive_run[k][0] for k in STATE_NAMES])
        problem = BoundProblem(model, n_periods, x0, limits, passive_run, max_iter=args.max_iter)
        build_s = time.perf_counter() - t0
        road = np.vstack([passive_run["z_lr"], passive_run["z_rr"]])
        tried = []
        lines = []  # what each start gave: printed at the end (a refusal stays one line)
        candidates = []  # (J replayed, label, run, metrics, areas)
        for name in starts:
            sol = problem.solve(name, laws[name][0], road)
            entry = {"start": name, "status": sol.status, "iterations": sol.iterations, "wall_s": sol.wall_s,
                     "predicted_j": sol.predicted_j if sol.success else None}
            if sol.success:
                rep, rep_metrics = run(params, scenario, ReplayController(params, areas=sol.areas), duration_s=duration)
                entry["replayed_j"] = _j(rep_metrics)
                entry["keeps_constraints"] = limits.kept_by(rep_metrics)
                entry["prediction_error"] = sol.predicted_j - _j(rep_metrics)
                if entry["keeps_constraints"]:
                    candidates.append((_j(rep_metrics), f"optimised from {name}", rep, rep_metrics, sol.areas))
            tried.append(entry)
            lines.append(f"start {name}: {sol.status}, {sol.iterations} iterations, {sol.wall_s:.1f} s"
                         + (f", J predicted {sol.predicted_j:.6g}, replayed {entry['replayed_j']:.6g} m/s^2 "
                            f"(prediction - replay {entry['prediction_error']:+.3g})"
                            + ("" if entry["keeps_constraints"] else ", breaks the constraints when replayed")
                            if sol.success else ""))
            if sys.stderr.isatty():
                print(lines[-1], file=sys.stderr, flush=True)
        if not any(e["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level") for e in tried):
            statuses = ", ".join(f"{e['start']}: {e['status']}" for e in tried)
            raise UserError(f"bound {scenario}: IPOPT found no solution from any start ({statuses})")
        if not candidates:
            raise UserError(f"bound {scenario}: no start's solution keeps the constraints when replayed "
                            "(tire load RMS and strut travel within passive's)")
        for name in starts:  # a start law's own sequence is a sequence too
            if keeps[name]:
                r, m = laws[name]
                candidates.append((_j(m), f"the start law {name} itself", r, m,
                                   np.column_stack([r["cmd_area_l"], r["cmd_area_r"]])))
        j_bound, label, result, metrics, areas = min(candidates, key=lambda c: c[0])  # (first of a tie)
        gap = j_passive - j_bound
        table = {}
        for name, (_, m) in laws.items():
            g = (j_passive - _j(m)) / gap if gap > 0 else None
            table[name] = {"j": _j(m), "keeps_constraints": keeps[name], "gap_closure": g}
            if keeps[name] and _j(m) < j_bound * (1.0 - 1e-9):
                warn(f"law {name} keeps the constraints with J {_j(m):.6g} < the bound's {j_bound:.6g}: "
                     "the optimiser's sequence is not the best")
        replayed = [e["replayed_j"] for e in tried if e.get("replayed_j") is not None]
        doc = sim.metrics_document(metrics, result)
        doc["run"]["controller"] = "bound"
        doc["bound"] = {
            "j_passive": j_passive,
            "j_bound": j_bound,
            "source": label,
            "limits": {"tire_rms_ratio": limits.tire_rms_ratio, "travel_ratio": limits.travel_ratio},
            "starts": tried,
            "starts_spread_j": (max(replayed) - min(replayed)) if replayed else None,
            "laws": table,
            "problem_build_s": build_s,
            "periods": n_periods,
            "note": "a local optimiser: the best sequence found, not a proof of optimality",
        }
        if not sys.stderr.isatty():
            print("\n".join(lines), file=sys.stderr)
        print(f"bound {scenario}: J {j_bound:.6g} m/s^2 ({label}); passive {j_passive:.6g}", file=sys.stderr)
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
