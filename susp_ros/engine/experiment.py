"""One named run: scenario string + controller name + params -> time series and metrics.

Shared by the offline CLI, the comparison report, the calibration and tuning
scripts, and the ROS plant node, so every entry point builds roads and scores
runs the same way.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from susp_ros.control import kernels, make_controller
from susp_ros.engine.period import RunResult
from susp_ros.engine.simulate import simulate
from susp_ros.engine.stepper import DivergedError
from susp_ros.model.layout import STATE_NAMES
from susp_ros.model.metrics import compute_metrics
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant
from susp_ros.model.scenarios import make_road

__all__ = ["DivergedError", "check_finite_run", "run", "run_metrics"]


def check_finite_run(result: RunResult) -> None:
    """Raise :class:`DivergedError` when the run had to hold its state (:mod:`.stepper`, rule 3),
    saying which state left the finite numbers, and when.

    A user error (one line, exit 2) because it comes from the params file in practice (a value
    orders of magnitude away from the shipped one).
    """
    if result.error is not None:
        raise DivergedError(
            f"run {result.scenario}/{result.controller} diverged: {result.error}; the parameters give no "
            "stable model (a value far from the shipped config? too few sim.substeps?)"
        )


def run_metrics(result: RunResult, params: Params) -> dict:
    """docs/model.md 9 metrics of a run."""
    return compute_metrics(
        result.columns,
        dt_s=result.period_s,
        impact_starts_s=result.impact_starts_s,
        static_tire_load_n=params.static_tire_load_n,
        tire_stiffness_n_per_m=params.vehicle.tire_stiffness,
        stroke_limit_m=params.strut.stroke_limit,
        tire_contact=params.vehicle.tire_contact,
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

    Raises :class:`DivergedError` when the state had to be held (no metrics of the model exist then).
    """
    plant = plant or Plant(params)
    if isinstance(controller, str):
        controller = make_controller(controller, params, plant)
    road = make_road(params, scenario)
    result = simulate(
        plant, controller, road, duration_s or params.road.duration, scenario=scenario, progress=progress
    )
    check_finite_run(result)
    metrics = run_metrics(result, params)
    metrics["saturated_fraction"] = saturated_fraction(controller, result)
    return result, metrics


def saturated_fraction(controller, result: RunResult) -> float | None:
    """Fraction of the run's control periods in which the law's raw force demand lay outside what
    the dampers could produce; None for a law without a compiled kernel."""
    kernel = getattr(controller, "kernel", None)
    if kernel is None:
        return None
    cols = result.columns
    states = np.ascontiguousarray(np.column_stack([cols[name] for name in STATE_NAMES])[:-1])  # x_0 .. x_n-1
    return float(kernels.saturated_fraction(kernel.kind, states, controller.c, kernel.kp, kernel.gain))
