"""Output files: checks before any work, and atomic writes.

What the programs and the libraries that write files (reports, the recorder, the params-file
editor) share, with no command-line plumbing (that is :mod:`susp_ros.apps.cli`, for programs only):

* :func:`check_writable` (one output file), :func:`check_output_dir` (a folder that will be
  created if needed) and :func:`check_new_dir` (a folder to create and fill, such as a bag):
  checked by creating and removing a probe file, since ``os.access`` says yes to root for
  read-only places such as ``/proc``;
* :func:`write_atomic`: a file replaced through a temporary file, so a failure leaves the old one whole;
* :func:`json_safe`: a result with its non-finite floats as strings, for strict JSON files.

Every refusal is a :class:`~susp_ros.errors.UserError` (or an
:class:`~susp_ros.errors.InputError` for a name that is no path at all): one line naming the
option, the path and the rule.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

from susp_ros.errors import InputError, UserError

__all__ = ["check_new_dir", "check_output_dir", "check_writable", "json_safe", "write_atomic"]


def _label(path: Path, what: str | None) -> str:
    return f"{what} {path}" if what else str(path)


def _check_name(path: str | os.PathLike, what: str | None) -> Path:
    text = os.fspath(path)
    if not isinstance(text, str) or not text:
        raise InputError(f"{what or 'output path'}: must be a non-empty path (got {path!r})")
    if "\0" in text:
        raise InputError(f"{what or 'output path'} {text!r}: a path cannot contain a NUL character")
    try:
        os.fsencode(text)
    except (UnicodeError, ValueError):
        raise InputError(f"{what or 'output path'} {text!r}: not a valid file name on this system") from None
    return Path(text)


def _probe_dir(directory: Path, label: str) -> None:
    """Create and remove a file in ``directory``, as :func:`write_atomic` will: InputError if that fails."""
    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".susp_ros_probe.", suffix=".tmp")
    except OSError as exc:
        raise InputError(f"{label}: cannot create a file in directory {directory} ({exc.strerror or exc})") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass


def check_writable(path: str | os.PathLike, what: str | None = None) -> Path:
    """The output file ``path``, after checking it can be written as :func:`write_atomic` writes it.

    Its directory must exist and take a new file (tried with a probe file that is removed
    at once: permission bits alone are not enough, root may "write" to ``/proc``); the path
    itself must not be a directory or another non-regular file (a device, a pipe), which an
    atomic replace would destroy. ``what`` (e.g. ``"--csv"``) prefixes the message.

    Raises
    ------
    UserError
        One line naming ``what``, the path and the rule (an :class:`InputError` for a path
        that is not a valid name at all).
    """
    path = _check_name(path, what)
    label = _label(path, what)
    parent = path.parent if str(path.parent) else Path(".")
    try:
        if path.is_dir():
            raise UserError(f"{label}: is a directory")
        if path.exists() and not path.is_file():
            raise UserError(f"{label}: exists and is not a regular file")
        if path.is_file() and (not os.access(path, os.W_OK) or not path.stat().st_mode & 0o222):
            raise UserError(f"{label}: exists and is read-only (nothing is overwritten)")
        if not parent.exists():
            raise UserError(f"{label}: directory {parent} does not exist")
        if not parent.is_dir():
            raise UserError(f"{label}: {parent} is not a directory")
    except OSError as exc:  # e.g. a name too long to stat
        raise UserError(f"{label}: cannot use this path ({exc.strerror or exc})") from None
    _probe_dir(parent, label)
    return path


def check_output_dir(path: str | os.PathLike, what: str | None = None) -> Path:
    """The output folder ``path``, after checking it is, or can be created as, a writable directory.

    An existing ``path`` must be a directory that takes a new file; otherwise the nearest
    existing parent must be a directory that takes a new file (tried with a probe file,
    removed at once), so that ``mkdir(parents=True)`` and the writes after it will succeed.
    Nothing is created here. ``what`` (e.g. ``"--out"``) prefixes the message.

    Raises
    ------
    UserError
        One line naming ``what``, the path and the rule.
    """
    path = _check_name(path, what)
    label = _label(path, what)
    try:
        probe = path
        while not probe.exists():
            if probe.is_symlink():
                raise UserError(f"{label}: {probe} is a dangling symbolic link")
            if probe.parent == probe:
                break
            probe = probe.parent if str(probe.parent) else Path(".")
        if not probe.exists():
            raise UserError(f"{label}: no existing parent directory")
        if not probe.is_dir():
            where = "exists and is not a directory" if probe == path else f"{probe} is not a directory"
            raise UserError(f"{label}: {where}")
    except OSError as exc:
        raise UserError(f"{label}: cannot use this path ({exc.strerror or exc})") from None
    _probe_dir(probe, label)
    return path


def check_new_dir(path: str | os.PathLike, what: str | None = None) -> Path:
    """A directory to create and fill (a bag): ``path`` must not exist or be an empty directory,
    and :func:`check_output_dir` must accept it. Nothing is created here.

    Raises
    ------
    UserError
        One line naming ``what``, the path and the rule.
    """
    path = check_output_dir(path, what)
    if path.exists() and any(path.iterdir()):
        raise UserError(f"{_label(path, what)}: directory exists and is not empty")
    return path


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, so a failure leaves the old file whole."""
    path = Path(path)
    try:  # an existing file keeps its mode; a new one gets the usual 0o666 less the umask
        mode = path.stat().st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        mode = 0o666 & ~mask
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def json_safe(value):
    """``value`` with every non-finite float as a string ("inf", "nan"), in dicts, lists and tuples
    at any depth, so that ``json.dumps(..., allow_nan=False)`` writes it as strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
