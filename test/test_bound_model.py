"""The CasADi plant of the bound (studies/bound_model.py) against the engine's.

At random states, areas and roads the right-hand side equals :meth:`Plant.derivative` (to
round-off with every smoothing width 0, within the stated smoothing effect with the defaults),
and one period of the model, a whole run of periods included, equals the engine's stepper.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from susp_ros.control import make_controller
from susp_ros.engine.experiment import run
from susp_ros.errors import InputError
from susp_ros.model.layout import STATE_NAMES
from susp_ros.model.metrics import wk_filter
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.plant import Plant
from susp_ros.studies.bound_model import OUTPUTS, BoundModel, Smoothing

EXACT = Smoothing(rate_m_s=0.0, stroke_m=0.0, tire_n=0.0)
CASES = {
    "connected": {},
    "unilateral": {"vehicle.tire_contact": "unilateral"},
    "independent": {"gas.topology": "independent", "valve.check_valve_area": 1e-5},
}


def _random_inputs(rng, params, n):
    va = params.valve
    scale = np.array([0.05, 1.0, 0.05, 1.0, 0.05, 0.5, 0.02, 0.3])
    for _ in range(n):
        x = rng.normal(size=8) * scale
        if rng.random() < 0.2:  # beyond a stroke limit: the end stops
            x[0] += 0.15 * rng.choice([-1, 1])
        areas = rng.uniform(va.orifice_area_min, va.orifice_area_max, size=2)
        road = rng.normal(size=2) * 0.03
        yield x, areas, road


@pytest.mark.parametrize("case", CASES)
def test_rhs_equals_the_engines_at_random_states(case):
    params = with_overrides(load_params(), CASES[case])
    plant = Plant(params)
    exact = BoundModel(params, EXACT).derivative_function()
    smooth = BoundModel(params).derivative_function()
    rng = np.random.default_rng(3)
    for x, areas, road in _random_inputs(rng, params, 300):
        want = plant.derivative(x, tuple(areas), tuple(road))
        got = np.array(exact(x, areas[0], areas[1], road[0], road[1])).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
        got = np.array(smooth(x, areas[0], areas[1], road[0], road[1])).ravel()
        # the default smoothing moves a damping force by < 0.5 N (a tire's by < 5 N), a wheel
        # acceleration by that over m_w
        newtons = 5.0 if case == "unilateral" else 0.5
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=newtons / params.vehicle.wheel_mass)


def test_friction_model_reynolds_is_refused():
    with pytest.raises(InputError, match="friction_model"):
        BoundModel(with_overrides(load_params(), {"valve.friction_model": "reynolds"}))


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_the_models_periods_are_the_engines_run(tau):
    """A law's commands fed period by period through the model's period function give the engine's
    states, the row's body acceleration and the metric's Wk-weighted acceleration."""
    params = with_overrides(load_params(), {"valve.time_constant": tau})
    result, metrics = run(params, "different_time", make_controller("bounded_hybrid", params), duration_s=0.7)
    model = BoundModel(params, EXACT)
    step, last = model.period_function(), model.output_function()
    n = len(result["t"]) - 1
    s = np.zeros(model.n_carried)
    if model.lag:
        s[8:10] = params.valve.nominal_orifice_area
    states, outs = [], []
    for k in range(n + 1):
        u = np.array([result["cmd_area_l"][k], result["cmd_area_r"][k]])
        r0 = np.array([result["z_lr"][k], result["z_rr"][k]])
        states.append(s[:8].copy())
        if k == n:
            outs.append(np.array(last(s, u, r0)).ravel())
            break
        r1 = np.array([result["z_lr"][k + 1], result["z_rr"][k + 1]])
        nxt, out = step(s, u, r0, r1)
        outs.append(np.array(out).ravel())
        s = np.array(nxt).ravel()
    states, outs = np.array(states), np.array(outs)
    for j, name in enumerate(STATE_NAMES):
        np.testing.assert_allclose(states[:, j], result[name], rtol=0, atol=1e-9 * max(1.0, np.ptp(result[name])))
    col = {name: outs[:, i] for i, name in enumerate(OUTPUTS)}
    np.testing.assert_allclose(col["ddz_b"], result["ddz_b"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(col["s_l"], result["s_l"], rtol=0, atol=1e-12)
    k_t = params.vehicle.tire_stiffness
    np.testing.assert_allclose(col["tire_r"], k_t * (result["z_rr"] - result["z_rw"]), rtol=0, atol=1e-6)
    tire_rms = np.sqrt(np.mean(col["tire_l"] ** 2)) / params.static_tire_load_n
    assert tire_rms == pytest.approx(metrics["dynamic_tire_load_rms_ratio"]["left"], rel=1e-9)
    wk = signal.sosfilt(wk_filter(1.0 / params.control_period_s), result["ddz_b"])
    np.testing.assert_allclose(col["wk_acc"], wk, rtol=0, atol=1e-7)
    assert np.sqrt(np.mean(col["wk_acc"] ** 2)) == pytest.approx(metrics["wk_rms_body_acceleration"], rel=1e-9)


def test_a_held_problem_predicts_the_engines_run_of_its_held_sequence():
    """BoundProblem(hold=3) on 40 periods with a 20 ms valve: a skyhook run's commands averaged over
    blocks of 3 rows from row 0 (the last block one row), replayed through the engine, is a
    decision vector of the held problem whose areas are that sequence and whose predicted J and
    limits are the engine's and whose shooting defects vanish (the exact model: to the engine's
    1e-9)."""
    from susp_ros.control.replay import ReplayController
    from susp_ros.studies.bound import BoundProblem, Limits

    params = with_overrides(load_params(), {"valve.time_constant": 0.02, "road.first_bump_time": 0.005})
    n, hold = 40, 3
    sky, _ = run(params, "same_time", "skyhook", duration_s=n * params.control_period_s)  # (dur below)
    cmd = np.column_stack([sky["cmd_area_l"], sky["cmd_area_r"]])
    assert cmd.shape == (n + 1, 2) and np.ptp(cmd[:, 0]) > 0  # a sequence that moves
    held = np.empty_like(cmd)
    v = (params.valve.orifice_area_min / cmd) ** 2
    for b0 in range(0, n + 1, hold):  # the block's mean in v = (A_min / A)^2, as the problem decides
        held[b0:b0 + hold] = params.valve.orifice_area_min / np.sqrt(v[b0:b0 + hold].mean(axis=0))
    dur = n * params.control_period_s
    result, metrics = run(params, "same_time", ReplayController(params, areas=held), duration_s=dur)
    passive, _ = run(params, "same_time", "passive", duration_s=dur)
    x0 = np.array([passive[k][0] for k in STATE_NAMES])
    problem = BoundProblem(BoundModel(params, EXACT), n, x0, Limits.of(metrics), passive, jit=False, hold=hold)
    assert problem.blocks == 14
    z = problem.initial_guess(result)
    assert len(z) == problem.model.n_carried * (n + 1) + 2 * 14
    np.testing.assert_allclose(problem.areas_of(z), held, rtol=1e-12)
    road = np.vstack([result["z_lr"], result["z_rr"]])
    j, lim = problem.predict(z, road)
    assert j == pytest.approx(metrics["wk_rms_body_acceleration"], rel=1e-8)
    assert lim.tire_rms_ratio == pytest.approx(metrics["dynamic_tire_load_rms_ratio"]["max"], rel=1e-8)
    assert lim.travel_ratio == pytest.approx(metrics["peak_strut_travel_ratio"], rel=1e-8)
    g = np.array(problem.solver.get_function("nlp_g")(z, road.ravel(order="F"))).ravel()
    defects = g[:problem.model.n_carried * n]  # the periods of the held commands join the engine's rows
    assert np.max(np.abs(defects)) < 1e-6
    other = problem.initial_guess(sky)  # the unheld run: the same blocks, so the same areas
    np.testing.assert_allclose(problem.areas_of(other), held, rtol=1e-12)
