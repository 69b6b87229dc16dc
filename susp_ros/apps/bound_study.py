"""The bound study: ``python -m susp_ros.bound study FILE --out DIR [--workers N | --scheduler ADDR] [...]``.

Every case of the study file (``config/studies/bound.yaml``; :mod:`susp_ros.studies.bound_study`)
is one task on a Dask cluster (a local one on 127.0.0.1 with ``--workers`` processes, or
``--scheduler``): the bound of the case from its starts, replayed through the engine, and every
shipped law's J and gap closure G on it. Each case's record is stored in ``DIR/cases/`` as it
finishes; run again on the same folder, the study computes only the cases not stored (a folder
holding another study, or another config, is refused). Then ``DIR/summary.json``,
``DIR/report.md`` and ``DIR/g_vs_speed.png`` are written from every stored record, counting the
cases solved, unsolved (IPOPT from no start), failed and not run.

``--cases N`` runs only the first N cases of the file; ``--time-limit S`` stops after S seconds
(what has not finished is not run; the report is written all the same); ``--report-only`` runs
nothing and writes the report of what is stored; ``--retry-failed`` computes the stored cases
whose status is not ``solved`` again; ``--rescore-laws`` solves nothing, runs every shipped law again
on each stored solved case (a law added or retuned since; the config may differ from the study's
then, each case's bound being checked by replaying its stored sequence, and once every case is
checked the folder takes that config as its own) and writes the report; ``--report-only`` is
allowed under another config too (it computes nothing).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from susp_ros.apps.cli import user_errors
from susp_ros.errors import InputError, UserError
from susp_ros.model.params import default_config_path, load_params
from susp_ros.studies import bound_study as bs
from susp_ros.studies.cluster import connect, local_cluster, map_calls


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m susp_ros.bound study", description=__doc__.splitlines()[0])
    ap.add_argument("study", help="the bound study file (e.g. config/studies/bound.yaml)")
    ap.add_argument("--out", required=True, help="the study folder: cases/, summary.json, report.md, g_vs_speed.png")
    ap.add_argument("--config", help="the params file (default config/params.yaml)")
    ap.add_argument("--workers", type=int, help="local Dask worker processes on 127.0.0.1 (default 2)")
    ap.add_argument("--scheduler", help="an existing Dask scheduler (tcp://HOST:PORT) instead of a local cluster")
    ap.add_argument("--cases", type=int, help="run only the first N cases of the study file")
    ap.add_argument("--time-limit", type=float, help="stop after this many seconds; the report covers what finished")
    ap.add_argument("--report-only", action="store_true", help="run nothing: the report of the stored cases")
    ap.add_argument("--retry-failed", action="store_true", help="compute the stored unsolved and failed cases again")
    ap.add_argument("--rescore-laws", action="store_true",
                    help="solve nothing: run every law again on the stored solved cases (new laws, new weights; "
                         "the bounds as solved, checked by replay) and write the report")
    return ap


def _config(args) -> tuple[str, str]:
    name = args.config or "config/params.yaml"
    path = Path(args.config) if args.config else default_config_path()
    try:
        return name, path.read_text()
    except OSError as exc:
        raise InputError(f"--config {name}: cannot be read ({exc.strerror or type(exc).__name__})") from None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        if args.workers is not None and not 1 <= args.workers <= 64:
            raise InputError(f"--workers {args.workers}: must be in [1, 64]")
        if args.workers is not None and args.scheduler:
            raise InputError("--workers and --scheduler: give one (a local cluster, or an existing one)")
        if args.scheduler is not None and not str(args.scheduler).startswith(("tcp://", "tls://")):
            raise InputError(f"--scheduler {args.scheduler!r}: must be an address such as tcp://127.0.0.1:8786")
        if args.cases is not None and args.cases < 1:
            raise InputError(f"--cases {args.cases}: must be >= 1")
        if args.time_limit is not None and not args.time_limit > 0:
            raise InputError(f"--time-limit {args.time_limit:g}: must be > 0 s")
        params = load_params(args.config)
        config_name, config_text = _config(args)
        study = bs.load_bound_study(args.study, params)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise UserError(f"--out {out}: exists and is not a folder")
        store = bs.CaseStore(out)
        # computing nothing (--report-only) or only the laws (--rescore-laws) is allowed under another config
        manifest = store.open(study, config_text, config_name,
                              same_config=not (args.rescore_laws or args.report_only))
        same_config = manifest.get("config_sha256") == bs.CaseStore.identity(study, config_text)["config_sha256"]
        if same_config:
            store.note_model(config_text)
        selected = study.cases[: args.cases] if args.cases else study.cases
        stored = store.records()
        todo = [c for c in selected if bs.case_id(c) not in stored
                or args.retry_failed and stored[bs.case_id(c)]["status"] != "solved"]
        if args.report_only or args.rescore_laws:
            todo = []
        n_stored = sum(bs.case_id(c) in stored for c in selected)
        if not args.rescore_laws:  # (a refusal of --rescore-laws stays one line)
            sys.stderr.write(f"[bound study] {study.path}: {len(study.cases)} cases, {len(selected)} selected, "
                             f"{n_stored} of them stored, {len(todo)} to run\n")
        if todo:
            _run(args, params, study, store, todo)
        if args.rescore_laws:
            n = bs.rescore_laws(params, study, store, selected,
                                same_model=same_config or store.same_model(config_text))
            sys.stderr.write(f"[bound study] --rescore-laws: every law run again on {n} solved cases "
                             "(their bounds as they were solved)\n")
            if not same_config and len(selected) == len(study.cases):
                store.adopt_config(study, config_text, config_name)  # every solved case checked under it
                sys.stderr.write(f"[bound study] the folder now holds the study under {config_name} (its cases' "
                                 "bounds replay the same under it, every law scored with it)\n")
        summary = bs.write_report(study, store, selected=len(selected))
        print(f"[bound study] wrote {out / 'report.md'}: {summary['cases_stored']}/{summary['cases_in_study']} cases "
              f"({summary['solved']} solved, {summary['unsolved']} unsolved, {summary['errors']} failed, "
              f"{summary['not_run']} not run)")
    return 0


def _run(args, params, study: bs.BoundStudy, store: bs.CaseStore, todo: list[dict]) -> None:
    from distributed import Client

    started, started_utc = time.monotonic(), time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    finished: list[str] = []
    attempted: list[dict] = []  # the cases submitted so far, in order (a round's index i is base + i)
    rounds = bs.plan(todo, study.cases, store.records())
    by_id = {bs.case_id(c): c for c in study.cases}
    total = sum(len(r) for r in rounds)
    again = len(rounds[0]) + len(rounds[1]) - len(todo)  # solved twins run again for their sequence
    cluster = None
    if args.scheduler:
        client = connect(args.scheduler, module=bs.run_case.__module__)
    else:
        # a case holds its worker in CasADi and IPOPT for minutes: a long heartbeat deadline
        cluster = local_cluster(args.workers or 2, worker_ttl="24h")
        client = Client(cluster)
    try:
        n_workers = max(1, len(client.scheduler_info()["workers"]))
        sys.stderr.write(f"[bound study] {total} cases on {n_workers} workers "
                         f"({args.scheduler or 'local cluster on 127.0.0.1'}): {len(rounds[0])} first ({again} of them "
                         f"solved cases run again for the sequence their stored record lacks), then "
                         f"{len(rounds[1])} lagged cases also started from their ideal-valve twin's sequence\n")

        def done(i: int, record: dict) -> None:
            store.write(record)
            finished.append(record["case"])
            b = record.get("bound") or {}
            what = (f"J_passive {b['j_passive']:.4g}, J_bound {b['j_bound']:.4g}" if record["status"] == "solved"
                    else record["reason"])
            sys.stderr.write(f"[bound study] {len(finished)}/{total} {record['case']}: {record['status']} "
                             f"({what}) in {record['wall_s'] or 0:.0f} s, "
                             f"{time.monotonic() - started:.0f} s in all\n")
            sys.stderr.flush()

        def failed(i: int, exc: BaseException) -> None:  # the task itself died (its worker lost)
            case = attempted[i]
            done(i, {"case": bs.case_id(case), "inputs": dict(case), "status": "error", "bound": None,
                     "reason": f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:500], "wall_s": None})

        try:
            deadline = None if args.time_limit is None else time.monotonic() + args.time_limit
            for round_cases in rounds:
                if not round_cases:
                    continue
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                calls = []
                records = store.records()  # (the first round's, for the second)
                for c in round_cases:  # a lagged case also starts from its twin's sequence, when stored
                    tw = bs.twin_id(c)
                    rec = records.get(tw) if tw else None
                    areas = store.sequence(params, by_id[tw], rec) if rec is not None and tw in by_id else None
                    calls.append((params, c, study.starts_of(params, c), study.max_iter,
                                  None if areas is None else areas.tolist(),
                                  study.hold_of(params, c)))
                base = len(attempted)
                attempted.extend(round_cases)
                map_calls(client, bs.run_case, calls, lambda i, r, b=base: done(b + i, r), time_limit_s=left,
                          on_error=lambda i, e, b=base: failed(b + i, e))
        finally:
            store.add_run({"started_utc": started_utc, "wall_s": time.monotonic() - started,
                           "workers": n_workers, "cases_run": len(finished),
                           "cases_asked": total, "pid": os.getpid(),
                           "time_limit_s": args.time_limit})
        if len(finished) < total:
            sys.stderr.write(f"[bound study] time limit: {total - len(finished)} cases not run\n")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
