"""A tire that can leave the road (``vehicle.tire_contact: unilateral``) and the paper's linear one.

Off the road a wheel feels only gravity and its strut: m_w z''_w = -m_w g - F_strut, whatever
K_t. On the road both tires push K_t (z_r - z_w) (absolute heights); only the linear one also
pulls. The checks take the strut force from the row and the heights from the state, so they
hold the engine's tire force against the equation, not against its own code.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_metrics import DT, KT, STATIC, _series

from susp_ros.control import make_controller
from susp_ros.engine.experiment import run
from susp_ros.engine.simulate import simulate
from susp_ros.model.metrics import compute_metrics
from susp_ros.model.params import ConfigError, load_params, with_overrides
from susp_ros.model.plant import Plant

LIFT_M = 0.05  # the drop start: wheels this far above the unloaded tire, struts at equilibrium


class _Flat:
    impact_starts_s = ()

    def heights(self, t):
        t = np.asarray(t, dtype=float)
        return np.zeros_like(t), np.zeros_like(t)


def _plant(contact: str, **extra) -> Plant:
    return Plant(with_overrides(load_params(), {"vehicle.tire_contact": contact, **extra}))


def _drop(plant: Plant, duration_s: float = 0.3):
    """Passive, flat road, from the wheels and the body lifted so that each tire is LIFT_M clear of the
    road with its strut at its equilibrium compression: the wheels start in the air."""
    x0 = np.zeros(8)
    x0[[0, 2, 4]] = -plant.eq.wheel_z_m + LIFT_M  # equilibrium coordinates: absolute z_w = LIFT_M
    ctl = make_controller("passive", plant.params, plant)
    return simulate(plant, ctl, _Flat(), duration_s, x0=x0)


def _absolute_wheels(plant: Plant, result) -> tuple[np.ndarray, np.ndarray]:
    return result["z_lw"] + plant.eq.wheel_z_m, result["z_rw"] + plant.eq.wheel_z_m


def _wheel_accelerations_expected(plant: Plant, result, unilateral: bool) -> list[np.ndarray]:
    """m_w z''_w = F_tire - F_strut - m_w g with F_tire = K_t (z_r - z_w), cut at 0 when unilateral."""
    v = plant.params.vehicle
    out = []
    for z_w, z_r, f in zip(_absolute_wheels(plant, result), (result["z_lr"], result["z_rr"]),
                           (result["f_l"], result["f_r"]), strict=True):
        tire = v.tire_stiffness * (z_r - z_w)
        if unilateral:
            tire = np.where(z_w > z_r, 0.0, tire)
        out.append((tire - f) / v.wheel_mass - v.gravity)
    return out


def test_a_dropped_wheel_flies_ballistically_until_it_lands():
    plant = _plant("unilateral")
    result = _drop(plant)
    v = plant.params.vehicle
    z_lw, z_rw = _absolute_wheels(plant, result)
    airborne = z_lw > 0.0
    assert airborne[0] and not airborne[-1]  # it started in the air and came down
    flight = np.flatnonzero(airborne)
    landed = int(np.flatnonzero(~airborne)[0])
    assert flight[0] == 0 and flight[-1] == landed - 1  # one flight, from the start to the landing
    # in the air: gravity and the strut, nothing from the tire
    ballistic = -v.gravity - result["f_l"][airborne] / v.wheel_mass
    np.testing.assert_allclose(result["ddz_lw"][airborne], ballistic, rtol=1e-12, atol=1e-9)
    # at the start the strut, at rest at its equilibrium compression, carries half the body
    assert result["ddz_lw"][0] == pytest.approx(-v.gravity * (1.0 + v.body_mass / (2.0 * v.wheel_mass)), rel=1e-9)
    # the whole run, in the air and on the road, both wheels
    for got, expect in zip((result["ddz_lw"], result["ddz_rw"]),
                           _wheel_accelerations_expected(plant, result, True), strict=True):
        np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-6)
    # the flight time of the metrics is the time the state was above the road
    metrics = compute_metrics(result.columns, dt_s=plant.period_s, impact_starts_s=(),
                              static_tire_load_n=plant.params.static_tire_load_n,
                              tire_stiffness_n_per_m=v.tire_stiffness, stroke_limit_m=plant.params.strut.stroke_limit,
                              tire_contact="unilateral")
    assert metrics["lift_off_time_s"]["left"] == pytest.approx(landed * plant.period_s)
    assert metrics["lift_off_time_s"]["right"] == pytest.approx(np.count_nonzero(z_rw > 0.0) * plant.period_s)
    assert metrics["min_tire_load_n"] >= 0.0 and metrics["wheel_lift_off_count"] >= 2


def test_the_linear_tire_pulls_the_lifted_wheel_down():
    """The same drop with the paper's tire: from t = 0 the tire pulls with K_t (0 - z_w) < 0."""
    plant = _plant("linear")
    result = _drop(plant)
    for got, expect in zip((result["ddz_lw"], result["ddz_rw"]),
                           _wheel_accelerations_expected(plant, result, False), strict=True):
        np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-6)
    v = plant.params.vehicle
    ballistic0 = -v.gravity - result["f_l"][0] / v.wheel_mass
    assert result["ddz_lw"][0] == pytest.approx(ballistic0 - v.tire_stiffness * LIFT_M / v.wheel_mass, rel=1e-12)
    unilateral = _drop(_plant("unilateral"))
    assert unilateral["ddz_lw"][0] == pytest.approx(ballistic0, rel=1e-12)  # same state, no pull
    assert np.max(np.abs(unilateral["z_lw"] - result["z_lw"])) > 1e-3


@pytest.mark.parametrize("controller", ["passive", "skyhook"])
def test_iso_e_at_30_mps_the_unilateral_tire_never_pulls(controller):
    """ISO 8608 class E at 30 m/s: the linear tire goes deep into tension (-200 kN and below), the
    unilateral one never below 0, its wheels fly for a measured time, and in the air the wheel
    acceleration is gravity and strut alone."""
    linear_p = with_overrides(load_params(), {"road.speed": 30.0})
    unilateral_p = with_overrides(linear_p, {"vehicle.tire_contact": "unilateral"})
    _, linear = run(linear_p, "iso8608:E:1", controller)
    result, metrics = run(unilateral_p, "iso8608:E:1", controller)
    assert linear["min_tire_load_n"] < -1e5 and linear["wheel_lift_off_count"] > 10
    assert "lift_off_time_s" not in linear  # the bump tables' metrics keep their keys
    assert metrics["min_tire_load_n"] >= 0.0
    assert metrics["wheel_lift_off_count"] > 10
    plant = Plant(unilateral_p)
    z_lw, z_rw = _absolute_wheels(plant, result)
    for side, z_w, z_r in (("left", z_lw, result["z_lr"]), ("right", z_rw, result["z_rr"])):
        airborne = z_w > z_r
        assert metrics["lift_off_time_s"][side] == pytest.approx(np.count_nonzero(airborne) * plant.period_s)
        assert metrics["lift_off_time_s"][side] > 0.1
    for got, expect in zip((result["ddz_lw"], result["ddz_rw"]),
                           _wheel_accelerations_expected(plant, result, True), strict=True):
        np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-6)


def test_unilateral_metrics_clip_the_tire_load_at_zero():
    """A hand-built series: the left wheel 2 static deflections above the road for 10 samples."""
    s = _series()
    s["z_lw"][100:110] = 2 * STATIC / KT
    kwargs = {"dt_s": DT, "impact_starts_s": (), "static_tire_load_n": STATIC, "tire_stiffness_n_per_m": KT,
              "stroke_limit_m": 0.05}
    linear = compute_metrics(s, **kwargs)
    m = compute_metrics(s, **kwargs, tire_contact="unilateral")
    assert linear["min_tire_load_n"] == pytest.approx(-STATIC) and m["min_tire_load_n"] == 0.0
    assert m["wheel_lift_off_count"] == linear["wheel_lift_off_count"] == 1
    assert m["lift_off_time_s"] == {"left": pytest.approx(10 * DT), "right": 0.0}
    # dynamic load: -static for 10 of 2000 samples (the linear tire: -2 static)
    assert m["dynamic_tire_load_rms_ratio"]["left"] == pytest.approx(np.sqrt(10 / 2000))
    assert linear["dynamic_tire_load_rms_ratio"]["left"] == pytest.approx(2 * np.sqrt(10 / 2000))
    with pytest.raises(ValueError, match="tire_contact"):
        compute_metrics(s, **kwargs, tire_contact="glued")


def test_tire_contact_outside_its_choices_is_refused_by_name():
    with pytest.raises(ConfigError, match=r"^vehicle\.tire_contact: must be one of linear, unilateral"):
        with_overrides(load_params(), {"vehicle.tire_contact": "glued"})
