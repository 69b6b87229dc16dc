"""bounded_hybrid controller: the law, the semiactive limits, the NaN guard, and the closed-loop claim.

The closed-loop tests run the tuned configuration (config/params.yaml) on both paper
scenarios with the compiled engine and check every target of the paper's Tables 2
and 3 (every entry below passive, by at least the paper's reduction where it gave
one), and that the strut-force bound is what buys the peak-acceleration entries.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from susp_ros.analysis.tables import target_verdicts
from susp_ros.control import CONTROLLERS, make_controller
from susp_ros.control.bounded_hybrid import TUNING_SPACE, BoundedHybridController
from susp_ros.engine.experiment import run
from susp_ros.model import hydraulics as hy
from susp_ros.model.params import ConfigError, with_overrides
from susp_ros.model.plant import static_forces, strut_kinematics
from susp_ros.model.scenarios import PAPER_SCENARIOS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def runs(params, plant):
    """(metrics of bounded_hybrid, metrics of passive) per paper scenario, tuned config."""
    return {
        s: (run(params, s, "bounded_hybrid", plant=plant)[1], run(params, s, "passive", plant=plant)[1])
        for s in PAPER_SCENARIOS
    }


def _random_states(n: int, seed: int, scale_factor: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.01, 0.3, 0.01, 0.3, 0.01, 0.2, 0.005, 0.1]) * scale_factor
    return rng.normal(size=(n, 8)) * scale


def _reference_demand(params, plant, x):
    """The law of the module docstring, written out again in NumPy (independent of the kernel)."""
    ctl, va, v = params.control, params.valve, params.vehicle
    a = v.half_track
    e_l, e_r, sd_l, sd_r = strut_kinematics(x, plant.c)
    fs = static_forces(x, plant.c)
    sd_roll = 0.5 * (sd_l - sd_r)
    out = []
    for sigma, e, sd, vw, f_s in ((1.0, e_l, sd_l, x[1], fs[0]), (-1.0, e_r, sd_r, x[3], fs[1])):
        k_nom = hy.damping_coefficient(va.nominal_orifice_area, sd, plant.c)
        f_lin = (
            ctl.bh_passive_scale * k_nom * sd * abs(sd)
            + ctl.bh_relative_damping * sd
            + sigma * ctl.bh_roll_relative_damping * sd_roll
            - ctl.bh_heave_skyhook * x[5]
            - sigma * ctl.bh_roll_skyhook * a * x[7]
            + ctl.bh_groundhook * vw
            + ctl.bh_deflection_stiffness * e
        )
        dfs = f_s - 0.5 * v.body_mass * v.gravity
        out.append(float(np.clip(dfs + f_lin, -ctl.bh_force_rebound, ctl.bh_force_compression) - dfs))
    return tuple(out)


def test_registered_and_compiled(params, plant):
    assert CONTROLLERS["bounded_hybrid"] is BoundedHybridController
    ctl = make_controller("bounded_hybrid", params, plant)
    assert ctl.kernel is not None  # runs in the compiled loop (test_fastloop checks it is bit-equal)


def test_kernel_matches_the_documented_law(params, plant):
    ctl = BoundedHybridController(params, plant)
    for x in _random_states(200, seed=11, scale_factor=3.0):
        np.testing.assert_allclose(ctl.desired_forces(x), _reference_demand(params, plant, x), rtol=1e-9, atol=1e-6)


def test_force_bound_holds_wherever_the_orifice_can_track(params, plant):
    """Where the demanded force is reachable, the total dynamic strut force stays within [-F_reb, F_comp]."""
    ctl = BoundedHybridController(params, plant)
    c = params.control
    f0 = 0.5 * params.vehicle.body_mass * params.vehicle.gravity
    checked = 0
    for x in _random_states(400, seed=12, scale_factor=3.0):
        fd = ctl.desired_forces(x)
        cmd = ctl.command(x)
        _, _, sd_l, sd_r = strut_kinematics(x, plant.c)
        fs = static_forces(x, plant.c)
        for i, (sd, area) in enumerate(zip((sd_l, sd_r), cmd.areas_m2, strict=True)):
            applied = hy.damping_force(area, sd, plant.c)
            if abs(sd) > 1e-3 and math.isclose(applied, fd[i], rel_tol=1e-6, abs_tol=1e-3):
                total = fs[i] - f0 + applied
                assert -c.bh_force_rebound - 1e-6 <= total <= c.bh_force_compression + 1e-6
                checked += 1
    assert checked > 50


@pytest.mark.parametrize("scale_factor", [0.1, 1.0, 5.0])
def test_dissipative_and_within_limits(params, plant, scale_factor):
    ctl = BoundedHybridController(params, plant)
    va = params.valve
    for x in _random_states(300, seed=13, scale_factor=scale_factor):
        cmd = ctl.command(x)
        assert not cmd.fallback
        _, _, sd_l, sd_r = strut_kinematics(x, plant.c)
        for area, sd, u in zip(cmd.areas_m2, (sd_l, sd_r), cmd.u, strict=True):
            assert va.orifice_area_min <= area <= va.orifice_area_max
            fd = hy.damping_force(area, sd, plant.c)
            assert fd * sd >= 0.0 and u * sd >= 0.0 and math.isfinite(u)


def test_no_nan_near_zero_strut_rate(params, plant):
    ctl = BoundedHybridController(params, plant)
    va = params.valve
    for tiny in (0.0, 1e-15, -1e-12, 1e-9, 5e-5, -5e-5, 1e-4, -1e-4):
        for offsets in ((0.001, -0.001, 0.0005, 0.0002), (0.05, 0.04, -0.01, 0.003), (0.0, 0.0, 0.0, 0.0)):
            x = np.array([offsets[0], tiny, offsets[1], -tiny, offsets[2], 0.0, offsets[3], 0.0])
            x[5] = x[1] if tiny else 0.0  # body moving with the wheel: s_dot ~ 0 with a nonzero skyhook term
            cmd = ctl.command(x)
            for area, u in zip(cmd.areas_m2, cmd.u, strict=True):
                assert math.isfinite(area) and math.isfinite(u)
                assert va.orifice_area_min <= area <= va.orifice_area_max


def test_nonfinite_state_is_passive_and_counted(params, plant):
    ctl = BoundedHybridController(params, plant)
    for i, bad in enumerate((np.nan, np.inf, -np.inf)):
        x = np.zeros(8)
        x[i + 4] = bad
        cmd = ctl.command(x)
        assert cmd.fallback and cmd.areas_m2 == (params.valve.nominal_orifice_area,) * 2 and cmd.u == (0.0, 0.0)
    assert ctl.nonfinite_states == 3


def test_parameters_are_validated(params):
    with pytest.raises(ConfigError, match="control.bh_force_compression"):
        with_overrides(params, {"control.bh_force_compression": -1.0})
    with pytest.raises(ConfigError, match="control.bh_heave_skyhook"):
        with_overrides(params, {"control.bh_heave_skyhook": -5.0})
    for key, lo, hi in TUNING_SPACE:  # the search box lies inside the config rules
        with_overrides(params, {key: lo})
        with_overrides(params, {key: hi})


@pytest.mark.parametrize("scenario", PAPER_SCENARIOS)
def test_tuned_configuration_meets_every_target(runs, scenario):
    """Every entry of the paper's table below passive, by the paper's reduction where it reported one."""
    metrics, passive = runs[scenario]
    verdicts = target_verdicts(metrics, passive, scenario)
    assert len(verdicts) == (6 if scenario == "same_time" else 10)
    failed = [(v["metric"], v["kind"], round(v["change_pct"], 2), v["required_pct"]) for v in verdicts if not v["met"]]
    assert not failed
    # ... and with the margin the tuning reported (report/tuning_bounded_hybrid.json), to 0.05 %.
    doc = json.loads((ROOT / "report" / "tuning_bounded_hybrid.json").read_text())
    claimed = {(e["scenario"], e["metric"], e["kind"]): e["change_pct"] for e in doc["entries"]}
    for v in verdicts:
        assert v["change_pct"] == pytest.approx(claimed[(scenario, v["metric"], v["kind"])], abs=0.05)


def test_force_bound_is_what_cuts_the_peaks(params, plant, runs):
    """Without the bound (F_comp, F_reb huge) the same law loses the peak-acceleration targets."""
    unbounded = with_overrides(params, {"control.bh_force_compression": 1e9, "control.bh_force_rebound": 1e9})
    lost = []
    for s in PAPER_SCENARIOS:
        m = run(unbounded, s, "bounded_hybrid", plant=plant)[1]
        lost += [(s, v["metric"]) for v in target_verdicts(m, runs[s][1], s) if not v["met"] and v["kind"] == "max"]
    assert ("different_time", "roll_acceleration") in lost or ("different_time", "body_acceleration") in lost


@pytest.mark.slow
def test_tune_script_runs_for_the_controller(tmp_path):
    """python -m susp_ros.tune --controller bounded_hybrid: small seeded search, two runs give the same result."""
    from susp_ros.apps import tune

    docs = []
    for i in range(2):
        out = tmp_path / f"r{i}"
        args = ["--controller", "bounded_hybrid", "--samples", "3", "--refine", "0", "--seed", "4", "--out", str(out)]
        assert tune.main(args) == 0
        docs.append(json.loads((out / "tuning_bounded_hybrid.json").read_text()))
        assert (out / "tradeoff_bounded_hybrid.png").stat().st_size > 0
    assert docs[0]["values"] == docs[1]["values"] and docs[0]["objective"] == docs[1]["objective"]
    assert docs[0]["evaluations"] == 4 and set(docs[0]["values"]) == {k for k, _, _ in TUNING_SPACE}


def test_symmetric_road_gives_no_roll(params, plant):
    """same_time excites heave only; the law treats both struts alike, so theta stays exactly 0."""
    result, _ = run(params, "same_time", "bounded_hybrid", plant=plant)
    assert np.max(np.abs(result["theta"])) == 0.0 and np.max(np.abs(result["z_b"])) > 1e-3
