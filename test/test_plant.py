"""Plant model: equilibrium, energy, symmetry, integrator accuracy, connection stiffness, end stops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from susp_ros.control import make_controller
from susp_ros.engine.experiment import run
from susp_ros.engine.simulate import simulate
from susp_ros.model import hydraulics as hy
from susp_ros.model.params import with_overrides
from susp_ros.model.plant import Plant, roll_stiffness, static_equilibrium
from susp_ros.model.scenarios import make_road


@pytest.mark.parametrize("topology", ["connected", "independent"])
@pytest.mark.parametrize("overrides", [{}, {"gas.precharge_pressure": 7.0e6, "vehicle.body_mass": 9000.0}])
def test_static_equilibrium_is_at_rest(params, topology, overrides):
    p = with_overrides(params, {"gas.topology": topology, **overrides})
    plant = Plant(p)
    for area in (p.valve.orifice_area_min, p.valve.nominal_orifice_area, p.valve.orifice_area_max):
        acc = plant.derivative(np.zeros(8), (area, area), (0.0, 0.0))
        assert np.max(np.abs(acc)) < 1e-9


def test_equilibrium_offsets_match_model_md(params):
    eq = static_equilibrium(params)
    # docs/model.md 3: tire static deflection (m_w g + m_b g / 2) / K_t ~ 21 mm.
    assert eq.wheel_z_m == pytest.approx(-(500 * 9.81 + 6000 * 9.81) / 3.0e6)
    # P0 (A1 - A2) differs from m_b g / 2 by about 14 N, so the strut sits slightly compressed.
    net_area = params.bore_area - params.annulus_area
    assert abs(params.gas.precharge_pressure * net_area - 6000 * 9.81) == pytest.approx(14.0, abs=1.0)
    assert 0 < eq.compression_m < 1e-4


def test_energy_conserved_without_damping_and_road(params):
    """Damping off (no pipe friction, huge orifice), flat road: energy is a constant of motion."""
    p = with_overrides(params, {"valve.friction_factor": 0.0})
    plant = Plant(p)
    x = np.array([0.004, -0.05, -0.003, 0.08, 0.01, 0.0, 0.004, 0.02])
    e0 = plant.energy(x) - plant.energy(np.zeros(8))
    huge_area = (1.0, 1.0)  # orifice term (rho/2) A2^3 / (c_z A)^2 ~ 3e-5 N s^2/m^2: negligible
    worst = 0.0
    for _ in range(2000):  # 2 s
        x = plant.step(x, huge_area, (0.0, 0.0), (0.0, 0.0))
        worst = max(worst, abs(plant.energy(x) - plant.energy(np.zeros(8)) - e0))
    assert e0 > 10.0
    assert worst / e0 < 1e-6, f"energy drift {worst / e0:.2e} of the initial energy"


def test_damping_dissipates(params):
    plant = Plant(params)
    x = np.array([0.004, -0.05, -0.003, 0.08, 0.01, 0.0, 0.004, 0.02])
    area = params.valve.nominal_orifice_area
    energies = [plant.energy(x)]
    for _ in range(500):
        x = plant.step(x, (area, area), (0.0, 0.0), (0.0, 0.0))
        energies.append(plant.energy(x))
    assert np.all(np.diff(energies) <= 1e-6)


@pytest.mark.parametrize("controller", ["passive", "fl_lqr", "skyhook"])
def test_same_time_gives_zero_roll(params, controller):
    result, _ = run(params, "same_time", controller)
    assert np.max(np.abs(result["theta"])) < 1e-12
    assert np.max(np.abs(result["ddtheta"])) < 1e-9
    assert np.max(np.abs(result["z_b"])) > 1e-3  # and the body did move


def _reference_solution(plant: Plant, road_l, road_r, times, areas_per_period):
    """solve_ivp (DOP853, rtol 1e-10) period by period with the same held areas and road ramps."""
    x = np.zeros(8)
    out = [x]
    period = times[1] - times[0]
    for k in range(len(times) - 1):
        a = areas_per_period[k]
        r0 = (road_l[k], road_r[k])
        slope = ((road_l[k + 1] - r0[0]) / period, (road_r[k + 1] - r0[1]) / period)

        def f(t, y, a=a, r0=r0, slope=slope, t0=times[k]):
            dt = t - t0
            return plant.derivative(y, a, (r0[0] + slope[0] * dt, r0[1] + slope[1] * dt))

        sol = solve_ivp(f, (times[k], times[k + 1]), x, method="DOP853", rtol=1e-10, atol=1e-13)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("controller", ["passive", "fl_lqr"])
def test_integrator_matches_solve_ivp(params, controller):
    """Fixed-step RK4 with the project's substeps vs scipy at rtol 1e-10: body heave within 1e-6 m.

    Covers the first bump of different_time (0.4-1.0 s of the run, where all the action is,
    plus the start of the second impact) with the controller's areas held per period.
    """
    p = with_overrides(params, {"road.first_bump_time": 0.05, "road.second_bump_time": 0.35})
    plant = Plant(p)
    ctl = make_controller(controller, p, plant)
    road = make_road(p, "different_time")
    result = simulate(plant, ctl, road, 0.6)
    areas = list(zip(result["area_l"], result["area_r"], strict=True))
    ref = _reference_solution(plant, result["z_lr"], result["z_rr"], result["t"], areas)
    err = np.max(np.abs(ref[:, 4] - result["z_b"]))
    assert np.max(np.abs(result["z_b"])) > 1e-3
    assert err < 1e-6, f"body displacement error {err:.2e} m"
    assert np.max(np.abs(ref[:, 6] - result["theta"])) < 1e-6


def test_connection_raises_roll_stiffness_as_analysed(params):
    """Roll stiffness 2 a^2 (n P / V) (A1 +- A2)^2: '+' connected, '-' independent (docs/model.md 2)."""
    connected = roll_stiffness(params)
    independent = roll_stiffness(with_overrides(params, {"gas.topology": "independent"}))
    eq = static_equilibrium(params)
    net = params.bore_area - params.annulus_area
    vol = params.gas.gas_volume - net * eq.compression_m
    base = 2 * params.vehicle.half_track**2 * params.gas.polytropic_exponent * eq.pressure_pa / vol
    assert connected > 3.0 * independent
    assert connected == pytest.approx(base * (params.bore_area + params.annulus_area) ** 2, rel=1e-5)
    assert independent == pytest.approx(base * net**2, rel=1e-5)


def test_damping_coefficient_round_trip(params):
    plant = Plant(params)
    for sd in (-0.5, -0.01, 0.003, 0.4):
        for area in np.geomspace(params.valve.orifice_area_min, params.valve.orifice_area_max, 7):
            k = hy.damping_coefficient(area, sd, plant.c)
            assert hy.area_for_coefficient(k, sd, plant.c) == pytest.approx(area, rel=1e-9)


def test_reynolds_friction_is_finite_and_continuous(params):
    p = with_overrides(params, {"valve.friction_model": "reynolds"})
    plant = Plant(p)
    area = p.valve.nominal_orifice_area
    forces = [hy.damping_force(area, sd, plant.c) for sd in np.linspace(-0.2, 0.2, 401)]
    assert all(math.isfinite(f) for f in forces)
    assert hy.damping_force(area, 0.0, plant.c) == 0.0
    result, metrics = run(p, "different_time", "passive", duration_s=2.0)
    assert np.all(np.isfinite(result["z_b"]))


@pytest.mark.parametrize("scenario", ["step:0.2", "step:0.4", "step:-0.35", "iso8608:H:3"])
@pytest.mark.parametrize("controller", ["passive", "fl_lqr"])
def test_extreme_roads_stay_finite_and_end_stops_hold(params, scenario, controller):
    """A 0.2 m step stays inside the stroke (the gas spring stiffens); 0.4 m, -0.35 m and class H reach
    the end stops; nothing becomes NaN and no gas volume is crushed."""
    result, metrics = run(params, scenario, controller, duration_s=2.0)
    for name, col in result.columns.items():
        assert np.all(np.isfinite(col)), name
    if scenario != "step:0.2":
        assert metrics["peak_strut_travel_ratio"] > 1.0  # the end stop was reached
    assert metrics["peak_strut_travel_ratio"] < 1.5  # and it held
    assert np.all(result["p_l"] > 0)


def test_unloaded_start_drops_about_20_mm(params):
    p = with_overrides(params, {"sim.initial_condition": "unloaded_tires"})
    result, _ = run(p, "same_time", "passive", duration_s=0.4)
    eq = static_equilibrium(p)
    assert result["z_b"][0] == pytest.approx(-eq.body_z_m)
    assert -eq.body_z_m == pytest.approx(0.0213, abs=0.001)


def test_parameters_without_a_finite_equilibrium_are_a_config_error(params):
    from susp_ros.model.params import ConfigError

    # a rod so thin next to the bore that the net piston area rounds to 0
    with pytest.raises(ConfigError, match="static equilibrium"):
        Plant(with_overrides(params, {"strut.rod": 2.5e-10}))


def test_a_diverging_run_is_a_one_line_user_error(params):
    from susp_ros.engine.experiment import DivergedError

    # 18 000 times the body mass: the state leaves the finite numbers in the first period
    absurd = with_overrides(params, {"vehicle.body_mass": 2.2e8, "road.duration": 0.05})
    with pytest.raises(DivergedError, match=r"same_time/passive diverged: state \w+ is not finite from t = "):
        run(absurd, "same_time", "passive")
