"""One named run: scenario string + controller name + params -> time series and metrics.

Shared by the offline CLI, the comparison report, the calibration and tuning
scripts, and the ROS plant node, so every entry point builds roads and scores
runs the same way.
"""

from __future__ import annotations

from collections.abc import Callable

from .metrics import compute_metrics
from .params import Params
from .plant import Plant
from .road import parse_scenario
from .simulate import RunResult, simulate

PAPER_SCENARIOS = ("same_time", "different_time")


def make_road(params: Params, scenario: str):
    """Road of ``scenario`` (same_time, different_time, iso8608:<class>:<seed>[:tracks], step:<h>)."""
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
    """Simulate ``controller`` (a name or a controller object) on ``scenario``; (result, metrics)."""
    from ..control import make_controller  # control builds on core, not the other way round

    plant = plant or Plant(params)
    if isinstance(controller, str):
        controller = make_controller(controller, params, plant)
    road = make_road(params, scenario)
    result = simulate(
        plant, controller, road, duration_s or params.road.duration, scenario=scenario, progress=progress
    )
    return result, run_metrics(result, params)
