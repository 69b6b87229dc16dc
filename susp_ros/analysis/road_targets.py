"""The road targets of a control law against passive on the same road case, and their margins.

A road case is one run spec without its controller (road, speed, mass, valve, tire). A law meets
the road targets on a case when, against passive on that case,

    Wk-weighted RMS body acceleration   <= 0.85 x passive's
    dynamic tire load RMS (worse side)  <= 0.95 x passive's
    peak strut travel                   <= passive's
    wheel lift-offs (count)             <= passive's

Each target's margin is in percent, below or at 0 when met: 100 (value / passive - limit) for the
first three, and 100 (lift-offs - passive's) / max(passive's, 1) for the count (so one extra
lift-off on a road where passive has none is +100 %).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: (row column, limit as a multiple of passive's value) of the ratio targets.
RATIO_TARGETS: tuple[tuple[str, float], ...] = (
    ("wk_rms_body_acceleration", 0.85),
    ("dynamic_tire_load_rms_ratio.max", 0.95),
    ("peak_strut_travel_ratio", 1.0),
)
LIFT_OFFS = "wheel_lift_off_count"
TARGET_COLUMNS = (*(c for c, _ in RATIO_TARGETS), LIFT_OFFS)


def case_key(row: Mapping[str, Any], inputs: list[str] | tuple[str, ...]) -> tuple:
    """The road case of a row: its input values other than the controller, in ``inputs`` order."""
    return tuple((k, row.get(k)) for k in inputs if k != "controller")


def change_pct(value: float, passive: float) -> float:
    """100 (value / passive - 1) [%]."""
    return 100.0 * (value / passive - 1.0)


#: The weaker question "no worse than passive": every ratio limit 1.
NO_WORSE: tuple[tuple[str, float], ...] = tuple((col, 1.0) for col, _ in RATIO_TARGETS)


def road_margins(
    row: Mapping[str, Any], passive: Mapping[str, Any], targets: tuple[tuple[str, float], ...] = RATIO_TARGETS
) -> dict[str, float]:
    """The margin [%] of each road target of ``row`` against ``passive`` (same case); <= 0: met.
    ``targets``: the ratio limits (default :data:`RATIO_TARGETS`; :data:`NO_WORSE`)."""
    out = {col: 100.0 * (float(row[col]) / float(passive[col]) - limit) for col, limit in targets}
    out[LIFT_OFFS] = 100.0 * (float(row[LIFT_OFFS]) - float(passive[LIFT_OFFS])) / max(float(passive[LIFT_OFFS]), 1.0)
    return out
