"""Rewrite chosen values of a params file in place, keeping its layout and comments.

Used by the calibration and tuning scripts, which write what they chose back to
``config/params.yaml`` so that a run afterwards uses it with no extra flag.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from susp_ros.files import write_atomic
from susp_ros.model.params import load_params, with_overrides


def _round(value: Any) -> Any:
    """Values as the file will hold them: floats to 6 significant digits."""
    if isinstance(value, (list, tuple)):
        return [_round(v) for v in value]
    if isinstance(value, float):
        return float(f"{value:.6g}")
    return value


def _format(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(float(f"{value:.6g}"))
    return str(value)


def update_params_file(path: str | Path, values: Mapping[str, Any], comments: Mapping[str, str] | None = None) -> None:
    """Set ``{"group.key": value}`` in the params file at ``path``.

    The values are validated first (as :func:`load_params` would), the new text is
    checked to load back to the same values, and the file is replaced atomically.
    An optional comment per key replaces the text after ``#`` on that line.
    """
    path = Path(path)
    values = {k: _round(v) for k, v in values.items()}
    params = with_overrides(load_params(path), values)  # validate before touching the file
    lines = path.read_text().splitlines(keepends=True)
    for dotted, value in values.items():
        group, _, key = dotted.partition(".")
        in_group = False
        group_indent = None
        for i, line in enumerate(lines):
            m = re.match(r"^(\s*)([A-Za-z_]\w*):\s*(#.*)?$", line)
            if m and m.group(2) == group:
                in_group, group_indent = True, len(m.group(1))
                continue
            if in_group and line.strip() and not line.lstrip().startswith("#"):
                indent = len(line) - len(line.lstrip())
                if indent <= group_indent:
                    in_group = False
                    continue
                km = re.match(r"^(\s*)" + re.escape(key) + r":(\s*)([^#\n]*?)(\s*)(#.*)?$", line.rstrip("\n"))
                if km:
                    comment = km.group(5) or ""
                    if comments and dotted in comments:
                        comment = "# " + comments[dotted]
                    text = _format(value)
                    pad = " " * max(1, len(km.group(3)) + len(km.group(4)) - len(text)) if comment else ""
                    lines[i] = f"{km.group(1)}{key}:{km.group(2)}{text}{pad}{comment}\n"
                    break
        else:
            raise KeyError(f"{path}: no line for {dotted}")
    new_text = "".join(lines)
    write_atomic(path, new_text)
    reloaded = load_params(path)
    if _values(reloaded, values) != _values(params, values):
        raise RuntimeError(f"{path}: rewritten file does not load back to the chosen values")


def _values(params, keys) -> list:
    out = []
    for dotted in keys:
        group, _, key = dotted.partition(".")
        out.append(getattr(getattr(params, group), key))
    return out
