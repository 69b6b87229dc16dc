"""One named run: scenario string + controller name + params -> time series and metrics.

Shared by the offline CLI, the comparison report, the calibration and tuning
scripts, and the ROS plant node, so every entry point builds roads and scores
runs the same way.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import SuspRosError
from .metrics import compute_metrics
from .params import Params
from .plant import STATE_NAMES, Plant
from .road import BumpRoad, StepRoad, parse_scenario
from .simulate import RunResult, simulate

PAPER_SCENARIOS = ("same_time", "different_time")


class DivergedError(SuspRosError):
    """A run whose state left the finite numbers: parameters that give no stable model.

    A user error (one line, exit 2) because it comes from the params file in practice (a
    value orders of magnitude away from the shipped one); the message says where it began.
    """


def check_finite_run(result: RunResult) -> None:
    """Raise :class:`DivergedError` naming the first state that is not finite, and when."""
    for name in STATE_NAMES:
        values = result.columns[name]
        finite = np.isfinite(values)
        if not finite.all():
            first = int(np.argmin(finite))
            raise DivergedError(
                f"run {result.scenario}/{result.controller} diverged: state {name} is not finite from "
                f"t = {result.columns['t'][first]:.6g} s on; the parameters give no stable model "
                "(a value far from the shipped config? too few sim.substeps?)"
            )


def make_road(params: Params, scenario: str):
    """Road of ``scenario`` (same_time, different_time, iso8608:<class>:<seed>[:tracks], step:<h>).

    Raises :class:`~susp_ros.errors.InputError` (one line) for a spec that breaks the rules of
    :func:`~susp_ros.core.road.parse_scenario`; see :func:`road_warnings` for what is allowed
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
    :data:`~susp_ros.core.road.MAX_OBSTACLE_HEIGHT_M` are refused when the road is built.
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


def run_metrics(result: RunResult, params: Params) -> dict:
    """MODEL.md 9 metrics of a run."""
    return compute_metrics(
        result.columns,
        dt_s=result.period_s,
        impact_starts_s=result.impact_starts_s,
        static_tire_load_n=params.static_tire_load_n,
        tire_stiffness_n_per_m=params.vehicle.tire_stiffness,
        stroke_limit_m=params.strut.stroke_limit,
    )


def run(
    params: Params,
    scenario: str,
    controller,
    *,
    duration_s: float | None = None,
    plant: Plant | None = None,
    progress: Callable[[float], None] | None = None,
) -> tuple[RunResult, dict]:
    """Simulate ``controller`` (a name or a controller object) on ``scenario``; (result, metrics).

    Raises :class:`DivergedError` when the state stops being finite (no metrics exist then).
    """
    from ..control import make_controller  # control builds on core, not the other way round

    plant = plant or Plant(params)
    if isinstance(controller, str):
        controller = make_controller(controller, params, plant)
    road = make_road(params, scenario)
    result = simulate(
        plant, controller, road, duration_s or params.road.duration, scenario=scenario, progress=progress
    )
    check_finite_run(result)
    return result, run_metrics(result, params)
