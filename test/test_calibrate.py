"""python -m susp_ros.calibrate: the J range, and a fit that is reproducible and consistent with its report."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from susp_ros.apps import calibrate as calibrate_module
from susp_ros.model.params import load_params, with_overrides

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def calibrate():
    return calibrate_module


def test_roll_inertia_range_is_the_bar_to_the_corners(calibrate):
    p = load_params()
    lo, hi = calibrate.roll_inertia_range(p)
    m, a = p.vehicle.body_mass, p.vehicle.half_track
    assert lo == pytest.approx(m * (2 * a) ** 2 / 12)  # the paper's printed J for its m_b and a
    assert lo == pytest.approx(calibrate.PAPER_ROLL_INERTIA)  # m_b and a are the paper's
    assert hi == pytest.approx(m * (1.25**2 + 1.0**2))
    box = m * (2.5**2 + 2.0**2) / 12  # a uniform box of the body section lies inside
    assert lo < box < hi


def test_fit_is_reproducible_inside_its_bounds_and_reports_its_own_objective(calibrate):
    params = load_params()
    first = calibrate.calibrate(params, grid=2, maxfev=8)
    again = calibrate.calibrate(params, grid=2, maxfev=8)
    assert first == again  # no randomness: the same inputs give the same values
    values, value, evals = first
    assert set(values) == set(calibrate.KEYS) and evals >= 8
    lo, hi = calibrate.roll_inertia_range(params)
    assert lo <= values["vehicle.roll_inertia"] <= hi
    assert calibrate.SPEED_RANGE[0] <= values["road.speed"] <= calibrate.SPEED_RANGE[1]
    assert value == pytest.approx(calibrate.objective(params, values), rel=1e-12)
    # the objective is the sum over the 16 entries, recomputed by hand from the runs: each printed
    # value stands for +- half a unit of its last decimal, and an entry inside that counts 0
    entries = calibrate.all_entries(params, values)
    assert len(entries) == 16

    def by_hand(model: float, printed: str) -> float:
        half = 0.5 * 10.0 ** -len(printed.split(".")[1])
        lo, hi = float(printed) - half, float(printed) + half
        return math.log(model / hi) ** 2 if model > hi else math.log(model / lo) ** 2 if model < lo else 0.0

    assert value == pytest.approx(sum(by_hand(m, p) for *_, m, p in entries), rel=1e-9)
    # and no worse than the grid's corners it started from
    corner = {"road.speed": calibrate.SPEED_RANGE[0], "valve.check_valve_area": calibrate.AREA_RANGE[0],
              "vehicle.roll_inertia": lo}
    assert value <= calibrate.objective(params, corner)


def test_orifice_variant_moves_the_control_range_with_the_nominal_area(calibrate):
    params = load_params()
    values, value, _ = calibrate.calibrate(params, keys=calibrate.ORIFICE_KEYS, grid=2, maxfev=6)
    assert set(values) == {*calibrate.ORIFICE_KEYS, "valve.orifice_area_min", "valve.orifice_area_max"}
    area = values["valve.nominal_orifice_area"]
    assert 0.25 * 1.41e-5 <= area <= 3.0 * 1.41e-5  # around the sister study's passive orifice
    # the control range moves with it, at docs/model.md 7's multiples
    assert values["valve.orifice_area_min"] == pytest.approx(0.2 * area)
    assert values["valve.orifice_area_max"] == pytest.approx(3.0 * area)
    assert value == pytest.approx(calibrate.objective(params, values), rel=1e-12)
    # A_nominal is the passive damper: a smaller one damps harder, so the struts travel less over the bump
    # and pass more of its impact to the body
    soft = calibrate.all_entries(params, {"valve.nominal_orifice_area": 2e-5})
    hard = calibrate.all_entries(params, {"valve.nominal_orifice_area": 7e-6})
    assert hard[5][:3] == ("Table 2", "suspension_deflection", "max") and hard[5][3] < soft[5][3]
    assert hard[3][:3] == ("Table 2", "body_acceleration", "max") and hard[3][3] > soft[3][3]


def test_paper_variant_holds_the_paper_j(calibrate, tmp_path):
    params = load_params()
    values, _, _ = calibrate.calibrate(params, {"vehicle.roll_inertia": 4000.0}, grid=2, maxfev=6)
    assert values["vehicle.roll_inertia"] == 4000.0
    config = tmp_path / "params.yaml"
    config.write_text((ROOT / "config" / "params.yaml").read_text())
    target = tmp_path / "params_paper_j.yaml"
    calibrate.write_paper_variant(config, target, values)
    written = load_params(target)
    assert written.vehicle.roll_inertia == 4000.0
    assert written == with_overrides(params, {k: float(f"{v:.6g}") for k, v in values.items()})
    assert "paper's printed value" in target.read_text()
