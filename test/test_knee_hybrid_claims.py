"""The claims made for knee_hybrid hold for the shipped configuration.

- report/robustness/ (the study the README's verdict comes from) is the study of the shipped
  parameters: cases the design never saw, re-run now, equal the committed rows.
- The shipped values are the design report/design_knee_hybrid.json names, and the bump margin
  recorded for it is what the offline engine gives on the paper's two bumps with them.
- The Pareto front of the design rounds is a front (no design on it beats another on both
  axes), and the shipped design follows the stated selection rule.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from susp_ros.analysis.tables import target_verdicts
from susp_ros.engine import study
from susp_ros.engine.experiment import run
from susp_ros.model.params import load_params
from susp_ros.model.scenarios import PAPER_SCENARIOS
from susp_ros.studies.store import read_sweep

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "report" / "design_knee_hybrid.json"
#: Validation cases outside config/studies/design.yaml: seed 2 or 3, the 12 t body, 10 or 20 m/s, the 10 ms valve.
UNSEEN = [
    {"scenario": "iso8608:B:2", "road.speed": 10.0, "vehicle.body_mass": 12000.0, "valve.time_constant": 0.01},
    {"scenario": "iso8608:D:3", "road.speed": 20.0, "vehicle.body_mass": 12000.0, "valve.time_constant": 0.0},
]
COLUMNS = ("wk_rms_body_acceleration", "dynamic_tire_load_rms_ratio.max", "peak_strut_travel_ratio",
           "wheel_lift_off_count", "body_acceleration.rms")


@pytest.fixture(scope="module")
def committed_rows():
    rows, _ = read_sweep(ROOT / "report" / "robustness" / "robustness.parquet")
    return rows


@pytest.mark.parametrize("case", UNSEEN, ids=lambda c: f"{c['scenario']}@{c['road.speed']}")
@pytest.mark.parametrize("controller", ["knee_hybrid", "passive"])
def test_the_committed_study_is_the_study_of_the_shipped_parameters(committed_rows, case, controller):
    spec = {"scenario": case["scenario"], "controller": controller, "road.duration": 20.0,
            "vehicle.tire_contact": "unilateral", **{k: v for k, v in case.items() if k != "scenario"}}
    match = [r for r in committed_rows if all(r.get(k) == v for k, v in spec.items())]
    assert len(match) == 1, spec
    fresh = study.run_one(load_params(), spec)
    assert fresh["error"] is None
    for col in COLUMNS:
        assert fresh[col] == pytest.approx(match[0][col], rel=1e-9, abs=1e-12), col


def test_the_design_s_bump_margin_is_the_shipped_law_s():
    doc = json.loads(DESIGN.read_text())["shipped"]
    p = load_params()
    # the params file holds 6 significant digits of the design's values
    assert doc["values"] == {k: pytest.approx(getattr(p.control, k.split(".")[1]), rel=1e-5) for k in doc["values"]}
    worst = []
    for s in PAPER_SCENARIOS:
        law, passive = run(p, s, "knee_hybrid")[1], run(p, s, "passive")[1]
        worst += [v["change_pct"] - v["required_pct"] for v in target_verdicts(law, passive, s)]
    assert max(worst) == pytest.approx(doc["bump_margin"], abs=0.1)


def test_the_reported_front_is_a_front_and_the_shipped_design_follows_the_rule():
    doc = json.loads(DESIGN.read_text())
    front = doc["front"]
    assert len(front) >= 2
    eligible = [f for f in front if f["bump_margin"] <= 25.0]
    assert doc["shipped"] == min(eligible, key=lambda f: f["mean_wk_change_pct"])
    for a in front:
        for b in front:
            if a is not b:
                assert not (b["bump_margin"] <= a["bump_margin"] and b["mean_wk_change_pct"] <= a["mean_wk_change_pct"])
