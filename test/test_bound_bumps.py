"""``python -m susp_ros.bound bumps`` on short bumps: the result is reproducible, its sequences are finite,
inside the area box and are what sim replays, it is no worse than its starts, and bad input is refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from susp_ros.control.replay import check_commands, read_commands
from susp_ros.model.params import load_params, with_overrides
from susp_ros.studies.bound_bumps import SCENARIOS, margins_of, worst_margin

#: both bumps early and close together, 0.4 s of run, a 20 ms valve: 370 periods per situation
SETS = {"road.first_bump_time": 0.05, "road.second_bump_time": 0.2}
CASE = ["--valve-tau", "0.02", "--duration", "0.4", "--lead", "0.02", "--hold", "10", "--max-iter", "200"]
for _k, _v in SETS.items():
    CASE += ["--set", f"{_k}={_v}"]


#: Two runs from the start bounded_hybrid (it converges in about 120 iterations; from passive IPOPT
#: stops at the 200-iteration limit): about 1 min each with the running-maximum form of the peak
#: constraints and the compiled objects cached (docs/bound.md).
LONG = pytest.mark.slow


def _bumps(out):
    done = run_cli("susp_ros.bound", "bumps", *CASE, "--starts", "bounded_hybrid", "--out", str(out), timeout=1200)
    assert done.returncode == 0, done.stderr
    return json.loads((out / "bumps.json").read_text()), done


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    a, b = tmp_path_factory.mktemp("bumps_a"), tmp_path_factory.mktemp("bumps_b")
    return (a, *_bumps(a)), (b, *_bumps(b))


@LONG
def test_the_bump_bound_is_reproducible(two_runs):
    (_, doc_a, _), (_, doc_b, _) = two_runs
    # same inputs, same margins: to 1e-6 percentage points, whatever the sign of a round-off
    assert doc_a["best_margin_pct"] == pytest.approx(doc_b["best_margin_pct"], abs=1e-6)
    for ea, eb in zip(doc_a["best_entries"], doc_b["best_entries"], strict=True):
        assert (ea["scenario"], ea["metric"], ea["kind"]) == (eb["scenario"], eb["metric"], eb["kind"])
        assert ea["margin_pct"] == pytest.approx(eb["margin_pct"], abs=1e-6)
    assert doc_a["blocking"] == doc_b["blocking"]


@LONG
def test_the_sequences_are_finite_in_the_box_and_sim_replays_their_margins(two_runs, tmp_path):
    (out, doc, done), _ = two_runs
    params = with_overrides(load_params(), {**SETS, "valve.time_constant": 0.02})
    sim_sets = [x for k, v in SETS.items() for x in ("--set", f"{k}={v}")] + ["--set", "valve.time_constant=0.02"]
    entries = []
    for sc in SCENARIOS:
        path = out / f"{sc}_commands.csv"
        areas = check_commands(read_commands(path), params, 400)  # one per period, in the box (else InputError)
        assert np.all(np.isfinite(areas))
        assert np.all(areas >= params.valve.orifice_area_min) and np.all(areas <= params.valve.orifice_area_max)
        got = {}
        for ctl, extra in (("replay", ["--commands", str(path)]), ("passive", [])):
            js = tmp_path / f"{sc}_{ctl}.json"
            r = run_cli("susp_ros.sim", "--scenario", sc, "--duration", "0.4", *sim_sets, *extra,
                        "--metrics-json", str(js))
            assert r.returncode == 0, r.stderr
            got[ctl] = json.loads(js.read_text())
        entries += margins_of(got["replay"], got["passive"], sc)
    # the reported margins are the engine's replay of the written sequences (independently re-run here)
    assert worst_margin(entries)["margin_pct"] == pytest.approx(doc["best_margin_pct"], abs=1e-9)
    for e, d in zip(entries, doc["best_entries"], strict=True):
        assert e["margin_pct"] == pytest.approx(d["margin_pct"], abs=1e-9)
    # no worse than any start's own sequence (each start law is a candidate), and the optimiser helped
    ok = [s for s in doc["starts"] if s["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")]
    assert ok, doc["starts"]
    for s in doc["starts"]:
        assert doc["best_margin_pct"] <= s["start_margin_pct"] + 1e-9
    assert doc["best_margin_pct"] < min(s["start_margin_pct"] for s in doc["starts"]) - 1.0
    for s in ok:  # the optimiser's model is the engine's to the smoothing and RK4 step: within 1 pp
        assert abs(s["prediction_error_pp"]) < 1.0, s
    assert "best worst margin" in done.stderr and "blocked by" in done.stderr


def test_bad_requests_are_refused(tmp_path):
    for extra, needle in ((["--hold", "0", "--out", str(tmp_path)], "--hold 0: must be >= 1"),
                          (["--out", str(tmp_path / "none")], "not a writable folder"),
                          (["--valve-tau", "-1", "--out", str(tmp_path)], "valve.time_constant"),
                          (["--set", "valve.friction_model=reynolds", "--out", str(tmp_path)], "no smooth model")):
        done = run_cli("susp_ros.bound", "bumps", *extra, timeout=300)
        assert_one_line_error(done, needle)
        assert done.returncode == 2
        assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_a_case_ipopt_cannot_solve_is_one_line_and_exit_2(tmp_path):
    done = run_cli("susp_ros.bound", "bumps", *CASE[:-2], "--max-iter", "1", "--starts", "passive",
                   "--out", str(tmp_path), timeout=900)
    assert_one_line_error(done, "IPOPT found no solution", "Maximum_Iterations_Exceeded", "bumps.json")
    # what was tried is a record (status unsolved, the start's last iterate replayed), never a result
    assert done.returncode == 2 and [p.name for p in tmp_path.iterdir()] == ["bumps.json"]
    doc = json.loads((tmp_path / "bumps.json").read_text())
    assert doc["status"] == "unsolved" and "best_margin_pct" not in doc and doc["max_iter"] == 1
    (start,) = doc["starts"]
    assert start["start"] == "passive" and start["iterations"] == 1 and np.isfinite(start["replayed_margin_pct"])
