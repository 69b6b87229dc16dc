"""fl_lqr's least-squares inverter against a brute-force search over the feasible box."""

from __future__ import annotations

import numpy as np
import pytest

from susp_ros.control import kernels as ck
from susp_ros.control import make_controller
from susp_ros.model import hydraulics as hy
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.plant import Plant, strut_kinematics


def _cost(f_l, f_r, t_l, t_r, m_b, j, a, p):
    """The documented objective, written out: weighted squared body-acceleration misses."""
    e_heave = ((f_l + f_r) - (t_l + t_r)) / m_b
    e_roll = a * ((f_l - f_r) - (t_l - t_r)) / j
    return p * e_heave**2 + (1.0 - p) * e_roll**2


@pytest.fixture(scope="module")
def plant():
    return Plant(load_params())


@pytest.mark.parametrize("priority", [0.05, 0.5, 0.95])
def test_least_squares_forces_match_a_brute_force_search(plant, priority):
    c, p = plant.c, load_params()
    m_b, j, a = p.vehicle.body_mass, p.vehicle.roll_inertia, p.vehicle.half_track
    rng = np.random.default_rng(11)
    grid = np.linspace(0.0, 1.0, 801)
    for _ in range(60):
        lo_l, lo_r = rng.uniform(-3e4, 1e4, size=2)
        hi_l, hi_r = lo_l + rng.uniform(0.0, 2e4), lo_r + rng.uniform(0.0, 2e4)
        t_l, t_r = rng.uniform(-5e4, 5e4, size=2)
        f_l, f_r = ck.least_squares_forces(t_l, t_r, lo_l, hi_l, lo_r, hi_r, c, priority)
        assert lo_l <= f_l <= hi_l and lo_r <= f_r <= hi_r
        fl_grid = lo_l + grid[:, None] * (hi_l - lo_l)
        fr_grid = lo_r + grid[None, :] * (hi_r - lo_r)
        brute = _cost(fl_grid, fr_grid, t_l, t_r, m_b, j, a, priority).min()
        best = _cost(f_l, f_r, t_l, t_r, m_b, j, a, priority)
        assert best <= brute * (1 + 1e-9) + 1e-18  # never worse than any of the 641 601 grid points


def test_a_feasible_demand_is_kept_and_the_areas_realize_the_forces(plant):
    params = load_params()
    ctl = make_controller("fl_lqr", params, plant)
    kp, c = ctl.kernel.kp, ctl.c
    assert ck.least_squares_forces(10.0, -20.0, 0.0, 100.0, -50.0, 0.0, c, 0.5) == (10.0, -20.0)
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = plant.initial_state() + rng.normal(size=8) * np.array([0.01, 0.3, 0.01, 0.3, 0.01, 0.2, 0.005, 0.1])
        f_l, f_r = ctl.feasible_forces(x)
        _, _, sd_l, sd_r = strut_kinematics(x, c)
        for f, sd in ((f_l, sd_l), (f_r, sd_r)):
            lo, hi = ck.force_interval(sd, c, kp)
            assert lo - 1e-9 * abs(lo) <= f <= hi + 1e-9 * abs(hi)
            area = ck.area_for_force(f, sd, c, kp)
            if abs(sd) >= params.control.velocity_threshold:  # the area's force is the chosen one
                assert hy.damping_force(area, sd, c) == pytest.approx(f, rel=1e-9, abs=1e-9)


def test_per_strut_is_the_papers_clip(plant):
    params = with_overrides(load_params(), {"control.inverter": "per_strut"})
    ctl = make_controller("fl_lqr", params, plant)
    rng = np.random.default_rng(5)
    for _ in range(50):
        x = plant.initial_state() + rng.normal(size=8) * 0.01
        assert ctl.feasible_forces(x) == ctl.force_demand(x)  # the raw demand: area_for_force clips it


def test_saturated_fraction_counts_the_demands_outside_the_box(plant):
    params = load_params()
    ctl = make_controller("fl_lqr", params, plant)
    k = ctl.kernel
    from susp_ros.engine.experiment import run
    from susp_ros.model.plant import STATE_NAMES

    result, metrics = run(params, "different_time", "fl_lqr")
    every = np.column_stack([result.columns[n] for n in STATE_NAMES])[:-1]
    assert metrics["saturated_fraction"] == ck.saturated_fraction(k.kind, np.ascontiguousarray(every), ctl.c,
                                                                   k.kp, k.gain)
    states = np.ascontiguousarray(every[::10])  # the states of a real run: some inside the box
    by_hand = 0
    for x in states:
        t_l, t_r = ctl.force_demand(x)
        _, _, sd_l, sd_r = strut_kinematics(x, ctl.c)
        (lo_l, hi_l), (lo_r, hi_r) = ck.force_interval(sd_l, ctl.c, k.kp), ck.force_interval(sd_r, ctl.c, k.kp)
        by_hand += not (lo_l <= t_l <= hi_l and lo_r <= t_r <= hi_r)
    assert ck.saturated_fraction(k.kind, np.ascontiguousarray(states), ctl.c, k.kp, k.gain) == by_hand / len(states)
    assert 0 < by_hand < len(states)
    passive = make_controller("passive", params, plant).kernel
    assert ck.saturated_fraction(passive.kind, states, ctl.c, passive.kp, passive.gain) == 0.0


def test_force_interval_and_the_clip_follow_the_damping_law(plant):
    # the box is the damping force at A_max and A_min (check valve open in compression), and a demand
    # outside it gets the nearer of the two settings (a non-dissipative one, the soft), from
    # hydraulics.damping_force directly
    params = load_params()
    ctl = make_controller("fl_lqr", params, plant)
    kp, c, va = ctl.kernel.kp, ctl.c, params.valve
    rng = np.random.default_rng(11)
    for sd in np.r_[rng.uniform(-1.0, 1.0, 200), -1e-3, 1e-3]:
        soft, hard = hy.damping_force(va.orifice_area_max, sd, c), hy.damping_force(va.orifice_area_min, sd, c)
        lo, hi = ck.force_interval(sd, c, kp)
        assert (lo, hi) == pytest.approx((min(soft, hard), max(soft, hard)), rel=1e-12)
        assert abs(hard) > abs(soft)  # the small orifice damps harder, either way
        for f, want in ((1.5 * hard, va.orifice_area_min), (0.5 * soft, va.orifice_area_max),
                        (-hard, va.orifice_area_max)):
            assert ck.area_for_force(f, sd, c, kp) == pytest.approx(want, rel=1e-12)
