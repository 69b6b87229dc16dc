"""Sweeps at scale: every (scenario, controller, parameter values) of a grid, on a Dask cluster.

    python -m susp_ros.sweep --scenarios S1,S2 --controllers C1,C2 --set KEY=V1,V2 [--set ...]
                             [--duration D] [--config F] --out FILE.parquet
                             [--scheduler tcp://host:port | --workers N] [--batch N]
    python -m susp_ros.sweep --study STUDY.yaml [--duration D] [--config F] --out FILE.parquet [...]
    python -m susp_ros.sweep report FILE.parquet [--out DIR]

The product of the lists runs in batches (one Dask task each) on a local ``dask.distributed``
cluster of processes bound to 127.0.0.1, one thread each, sized to the cores (``--workers``),
or unchanged on an existing cluster (``--scheduler``; its scheduler and its workers need this
package and its requirements, checked before any work). One row per run goes to the Parquet
file (:mod:`susp_ros.engine.study` says which columns); a run that fails is a row with its
error. Dask reschedules the tasks of a worker that dies. Ctrl-C cancels the tasks, closes the
cluster and writes nothing (exit 130).

A study file (``--study``, e.g. ``config/studies/robustness.yaml``) names the same grid in YAML:
``controllers`` and named ``grids``, each with ``scenarios`` and/or ``roads`` (ISO 8608
``classes`` x ``seeds``) and ``set`` (params keys and their values); the study's runs are its
grids' products one after the other, rows as above (:func:`susp_ros.engine.study.study_specs`).

``report`` writes ``sweep.md`` and plots: each headline metric against each swept value per
controller, and comfort (Wk RMS) against road holding (dynamic tire load) per controller; for a
study with road cases and a passive run also the robustness report (:mod:`~susp_ros.studies.robustness`:
every controller against passive case by case, ``robustness.md``, ``summary.json``, plots).

The modules: this one (the command line), :mod:`~susp_ros.studies.cluster`
(Dask: the local cluster, the check of an existing one, the map of the runs),
:mod:`~susp_ros.studies.store` (the Parquet file), :mod:`~susp_ros.studies.summary` (``sweep.md``
and its plots) and :mod:`~susp_ros.studies.robustness` (the robustness report).
The runs themselves are :mod:`susp_ros.engine.study` (no Dask).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from susp_ros.apps.cli import ArgumentParser, check_run_size, user_errors
from susp_ros.engine import study
from susp_ros.errors import InputError, UserError
from susp_ros.files import check_output_dir, check_writable
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.rules import check_duration
from susp_ros.studies import robustness
from susp_ros.studies.cluster import connect, local_cluster, map_runs
from susp_ros.studies.store import read_sweep, write_parquet
from susp_ros.studies.summary import write_summary

DESCRIPTION = "Sweeps at scale: every (scenario, controller, parameter values) of a grid, on a Dask cluster."


def _list(text: str, what: str) -> list[str]:
    items = [t.strip() for t in str(text).split(",")]
    if not items or any(not t for t in items):
        raise InputError(f"{what} {text!r}: a comma-separated list of names, none empty")
    return items


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog="python -m susp_ros.sweep", description=DESCRIPTION)
    ap.add_argument("--study", help="a study file naming the grids (e.g. config/studies/robustness.yaml); "
                    "instead of --scenarios, --controllers and --set")
    ap.add_argument("--scenarios", help="comma-separated, e.g. same_time,iso8608:C:1")
    ap.add_argument("--controllers", help="comma-separated, e.g. passive,fl_lqr,bounded_hybrid")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2",
                    help="a params key and its values (repeatable; the grid is the product)")
    ap.add_argument("--duration", type=float, help="run length [s] (default: road.duration)")
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--out", required=True, help="Parquet file to create (must not exist)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    where.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    ap.add_argument("--batch", type=int, help="runs per task (default: about 20 tasks per worker)")
    return ap


def _check(args):
    """Every refusal before any work: (params, specs, input columns, duration, out path)."""
    params = load_params(args.config)
    if args.study is not None:
        given = [o for o, v in (("--scenarios", args.scenarios), ("--controllers", args.controllers),
                                ("--set", args.set)) if v]
        if given:
            raise InputError(f"--study {args.study}: the study file names the grid; {given[0]} goes with it")
        specs, inputs = study.load_study(args.study, params)
    else:
        for opt, value in (("--scenarios", args.scenarios), ("--controllers", args.controllers)):
            if value is None:
                raise InputError(f"{opt}: required (or --study FILE)")
        scenarios, controllers = _list(args.scenarios, "--scenarios"), _list(args.controllers, "--controllers")
        study.check_names(scenarios, controllers, params)
        sets = study.parse_sets(args.set, params)
        specs = study.grid(scenarios, controllers, sets)
        inputs = [*study.INPUT_COLUMNS, *sets]
    duration = None if args.duration is None else check_duration(args.duration, "--duration")
    _check_run_sizes(params, specs, duration, args.config)
    out = Path(args.out)
    if out.suffix != ".parquet":
        raise InputError(f"--out {out}: must end in .parquet")
    if out.exists():
        raise UserError(f"--out {out}: exists (nothing is overwritten)")
    check_writable(out, "--out")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise InputError(f"--workers {args.workers}: must be in [1, 256]")
    if args.scheduler is not None and not str(args.scheduler).startswith(("tcp://", "tls://", "inproc://")):
        raise InputError(f"--scheduler {args.scheduler!r}: must be an address such as tcp://127.0.0.1:8786")
    return params, specs, inputs, duration, out


def _check_run_sizes(params, specs: list[dict], duration: float | None, config: str | None) -> None:
    """Each run's length against one control period and the memory one run needs (a worker holds
    one run at a time), before any worker starts: the shortest and the longest run of the grid,
    one line naming where the length came from."""
    runs = []
    for spec in specs:
        overrides = {k: v for k, v in spec.items() if k not in study.INPUT_COLUMNS}
        p = with_overrides(params, overrides) if overrides else params
        length = duration if duration is not None else p.road.duration
        runs.append((length * p.sim.control_rate, length, p.sim.control_rate, spec))
    if not runs:
        return
    for _, length, rate, spec in (min(runs, key=lambda r: r[0]), max(runs, key=lambda r: r[0])):
        if duration is not None:
            what = "--duration"
        elif "road.duration" in spec:
            what = f"road.duration of the run {spec['scenario']}/{spec['controller']}"
        else:
            what = f"road.duration of {config or 'config/params.yaml'}"
        check_run_size(length, rate, what)


class _Progress:
    """A progress bar on a terminal; a line per tenth of the runs otherwise (logs, CI)."""

    def __init__(self) -> None:
        self.tty, self.shown = sys.stderr.isatty(), -1

    def __call__(self, done: int, total: int, failed: int) -> None:
        tenth = 10 * done // total
        if not self.tty and tenth == self.shown:
            return
        self.shown = tenth
        bar = "#" * (20 * done // total)
        text = f"[sweep] [{bar:<20}] {done}/{total} runs ({100 * done / total:5.1f} %), {failed} failed"
        sys.stderr.write(f"\r{text}" + ("\n" if done >= total else "") if self.tty else text + "\n")
        sys.stderr.flush()


def run_sweep(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    with user_errors():
        params, specs, inputs, duration, out = _check(args)
        started = time.monotonic()
        from distributed import Client

        cluster = None
        if args.scheduler:
            client = connect(args.scheduler)
        else:
            cluster = local_cluster(args.workers or os.cpu_count() or 1)
            client = Client(cluster)
        try:
            n_workers = max(1, len(client.scheduler_info()["workers"]))
            batch = args.batch or study.default_batch_size(len(specs), n_workers)
            sys.stderr.write(f"[sweep] {len(specs)} runs in tasks of {batch} on {n_workers} workers "
                             f"({args.scheduler or 'local cluster'})\n")
            rows = map_runs(client, params, specs, duration, batch, _Progress())
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        meta = {"inputs": inputs, "config": str(args.config or "config/params.yaml"), "duration_s": duration,
                "runs": len(rows), "wall_s": time.monotonic() - started}
        if args.study is not None:
            meta["study"] = str(args.study)
        write_parquet(rows, out, meta)
        failed = sum(r["error"] is not None for r in rows)
        print(f"[sweep] wrote {out}: {len(rows)} rows ({failed} failed) in {meta['wall_s']:.1f} s")
    return 0


def run_report(argv: list[str]) -> int:
    ap = ArgumentParser(prog="python -m susp_ros.sweep report", description="tables and plots of a sweep")
    ap.add_argument("parquet")
    ap.add_argument("--out", help="folder for sweep.md and the plots (default: beside the file); a study with "
                    "road cases and passive also gets robustness.md, summary.json and its plots")
    args = ap.parse_args(argv)
    with user_errors():
        rows, meta = read_sweep(args.parquet)
        robust = robustness.applies(rows, meta)
        if robust:
            robustness.check_columns(rows, str(args.parquet))
        out = check_output_dir(args.out or Path(args.parquet).with_suffix(""), "--out")
        md = write_summary(rows, meta, Path(out))
        print(f"[sweep] wrote {md}")
        if robust:
            print(f"[sweep] wrote {robustness.write_robustness(rows, meta, Path(out))}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "report":
        return run_report(argv[1:])
    return run_sweep(argv)
