"""The bound study (``python -m susp_ros.bound study``): its summary is what its per-case records
say, recomputed here from the J values; a law that keeps the constraints is never below the bound;
a case IPOPT cannot solve is a record, counted; a tiny study runs end to end on 2 Dask workers and
resumes; the committed ``report/bound/`` is its own cases."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from helpers import ROOT, assert_one_line_error, run_cli

from susp_ros.control import CONTROLLERS
from susp_ros.errors import InputError
from susp_ros.model.params import load_params
from susp_ros.studies import bound_study as bs

TINY = """\
grids:
  bump:
    scenarios: [same_time]
    set:
      road.first_bump_time: 0.02
      road.duration: 0.2
      valve.time_constant: [0.0, 0.02]
"""


def _recomputed(cases_dir: Path) -> dict:
    """Per law, the G of every solved case with a bound gain above the threshold, from the records'
    J values alone; and the counts by status."""
    gs: dict[str, list[float]] = {}
    status: dict[str, int] = {}
    breaks: dict[str, int] = {}
    for p in sorted(cases_dir.glob("*.json")):
        rec = json.loads(p.read_text())
        status[rec["status"]] = status.get(rec["status"], 0) + 1
        if rec["status"] != "solved":
            continue
        b = rec["bound"]
        jp, jb = b["j_passive"], b["j_bound"]
        for name, law in b["laws"].items():
            breaks[name] = breaks.get(name, 0) + (not law["keeps_constraints"])
            if jp - jb > bs.GAP_MIN_REL * jp:
                gs.setdefault(name, []).append((jp - law["j"]) / (jp - jb))
    return {"gs": gs, "status": status, "breaks": breaks}


def _check_summary_against_cases(out: Path) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    again = _recomputed(out / "cases")
    st = again["status"]
    assert summary["solved"] == st.get("solved", 0)
    assert summary["unsolved"] == st.get("unsolved", 0)
    assert summary["errors"] == st.get("error", 0)
    assert summary["cases_stored"] == sum(st.values())
    assert summary["not_run"] == summary["cases_in_study"] - summary["cases_stored"]
    for name, e in summary["laws"].items():
        gs = again["gs"].get(name, [])
        assert e["cases"] == len(gs), name
        if gs:
            assert e["mean_g"] == pytest.approx(sum(gs) / len(gs), rel=1e-12, abs=1e-12), name
            assert e["worst_g"] == pytest.approx(min(gs), rel=1e-12, abs=1e-12), name
        else:
            assert e["mean_g"] is None and e["worst_g"] is None
        assert e["breaks_constraints"] == again["breaks"].get(name, 0), name
    return summary


def _check_bound_below_keeping_laws(out: Path) -> int:
    """Every law keeping passive's limits on a solved case (recomputed from its ratios) has J >= the
    bound's; the number of (case, law) pairs checked."""
    checked = 0
    for p in sorted((out / "cases").glob("*.json")):
        rec = json.loads(p.read_text())
        if rec["status"] != "solved":
            continue
        b = rec["bound"]
        lim = b["limits"]
        assert rec["replay"]["dynamic_tire_load_rms_ratio_max"] <= lim["tire_rms_ratio"] * (1 + 1e-9)
        assert rec["replay"]["peak_strut_travel_ratio"] <= lim["travel_ratio"] * (1 + 1e-9)
        assert b["j_bound"] <= b["j_passive"] * (1 + 1e-12)
        for name, law in b["laws"].items():
            keeps = (law["tire_rms_ratio"] <= lim["tire_rms_ratio"] * (1 + 1e-9)
                     and law["travel_ratio"] <= lim["travel_ratio"] * (1 + 1e-9))
            assert keeps == law["keeps_constraints"], (rec["case"], name)
            if keeps:
                checked += 1
                assert b["j_bound"] <= law["j"] * (1 + 1e-9), (rec["case"], name, law["j"], b["j_bound"])
    return checked


def _record(case: dict, status: str, jp: float = 0.0, jb: float = 0.0, laws: dict | None = None) -> dict:
    bound = None
    if status == "solved":
        bound = {"j_passive": jp, "j_bound": jb, "source": "x", "periods": 10, "problem_build_s": 1.0,
                 "limits": {"tire_rms_ratio": 0.1, "travel_ratio": 0.1}, "starts_spread_j": 0.0,
                 "starts": [{"start": "passive", "status": "Solve_Succeeded", "iterations": 3, "wall_s": 1.0,
                             "replayed_j": jb}],
                 "laws": {n: {"j": j, "keeps_constraints": k, "tire_rms_ratio": 0.1, "travel_ratio": 0.1}
                          for n, (j, k) in (laws or {}).items()}}
    return {"case": bs.case_id(case), "inputs": case, "status": status, "bound": bound, "wall_s": 2.0,
            "reason": None if status == "solved" else f"{status}: why"}


def test_summary_counts_every_case_and_means_over_defined_g(tmp_path):
    """Records written by hand: two solved cases (one whose bound gains nothing: G undefined), one
    unsolved, one failed, one not run; the summary counts each and averages G over the one case
    where it is defined."""
    study_file = tmp_path / "s.yaml"
    study_file.write_text(TINY.replace("[0.0, 0.02]", "[0.0, 0.005, 0.01, 0.015, 0.02]"))
    study = bs.load_bound_study(study_file, load_params())
    assert len(study.cases) == 5 and "controller" not in study.cases[0]
    store = bs.CaseStore(tmp_path / "out")
    store.open(study, "config text", "cfg")
    c = study.cases
    store.write(_record(c[0], "solved", 4.0, 3.0, {"passive": (4.0, True), "skyhook": (3.5, True),
                                                   "hybrid": (2.5, False)}))
    store.write(_record(c[1], "solved", 4.0, 4.0 * (1 - bs.GAP_MIN_REL / 2), {"passive": (4.0, True),
                                                                               "skyhook": (3.0, False)}))
    store.write(_record(c[2], "unsolved"))
    store.write(_record(c[3], "error"))
    summary = bs.write_report(study, store)
    assert (summary["cases_in_study"], summary["cases_stored"], summary["solved"], summary["unsolved"],
            summary["errors"], summary["not_run"], summary["whole_study"]) == (5, 4, 2, 1, 1, 1, False)
    assert summary["g_defined_cases"] == 1 and summary["g_undefined_cases"] == [bs.case_id(c[1])]
    law = summary["laws"]
    assert law["skyhook"]["mean_g"] == pytest.approx(0.5) and law["skyhook"]["worst_g"] == pytest.approx(0.5)
    assert law["hybrid"]["mean_g"] == pytest.approx(1.5) and law["hybrid"]["mean_g_keeping"] is None
    assert law["skyhook"]["breaks_constraints"] == 1 and law["hybrid"]["breaks_constraints"] == 1
    assert law["passive"]["mean_g"] == 0.0
    assert all(not e["below_bound_keeping"] for e in law.values())
    _check_summary_against_cases(store.out)
    md = (store.out / "report.md").read_text()
    assert "4 of its 5 cases" in md and "not the whole study file" in md and "**unsolved**" in md
    assert "2.5 / +1.500 *" in md  # hybrid's J / G, marked: it breaks the constraints
    # a law keeping the constraints below the bound is reported as the bound being wrong
    store.write(_record(c[4], "solved", 4.0, 3.0, {"passive": (4.0, True), "skyhook": (2.9, True)}))
    summary = bs.write_report(study, store)
    assert summary["laws"]["skyhook"]["below_bound_keeping"] == [bs.case_id(c[4])]
    assert "The bound is not the best on some cases" in (store.out / "report.md").read_text()
    # a bound preview folder of a case: its curve in summary.json and report.md
    pv = store.out / "preview" / bs.case_id(c[0])
    pv.mkdir(parents=True)
    pv.joinpath("preview.json").write_text(json.dumps({
        "j_passive": 4.0, "j_bound": 3.0, "every": 100, "tail_s": 0.15, "tire_price": "search", "complete": False,
        "limits": {"tire_rms_ratio": 0.1, "travel_ratio": 0.1},
        "horizons": [{"horizon_s": 0.25, "gap_closure": 0.75, "j": 3.25, "keeps_constraints": False,
                      "tire_price": 0.5, "tire_rms_ratio": 0.11}]}))
    summary = bs.write_report(study, store)
    (curve,) = summary["preview"]
    assert curve["case"] == bs.case_id(c[0]) and curve["inputs"] == c[0]
    assert curve["horizons"][0]["tire_rms_ratio"] == pytest.approx(1.1)
    row = next(ln for ln in (store.out / "report.md").read_text().splitlines() if ln.startswith("| same_time"))
    assert "| not run | +0.750 * | not run | not run |" in row
    # a bound bumps result: in summary.json and report.md
    bf = store.out / "bumps" / "tau_20ms"
    bf.mkdir(parents=True)
    bf.joinpath("bumps.json").write_text(json.dumps({
        "valve_time_constant_s": 0.02, "tire_contact": "linear", "duration_s": 5.0, "hold_periods": 10,
        "best_margin_pct": 3.25, "all_met": False, "blocking": ["same_time body_acceleration max"],
        "best_source": {"same_time": "x", "different_time": "y"},
        "starts": [{"start": "passive", "status": "Solve_Succeeded", "iterations": 50, "wall_s": 9.0,
                    "start_margin_pct": 26.0, "replayed_margin_pct": 3.25, "predicted": []}]}))
    summary = bs.write_report(study, store)
    (bump,) = summary["bumps"]
    assert bump["name"] == "tau_20ms" and bump["best_margin_pct"] == 3.25 and "predicted" not in bump["starts"][0]
    line = next(ln for ln in (store.out / "report.md").read_text().splitlines() if ln.startswith("| `tau_20ms`"))
    assert "| 20 ms | linear | 5 s | 10 periods | +3.25 % | no | same_time body_acceleration max |" in line
    assert "passive: Solve_Succeeded, 50, +26.00 % -> +3.25 %" in line
    uf = store.out / "bumps" / "tau_10ms"
    uf.mkdir()
    uf.joinpath("bumps.json").write_text(json.dumps({
        "valve_time_constant_s": 0.01, "tire_contact": "linear", "duration_s": 5.0, "hold_periods": 10,
        "status": "unsolved", "reason": "IPOPT found no solution from any start (passive: Maximum_Iterations_Exceeded)",
        "starts": [{"start": "passive", "status": "Maximum_Iterations_Exceeded", "iterations": 300, "wall_s": 9.0,
                    "start_margin_pct": 60.0, "replayed_margin_pct": 4.5}]}))
    summary = bs.write_report(study, store)
    assert [(b["name"], b["status"], b["best_margin_pct"]) for b in summary["bumps"]] == [
        ("tau_10ms", "unsolved", None), ("tau_20ms", "solved", 3.25)]
    line = next(ln for ln in (store.out / "report.md").read_text().splitlines() if ln.startswith("| `tau_10ms`"))
    assert "**unsolved**" in line and "passive: Maximum_Iterations_Exceeded, 300, +60.00 % -> +4.50 %" in line


def test_a_lagged_case_runs_after_its_ideal_valve_twin(tmp_path):
    """plan: each lagged case whose twin (same inputs, valve.time_constant 0.0) is in the study goes in
    the second round; a solved twin stored without a sequence file is run again in the first; the
    store writes a solved record's sequence as a commands file that reads back exactly and checked."""
    study_file = tmp_path / "s.yaml"
    other = "  other:\n    scenarios: [same_time]\n    set: {road.duration: 0.2, valve.time_constant: 0.02}\n"
    study_file.write_text(TINY.replace("[0.0, 0.02]", "[0.0, 0.01, 0.02]") + other)
    params = load_params()
    study = bs.load_bound_study(study_file, params)
    ideal, lag1, lag2, lone = study.cases
    ids = [bs.case_id(c) for c in study.cases]
    assert bs.twin_id(ideal) is None and bs.twin_id(lag1) == bs.twin_id(lag2) == ids[0]
    assert bs.twin_id(lone) not in ids  # its twin would set road.first_bump_time too: not in the study
    assert bs.plan(study.cases, study.cases, {}) == ([ideal, lone], [lag1, lag2])
    store = bs.CaseStore(tmp_path / "out")
    store.open(study, "config text", "cfg")
    old = _record(ideal, "solved", 4.0, 3.0, {"passive": (4.0, True)})  # a record from before sequences
    store.write(old)
    assert bs.plan([lag2], study.cases, store.records()) == ([ideal], [lag2])  # its sequence is needed
    assert bs.plan([lone], study.cases, store.records()) == ([lone], [])
    n = 10
    period = params.control_period_s
    t = [k * period for k in range(n + 1)]
    lo, hi = params.valve.orifice_area_min, params.valve.orifice_area_max
    areas = [[lo + (hi - lo) * k / n, hi - (hi - lo) * k / (3 * n)] for k in range(n + 1)]
    store.write({**old, "sequence": {"t": t, "areas": areas}})
    rec = store.records()[ids[0]]
    assert rec["commands"] == f"{ids[0]}.commands.csv" and "sequence" not in rec
    assert bs.plan([lag2], study.cases, store.records()) == ([], [lag2])
    got = store.sequence(params, ideal, rec)
    assert got.tolist() == areas  # read back exactly (repr of every value)
    assert store.sequence(params, lag1, _record(lag1, "unsolved")) is None
    (store.cases_dir / rec["commands"]).write_text("t,area_l,area_r\n0.0,1.0,1.0\n")
    with pytest.raises(InputError, match="bound study: .*rows for a run of 10 control periods"):
        store.sequence(params, ideal, rec)


def test_lagged_cases_take_their_own_hold_and_starts(tmp_path):
    params = load_params()
    f = tmp_path / "s.yaml"
    f.write_text(TINY)
    ideal, lagged = bs.load_bound_study(f, params).cases
    plain = bs.load_bound_study(f, params)
    assert [plain.hold_of(params, c) for c in (ideal, lagged)] == [1, 1]
    assert plain.starts_of(params, lagged) == plain.starts == ("passive", "skyhook", "best")
    f.write_text(TINY + "starts: [passive, skyhook]\nlagged_hold: 4\nlagged_starts: [best]\n")
    study = bs.load_bound_study(f, params)
    assert [study.hold_of(params, c) for c in (ideal, lagged)] == [1, 4]
    assert [study.starts_of(params, c) for c in (ideal, lagged)] == [("passive", "skyhook"), ("best",)]


def test_study_file_refusals(tmp_path):
    params = load_params()
    for text, needle in ((TINY + "controllers: [passive]\n", "controllers: unknown key"),
                         (TINY + "starts: [nobody]\n", "starts:"),
                         (TINY + "max_iter: 0\n", "max_iter"),
                         (TINY + "lagged_hold: 0\n", "lagged_hold: must be an integer >= 1"),
                         (TINY + "lagged_hold: true\n", "lagged_hold"),
                         (TINY + "lagged_starts: []\n", "lagged_starts: must be a non-empty list"),
                         (TINY + "lagged_starts: [nobody]\n", "lagged_starts:"),
                         (TINY.replace("road.duration: 0.2", "road.duration: 0.2\n      sim.control_rate: 200.0"),
                          "400 Hz"),
                         (TINY.replace("same_time", "nowhere"), "nowhere"),
                         ("grids: {}\n", "grids")):
        f = tmp_path / "bad.yaml"
        f.write_text(text)
        with pytest.raises(InputError, match=needle):
            bs.load_bound_study(f, params)
    f.write_text(TINY)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x.txt").write_text("mine")
    done = run_cli("susp_ros.bound", "study", str(f), "--out", str(tmp_path / "busy"))
    assert_one_line_error(done, "not a bound study folder")
    assert done.returncode == 2 and (tmp_path / "busy" / "x.txt").read_text() == "mine"
    done = run_cli("susp_ros.bound", "study", str(f), "--out", str(tmp_path / "o"), "--cases", "0")
    assert_one_line_error(done, "--cases")
    assert not (tmp_path / "o").exists()
    # --cases 1 --report-only: nothing run, both cases counted as not run
    done = run_cli("susp_ros.bound", "study", str(f), "--out", str(tmp_path / "o"), "--cases", "1", "--report-only")
    assert done.returncode == 0, done.stderr
    assert "2 cases, 1 selected, 0 of them stored, 0 to run" in done.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert (s["cases_in_study"], s["cases_selected"], s["cases_stored"], s["not_run"]) == (2, 1, 0, 2)


def test_a_folder_of_another_study_is_refused(tmp_path):
    params = load_params()
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(TINY)
    b.write_text(TINY.replace("[0.0, 0.02]", "[0.0]"))
    bs.CaseStore(tmp_path / "out").open(bs.load_bound_study(a, params), "cfg", "cfg")
    with pytest.raises(Exception, match="holds another study"):
        bs.CaseStore(tmp_path / "out").open(bs.load_bound_study(b, params), "cfg", "cfg")
    with pytest.raises(Exception, match="holds another study"):  # another config
        bs.CaseStore(tmp_path / "out").open(bs.load_bound_study(a, params), "other cfg", "cfg")


def test_the_model_digest_ignores_the_laws_keys_and_is_recorded_only_for_the_study_config(tmp_path):
    """model_digest: the same for configs that differ in a control.* key only, another for a model
    change; note_model records it only for the config the folder's study was solved under (its text's
    digest is the manifest's), and same_model compares against it (False while none is recorded)."""
    text = (ROOT / "config" / "params.yaml").read_text()
    assert "preview_horizon: 0.25 " in text and "tire_stiffness: 3.0e6 " in text and "orifice_area_min" in text
    laws_only = text.replace("preview_horizon: 0.25 ", "preview_horizon: 0.0 ")
    model = text.replace("tire_stiffness: 3.0e6 ", "tire_stiffness: 3.1e6 ")
    assert bs.model_digest(text) == bs.model_digest(laws_only) != bs.model_digest(model)
    assert bs.model_digest("- a list") is None and bs.model_digest("a: [") is None
    study_file = tmp_path / "s.yaml"
    study_file.write_text(TINY)
    store = bs.CaseStore(tmp_path / "out")
    store.open(bs.load_bound_study(study_file, load_params()), text, "cfg")
    assert not store.same_model(laws_only)  # not recorded yet
    assert not store.note_model(laws_only)  # not the config the folder was made under
    assert store.note_model(text) and not store.note_model(text)  # once
    assert store.same_model(laws_only) and store.same_model(text) and not store.same_model(model)


def test_the_committed_bound_report_is_its_cases_and_no_law_beats_the_bound():
    """report/bound/: summary.json is what its cases/*.json say, and on every solved case no law that
    keeps the constraints has a J below the bound's (that would make the bound wrong)."""
    out = ROOT / "report" / "bound"
    summary = _check_summary_against_cases(out)
    assert summary["study"] == "config/studies/bound.yaml"
    assert summary["cases_stored"] > 0
    assert _check_bound_below_keeping_laws(out) >= summary["solved"]  # passive keeps its own limits
    assert set(summary["laws"]) >= set(CONTROLLERS)
    study = bs.load_bound_study(ROOT / summary["study"], load_params())
    assert summary["cases_in_study"] == len(study.cases)
    # the Wk road target (0.85 x passive) against the bound, from the J values of the records
    ratios = {}
    for p in (out / "cases").glob("*.json"):
        rec = json.loads(p.read_text())
        if rec["status"] == "solved":
            ratios[rec["case"]] = rec["bound"]["j_bound"] / rec["bound"]["j_passive"]
    assert summary["wk_target"]["j_bound_ratio_max"] == pytest.approx(max(ratios.values()), rel=1e-12)
    assert set(summary["wk_target"]["out_of_reach"]) == {c for c, q in ratios.items() if q > 0.85}
    # the preview curves: against the case's stored bound, G recomputed from the J values
    for curve in summary["preview"]:
        rec = json.loads((out / "cases" / f"{curve['case']}.json").read_text())
        assert curve["j_bound"] == rec["bound"]["j_bound"] and curve["j_passive"] == rec["bound"]["j_passive"]
        for row in curve["horizons"]:
            g = (curve["j_passive"] - row["j"]) / (curve["j_passive"] - curve["j_bound"])
            assert row["gap_closure"] == pytest.approx(g, rel=1e-12), (curve["case"], row["horizon_s"])
            assert (out / "preview" / curve["case"] / f"commands_h{row['horizon_s']:g}.csv").is_file()


@pytest.mark.slow  # IPOPT from one start, the gcc compile: about a minute
def test_a_case_ipopt_cannot_solve_is_a_record():
    case = {"scenario": "same_time", "road.first_bump_time": 0.02, "road.duration": 0.2}
    rec = bs.run_case(load_params(), case, ["passive"], max_iter=1)
    assert rec["status"] == "unsolved" and rec["bound"] is None
    assert "IPOPT found no solution" in rec["reason"] and "Maximum_Iterations_Exceeded" in rec["reason"]


@pytest.mark.slow  # two bound cases of 0.2 s on 2 Dask workers: several minutes
def test_a_tiny_study_runs_end_to_end_and_resumes(tmp_path):
    """The bump case of test_bound.py (ideal valve, which IPOPT solves) and the same with a 20 ms
    valve, its commands held over 4 periods (solved or not: either way a record, counted)."""
    study = tmp_path / "tiny.yaml"
    study.write_text(TINY + "max_iter: 100\nstarts: [passive]\nlagged_hold: 4\n")
    out = tmp_path / "out"
    done = run_cli("susp_ros.bound", "study", str(study), "--out", str(out), "--workers", "2", timeout=2400)
    assert done.returncode == 0, done.stderr
    records = {r["inputs"]["valve.time_constant"]: r for r in
               (json.loads(p.read_text()) for p in (out / "cases").glob("*.json"))}
    what = {tau: (r["status"], r["reason"]) for tau, r in records.items()}
    assert set(records) == {0.0, 0.02}, what
    summary = _check_summary_against_cases(out)
    assert (summary["cases_in_study"], summary["errors"], summary["not_run"], summary["whole_study"]) == (
        2, 0, 0, True), what
    assert records[0.0]["status"] == "solved", what
    assert records[0.02]["status"] in ("solved", "unsolved"), what
    if records[0.02]["status"] == "unsolved":
        reason = records[0.02]["reason"]
        assert "IPOPT found no solution" in reason or "keeps the constraints" in reason, reason
    assert _check_bound_below_keeping_laws(out) >= summary["solved"]  # passive keeps its own limits
    b = records[0.0]["bound"]
    assert b["j_bound"] < b["j_passive"] * 0.99  # the bump leaves room
    # the lagged case ran after its twin, started also from the twin's stored sequence, which sim
    # --commands replays to the twin's J_bound
    lag_entries = (records[0.02]["bound"] or records[0.02])["starts"]
    assert [e["start"] for e in lag_entries] == ["passive", f"sequence {bs.TWIN_START}"], lag_entries
    assert [e["hold_periods"] for e in lag_entries] == [4, 4]  # the study's lagged_hold
    assert [e["hold_periods"] for e in records[0.0]["bound"]["starts"]] == [1]
    commands = out / "cases" / records[0.0]["commands"]
    replay = run_cli("susp_ros.sim", "--scenario", "same_time", "--set", "road.first_bump_time=0.02",
                     "--set", "road.duration=0.2", "--commands", str(commands), "--metrics-json",
                     str(tmp_path / "replay.json"), timeout=300)
    assert replay.returncode == 0, replay.stderr
    replayed = json.loads((tmp_path / "replay.json").read_text())["wk_rms_body_acceleration"]
    assert replayed == pytest.approx(b["j_bound"], rel=1e-12)
    assert set(b["laws"]) == set(CONTROLLERS)
    assert math.isfinite(b["starts_spread_j"]) and b["starts_spread_j"] >= 0.0
    md = (out / "report.md").read_text()
    assert "2 of its 2 cases" in md and "(the whole study file)" in md
    # --rescore-laws under a config whose preview_lqr reads 0 s of road: that law's J changes to its
    # no-preview form's (fl_lqr's gain, discrete), the bound and every other law stay; a config that
    # changes the model is refused, naming the case, and nothing is rewritten
    before = json.loads((out / "cases" / f"{records[0.0]['case']}.json").read_text())
    text = (ROOT / "config" / "params.yaml").read_text()
    assert "preview_horizon: 0.25 " in text and "tire_stiffness: 3.0e6 " in text
    cfg = tmp_path / "params.yaml"
    cfg.write_text(text.replace("preview_horizon: 0.25 ", "preview_horizon: 0.0 "))
    rescored = run_cli("susp_ros.bound", "study", str(study), "--out", str(out), "--config", str(cfg),
                       "--rescore-laws", timeout=600)
    assert rescored.returncode == 0, rescored.stderr
    after = json.loads((out / "cases" / f"{records[0.0]['case']}.json").read_text())
    assert after["bound"]["j_bound"] == before["bound"]["j_bound"] and after["commands"] == before["commands"]
    for name, law in after["bound"]["laws"].items():
        if name != "preview_lqr":
            assert law == before["bound"]["laws"][name], name
    assert after["bound"]["laws"]["preview_lqr"]["j"] != before["bound"]["laws"]["preview_lqr"]["j"]
    import hashlib

    manifest = json.loads((out / "study.json").read_text())  # every solved case checked: the folder takes it
    assert manifest["config_sha256"] == hashlib.sha256(cfg.read_bytes()).hexdigest()
    assert len(manifest["config_changes"]) == 1 and "the folder now holds the study under" in rescored.stderr
    cfg.write_text(text.replace("tire_stiffness: 3.0e6 ", "tire_stiffness: 3.1e6 "))
    kept = {p.name: p.read_bytes() for p in (out / "cases").iterdir()}
    refused = run_cli("susp_ros.bound", "study", str(study), "--out", str(out), "--config", str(cfg),
                      "--rescore-laws", timeout=600)
    assert_one_line_error(refused, "--rescore-laws", records[0.0]["case"], "changed since the bound was solved")
    assert {p.name: p.read_bytes() for p in (out / "cases").iterdir()} == kept
    # and back under the study's own config: the laws as solved
    back = run_cli("susp_ros.bound", "study", str(study), "--out", str(out), "--rescore-laws", timeout=600)
    assert back.returncode == 0, back.stderr
    again_laws = json.loads((out / "cases" / f"{records[0.0]['case']}.json").read_text())["bound"]["laws"]
    assert again_laws == before["bound"]["laws"]
    manifest = json.loads((out / "study.json").read_text())
    assert manifest["config_sha256"] == hashlib.sha256((ROOT / "config" / "params.yaml").read_bytes()).hexdigest()
    assert len(manifest["config_changes"]) == 2
    # --report-only computes nothing: allowed under another config, the folder's config unchanged
    other = run_cli("susp_ros.bound", "study", str(study), "--out", str(out), "--config", str(cfg),
                    "--report-only", timeout=300)
    assert other.returncode == 0, other.stderr
    assert json.loads((out / "study.json").read_text())["config_sha256"] == manifest["config_sha256"]
    first = (out / "summary.json").read_text()
    # run again: nothing to compute, the same summary
    again = run_cli("susp_ros.bound", "study", str(study), "--out", str(out), "--workers", "1", timeout=300)
    assert again.returncode == 0, again.stderr
    assert "2 of them stored, 0 to run" in again.stderr
    assert (out / "summary.json").read_text() == first


def test_the_preview_and_bumps_scripts_take_no_options_and_name_study_cases():
    """scripts/bound_preview.sh and scripts/bound_bumps.sh refuse any option in one line (exit 2,
    before any work), and every case bound_preview.sh measures is a case of the bound study file."""
    import re
    import subprocess

    for name in ("bound_preview.sh", "bound_bumps.sh"):
        done = subprocess.run(["bash", str(ROOT / "scripts" / name), "--workers", "2"], capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert done.stderr.startswith("error: --workers: ") and name in done.stderr
    text = (ROOT / "scripts" / "bound_preview.sh").read_text()
    cases = re.findall(r'^\s+"(iso8608-[^"]+)"$', text, re.M)
    study = bs.load_bound_study(ROOT / "config" / "studies" / "bound.yaml", load_params())
    assert len(cases) == 3 and set(cases) <= {bs.case_id(c) for c in study.cases}
