"""Scenario strings -> roads, with the model's road parameters; and the warnings a road deserves.

Light on purpose (no metrics, no scipy): the road node imports only this and the road module.
"""

from __future__ import annotations

from susp_ros.model.params import Params
from susp_ros.model.road import BumpRoad, StepRoad, parse_scenario

PAPER_SCENARIOS = ("same_time", "different_time")


def make_road(params: Params, scenario: str):
    """Road of ``scenario`` (same_time, different_time, iso8608:<class>:<seed>[:tracks], step:<h>).

    Raises :class:`~susp_ros.errors.InputError` (one line) for a spec that breaks the rules of
    :func:`~susp_ros.model.road.parse_scenario`; see :func:`road_warnings` for what is allowed
    but worth a warning.
    """
    r = params.road
    return parse_scenario(
        scenario,
        speed_mps=r.speed,
        bump_height_m=r.bump_height,
        bump_length_m=r.bump_length,
        left_start_s=r.first_bump_time,
        right_start_s_different=r.second_bump_time,
        same_start_s=r.first_bump_time,
    )


def road_warnings(params: Params, road) -> list[str]:
    """One-line warnings about a road the model can run but that drives it beyond its design.

    Rule: a step, or a bump, whose height magnitude exceeds the strut stroke limit plus the
    static tire deflection (``strut.stroke_limit`` + static tire load / ``vehicle.tire_stiffness``,
    0.121 m with the shipped parameters) moves the wheel further than the suspension can
    follow: the strut hits its end stop or the tire leaves the road. That is allowed (the
    extreme-road tests do it on purpose) and warned about; heights above
    :data:`~susp_ros.model.road.MAX_OBSTACLE_HEIGHT_M` are refused when the road is built.
    Random (ISO 8608) roads get no warning: their long waves lift the whole vehicle, so
    their height says little about the strut travel.
    """
    height = getattr(road, "height_m", None)
    if height is None or not isinstance(road, (BumpRoad, StepRoad)):
        return []
    travel = params.strut.stroke_limit + params.static_tire_load_n / params.vehicle.tire_stiffness
    if abs(height) <= travel:
        return []
    what = "bump height (road.bump_height)" if isinstance(road, BumpRoad) else "step height"
    return [
        f"{what} {abs(height):g} m exceeds the strut stroke plus the static tire deflection "
        f"({travel:.3g} m): the struts will hit their end stops or a tire will leave the road"
    ]
