"""Command-line plumbing for the programs: one-line user errors, argument parsing, progress, run size.

Every CLI refuses an impossible request before doing any work: one line on stderr
(``error: ...`` naming the option, key or file and the rule), exit status 2, nothing
written. The pieces here are for programs only (``python -m susp_ros.sim``, ``compare``,
``run``, ``job``, ``report``, ``sweep``, ``calibrate``, ``tune``); file checks and atomic writes,
which libraries and nodes use too, are in :mod:`susp_ros.files`.

* :class:`ArgumentParser`: argparse with one-line errors (no usage block);
* :func:`user_errors`: the project's errors as one line and exit status 2;
* :func:`check_periods`: a run length of at least one control period;
* :func:`check_run_size`: a run length that is finite, > 0
  (:func:`susp_ros.model.rules.check_duration`), of at least one control period and whose arrays
  fit in the memory available now.

Only the project's own errors (:class:`susp_ros.errors.SuspRosError`) become one line;
anything else is a defect and keeps its traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from susp_ros.errors import InputError, SuspRosError, UserError
from susp_ros.model.layout import N_COLUMNS
from susp_ros.model.rules import check_duration

__all__ = [
    "ArgumentParser",
    "SuspRosError",
    "UserError",
    "check_periods",
    "check_run_size",
    "fail",
    "progress_printer",
    "user_errors",
    "warn",
]


def one_line(message: str) -> str:
    """``message`` on one line: line breaks (of a path, a multi-line text) shown as ``\\n``."""
    return "\\n".join(str(message).splitlines()) or "invalid input"


def fail(message: str, status: int = 2) -> None:
    print(f"error: {one_line(message)}", file=sys.stderr)
    raise SystemExit(status)


def warn(message: str) -> None:
    """One ``warning:`` line on stderr; the run goes on."""
    print(f"warning: {one_line(message)}", file=sys.stderr, flush=True)


@contextmanager
def user_errors():
    """Turn the project's user errors (:class:`SuspRosError`) into one line on stderr and exit 2.

    Nothing else is caught: a plain ``ValueError`` or ``OSError`` is a defect and keeps its
    traceback. Ctrl-C ends with ``error: interrupted`` and exit status 130.
    """
    try:
        yield
    except SuspRosError as exc:
        fail(str(exc) or type(exc).__name__)
    except KeyboardInterrupt:
        fail("interrupted", 130)


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a bad command line is one ``error:`` line (exit 2) instead of usage + error."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        fail(f"{message} (see {self.prog} --help)")


def progress_printer(label: str) -> Callable[[float], None] | None:
    """A progress callback for a terminal; None when stderr is not one (CI, pipes)."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        end = "\n" if fraction >= 1.0 else ""
        sys.stderr.write(f"\r{label}: {100 * fraction:5.1f} %{end}")
        sys.stderr.flush()

    return show


# -- run length ---------------------------------------------------------------------------------

#: Columns a run records, one float64 each per control period (the row of :mod:`.core.layout`).
RUN_COLUMNS = N_COLUMNS
#: Float64 columns of scratch a run holds at its peak besides the recorded ones (time grid,
#: road heights and their temporaries): measured with tracemalloc, 284 B per row in all.
SCRATCH_COLUMNS = 6
#: Extra bytes per row of ``python -m susp_ros.sim --csv``: the CSV text is built in memory
#: before it is written (measured 880-1060 B per row with 17 significant digits).
CSV_BYTES_PER_ROW = 1200


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().strip()
        return int(text) if text.isdigit() else None
    except (OSError, ValueError):
        return None


def available_memory_bytes() -> int | None:
    """Memory this process can still get [B]: MemAvailable (or free pages), capped by a cgroup limit.

    None when the system says nothing (then :func:`check_run_size` does not refuse).
    """
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (AttributeError, OSError, ValueError):
            avail = None
    # a container's limit: cgroup v2, then v1 (an unlimited v1 limit is a huge number, harmless)
    for limit_file, usage_file in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        limit, usage = _read_int(limit_file), _read_int(usage_file)
        if limit is not None and usage is not None:
            room = max(limit - usage, 0)
            avail = room if avail is None else min(avail, room)
            break
    return avail


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units, 3 significant digits: ``7.11 PiB``."""
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if abs(n) < 1024.0 or unit == "EiB":
            return f"{n:.3g} {unit}"
        n /= 1024.0
    raise AssertionError("unreachable")


def check_periods(duration_s: float, control_rate_hz: float, what: str = "--duration") -> float:
    """``duration_s``, after checking it holds at least one control period (InputError naming ``what``)."""
    rate = float(control_rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise InputError(f"control rate must be a finite number > 0 (got {control_rate_hz!r})")
    if duration_s * rate < 1.0 - 1e-9:
        raise InputError(f"{what} {duration_s:g} s: shorter than one control period ({1.0 / rate:g} s at "
                         f"sim.control_rate {rate:g} Hz)")
    return duration_s


def check_run_size(
    duration_s,
    control_rate_hz: float,
    what: str = "--duration",
    *,
    runs: int = 1,
    columns: int = RUN_COLUMNS + SCRATCH_COLUMNS,
    extra_bytes_per_row: float = 0.0,
    available_bytes: int | None = None,
) -> float:
    """Refuse a run whose arrays cannot fit in memory; returns the estimated bytes.

    A run holds one row per control period, ``duration_s × control_rate_hz + 1`` rows of
    ``columns`` float64 values (the recorded columns plus scratch, see :data:`RUN_COLUMNS`,
    :data:`SCRATCH_COLUMNS`), plus ``extra_bytes_per_row`` (e.g. :data:`CSV_BYTES_PER_ROW`),
    times ``runs`` when several runs are kept at once (``python -m susp_ros.compare``). RK4
    substeps are not recorded, so they do not change the size. The estimate is compared
    with :func:`available_memory_bytes` (or ``available_bytes``).

    Raises
    ------
    InputError
        One line naming ``what`` (the option or config key the duration came from), the
        memory needed and available, and the longest duration that fits; also for a
        duration that is not a finite number > 0 (:func:`~susp_ros.model.rules.check_duration`).
    """
    duration = check_periods(check_duration(duration_s, what), control_rate_hz, what)
    rate = float(control_rate_hz)
    per_row = 8.0 * columns + float(extra_bytes_per_row)
    rows = duration * rate + 1.0  # a float: 1e300 s must not overflow an int
    need = rows * per_row * max(int(runs), 1)
    avail = available_memory_bytes() if available_bytes is None else available_bytes
    if avail is not None and need > avail:
        longest = max(avail / (per_row * max(int(runs), 1)) - 1.0, 0.0) / rate
        several = f" for {int(runs)} runs kept at once" if runs > 1 else ""
        raise InputError(
            f"{what} {duration:g} s: {rows:.3g} rows at {rate:g} Hz need about {format_bytes(need)} of memory"
            f"{several}, only {format_bytes(avail)} available (at most about {longest:.3g} s fits)"
        )
    return need
