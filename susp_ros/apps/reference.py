"""The reference results in ``report/``: compared, and replaced only when they change.

    python -m susp_ros.reference RUN_REPORT [--reference report] [--check] [--force]

``RUN_REPORT`` is the report folder of one main job (``bags/latest/report``, holding the offline
``report.md``, ``metrics.json``, plots and ``ros/`` from the bags). The committed ``report/``
holds the same files. A run differs from the reference when

* a number of a ``metrics.json`` differs by more than ``RTOL`` of its size (the last digits of a
  float differ between CPUs and library builds: round-off, not a result), or a key is missing
  or added;
* the text of a ``report.md`` differs with its numbers taken out, or one of its printed numbers
  differs by more than one unit of its last printed digit (a value on the edge of a rounding
  step prints either way after round-off);
* a file of the run has no counterpart in the reference.

Only then are the run's files copied over the reference (the plots with them: they are drawn from
the same numbers); otherwise nothing is written. ``--check`` reports and writes nothing (exit 1 when
they differ); ``--force`` copies whatever the comparison says (after a change of the plots' layout).
Files of ``report/`` that the job does not produce (calibration, tuning, sweep studies) are left alone.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import sys
from pathlib import Path

from susp_ros.apps.cli import ArgumentParser, UserError, user_errors

RTOL = 1e-9  # relative: the metrics are O(1e-3..1e1); CPUs disagree from about the 12th digit
ATOL = 1e-15  # absolute, for figures that are zero in one run and round-off in another
# A printed number: optional sign, digits with an optional fraction, optional exponent.
NUMBER = re.compile(r"[-+−]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
# What the job writes and the comparison covers, relative to a report folder.
REFERENCE_GLOBS = ("metrics.json", "report.md", "*.png", "ros/metrics.json", "ros/report.md", "ros/*.png")


def _is_number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _close(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= max(ATOL, RTOL * max(abs(a), abs(b)))


def json_differences(new: object, ref: object, where: str = "") -> list[str]:
    """Where two parsed ``metrics.json`` documents differ beyond round-off (empty when they agree).

    Parameters
    ----------
    new, ref : object
        The parsed documents (nested dicts and lists of numbers, strings, booleans, None).
    where : str
        The key path of ``new`` inside the whole document, for the messages.

    Returns
    -------
    list of str
        One line per difference: the key path and both values.
    """
    if isinstance(new, dict) and isinstance(ref, dict):
        out = [f"{where}/{k}: only in the run" for k in new.keys() - ref.keys()]
        out += [f"{where}/{k}: only in the reference" for k in ref.keys() - new.keys()]
        for k in new.keys() & ref.keys():
            out += json_differences(new[k], ref[k], f"{where}/{k}")
        return sorted(out)
    if isinstance(new, list) and isinstance(ref, list):
        if len(new) != len(ref):
            return [f"{where}: {len(new)} items, reference {len(ref)}"]
        pairs = enumerate(zip(new, ref, strict=True))
        return [d for i, (a, b) in pairs for d in json_differences(a, b, f"{where}[{i}]")]
    if _is_number(new) and _is_number(ref):
        return [] if _close(float(new), float(ref)) else [f"{where}: {new!r}, reference {ref!r}"]
    same = new == ref and (isinstance(new, bool) == isinstance(ref, bool))  # True is not 1 here
    return [] if same else [f"{where}: {new!r}, reference {ref!r}"]


def _last_digit_unit(token: str) -> float:
    """One unit of the last printed digit of ``token`` (``"1.23"`` -> 0.01, ``"4.5e-3"`` -> 1e-4)."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def _value(token: str) -> float:
    return float(token.replace("−", "-"))


def markdown_differences(new: str, ref: str) -> list[str]:
    """Where two ``report.md`` texts differ beyond round-off (empty when they agree).

    The texts must be equal with every number taken out, and each pair of numbers at the same
    place may differ by at most one unit of the last digit either of them prints.

    Parameters
    ----------
    new, ref : str
        The Markdown texts of the run and of the reference.

    Returns
    -------
    list of str
        One line per difference: the line number and both lines.
    """
    new_lines, ref_lines = new.splitlines(), ref.splitlines()
    if len(new_lines) != len(ref_lines):
        return [f"{len(new_lines)} lines, reference {len(ref_lines)}"]
    out = []
    for i, (a, b) in enumerate(zip(new_lines, ref_lines, strict=True), start=1):
        if a == b:
            continue
        ta, tb = NUMBER.findall(a), NUMBER.findall(b)
        same = NUMBER.sub("#", a) == NUMBER.sub("#", b) and len(ta) == len(tb)
        if same:
            for x, y in zip(ta, tb, strict=True):
                unit = max(_last_digit_unit(x), _last_digit_unit(y))
                if abs(_value(x) - _value(y)) > unit * (1 + 1e-9):
                    same = False
                    break
        if not same:
            out.append(f"line {i}: {a!r}, reference {b!r}")
    return out


def reference_files(report: Path) -> list[Path]:
    """The files of a report folder that the reference covers, relative to it, sorted."""
    return sorted({p.relative_to(report) for pattern in REFERENCE_GLOBS for p in report.glob(pattern) if p.is_file()})


def differences(run: Path, reference: Path) -> list[str]:
    """Where the report of a run differs from the reference beyond round-off (empty when it does not).

    Parameters
    ----------
    run : Path
        The report folder of one run of the main job.
    reference : Path
        The reference folder (``report/`` of the repository).

    Returns
    -------
    list of str
        One line per difference, each starting with the file it is in.
    """
    files = reference_files(run)
    if not any(f.name == "metrics.json" for f in files):
        raise UserError(f"{run}: no metrics.json (not the report folder of a main job run)")
    out = []
    for rel in files:
        new, ref = run / rel, reference / rel
        if not ref.is_file():
            out.append(f"{rel}: not in the reference")
        elif rel.suffix == ".json":
            out += [f"{rel}: {d}" for d in json_differences(json.loads(new.read_text()), json.loads(ref.read_text()))]
        elif rel.suffix == ".md":
            out += [f"{rel}: {d}" for d in markdown_differences(new.read_text(), ref.read_text())]
    return out


def update(run: Path, reference: Path, *, force: bool = False) -> list[str]:
    """Copy the run's report over the reference when they differ beyond round-off (or ``force``).

    Returns
    -------
    list of str
        The differences found; nothing was written when it is empty and ``force`` is false.
    """
    found = differences(run, reference)
    if found or force:
        for rel in reference_files(run):
            (reference / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(run / rel, reference / rel)
    return found


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m susp_ros.reference", description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="report folder of a main job run (e.g. bags/latest/report)")
    ap.add_argument("--reference", type=Path, default=Path("report"), help="reference folder (default: report)")
    ap.add_argument("--check", action="store_true", help="only compare: exit 1 when they differ, write nothing")
    ap.add_argument("--force", action="store_true", help="copy the run's files even when they agree")
    args = ap.parse_args(argv)
    with user_errors():
        if not args.run.is_dir():
            raise UserError(f"{args.run}: no such folder")
        if args.check:
            found = differences(args.run, args.reference)
        else:
            found = update(args.run, args.reference, force=args.force)
        for line in found[:20]:
            print(f"[reference] {line}", file=sys.stderr)
        if len(found) > 20:
            print(f"[reference] ... {len(found) - 20} more", file=sys.stderr)
        if args.check:
            verdict = "differs from" if found else "equals (within round-off)"
            print(f"[reference] {args.run} {verdict} {args.reference}", file=sys.stderr)
            return 1 if found else 0
        if found or args.force:
            print(f"[reference] {args.reference} updated from {args.run}", file=sys.stderr)
        else:
            print(f"[reference] {args.reference} unchanged: {args.run} equals it within round-off", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
