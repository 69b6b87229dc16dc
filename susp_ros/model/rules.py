"""The rules a value given by a user must obey, each written once.

:class:`Rule` is the one rule type of every parameter: the model's (``vehicle.body_mass`` > 0,
:mod:`susp_ros.model.params`) and the nodes' (``mode`` one of lockstep, realtime,
:mod:`susp_ros.ros.runtime.parameters`). A rule checks a value (:meth:`Rule.reason`,
:meth:`Rule.check`: one line naming the key and the rule), and describes itself for a ROS
``ParameterDescriptor`` (:attr:`Rule.constraint`, :attr:`Rule.float_range`,
:attr:`Rule.int_range`) and for a Markdown table (:attr:`Rule.markdown`).

:func:`check_duration` is the rule of a run length given on a command line, to an engine
or to a graph: a finite number of seconds > 0 (or 0 where 0 stands for a default).
:func:`plain` shows a value in a message without numpy's reprs (``0.0``, not ``np.float64(0.0)``).
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from susp_ros.errors import InputError

__all__ = ["ConfigError", "Rule", "check_duration", "markdown_cell", "plain", "short_repr"]


class ConfigError(InputError):
    """A configuration value breaks a rule; the message names the key."""


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and arrays (also inside lists, tuples, dicts) as Python numbers and
    lists, so that ``repr`` and f-strings show ``[0.0, 1.5]`` instead of ``[np.float64(0.0), ...]``."""
    if isinstance(value, (np.ndarray, array.array)):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return type(value)(plain(v) for v in value) if isinstance(value, list) else tuple(plain(v) for v in value)
    if isinstance(value, dict):
        return {plain(k): plain(v) for k, v in value.items()}
    return value


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr`` of ``value`` (numpy shown plainly), cut to ``limit`` characters."""
    text = repr(plain(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def markdown_cell(text: str) -> str:
    """``text`` for one cell of a Markdown table: ``|`` escaped, on one line."""
    return " ".join(str(text).split()).replace("|", "\\|")


def is_number(value: Any) -> bool:
    """A finite int or float (not a bool, not an int too large for a float)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class Rule:
    """One rule: what kind of value, its bounds or choices, and an optional extra check.

    Build rules with the constructors (:meth:`positive`, :meth:`nonnegative`, :meth:`between`,
    :meth:`integer`, :meth:`one_of`, :meth:`list_of`); ``extra(value) -> reason | None`` adds
    a rule that needs more than bounds (a CPU this process may use).
    """

    kind: str  # "number", "integer", "choice" or "list"
    low: float | None = None
    high: float | None = None
    low_open: bool = False  # "> low" instead of ">= low"
    choices: tuple[str, ...] = ()
    length: int = 0  # of a "list"
    item: Rule | None = None  # the rule of each element of a "list"
    extra: Callable[[Any], str | None] | None = None

    # -- constructors -------------------------------------------------------------------------

    @classmethod
    def positive(cls) -> Rule:
        """A finite number > 0."""
        return cls("number", low=0.0, low_open=True)

    @classmethod
    def nonnegative(cls) -> Rule:
        """A finite number >= 0."""
        return cls("number", low=0.0)

    @classmethod
    def between(cls, low: float, high: float) -> Rule:
        """A finite number in [low, high]."""
        return cls("number", low=low, high=high)

    @classmethod
    def integer(cls, low: int = 1, high: int | None = None, extra: Callable[[Any], str | None] | None = None) -> Rule:
        """An integer >= low (and <= high when given)."""
        return cls("integer", low=low, high=high, extra=extra)

    @classmethod
    def one_of(cls, choices: Iterable[str]) -> Rule:
        """One of the strings ``choices``."""
        return cls("choice", choices=tuple(choices))

    @classmethod
    def list_of(cls, length: int, item: Rule) -> Rule:
        """A list of ``length`` values, each obeying ``item``."""
        return cls("list", length=length, item=item)

    # -- checking -----------------------------------------------------------------------------

    def accepts(self, value: Any) -> bool:
        """True when ``value`` obeys the rule (the extra check aside)."""
        if self.kind == "choice":
            return isinstance(value, str) and value in self.choices
        if self.kind == "list":
            items = list(value) if isinstance(value, (list, tuple)) or type(value).__name__ == "array" else None
            return items is not None and len(items) == self.length and all(self.item.accepts(v) for v in items)
        if self.kind == "integer":
            if not _is_int(value):
                return False
        elif not is_number(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or value <= self.high

    def reason(self, value: Any) -> str | None:
        """Why ``value`` is refused (``"must be ... (got ...)"``), or None when it obeys the rule."""
        if not self.accepts(value):
            return f"{self.text} (got {short_repr(value)})"
        return self.extra(value) if self.extra is not None else None

    def check(self, key: str, value: Any) -> None:
        """Raise :class:`ConfigError` ``"key: must be ... (got ...)"`` unless ``value`` obeys the rule."""
        reason = self.reason(value)
        if reason:
            raise ConfigError(f"{key}: {reason}")

    # -- describing ---------------------------------------------------------------------------

    @property
    def bounds_text(self) -> str:
        """The bounds alone: ``> 0``, ``>= 0``, ``in [1.0, 1.67]``, ``one of a, b``."""
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "list":
            return f"{self.length} numbers, each {self.item.bounds_text}"
        if self.low is not None and self.high is not None:
            return f"in [{self.low}, {self.high}]"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        return f"<= {self.high}" if self.high is not None else "any"

    @property
    def text(self) -> str:
        """The rule as an error message says it: ``must be a number > 0``."""
        if self.kind == "choice":
            return "must be " + self.bounds_text
        if self.kind == "list":
            return f"must be a list of {self.length} numbers, each {self.item.text.removeprefix('must be ')}"
        noun = "an integer" if self.kind == "integer" else "a number"
        return f"must be {noun} {self.bounds_text}"

    @property
    def constraint(self) -> str:
        """The rule as a ROS descriptor's ``additional_constraints`` says it: ``value > 0``."""
        if self.kind == "choice":
            return "one of: " + ", ".join(self.choices)
        if self.kind == "list":
            return f"{self.length} numbers, each {self.item.bounds_text}"
        if self.low is not None and self.high is not None:
            return f"{self.low} <= value <= {self.high}"
        what = "integer" if self.kind == "integer" else "value"
        return f"{what} {self.bounds_text}"

    @property
    def float_range(self) -> tuple[float, float] | None:
        """[low, high] of a number with both bounds inclusive (what a ROS FloatingPointRange can say)."""
        if self.kind == "number" and self.low is not None and self.high is not None and not self.low_open:
            return float(self.low), float(self.high)
        return None

    @property
    def int_range(self) -> tuple[int, int] | None:
        """[low, high] of an integer with both bounds (what a ROS IntegerRange can say)."""
        if self.kind == "integer" and self.low is not None and self.high is not None:
            return int(self.low), int(self.high)
        return None

    @property
    def markdown(self) -> str:
        """The rule in a Markdown table cell: ``> 0``, ``range [1, 1.67]``, ``one of `a`, `b```."""
        if self.kind == "choice":
            return "one of " + ", ".join(f"`{c}`" for c in self.choices)
        if self.kind == "list":
            return f"{self.length} numbers, each {self.item.markdown}"
        if self.low is not None and self.high is not None:
            return f"range [{self.low:g}, {self.high:g}]"
        return self.bounds_text


def check_duration(value: Any, what: str = "duration_s", *, zero_means: str | None = None) -> float:
    """A run length as a float [s], after checking it is a finite number of seconds > 0.

    ``zero_means``: what 0 stands for where 0 is allowed (``"road.duration"``: the params file's).
    A string that reads as a number is taken (a launch argument, a ``-p`` value).

    Raises
    ------
    InputError
        ``"<what>: must be a finite number of seconds > 0 (got ...)"``.
    """
    rule = "> 0" if zero_means is None else f">= 0 (0 = {zero_means})"
    try:
        seconds = float(value)
    except (TypeError, ValueError, OverflowError):
        seconds = math.nan
    if not (math.isfinite(seconds) and (seconds > 0.0 or (zero_means is not None and seconds == 0.0))):
        raise InputError(f"{what}: must be a finite number of seconds {rule} (got {short_repr(value)})")
    return seconds
