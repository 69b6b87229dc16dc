"""python -m susp_ros.tune --objective robust / no_worse: the score of a candidate law over a design
study (bump targets and road targets together), recomputed here from runs of the same specs."""

from __future__ import annotations

import json

import pytest

from susp_ros.analysis.tables import target_verdicts
from susp_ros.apps import tune
from susp_ros.engine import study
from susp_ros.model.params import load_params

DESIGN = """\
controllers: [passive]
grids:
  roads:
    roads: {classes: [C], seeds: [1]}
    set: {road.duration: 2.0, road.speed: [10.0, 20.0], vehicle.tire_contact: unilateral}
  bumps:
    scenarios: [same_time]
"""


def _row(spec: dict) -> dict:
    row = study.run_one(load_params(), spec)
    assert row["error"] is None, row["error"]
    return row


@pytest.mark.slow
@pytest.mark.parametrize(("controller", "objective"), [("knee_hybrid", "robust"), ("fl_lqr", "no_worse")])
def test_the_score_is_the_worst_target_margin_of_the_design_runs(tmp_path, controller, objective):
    design = tmp_path / "design.yaml"
    design.write_text(DESIGN)
    out = tmp_path / "out"
    args = ["--controller", controller, "--objective", objective, "--design", str(design), "--samples", "0",
            "--refine", "0", "--workers", "1", "--out", str(out)]
    assert tune.main(args) == 0
    doc = json.loads((out / f"tuning_{controller}_{objective}.json").read_text())
    p = load_params()
    if controller == "fl_lqr":
        values = {"control.q": list(p.control.q), "control.r": list(p.control.r)}
        assert doc["q"] == pytest.approx(values["control.q"], rel=1e-9)
    else:
        values = doc["values"]
        space = tune.tunable_controllers()[controller]
        assert values == {k: pytest.approx(getattr(p.control, k.split(".")[1])) for k, _, _ in space}
    limit = {"robust": (0.85, 0.95, 1.0), "no_worse": (1.0, 1.0, 1.0)}[objective]
    margins, wk = [], []
    for speed in (10.0, 20.0):
        spec = {"scenario": "iso8608:C:1", "road.duration": 2.0, "road.speed": speed,
                "vehicle.tire_contact": "unilateral"}
        law, base = _row({**spec, "controller": controller, **values}), _row({**spec, "controller": "passive"})
        cols = ("wk_rms_body_acceleration", "dynamic_tire_load_rms_ratio.max", "peak_strut_travel_ratio")
        m = [100 * (law[c] / base[c]) - 100 * lim for c, lim in zip(cols, limit, strict=True)]
        n_law, n_base = law["wheel_lift_off_count"], base["wheel_lift_off_count"]
        m.append(100 * (n_law - n_base) / max(n_base, 1))
        margins.append(max(m))
        wk.append(100 * (law[cols[0]] / base[cols[0]] - 1))
    bump_law = study.unflatten(_row({"scenario": "same_time", "controller": controller, **values}))
    bump_passive = study.unflatten(_row({"scenario": "same_time", "controller": "passive"}))
    bump = max(v["change_pct"] - v["required_pct"] for v in target_verdicts(bump_law, bump_passive, "same_time"))
    assert doc["road_worst_margin"] == pytest.approx(max(margins), rel=1e-7)
    assert doc["bump_margin"] == pytest.approx(bump, rel=1e-7)
    assert doc["mean_wk_change_pct"] == pytest.approx(sum(wk) / 2, rel=1e-7)
    shortfall = sum(max(0.0, m) for m in margins) / 2
    bump_term = 0.0 if objective == "no_worse" else 0.25 * max(0.0, bump)
    assert doc["objective"] == pytest.approx(shortfall + bump_term + 0.1 * sum(wk) / 2, rel=1e-7)
    assert len(doc["road_cases"]) == 2 and len(doc["front"]) == 1
    assert (out / f"front_{controller}.png").stat().st_size > 0
