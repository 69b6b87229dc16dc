#!/usr/bin/env python3
"""Benchmark of the simulation engine and of the ROS graph.

Usage::

    python bench/run.py [--quick] [--out bench/results/latest.json] [--only engine,scipy,...]

This file is the runner only: argument parsing, machine facts, the section registry
(:data:`SECTION_MODULES`), the JSON and the table. Each section is a module of the package
``bench/sections`` (interface in ``bench/sections/__init__.py``): ``NAME``, ``FIGURES`` (the
headline keys it sets) and ``run(quick, out) -> dict`` (its detail dict, stored under its name
in the JSON; headline figures, table rows and skipped details go to ``out``). Sections run in
registry order; one that raises is recorded with its error and the others still run.

The headline figures (top-level keys of the JSON, read by ``scripts/update_readme.py``) are
present only when measured: a figure whose section was left out (``--only``) is listed in
``"skipped"``, one its section failed to produce (an error, no rtol of the ladder met, a NaN)
in ``"unmeasured"`` with the reason, and detail figures left out on purpose (the cold compile
in ``--quick``) are listed in ``"skipped"`` as ``section.key``. So no key of the JSON is ever a
placeholder.

Sections (``bench/README.md`` says what each measures): engine, scipy, python_control, scaling
(engine); ros_lockstep, ros_realtime, ros_composed, recorder, rate_sweep, node_startup (ROS graph; every graph
on a ROS_DOMAIN_ID leased from ``susp_ros.testing.domains`` with the loopback-only environment).
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
for _path in (ROOT, BENCH):  # susp_ros of this checkout, and the sections package next to this file
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from sections import rosgraph  # noqa: E402
from sections.common import Output  # noqa: E402

from susp_ros.ros.runtime.cpus import graph_cpus  # noqa: E402

DEFAULT_OUT = BENCH / "results" / "latest.json"
# The registry: section modules of bench/sections, in run order.
SECTION_MODULES = (
    "engine", "scipy_cmp", "python_control", "scaling", "sweep",
    "ros_floor", "ros_lockstep", "ros_realtime", "ros_foxglove", "ros_composed", "recorder", "rate_sweep",
    "node_startup",
)


def load_sections() -> list:
    """The section modules in run order; their names and headline keys must not collide."""
    mods = [importlib.import_module(f"sections.{name}") for name in SECTION_MODULES]
    names = [m.NAME for m in mods]
    if len(set(names)) != len(names):
        raise RuntimeError(f"duplicate section names: {names}")
    keys = [k for m in mods for k in m.FIGURES]
    if len(set(keys)) != len(keys):
        raise RuntimeError(f"headline figures set by two sections: {keys}")
    return mods


SECTIONS = load_sections()
# Headline figures (top-level JSON keys, read by scripts/update_readme.py) -> the section setting them.
FIGURES = {key: mod.NAME for mod in SECTIONS for key in mod.FIGURES}


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i
    return time.perf_counter() - t0


def cpu_capacity(n: int = 4_000_000) -> float:
    """How many cores' worth of CPU this VM gives right now: ``cores`` processes spinning the same
    loop at once vs one alone (cores x t_alone / t_together; ``cores`` when nothing else competes
    on the host). The ROS and sweep figures depend on it: a run with a clearly lower value was
    made while the host was busy. About 1 s."""
    import multiprocessing as mp

    cores = os.cpu_count() or 1
    ctx = mp.get_context("fork")
    with ctx.Pool(cores) as pool:
        pool.map(_spin, [1000] * cores)  # the workers are up
        alone = min(pool.apply(_spin, (n,)) for _ in range(2))
        t0 = time.perf_counter()
        pool.map(_spin, [n] * cores, chunksize=1)
        together = time.perf_counter() - t0
    return cores * alone / together


def machine_info() -> dict:
    import numba
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    ram_gb = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                ram_gb = round(int(line.split()[1]) / 1024**2, 2)
    except OSError:
        pass
    try:
        import control

        control_version = control.__version__
    except ImportError:
        control_version = None
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "cpu_model": cpu,
        "cores": os.cpu_count(),
        "ram_gb": ram_gb,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "control": control_version,
        "load_average_at_start": load,
        "cpu_capacity_at_start": cpu_capacity(),
        # where the ROS graph sections' nodes ran (run_graph's default, cpus=auto; susp_ros.ros.runtime.cpus)
        "graph_cpus": graph_cpus("auto"),
    }


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.3e}"
    return "-" if value is None else str(value)


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` (parent created), via a temporary file so readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    tmp.replace(path)


def check_figures(summary: dict, details: dict, skipped: list) -> tuple[dict, dict]:
    """(headline figures that were measured, {figure: why not} for those of sections that ran).

    A figure is measured when its section set it to a finite number; ``None`` or NaN is not.
    Figures of sections that did not run are already in ``skipped``.
    """
    figures, unmeasured = {}, {}
    for key, sec in FIGURES.items():
        if key in skipped:
            continue
        value = summary.get(key)
        error = details.get(sec, {}).get("error")
        if error:  # whatever it set before failing is not trusted
            unmeasured[key] = f"section {sec} failed: {error}"
        elif isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
            unmeasured[key] = f"section {sec} gave {value!r}"
        else:
            figures[key] = value
    return figures, unmeasured


def run_section(mod, quick: bool) -> tuple[dict, Output]:
    """Run one section: (its detail dict, with ``section_wall_s`` and ``error`` when it failed; its Output)."""
    out = Output(mod.NAME)
    t0 = time.perf_counter()
    try:
        details = mod.run(quick, out)
        unknown = set(out.figures) - set(mod.FIGURES)
        if unknown:
            raise RuntimeError(f"section set headline keys missing from its FIGURES: {sorted(unknown)}")
    except Exception as exc:  # noqa: BLE001 - one broken section must not hide the others
        details = {"error": f"{type(exc).__name__}: {exc}"}
        out.row("ERROR", f"{type(exc).__name__}: {exc}")
    details["section_wall_s"] = time.perf_counter() - t0
    return details, out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="CI size: fewer repeats, shorter runs (about 75 s)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    parser.add_argument("--only", default="", help="comma-separated sections to run (default all)")
    parser.add_argument("--keep-bags", type=Path, metavar="DIR",
                        help="keep the bags of the graph sections in DIR (each section's JSON names its bag)")
    args = parser.parse_args(argv)
    rosgraph.KEEP_BAGS_IN = args.keep_bags
    only = {s for s in args.only.split(",") if s}
    known = [m.NAME for m in SECTIONS]
    unknown = only - set(known)
    if unknown:
        parser.error(f"unknown section(s) {', '.join(sorted(unknown))}; known: {', '.join(known)}")
    started = time.perf_counter()
    data = {
        "machine": machine_info(),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "quick": args.quick,
    }
    summary: dict = {}
    details: dict = {}
    skipped: list = []
    rows: list = []
    for mod in SECTIONS:
        if only and mod.NAME not in only:
            skipped += list(mod.FIGURES)
            continue
        details[mod.NAME], out = run_section(mod, args.quick)
        if "error" not in details[mod.NAME]:
            summary.update(out.figures)
        skipped += out.skipped
        rows += out.rows
    figures, unmeasured = check_figures(summary, details, skipped)
    data.update(figures)
    data["skipped"] = skipped
    data["unmeasured"] = unmeasured
    data.update(details)
    data["machine"]["cpu_capacity_at_end"] = cpu_capacity()
    data["total_wall_s"] = time.perf_counter() - started
    width = max((len(r[1]) for r in rows), default=10)
    print(f"{'section':<15} {'measure':<{width}}  value")
    for sec, name, value, unit in rows:
        print(f"{sec:<15} {name:<{width}}  {_fmt(value)} {unit}")
    m = data["machine"]
    print(f"cpu capacity (cores' worth the host gave): {m['cpu_capacity_at_start']:.2f} at start, "
          f"{m['cpu_capacity_at_end']:.2f} at the end, of {m['cores']}")
    print(f"total {data['total_wall_s']:.1f} s -> {args.out}")
    write_json(args.out, data)
    if unmeasured:
        print("not measured: " + "; ".join(f"{k} ({v})" for k, v in unmeasured.items()))
    errors = [n for n, d in details.items() if "error" in d]
    return 1 if errors or unmeasured else 0


if __name__ == "__main__":
    sys.exit(main())
