"""The bump feasibility bound: ``python -m susp_ros.bound bumps [--valve-tau T] --out DIR``.

Is there any command sequence that meets all 16 targets of the paper's Tables 2 and 3 (both
situations, against passive on the same case)? The worst target margin (change + required
reduction, %, < 0: all met) minimised over the commanded areas of both situations
(:mod:`susp_ros.studies.bound_bumps`: commands held over ``--hold`` control periods, one
shooting node per period), from several starts (``--starts``: passive, bounded_hybrid). Every
solution is replayed through the engine (``sim --commands``); the replayed margins are the
result, and the best replayed sequence of each situation is written to
``DIR/<scenario>_commands.csv`` (``t, area_l, area_r``) with ``DIR/bumps.json`` (per start:
status, iterations, wall time, predicted and replayed margins per entry; the best; the entries
that block it). A start law's own sequence is a candidate too.

A local optimiser: the best worst margin found, not a proof that none better exists. Every
start's last iterate is replayed, converged or not. IPOPT converging from no start is one
``error:`` line and exit 2 (never a passive result), with ``DIR/bumps.json`` recording
``status: unsolved`` and what each start gave, and no sequence; a bad option, a bad ``--set``
and an ``--out`` that is not a writable folder are one line and exit 2 too, nothing written.
"""

from __future__ import annotations

import json
import os
import sys
import time
from argparse import ArgumentParser

import numpy as np

from susp_ros.apps.cli import UserError, user_errors
from susp_ros.control import CONTROLLERS
from susp_ros.control.replay import ReplayController, commands_csv
from susp_ros.engine.experiment import run
from susp_ros.engine.study import parse_sets
from susp_ros.files import write_atomic
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.rules import check_duration
from susp_ros.studies.bound import SOLVED
from susp_ros.studies.bound_bumps import SCENARIOS, BumpProblem, make_case, margins_of, worst_margin
from susp_ros.studies.bound_model import BoundModel

#: entries within this of the worst margin [percentage points] are named as what blocks it
BLOCKING_PP = 0.05


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog="python -m susp_ros.bound bumps", description=__doc__.splitlines()[0])
    ap.add_argument("--valve-tau", type=float, help="valve.time_constant [s] (default: the config's)")
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a params value (repeatable), e.g. vehicle.tire_contact=unilateral")
    ap.add_argument("--duration", type=float, help="run length [s] (default: road.duration)")
    ap.add_argument("--hold", type=int, default=10, help="control periods each command is held (default 10)")
    ap.add_argument("--rk4", type=int, help="the optimiser's RK4 steps per control period (default: sim.substeps, "
                                           "the engine's; fewer diverged, docs/bound.md)")
    ap.add_argument("--lead", type=float, default=0.1,
                    help="[s] the problem starts this long before the first impact (default 0.1)")
    ap.add_argument("--starts", nargs="+", default=["passive", "bounded_hybrid"], choices=sorted(CONTROLLERS),
                    help="the laws whose runs start the optimiser (default: passive bounded_hybrid)")
    ap.add_argument("--max-iter", type=int, default=300, help="IPOPT's iteration limit per start (default 300)")
    ap.add_argument("--out", required=True, help="folder for <scenario>_commands.csv and bumps.json")
    return ap


def _entries_text(entries: list[dict]) -> str:
    return ", ".join(f"{e['scenario']} {e['metric']} {e['kind']} {e['margin_pct']:+.2f}" for e in entries)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        params = load_params(args.config)
        sets = parse_sets(args.set, params, single=True)
        over = {k: v[0] for k, v in sets.items()}
        if args.valve_tau is not None:
            over["valve.time_constant"] = args.valve_tau
        if over:
            params = with_overrides(params, over)
        duration = check_duration(args.duration if args.duration is not None else params.road.duration,
                                  "--duration" if args.duration is not None else "road.duration")
        if args.rk4 is None:
            args.rk4 = params.sim.substeps
        for opt, value, low in (("--hold", args.hold, 1), ("--rk4", args.rk4, 1), ("--max-iter", args.max_iter, 1)):
            if value < low:
                raise UserError(f"{opt} {value}: must be >= {low}")
        if not (args.lead >= 0.0 and np.isfinite(args.lead)):
            raise UserError(f"--lead {args.lead}: must be finite and >= 0")
        if not os.path.isdir(args.out) or not os.access(args.out, os.W_OK):
            raise UserError(f"--out {args.out}: not a writable folder")
        model = BoundModel(params)
        passive, laws, cases = {}, {}, []
        for sc in SCENARIOS:
            passive[sc] = run(params, sc, "passive", duration_s=duration)
            cases.append(make_case(sc, *passive[sc], args.hold, args.lead))
            for name in args.starts:
                laws.setdefault(name, {})[sc] = run(params, sc, name, duration_s=duration)
        t0 = time.perf_counter()
        problem = BumpProblem(model, cases, rk4_per_period=args.rk4, max_iter=args.max_iter)
        build_s = time.perf_counter() - t0
        tried, lines = [], []
        # per scenario: candidates (worst replayed margin of the scenario, label, run, entries, areas)
        candidates: dict[str, list] = {sc: [] for sc in SCENARIOS}
        for name in args.starts:
            own = {sc: margins_of(laws[name][sc][1], passive[sc][1], sc) for sc in SCENARIOS}
            for sc in SCENARIOS:
                r = laws[name][sc][0]
                candidates[sc].append((worst_margin(own[sc])["margin_pct"], f"the law {name} itself", r, own[sc],
                                       np.column_stack([r["cmd_area_l"], r["cmd_area_r"]])))
            sol = problem.solve(name, laws[name])
            entry = {"start": name, "status": sol.status, "iterations": sol.iterations, "wall_s": sol.wall_s,
                     "start_margin_pct": worst_margin(own["same_time"] + own["different_time"])["margin_pct"]}
            if sol.areas:  # every start's last iterate is a sequence: its replay says what it is worth
                replayed = []
                label = f"optimised from {name}" if sol.success else f"last iterate from {name} ({sol.status})"
                for sc in SCENARIOS:
                    rep, rep_m = run(params, sc, ReplayController(params, areas=sol.areas[sc]), duration_s=duration)
                    ent = margins_of(rep_m, passive[sc][1], sc)
                    replayed += ent
                    candidates[sc].append((worst_margin(ent)["margin_pct"], label, rep, ent, sol.areas[sc]))
                w = worst_margin(replayed)
                entry.update(predicted_margin_pct=worst_margin(sol.predicted)["margin_pct"],
                             replayed_margin_pct=w["margin_pct"],
                             prediction_error_pp=worst_margin(sol.predicted)["margin_pct"] - w["margin_pct"],
                             predicted=sol.predicted, replayed=replayed)
            tried.append(entry)
            lines.append(f"start {name} (its own margin {entry['start_margin_pct']:+.2f} %): {sol.status}, "
                         f"{sol.iterations} iterations, {sol.wall_s:.0f} s"
                         + (f", worst margin predicted {entry['predicted_margin_pct']:+.3f} %, replayed "
                            f"{entry['replayed_margin_pct']:+.3f} % (prediction - replay "
                            f"{entry['prediction_error_pp']:+.3f} pp)" if "replayed_margin_pct" in entry else ""))
            if sys.stderr.isatty():  # else at the end: a refusal stays one line
                print(lines[-1], file=sys.stderr, flush=True)
        head = {"valve_time_constant_s": params.valve.time_constant, "tire_contact": params.vehicle.tire_contact,
                "duration_s": duration, "hold_periods": args.hold, "rk4_per_period": args.rk4,
                "max_iter": args.max_iter, "first_row": {c.scenario: c.k0 for c in cases}}
        if not any(e["status"] in SOLVED for e in tried):
            # a record of what was tried (no sequence, no result), then the one-line refusal
            statuses = ", ".join(f"{e['start']}: {e['status']}" for e in tried)
            write_atomic(os.path.join(args.out, "bumps.json"), json.dumps(
                {**head, "status": "unsolved", "reason": f"IPOPT found no solution from any start ({statuses})",
                 "starts": tried, "problem_build_s": build_s}, indent=2) + "\n")
            raise UserError(f"bound bumps: IPOPT found no solution from any start ({statuses}); what each start "
                            f"gave is in {os.path.join(args.out, 'bumps.json')}")
        best = {sc: min(candidates[sc], key=lambda c: c[0]) for sc in SCENARIOS}
        entries = best["same_time"][3] + best["different_time"][3]
        worst = worst_margin(entries)
        blocking = [e for e in entries if e["margin_pct"] >= worst["margin_pct"] - BLOCKING_PP]
        doc = {
            **head,
            "status": "solved",
            "best_margin_pct": worst["margin_pct"],
            "all_met": bool(worst["margin_pct"] < 0.0),
            "best_source": {sc: best[sc][1] for sc in SCENARIOS},
            "best_entries": entries,
            "blocking": [f"{e['scenario']} {e['metric']} {e['kind']}" for e in blocking],
            "starts": tried,
            "problem_build_s": build_s,
            "note": "a local optimiser: the best worst margin found, not a proof that none better exists",
        }
        if not sys.stderr.isatty():
            print("\n".join(lines), file=sys.stderr)
        for sc in SCENARIOS:
            write_atomic(os.path.join(args.out, f"{sc}_commands.csv"), commands_csv(best[sc][2]["t"], best[sc][4]))
        write_atomic(os.path.join(args.out, "bumps.json"), json.dumps(doc, indent=2) + "\n")
        print(f"bound bumps (valve {1000 * params.valve.time_constant:g} ms, {params.vehicle.tire_contact} tire): "
              f"best worst margin {worst['margin_pct']:+.3f} % ({'all 16 met' if doc['all_met'] else 'not all met'}); "
              f"same_time from {best['same_time'][1]}, different_time from {best['different_time'][1]}; "
              f"blocked by {_entries_text(blocking)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
