"""Shared command-line plumbing: one-line user errors, progress, atomic output files."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from .errors import SuspRosError


class UserError(SuspRosError):
    """Bad input from the user: printed as one line, exit status 2, no traceback."""


def fail(message: str, status: int = 2) -> None:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(status)


@contextmanager
def user_errors():
    """Turn the known user-error types into one line on stderr and a non-zero exit."""
    from .control.lqr import WeightError
    from .core.params import ConfigError

    try:
        yield
    except (UserError, ConfigError, WeightError, FileExistsError) as exc:
        fail(str(exc))
    except ValueError as exc:  # core input checks (and BagError) are ValueErrors with a one-line message
        fail(str(exc).splitlines()[0] if str(exc) else "invalid value")
    except KeyboardInterrupt:
        fail("interrupted", 130)


def progress_printer(label: str) -> Callable[[float], None] | None:
    """A progress callback for a terminal; None when stderr is not one (CI, pipes)."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        end = "\n" if fraction >= 1.0 else ""
        sys.stderr.write(f"\r{label}: {100 * fraction:5.1f} %{end}")
        sys.stderr.flush()

    return show


def check_writable(path: str | Path) -> Path:
    """The output path, after checking its directory exists and is writable."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"{path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UserError(f"{path}: directory {parent} is not writable")
    if path.is_dir():
        raise UserError(f"{path}: is a directory")
    return path


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, so a failure leaves the old file whole."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
