"""A tuned law's designs against the bound (``python -m susp_ros.bound designs``): the front is the
non-dominated set; G is (J_passive - J) / (J_passive - J_bound) of the stored bound; on the committed
bound folder the shipped design's G is the one the bound study stored, its ideal-valve bump margin
the robustness study's, its design-road Wk change an engine run's; bad input and a folder scored
under another config are refused in one line with nothing written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, assert_one_line_error, run_cli

from susp_ros.apps.config_edit import update_params_file
from susp_ros.engine.experiment import run
from susp_ros.errors import UserError
from susp_ros.model.params import load_params, with_overrides
from susp_ros.studies import designs as ds

TUNING = ROOT / "report" / "tuning_preview_mpc_robust.json"
BOUND = ROOT / "report" / "bound"
TINY_DESIGN = """\
controllers: [passive]
grids:
  roads:
    roads:
      classes: [C]
      seeds: [1]
    set:
      road.duration: 1.0
      road.speed: [15.0]
      vehicle.tire_contact: unilateral
"""


def _objs(p):
    return {"bump_worst_margin_pct": p[0], "mean_wk_change_pct": p[1], "worst_g": p[2]}


def test_the_front_is_every_design_no_other_beats_on_all_three() -> None:
    rng = np.random.default_rng(3)
    pts = [_objs(tuple(rng.integers(0, 4, 3).astype(float))) for _ in range(40)] + [_objs((None, 1.0, 0.5))]
    got = ds.front(pts)

    def better_or_equal(a, b):  # a at least as good as b on all three (bump and Wk lower, G higher)
        return (a["bump_worst_margin_pct"] <= b["bump_worst_margin_pct"] and a["mean_wk_change_pct"]
                <= b["mean_wk_change_pct"] and a["worst_g"] >= b["worst_g"])

    valid = [i for i, p in enumerate(pts) if p["bump_worst_margin_pct"] is not None]
    want = [i for i in valid if not any(better_or_equal(pts[j], pts[i]) and pts[j] != pts[i] for j in valid)]
    assert got == want
    assert 0 < len(got) < len(valid)
    assert ds.front([_objs((1.0, 1.0, 0.5)), _objs((1.0, 1.0, 0.5))]) == [0, 1]  # equals do not beat each other
    a, b = _objs((1.0, 1.0, 0.5)), _objs((1.0, 2.0, 0.4))  # b loses on the three figures, wins on the roads
    a["road_cases_all_met"], b["road_cases_all_met"] = 3, 9
    assert ds.front([a, b]) == [0] and ds.front([a, b], roads=True) == [0, 1]


def test_bound_scores_are_the_gap_closure_of_the_stored_bound() -> None:
    recs = [{"case": f"c{i}", "bound": {"j_passive": 2.0, "j_bound": 1.0,
                                        "limits": {"tire_rms_ratio": 0.1, "travel_ratio": 0.5}}} for i in range(3)]
    rows = [{"wk_rms_body_acceleration": 1.5, "dynamic_tire_load_rms_ratio.max": 0.1, "peak_strut_travel_ratio": 0.4},
            {"wk_rms_body_acceleration": 1.2, "dynamic_tire_load_rms_ratio.max": 0.2, "peak_strut_travel_ratio": 0.4},
            {"wk_rms_body_acceleration": 2.5, "dynamic_tire_load_rms_ratio.max": 0.05, "peak_strut_travel_ratio": 0.5}]
    s = ds.bound_scores(recs, rows)
    assert [c["g"] for c in s["cases"]] == pytest.approx([0.5, 0.8, -0.5])
    assert [c["keeps_constraints"] for c in s["cases"]] == [True, False, True]
    assert s["mean_g"] == pytest.approx(0.8 / 3) and s["worst_g"] == pytest.approx(-0.5)
    assert (s["cases_keeping"], s["breaks_constraints"]) == (2, 1)
    assert s["mean_g_keeping"] == pytest.approx(0.0) and s["worst_g_keeping"] == pytest.approx(-0.5)
    failed = ds.bound_scores(recs, [*rows[:2], {"error": "diverged"}])
    assert failed["failed"] == 1 and failed["mean_g"] is None and failed["worst_g"] is None


def test_passive_must_still_give_the_stored_bound_cases() -> None:
    recs = [{"case": "c0", "bound": {"j_passive": 2.0, "j_bound": 1.0,
                                     "limits": {"tire_rms_ratio": 0.1, "travel_ratio": 0.5}}}]
    row = {"wk_rms_body_acceleration": 2.0, "dynamic_tire_load_rms_ratio.max": 0.1, "peak_strut_travel_ratio": 0.5}
    ds.check_passive(recs, [row])
    for key in row:
        with pytest.raises(UserError, match="c0"):
            ds.check_passive(recs, [{**row, key: row[key] * (1.0 + 1e-7)}])
    with pytest.raises(UserError, match="fails"):
        ds.check_passive(recs, [{"error": "diverged"}])


def test_the_designs_are_the_tunes_points_its_best_and_the_variants() -> None:
    tuning = json.loads(TUNING.read_text())
    params = load_params()
    designs = ds.designs_of(tuning, params, [{"control.mpc_obstacle_law": "none"}])
    assert len(designs) == 1 + tuning["samples"] + 1 + 2
    assert designs[0].values == {"control.mpc_q_tire": params.control.mpc_q_tire,
                                 "control.mpc_q_travel": params.control.mpc_q_travel,
                                 "control.mpc_force_weight": params.control.mpc_force_weight,
                                 "control.mpc_rate_cap": params.control.mpc_rate_cap}
    space = [(e["key"], e["low"], e["high"]) for e in tuning["search_space"]]
    first = np.random.default_rng(tuning["seed"]).random(len(space))  # the tune's first random point
    want = {k: lo + (hi - lo) * u for (k, lo, hi), u in zip(space, first, strict=True)}
    assert designs[1].values == pytest.approx(want)
    assert designs[1 + tuning["samples"]].values == tuning["values"]
    assert designs[-1].values == {**tuning["values"], "control.mpc_obstacle_law": "none"}


@pytest.mark.slow
def test_the_shipped_design_scores_what_the_bound_and_robustness_studies_stored(tmp_path: Path) -> None:
    design = tmp_path / "design.yaml"
    design.write_text(TINY_DESIGN)
    out = tmp_path / "out"
    proc = run_cli("susp_ros.bound", "designs", "--tuning", str(TUNING), "--out", str(out), "--samples", "1",
                   "--cases", "3", "--design", str(design), "--workers", "2", timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "designs_preview_mpc.json").read_text())
    shipped = doc["designs"][0]
    assert shipped["label"] == "shipped" and len(doc["designs"]) == 3
    stored = [json.loads(p.read_text()) for p in sorted((BOUND / "cases").glob("*.json"))]
    stored = [r for r in stored if r["status"] == "solved"][:3]
    for rec, case in zip(stored, shipped["bound"]["cases"], strict=True):
        b = rec["bound"]
        want = (b["j_passive"] - b["laws"]["preview_mpc"]["j"]) / (b["j_passive"] - b["j_bound"])
        assert case["case"] == rec["case"] and case["g"] == pytest.approx(want, rel=1e-9)
        assert case["keeps_constraints"] == b["laws"]["preview_mpc"]["keeps_constraints"]
    robustness = json.loads((ROOT / "report" / "robustness" / "summary.json").read_text())
    per_tau = robustness["controllers"]["preview_mpc"]["bumps_per_tau"]
    for label, entry in per_tau.items():
        assert shipped["bumps"]["per_tau"][label]["margin_pct"] == pytest.approx(entry["margin_pct"], abs=1e-9)
    p = with_overrides(load_params(), {"road.duration": 1.0, "road.speed": 15.0, "vehicle.tire_contact": "unilateral"})
    j = {c: run(p, "iso8608:C:1", c)[1]["wk_rms_body_acceleration"] for c in ("passive", "preview_mpc")}
    assert shipped["mean_wk_change_pct"] == pytest.approx(100.0 * (j["preview_mpc"] / j["passive"] - 1.0), abs=1e-9)
    assert doc["front"] == ds.front(doc["designs"])
    assert doc["front_with_roads"] == ds.front(doc["designs"], roads=True)
    assert (out / "designs_preview_mpc.md").read_text().count("| shipped |") == 1
    assert (out / "designs_preview_mpc.png").stat().st_size > 0


def test_bad_input_is_refused_in_one_line_with_nothing_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cases = [
        (("--tuning", str(tmp_path / "none.json")), "--tuning"),
        (("--tuning", str(ROOT / "report" / "metrics.json")), "not a robust tuning JSON"),
        (("--tuning", str(TUNING), "--bound", str(tmp_path)), "--bound"),
        (("--tuning", str(TUNING), "--variant", "control.nope=1"), "control.nope"),
        (("--tuning", str(TUNING), "--samples", "-1"), "--samples"),
    ]
    for extra, needle in cases:
        proc = run_cli("susp_ros.bound", "designs", *extra, "--out", str(out))
        assert_one_line_error(proc, needle)
        assert proc.returncode == 2
    assert not out.exists()


@pytest.mark.slow
def test_a_bound_folder_scored_under_other_weights_is_refused(tmp_path: Path) -> None:
    config = tmp_path / "params.yaml"
    shutil.copy(ROOT / "config" / "params.yaml", config)
    update_params_file(config, {"control.mpc_q_tire": 5.0})  # the shipped design is no longer what was scored
    design = tmp_path / "design.yaml"
    design.write_text(TINY_DESIGN)
    out = tmp_path / "out"
    proc = run_cli("susp_ros.bound", "designs", "--tuning", str(TUNING), "--out", str(out), "--samples", "0",
                   "--cases", "1", "--design", str(design), "--workers", "1", "--config", str(config), timeout=300)
    assert_one_line_error(proc, "--rescore-laws")
    assert not out.exists()
