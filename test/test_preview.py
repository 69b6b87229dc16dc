"""preview_lqr (susp_ros/control/preview.py): its design against python-control, causality through
the offline engine, its no-preview form, the area box, and its per-command time."""

from __future__ import annotations

import time

import control
import numpy as np
import pytest

from susp_ros.control import CONTROLLERS, make_controller
from susp_ros.control.fl_lqr import FlLqrController
from susp_ros.control.lqr import lqr_gain
from susp_ros.control.preview import PreviewLqrController, augmented_system, design
from susp_ros.engine.simulate import simulate
from susp_ros.errors import InputError
from susp_ros.model.layout import ROW_AREA_L, ROW_AREA_R, ROW_COLUMNS
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.plant import Plant
from susp_ros.model.road import BumpRoad


@pytest.fixture(scope="module")
def params():
    return load_params()


def _ctl(params, h: float) -> PreviewLqrController:
    return PreviewLqrController(params, horizon_s=h)


def _random_states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.02, 0.3, 0.02, 0.3, 0.02, 0.3, 0.01, 0.1])  # positions ~ cm, rates ~ dm/s, roll ~ 0.5 deg
    return rng.normal(size=(n, scale.size)) * scale


def test_listed_with_the_other_laws(params):
    assert CONTROLLERS["preview_lqr"] is PreviewLqrController
    assert isinstance(make_controller("preview_lqr", params), PreviewLqrController)


def test_design_equals_dlqr_of_the_augmented_system(params):
    """The gains of the finite recursion equal python-control's dlqr of the preview problem written out."""
    ctl = params.control
    T = params.control_period_s
    for h in (0.003, 0.008):
        d = design(params, ctl.preview_q, ctl.preview_r, ctl.epsilon, h, T)
        K, _, eig = control.dlqr(*augmented_system(params, ctl.preview_q, ctl.preview_r, ctl.epsilon, h, T))
        K = np.asarray(K)
        assert np.all(np.abs(eig) < 1.0)
        n = d.periods_ahead + 1
        assert n == round(h / T) + 1 and K.shape == (2, 8 + 2 * n)
        kw = K[:, 8:].reshape(2, n, 2)
        assert np.allclose(d.gain, K[:, :8], rtol=1e-5, atol=1e-6 * np.max(np.abs(K[:, :8])))
        for side, gain in ((0, d.road_left), (1, d.road_right)):
            assert np.allclose(gain, kw[:, :, side], rtol=1e-5, atol=1e-6 * np.max(np.abs(kw)))


def test_state_gain_tends_to_the_continuous_lqr(params):
    """As the period shrinks the discrete state gain tends to the continuous design of docs/model.md 5
    (an independent Riccati equation: python-control's continuous lqr), the error shrinking with T."""
    ctl = params.control
    kc = lqr_gain(params, ctl.preview_q, ctl.preview_r, ctl.epsilon)

    def error(period_s: float) -> float:
        kd = design(params, ctl.preview_q, ctl.preview_r, ctl.epsilon, 0.0, period_s).gain
        return float(np.max(np.abs(kd - kc) / np.max(np.abs(kc), axis=1, keepdims=True)))

    coarse, fine = error(1e-3), error(1e-4)
    assert fine <= 0.02
    assert fine <= coarse / 5.0


def test_no_preview_form(params):
    """h = 0, no road given, or a zero road ahead: the law is fl_lqr with the discrete state gain."""
    zero = _ctl(params, 0.0)
    assert zero.road_ahead_periods == 0
    long = _ctl(params, 0.25)
    assert long.road_ahead_periods == 250
    np.testing.assert_array_equal(zero.gain, long.gain)  # the state gain does not depend on h
    fl = FlLqrController(params, gain=zero.gain)
    n = long.road_ahead_periods + 1
    flat = (np.zeros(n), np.zeros(n))
    bump = (np.full(n, 0.03), np.linspace(0.0, 0.04, n))
    changed = 0
    for x in _random_states(50):
        ref = fl.command(x)
        assert zero.command(x, road_ahead=(np.zeros(1), np.zeros(1))) == ref
        assert long.command(x) == ref
        assert long.command(x, road_ahead=flat) == ref
        changed += long.command(x, road_ahead=bump).areas_m2 != ref.areas_m2
    assert changed > 25  # the road ahead does change the command


def test_commands_in_the_area_box(params):
    c = _ctl(params, 0.5)
    rng = np.random.default_rng(1)
    n = c.road_ahead_periods + 1
    lo, hi = params.valve.orifice_area_min, params.valve.orifice_area_max
    for x in _random_states(200, seed=2) * 5.0:
        road = (rng.normal(0.0, 0.05, n), rng.normal(0.0, 0.05, n))
        cmd = c.command(x, road_ahead=road)
        assert all(lo <= a <= hi for a in cmd.areas_m2)
        assert all(np.isfinite(cmd.u)) and not cmd.fallback
    assert c.command(np.full(8, np.nan), road_ahead=road).fallback


def _areas(result) -> np.ndarray:
    return np.stack([result.columns[ROW_COLUMNS[ROW_AREA_L]], result.columns[ROW_COLUMNS[ROW_AREA_R]]], axis=1)


class _Recording(PreviewLqrController):
    """preview_lqr that keeps the road ahead the engine hands it and the virtual inputs it demands."""

    def command(self, x, road_ahead=None):
        self.seen.append(None if road_ahead is None else (np.array(road_ahead[0]), np.array(road_ahead[1])))
        self.nu.append(self.virtual_inputs(np.asarray(x, dtype=float), road_ahead))
        return super().command(x, road_ahead=road_ahead)


def _recording(params, h: float) -> _Recording:
    law = _Recording(params, horizon_s=h)
    law.seen, law.nu = [], []
    return law


def test_causal_through_the_engine(params):
    """A road changed from t* on changes no command (nor demand) at t_k < t* - h, and changes the
    demand at the first t_k whose horizon reaches t*: the engine hands the law the road up to
    t_k + h, and the law reads all of it."""
    plant = Plant(params)
    T = params.control_period_s
    base = BumpRoad(0.04, 0.4, 10.0, 0.2, 0.2)
    later = BumpRoad(0.04, 0.4, 10.0, 0.2, 0.3)  # the right tire's bump moved from 0.2 s to 0.3 s
    # the first grid time at which the two roads differ
    k_road = next(k for k in range(400) if base.heights(k * T)[1] != later.heights(k * T)[1])
    for h in (0.05, 0.1):
        a, b = _recording(params, h), _recording(params, h)
        ra, rb = _areas(simulate(plant, a, base, 0.4)), _areas(simulate(plant, b, later, 0.4))
        k_first = k_road - a.road_ahead_periods  # the first period whose horizon reaches it
        assert k_first > 10
        np.testing.assert_array_equal(ra[:k_first], rb[:k_first])
        assert a.nu[:k_first] == b.nu[:k_first]
        assert a.nu[k_first] != b.nu[k_first]


def test_engine_hands_the_road_from_t_k_to_t_k_plus_h(params):
    """Every period the engine gives the law the road at t_k, ..., t_k + N T, and past the run's end the
    scenario's road (a bump after the end is seen by the last periods)."""
    plant = Plant(params)
    law = _recording(params, 0.1)
    T = params.control_period_s
    road = BumpRoad(0.04, 0.4, 10.0, 0.25, 0.32)  # the right bump starts after the 0.3 s run
    simulate(plant, law, road, 0.3)
    n = law.road_ahead_periods
    assert n == 100 and len(law.seen) == 301
    for k in (0, 1, 150, 249, 300):
        times = (k + np.arange(n + 1)) * T
        zl, zr = road.heights(times)
        np.testing.assert_allclose(law.seen[k][0], zl, rtol=0, atol=1e-15)
        np.testing.assert_allclose(law.seen[k][1], zr, rtol=0, atol=1e-15)
    assert np.max(law.seen[300][1]) > 0.01  # the scenario's road past the end


def test_horizon_rule(params):
    with pytest.raises(InputError, match="control.preview_horizon"):
        with_overrides(params, {"control.preview_horizon": -0.1})
    with pytest.raises(InputError, match="control.preview_horizon"):
        with_overrides(params, {"control.preview_horizon": 2.5})
    p = with_overrides(params, {"control.preview_horizon": 0.1})
    assert make_controller("preview_lqr", p).road_ahead_periods == 100


def test_command_time_against_fl_lqr(params):
    """One command with 0.5 s of road ahead costs at most 15 times fl_lqr's compiled command, measured
    interleaved (the floor: one call into the same kernels without the road)."""
    law, floor = _ctl(params, 0.5), FlLqrController(params)
    n = law.road_ahead_periods + 1
    road = (np.full(n, 0.01), np.full(n, 0.02))
    xs = _random_states(200, seed=3)

    def per_call(fn) -> float:
        t0 = time.perf_counter()
        for x in xs:
            fn(x)
        return (time.perf_counter() - t0) / len(xs)

    per_call(lambda x: law.command(x, road_ahead=road))
    per_call(floor.command)
    best_law, best_floor = np.inf, np.inf
    for _ in range(7):
        best_law = min(best_law, per_call(lambda x: law.command(x, road_ahead=road)))
        best_floor = min(best_floor, per_call(floor.command))
    assert best_law <= 15.0 * best_floor, (best_law, best_floor)
