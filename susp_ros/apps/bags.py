"""Bag tools, as ``ros2 bag`` users know them, without a system ROS: ``python -m susp_ros.bags``
(or ``python -m susp_ros.bag``, :mod:`susp_ros.bag.__main__`).

``python -m susp_ros.bags info BAG`` prints what ``ros2 bag info`` prints (files, size, storage,
duration, start and end, messages, per topic its type, count, serialization format and offered
QoS), then the bag's label: run, status, scenario, controller, mode, the sim time the state covers.

``python -m susp_ros.bags export BAG (--csv FILE | --parquet FILE) [--topics TOPIC ...]`` writes
one row per recorded plant state with the columns of ``python -m susp_ros.sim --csv`` plus the
commanded areas (``cmd_area_l``, ``cmd_area_r``; :func:`susp_ros.bag.series.read_frame` gives
the same as a pandas DataFrame); with ``--topics``, those topics instead as one long table (a row
per numeric field of each message: topic, log_time_ns, sequence, field, value).

A bag whose label names foreign publishers on the command topic is refused in one line unless
``--allow-foreign``. Every bag is verified as it is read (the MCAP CRCs): a damaged one is refused in one line.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from susp_ros.apps.cli import ArgumentParser, user_errors
from susp_ros.bag.info import info_text
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import export_columns, topic_frame
from susp_ros.errors import UserError
from susp_ros.files import check_writable

PROG = "python -m susp_ros.bags"


def build_parser(prog: str = PROG) -> ArgumentParser:
    ap = ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True, metavar="{info,export}")
    info = sub.add_parser("info", help="what the bag holds, as ros2 bag info prints it, and its label")
    info.add_argument("bag", type=Path)
    export = sub.add_parser("export", help="the recorded run (or --topics) as CSV or Parquet")
    export.add_argument("bag", type=Path)
    out = export.add_mutually_exclusive_group(required=True)
    out.add_argument("--csv", help="write a CSV file here")
    out.add_argument("--parquet", help="write a Parquet file here")
    export.add_argument("--topics", nargs="+", help="export these topics as one long table instead of the run's rows")
    export.add_argument("--allow-foreign", action="store_true",
                        help="export a bag whose label names foreign publishers on the command topic (the "
                             "commanded areas of a state two publishers answered are then NaN)")
    for p in (info, export):
        p.error = ap.error  # one line for a bad sub-command line too
    return ap


def _write(path: Path, write) -> None:
    """``write(tmp)`` to a temporary file beside ``path``, then put it in place (a failure leaves no file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        mode = path.stat().st_mode & 0o777 if path.exists() else 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def export(bag: Path, *, csv: str | None = None, parquet: str | None = None, topics: list[str] | None = None,
           allow_foreign: bool = False) -> str:
    """Write the export of ``bag``; returns what was written, in one line."""
    target = check_writable(csv or parquet, "--csv" if csv else "--parquet")
    if topics:
        frame = topic_frame(read_bag(bag), topics)
        rows, what = len(frame), f"{len(topics)} topics as a long table"
        if csv:
            _write(target, lambda tmp: frame.to_csv(tmp, index=False, float_format="%.17g"))
        else:
            _write(target, lambda tmp: frame.to_parquet(tmp, index=False))
    else:
        cols = export_columns(bag, allow_foreign=allow_foreign)
        rows, what = len(cols["t"]), "one row per recorded state"
        if csv:
            table = np.column_stack(list(cols.values()))
            _write(target, lambda tmp: np.savetxt(tmp, table, delimiter=",", header=",".join(cols), comments="",
                                                  fmt="%.17g"))
        else:
            import pandas as pd

            frame = pd.DataFrame(cols)
            _write(target, lambda tmp: frame.to_parquet(tmp, index=False))
    return f"wrote {target} ({rows} rows, {what})"


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """The program; ``prog`` is the name its usage and errors give (``python -m susp_ros.bag`` runs it too)."""
    args = build_parser(prog).parse_args(argv)
    with user_errors():
        if args.command == "info":
            print(info_text(read_bag(args.bag)))
            return 0
        if args.topics is not None and not args.topics:
            raise UserError("--topics: name at least one topic")
        line = export(args.bag, csv=args.csv, parquet=args.parquet, topics=args.topics,
                      allow_foreign=args.allow_foreign)
        print(f"[bags] {line}", file=sys.stderr)
    return 0
