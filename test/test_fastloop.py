"""The offline closed loops against an independent model, and the period stepper's rules.

``test/independent_model.py`` writes the plant (docs/model.md 1-3, 10), the passive and skyhook laws
(docs/model.md 6) and the loop order again in plain Python floats. The compiled loop
(engine/fastloop.py) and the Python loop (engine/simulate.py) must agree with it in every
column to 1e-9 of the column's largest value: the two implementations differ by round-off
(about 1e-13), so the tolerance holds on any CPU, and any real slip is far above it. The
non-finite rule of engine/stepper.py is tested with injected faults.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from independent_model import IndependentModel, closed_loop

from susp_ros.control import CONTROLLERS, make_controller
from susp_ros.control.base import Controller
from susp_ros.control.baselines import SkyhookController
from susp_ros.engine.experiment import DivergedError, check_finite_run
from susp_ros.engine.fastloop import simulate_fast, supports
from susp_ros.engine.period import CSV_COLUMNS, ROW_COLUMNS
from susp_ros.engine.simulate import simulate
from susp_ros.errors import InputError
from susp_ros.model.layout import STATE_NAMES
from susp_ros.model.plant import static_equilibrium
from susp_ros.model.scenarios import make_road

#: Agreement with the independent model, relative to each column's largest value.
TOLERANCE = 1e-9
RUNS = [("different_time", 2.0), ("iso8608:C:5", 1.0)]


def _assert_matches_model(result, ref: dict[str, list[float]]) -> None:
    assert set(ref) < set(result.columns)
    for name, values in ref.items():
        expect = np.asarray(values)
        scale = float(np.max(np.abs(expect))) or 1.0
        np.testing.assert_allclose(result[name], expect, rtol=0.0, atol=TOLERANCE * scale, err_msg=name)


def _assert_same_run(fast, slow):
    assert list(fast.columns) == list(slow.columns)
    for name in slow.columns:
        np.testing.assert_array_equal(fast[name], slow[name], err_msg=name)
    for attr in ("controller", "period_s", "impact_starts_s", "scenario", "nonfinite_states", "held_periods", "error"):
        assert getattr(fast, attr) == getattr(slow, attr), attr


class _PlainSkyhook(Controller):
    """The independent model's skyhook as a user writes a law in Python: no kernel."""

    name = "plain_skyhook"

    def __init__(self, params, plant=None):
        super().__init__(params, plant)
        self.model = IndependentModel(params)

    def _areas(self, x):
        return self.model.skyhook([float(v) for v in x])


@pytest.mark.parametrize(("scenario", "duration"), RUNS)
@pytest.mark.parametrize("name", ["passive", "skyhook"])
def test_compiled_loop_matches_the_independent_model(params, plant, name, scenario, duration):
    ctl = make_controller(name, params, plant)
    assert supports(ctl)
    road = make_road(params, scenario)
    result = simulate(plant, ctl, road, duration)  # auto: the compiled loop
    model = IndependentModel(params)
    _assert_matches_model(result, closed_loop(model, getattr(model, name), road, len(result["t"]) - 1))
    assert result.nonfinite_states == 0 and result.error is None and not np.any(result["fallback"])
    assert np.max(np.abs(result["z_b"])) > 1e-3  # the road did excite the body
    if name == "skyhook":  # and the law did move the orifices over their range
        assert np.ptp(result["area_l"]) > 0.5 * (params.valve.orifice_area_max - params.valve.orifice_area_min)


@pytest.mark.parametrize("engine", ["auto", "python"])
def test_python_loop_matches_the_independent_model(params, plant, engine):
    """A Python law (no kernel) in the Python loop; and a built-in law forced into it."""
    ctl = _PlainSkyhook(params, plant) if engine == "auto" else make_controller("skyhook", params, plant)
    assert supports(ctl) == (engine == "python")
    road = make_road(params, "different_time")
    result = simulate(plant, ctl, road, 2.0, engine=engine)
    model = IndependentModel(params)
    _assert_matches_model(result, closed_loop(model, model.skyhook, road, len(result["t"]) - 1))
    assert result.controller == ctl.name and result.error is None


# a law that reads the road ahead (preview_lqr) runs in the Python loop: no compiled-loop kernel
@pytest.mark.parametrize("name", sorted(n for n in CONTROLLERS if not hasattr(CONTROLLERS[n], "road_ahead_periods")))
def test_a_controller_runs_its_own_kernel_with_its_laws_numbers(params, plant, name):
    """``command`` dispatches to the compiled kernel; the law's own Python methods give the same
    numbers at the states of a run (what the compiled loop runs is the class's law)."""
    ctl = make_controller(name, params, plant)
    assert ctl.kernel is not None
    result = simulate(plant, ctl, make_road(params, "iso8608:C:5"), 1.0)
    states = np.column_stack([result[n] for n in STATE_NAMES])
    for x in states[::10]:
        cmd = ctl.command(x)
        areas = ctl._areas(x)
        assert cmd.areas_m2 == areas and cmd.u == ctl.u_of(x, areas) and not cmd.fallback


def test_row_layout(params, plant):
    road = make_road(params, "different_time")
    result = simulate_fast(plant, make_controller("fl_lqr", params, plant), road, 0.7)
    assert tuple(result.columns) == ROW_COLUMNS and set(CSV_COLUMNS) < set(ROW_COLUMNS)
    n = int(round(0.7 / plant.period_s)) + 1
    assert all(col.shape == (n,) for col in result.columns.values())
    np.testing.assert_array_equal(result["t"], np.arange(n) * plant.period_s)
    np.testing.assert_array_equal(result["z_b"][0], 0.0)  # starts at the equilibrium
    va = params.valve
    assert np.all((result["area_l"] >= va.orifice_area_min) & (result["area_l"] <= va.orifice_area_max))
    assert result.scenario == "" and result.controller == "fl_lqr"
    # The row's derived quantities, from its own state, forces and command (docs/model.md 1-3), in the
    # period where the body accelerates most (on the first bump).
    r = {name: result[name][np.argmax(np.abs(result["ddz_b"]))] for name in ROW_COLUMNS}
    v, a = params.vehicle, params.vehicle.half_track
    assert abs(r["ddz_b"]) > 0.1 and abs(r["ds_l"]) > 1e-3 and abs(r["ds_r"]) > 1e-3
    zw = static_equilibrium(params).wheel_z_m
    expect = {
        "s_l": r["z_lw"] - (r["z_b"] + a * r["theta"]),
        "s_r": r["z_rw"] - (r["z_b"] - a * r["theta"]),
        "ds_l": r["dz_lw"] - (r["dz_b"] + a * r["dtheta"]),
        "ds_r": r["dz_rw"] - (r["dz_b"] - a * r["dtheta"]),
        "ddz_b": (r["f_l"] + r["f_r"]) / v.body_mass - v.gravity,
        "ddtheta": a * (r["f_l"] - r["f_r"]) / v.roll_inertia,
        "ddz_lw": (v.tire_stiffness * (r["z_lr"] - (r["z_lw"] + zw)) - r["f_l"]) / v.wheel_mass - v.gravity,
        "ddz_rw": (v.tire_stiffness * (r["z_rr"] - (r["z_rw"] + zw)) - r["f_r"]) / v.wheel_mass - v.gravity,
        "fd_l": r["u1"] * r["ds_l"] ** 2,  # Fd = s_dot^2 u (docs/model.md 2)
        "fd_r": r["u2"] * r["ds_r"] ** 2,
        # the spring part of the strut force from the gas pressures (connected, docs/model.md 2)
        "f_l": r["p_l"] * params.bore_area - r["p_r"] * params.annulus_area + r["fd_l"],
        "f_r": r["p_r"] * params.bore_area - r["p_l"] * params.annulus_area + r["fd_r"],
    }
    for key, value in expect.items():
        assert r[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_progress_chunks_give_the_same_numbers(params, plant):
    road = make_road(params, "different_time")
    seen = []
    chunked = simulate(plant, make_controller("fl_lqr", params, plant), road, 2.0, progress=seen.append)
    whole = simulate(plant, make_controller("fl_lqr", params, plant), road, 2.0)
    _assert_same_run(chunked, whole)
    assert seen[-1] == 1.0 and seen == sorted(seen) and len(seen) >= 50


def test_new_weights_reach_the_compiled_loop(params, plant):
    road = make_road(params, "different_time")
    runs = []
    for engine in ("python", "compiled"):
        ctl = make_controller("fl_lqr", params, plant)
        ctl.set_weights([2e6, 1e6, 1e5, 1.0, 1.0], [1.0, 1.0])
        runs.append(simulate(plant, ctl, road, 2.0, engine=engine))
    _assert_same_run(runs[1], runs[0])
    default = simulate(plant, make_controller("fl_lqr", params, plant), road, 2.0)
    assert not np.array_equal(default["area_l"], runs[1]["area_l"])


class _HalfSkyhook(SkyhookController):
    """A user law the kernels do not know: must run in the Python loop."""

    name = "half_skyhook"

    def desired_forces(self, x):
        fl, fr = super().desired_forces(x)
        return 0.5 * fl, 0.5 * fr


def test_overridden_law_falls_back_to_python(params, plant):
    ctl = _HalfSkyhook(params, plant)
    assert ctl.kernel is None and not supports(ctl)
    road = make_road(params, "different_time")
    auto = simulate(plant, ctl, road, 2.0)
    full = simulate(plant, make_controller("skyhook", params, plant), road, 2.0)
    assert auto.controller == "half_skyhook"
    assert not np.array_equal(auto["area_l"], full["area_l"])  # the override took effect
    with pytest.raises(ValueError, match="no compiled kernel"):
        simulate(plant, ctl, road, 1.0, engine="compiled")
    with pytest.raises(ValueError, match="engine"):
        simulate(plant, ctl, road, 1.0, engine="fortran")


# -- the non-finite rule (engine/stepper.py, rule 3), with injected faults ----------------------


class _NanOnce(Controller):
    """Nominal areas, but NaN areas for the state of one period (``at``): a law that fails once."""

    name = "nan_once"

    def __init__(self, params, plant=None, at=520):
        super().__init__(params, plant)
        self.calls, self.at = 0, at

    def _areas(self, x):
        self.calls += 1
        return (math.nan, math.nan) if self.calls == self.at + 1 else (self.area_nominal, self.area_nominal)


class _Spike:
    """The different_time road with one sample ``height`` [m] (NaN: a bad sample) under the left
    tire at ``at_s``."""

    def __init__(self, params, at_s, height):
        self.road, self.at_s, self.height = make_road(params, "different_time"), at_s, height
        self.impact_starts_s = self.road.impact_starts_s

    def heights(self, t):
        zl, zr = self.road.heights(t)
        return np.where(np.abs(np.asarray(t) - self.at_s) < 1e-9, self.height, zl), zr


def test_a_step_that_is_not_finite_is_redone_passive(params, plant):
    """NaN areas at period 520 (on the first bump): the step is redone with the nominal areas on
    the road held at its t_520 height, the row says so, and the run goes on (no error)."""
    k = 520
    result = simulate(plant, _NanOnce(params, plant, at=k), make_road(params, "different_time"), 0.8)
    assert result.nonfinite_states == 1 and result.held_periods == 0 and result.error is None
    for name, col in result.columns.items():
        assert np.all(np.isfinite(col)), name
    nominal = params.valve.nominal_orifice_area
    np.testing.assert_array_equal(np.flatnonzero(result["fallback"]), [k])
    assert result["area_l"][k] == result["area_r"][k] == nominal
    model = IndependentModel(params)
    x = [result[n][k] for n in STATE_NAMES]
    road = (result["z_lr"][k], result["z_rr"][k])
    expect = model.step(x, (nominal, nominal), road, road)  # the redo: passive, the road held
    moved = model.step(x, (nominal, nominal), road, (result["z_lr"][k + 1], result["z_rr"][k + 1]))
    scale = np.max(np.abs(expect))
    np.testing.assert_allclose([result[n][k + 1] for n in STATE_NAMES], expect, rtol=0, atol=1e-9 * scale)
    assert np.max(np.abs(np.subtract(moved, expect))) > 1e-6 * scale  # (the road held does matter)
    out = model.outputs(x, (nominal, nominal), *road)
    assert result["u1"][k] == pytest.approx(out["u1"], rel=1e-9) and abs(out["u1"]) > 0.0


@pytest.mark.parametrize("name", ["passive", "skyhook"])
def test_a_redo_that_is_not_finite_holds_the_state_and_the_run_is_an_error(params, plant, name):
    """A NaN road sample at t = 0.6 s (the state is moving: the first bump's rebound). The period
    before steps onto it: not finite, redone passive on the road held at t_599. The period at
    it: the redo is not finite either, so x_600 is held for t_601, and the run is an error.
    Then the run goes on from the held state. No NaN in the state, and both loops agree."""
    road = _Spike(params, 0.6, math.nan)
    runs = [simulate(plant, make_controller(name, params, plant), road, 1.0, engine=e) for e in ("compiled", "python")]
    _assert_same_run(*runs)
    result = runs[0]
    assert result.nonfinite_states == 2 and result.held_periods == 1
    assert result.error.startswith("state ") and "from t = 0.6 s" in result.error and "1 period(s) held" in result.error
    states = np.column_stack([result[n] for n in STATE_NAMES])
    assert np.all(np.isfinite(states))
    np.testing.assert_array_equal(np.flatnonzero(result["fallback"]), [599, 600])
    assert result["area_l"][599] == result["area_l"][600] == params.valve.nominal_orifice_area
    np.testing.assert_array_equal(states[601], states[600])  # held
    assert np.all(states[600] != states[599]) and np.all(states[602] != states[601])  # moving before and after
    assert np.isnan(result["z_lr"][600]) and np.isfinite(np.delete(result["z_lr"], 600)).all()  # as the road gave it
    with pytest.raises(DivergedError, match=r"^run /\w+ diverged: state \w+ is not finite from t = 0.6 s"):
        check_finite_run(result)


@pytest.mark.parametrize("name", ["passive", "skyhook"])
def test_a_1000_m_road_sample_ends_in_an_error_without_nan(params, plant, name):
    """A road sample of 1000 m, offline: whatever the law makes of it (a held period at
    once, or a finite but absurd state that cannot be stepped from), nothing is NaN and the run
    is an error."""
    road = _Spike(params, 0.6, 1000.0)
    runs = [simulate(plant, make_controller(name, params, plant), road, 1.0, engine=e) for e in ("compiled", "python")]
    _assert_same_run(*runs)
    assert runs[0].held_periods >= 1 and runs[0].error is not None
    for col_name, col in runs[0].columns.items():
        assert np.all(np.isfinite(col)), col_name


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_start_that_is_not_finite_is_refused(params, plant, engine):
    x0 = np.zeros(8)
    x0[2] = np.nan
    road = make_road(params, "same_time")
    with pytest.raises(InputError, match="x0 must be finite"):
        simulate(plant, make_controller("passive", params, plant), road, 0.02, x0=x0, engine=engine)
    with pytest.raises(InputError, match="x0 must have 8 entries"):
        simulate(plant, make_controller("passive", params, plant), road, 0.02, x0=np.zeros(7), engine=engine)
