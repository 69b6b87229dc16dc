"""The valve's first-order lag (``valve.time_constant``) in the one period step, offline.

The applied orifice area A follows the held command A_c with dA/dt = (A_c - A) / tau; over a
constant command from A_0 at t = 0 that is A(t) = A_c + (A_0 - A_c) exp(-t / tau). The checks
here derive what the rows must hold from that equation (and from scipy for the state), not from
the package's own lag.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from susp_ros.control import make_controller
from susp_ros.control.base import Controller
from susp_ros.engine.simulate import simulate
from susp_ros.engine.stepper import APPLIED_L, APPLIED_R, N_CARRIED, PeriodStepper
from susp_ros.model.layout import STATE_NAMES
from susp_ros.model.params import ConfigError, with_overrides
from susp_ros.model.plant import Plant
from susp_ros.model.scenarios import make_road

TAU = 0.01  # [s], the middle of a real proportional valve's 5-20 ms


class _Steps(Controller):
    """A Python law (no kernel): A_max on the left and A_min on the right until ``switch_s``,
    then the other way round: two opposite steps, then a step back from wherever the lag got to."""

    name = "steps"

    def __init__(self, params, plant=None, switch_s=0.05):
        super().__init__(params, plant)
        self.calls, self.switch_k = 0, int(round(switch_s * params.sim.control_rate))

    def _areas(self, x):
        self.calls += 1
        if self.calls <= self.switch_k:
            return self.area_max, self.area_min
        return self.area_min, self.area_max


def _lagged(params, tau=TAU):
    return with_overrides(params, {"valve.time_constant": tau})


def _commands(ctl, result) -> np.ndarray:
    """The command the (stateless) law gave at each row's state: (n_rows, 2)."""
    states = np.column_stack([result[n] for n in STATE_NAMES])
    return np.array([ctl.command(x).areas_m2 for x in states])


def test_step_response_is_the_first_order_lag(params):
    """From A_nominal, a step to A_max (left) and A_min (right) at t = 0: after one time
    constant the area has gone 63.2 % of the step, and at every row it is on the exp curve; after
    the switch at 50 ms it follows the exp curve from where it was towards the new command."""
    p = _lagged(params)
    plant = Plant(p)
    va = p.valve
    result = simulate(plant, _Steps(p, plant), make_road(p, "different_time"), 0.1)
    t, area_l, area_r = result["t"], result["area_l"], result["area_r"]
    k_tau = int(round(TAU / plant.period_s))
    assert t[k_tau] == pytest.approx(TAU)
    for area, target in ((area_l, va.orifice_area_max), (area_r, va.orifice_area_min)):
        fraction = (area[k_tau] - va.nominal_orifice_area) / (target - va.nominal_orifice_area)
        assert fraction == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)  # 0.632
        assert fraction == pytest.approx(0.632, abs=5e-4)
    first = t <= 0.05 + 1e-12
    for area, target in ((area_l, va.orifice_area_max), (area_r, va.orifice_area_min)):
        expect = target + (va.nominal_orifice_area - target) * np.exp(-t[first] / TAU)
        np.testing.assert_allclose(area[first], expect, rtol=1e-12, atol=0)
    k_switch = int(np.flatnonzero(first)[-1])
    after = t[k_switch:] - t[k_switch]
    for area, target in ((area_l, va.orifice_area_min), (area_r, va.orifice_area_max)):
        expect = target + (area[k_switch] - target) * np.exp(-after / TAU)
        np.testing.assert_allclose(area[k_switch:], expect, rtol=1e-12, atol=0)
    assert area_l[0] == area_r[0] == va.nominal_orifice_area  # the valve starts where the plant starts
    assert not np.any(result["fallback"]) and result.error is None


@pytest.mark.parametrize("name", ["skyhook", "fl_lqr"])
def test_compiled_loop_has_the_same_valve_as_the_python_loop(params, name):
    """A built-in law with a lag, in the compiled loop and in the Python loop: the same numbers, and
    the applied areas obey A_k+1 = A_c,k + (A_k - A_c,k) exp(-T/tau) with A_c,k the law's command at x_k."""
    p = _lagged(params)
    plant = Plant(p)
    road = make_road(p, "iso8608:C:5")
    fast = simulate(plant, make_controller(name, p, plant), road, 0.5, engine="compiled")
    slow = simulate(plant, make_controller(name, p, plant), road, 0.5, engine="python")
    for col in slow.columns:
        np.testing.assert_array_equal(fast[col], slow[col], err_msg=col)
    cmd = _commands(make_controller(name, p, plant), fast)
    decay = math.exp(-plant.period_s / TAU)
    for i, col in enumerate(("area_l", "area_r")):
        applied = fast[col]
        expect = cmd[:-1, i] + (applied[:-1] - cmd[:-1, i]) * decay
        np.testing.assert_allclose(applied[1:], expect, rtol=1e-12, atol=0, err_msg=col)
        assert np.max(np.abs(applied - cmd[:, i])) > 0.1 * (p.valve.orifice_area_max - p.valve.orifice_area_min)


def _lagged_reference(plant, result, commands, tau):
    """solve_ivp (DOP853, rtol 1e-10) of the state and the two areas together, period by period:
    dx/dt of the plant at the areas in the state, dA/dt = (A_c - A) / tau, the road linear."""
    times, zl, zr = result["t"], result["z_lr"], result["z_rr"]
    y = np.concatenate([np.zeros(8), [plant.params.valve.nominal_orifice_area] * 2])
    out = [y]
    for k in range(len(times) - 1):
        a_c = commands[k]
        t0, period = times[k], times[k + 1] - times[k]
        slope = ((zl[k + 1] - zl[k]) / period, (zr[k + 1] - zr[k]) / period)

        def f(t, y, a_c=a_c, t0=t0, r0=(zl[k], zr[k]), slope=slope):
            dt = t - t0
            dx = plant.derivative(y[:8], (y[8], y[9]), (r0[0] + slope[0] * dt, r0[1] + slope[1] * dt))
            return np.concatenate([dx, (np.asarray(a_c) - y[8:]) / tau])

        y = solve_ivp(f, (t0, times[k + 1]), y, method="DOP853", rtol=1e-10, atol=1e-13).y[:, -1]
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("tau", [0.002, TAU])
def test_the_lag_acts_inside_the_step_as_an_ode_solver_integrates_it(params, tau):
    """fl_lqr (bang-bang between A_min and A_max in places) over the first bump with a 2 ms and a
    10 ms valve: the state (body heave, roll) and the areas equal scipy's integration of the state
    and the lag ODE together; and the lag does move the run (the same run with the ideal valve
    differs by far more than that agreement)."""
    p = with_overrides(_lagged(params, tau), {"road.first_bump_time": 0.05, "road.second_bump_time": 0.35})
    plant = Plant(p)
    ctl = make_controller("fl_lqr", p, plant)
    road = make_road(p, "different_time")
    result = simulate(plant, ctl, road, 0.4)
    ref = _lagged_reference(plant, result, _commands(ctl, result), tau)
    assert np.max(np.abs(ref[:, 4] - result["z_b"])) < 1e-6
    assert np.max(np.abs(ref[:, 6] - result["theta"])) < 1e-6
    scale = p.valve.orifice_area_max
    assert np.max(np.abs(ref[:, 8] - result["area_l"])) < 1e-9 * scale
    assert np.max(np.abs(ref[:, 9] - result["area_r"])) < 1e-9 * scale
    ideal = simulate(Plant(_lagged(p, 0.0)), make_controller("fl_lqr", p, plant), road, 0.4)
    assert np.max(np.abs(ideal["z_b"] - result["z_b"])) > 1e-4
    assert np.max(np.abs(ideal["area_l"] - result["area_l"])) > 0.1 * scale


def test_ideal_valve_applies_the_command(params, plant):
    """tau = 0: every row's areas are the law's command at that row's state."""
    road = make_road(params, "iso8608:C:5")
    ideal = simulate(plant, make_controller("skyhook", params, plant), road, 0.5)
    cmd = _commands(make_controller("skyhook", params, plant), ideal)
    np.testing.assert_array_equal(ideal["area_l"], cmd[:, 0])
    np.testing.assert_array_equal(ideal["area_r"], cmd[:, 1])
    assert np.ptp(cmd[:, 0]) > 0.5 * (params.valve.orifice_area_max - params.valve.orifice_area_min)


class _NanOnce(Controller):
    """A_max on both sides, but NaN areas for the state of one period (``at``)."""

    name = "nan_once"

    def __init__(self, params, plant=None, at=30):
        super().__init__(params, plant)
        self.calls, self.at = 0, at

    def _areas(self, x):
        self.calls += 1
        return (math.nan, math.nan) if self.calls == self.at + 1 else (self.area_max, self.area_max)


def test_a_redo_with_a_lag_follows_the_nominal_command_from_the_areas_the_valve_has(params):
    """A NaN command at period k with a lag: the row of t_k records the areas the valve has then
    (fallback 1), and over the redone period the valve follows the nominal command from there."""
    p = _lagged(params)
    plant = Plant(p)
    k = 30
    result = simulate(plant, _NanOnce(p, plant, at=k), make_road(p, "different_time"), 0.06)
    assert result.nonfinite_states == 1 and result.held_periods == 0 and result.error is None
    np.testing.assert_array_equal(np.flatnonzero(result["fallback"]), [k])
    va = p.valve
    t_k = k * plant.period_s
    expect_k = va.orifice_area_max + (va.nominal_orifice_area - va.orifice_area_max) * math.exp(-t_k / TAU)
    assert result["area_l"][k] == pytest.approx(expect_k, rel=1e-12)
    expect = va.nominal_orifice_area + (expect_k - va.nominal_orifice_area) * math.exp(-plant.period_s / TAU)
    assert result["area_l"][k + 1] == pytest.approx(expect, rel=1e-12)
    assert result["area_r"][k + 1] == pytest.approx(expect, rel=1e-12)
    for col in result.columns.values():
        assert np.all(np.isfinite(col))


def test_carried_state_starts_at_the_nominal_area(params, plant):
    s = PeriodStepper(plant).initial(np.zeros(8))
    assert s.shape == (N_CARRIED,) and s[APPLIED_L] == s[APPLIED_R] == params.valve.nominal_orifice_area


@pytest.mark.parametrize("bad", [-0.001, 0.6, math.nan, "fast"])
def test_time_constant_outside_its_rule_is_refused_by_name(params, bad):
    with pytest.raises(ConfigError, match=r"^valve\.time_constant: must be a number in \[0\.0, 0\.5\]"):
        with_overrides(params, {"valve.time_constant": bad})
