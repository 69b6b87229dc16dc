"""``python -m susp_ros.bound preview`` on a short bump case: with one window that knows the whole
case the receding horizon is the whole-road bound (the same optimum, reached by another
formulation: soft window constraints, its own start); with a short horizon every window solves,
and every written sequence is what ``sim --commands`` replays to the reported J."""

from __future__ import annotations

import json

import pytest
from helpers import assert_one_line_error, run_cli

#: the bump 20 ms after the start, 0.2 s of run: 200 periods (test_bound.py's case)
CASE = ["--scenario", "same_time", "--set", "road.first_bump_time=0.02", "--duration", "0.2"]


@pytest.fixture(scope="module")
def preview(tmp_path_factory):
    """Two runs: one window that knows the whole case (the whole-road bound solved in the same
    process), and a 0.05 s horizon re-solved every 25 periods with that bound given. Its tail is
    0.15 s: with 0.05 s the windows leave the bump's energy in the struts, and the run is worse
    than passive (J 4.41 against 3.46 m/s^2)."""
    d = tmp_path_factory.mktemp("preview")
    (d / "whole").mkdir()
    (d / "short").mkdir()
    done = run_cli("susp_ros.bound", "preview", *CASE, "--horizons", "0.2", "--every", "201", "--tail", "0",
                   "--out", str(d / "whole"), timeout=1800)
    assert done.returncode == 0, done.stderr
    whole = json.loads((d / "whole" / "preview.json").read_text())
    given = d / "bound.json"
    given.write_text(json.dumps({"bound": {"j_bound": whole["j_bound"], "j_passive": whole["j_passive"]}}))
    done = run_cli("susp_ros.bound", "preview", *CASE, "--horizons", "0.05", "--every", "25", "--tail", "0.15",
                   "--bound-from", str(given), "--out", str(d / "short"), timeout=1800)
    assert done.returncode == 0, done.stderr
    return d, whole, json.loads((d / "short" / "preview.json").read_text())


@pytest.mark.slow  # IPOPT and CasADi's compiled model: minutes
def test_one_window_that_knows_the_case_is_the_whole_road_bound(preview):
    _, doc, _ = preview
    (whole,) = doc["horizons"]
    assert doc["complete"] and doc["horizons_asked"] == [0.2]
    assert whole["horizon_s"] == 0.2 and len(whole["windows"]) == 1
    assert whole["windows"][0]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert doc["j_bound"] < doc["j_passive"] * 0.99
    assert whole["j"] == pytest.approx(doc["j_bound"], rel=2e-3), (whole["j"], doc["j_bound"])
    assert whole["gap_closure"] == pytest.approx(
        (doc["j_passive"] - whole["j"]) / (doc["j_passive"] - doc["j_bound"]), rel=1e-12)


@pytest.mark.slow  # IPOPT and CasADi's compiled model: minutes
def test_a_short_horizon_solves_every_window_and_every_sequence_replays_to_its_j(preview, tmp_path):
    d, whole, short = preview
    assert short["j_bound"] == whole["j_bound"] and short["bound_source"].endswith("bound.json")
    (row,) = short["horizons"]
    assert len(row["windows"]) == 9 and row["windows_solved"] == 9  # rows 0, 25, ..., 200
    # it helps, and knowing less than the whole road it gets about as far as the bound: both are local
    # optima of IPOPT, and on this case the windows land within 0.1 % of it (with a 0.5 s tail 0.15 %
    # below it), so no strict order holds between them
    assert whole["j_bound"] * 0.99 <= row["j"] < whole["j_passive"]
    assert row["keeps_constraints"]
    for folder, doc in (("whole", whole), ("short", short)):
        (r,) = doc["horizons"]
        out = tmp_path / f"{folder}.json"
        cmd = d / folder / f"commands_h{r['horizon_s']:g}.csv"
        done = run_cli("susp_ros.sim", *CASE, "--commands", str(cmd), "--metrics-json", str(out))
        assert done.returncode == 0, done.stderr
        replay = json.loads(out.read_text())
        assert replay["wk_rms_body_acceleration"] == pytest.approx(r["j"], rel=1e-12), folder
        assert replay["dynamic_tire_load_rms_ratio"]["max"] == pytest.approx(r["tire_rms_ratio"], rel=1e-12)
        assert (d / folder / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the G-against-h plot


@pytest.mark.slow  # IPOPT and CasADi's compiled model: minutes
def test_a_receding_horizon_sequence_is_one_more_start_of_the_bound(preview, tmp_path):
    """bound --start-from the short horizon's sequence: it is solved from as a start, it is a
    candidate itself, so the bound is no worse than it (nor than the passive start's replay)."""
    d, _, short = preview
    (row,) = short["horizons"]
    seq = d / "short" / "commands_h0.05.csv"
    out = tmp_path / "bound.json"
    done = run_cli("susp_ros.bound", *CASE, "--starts", "passive", "--start-from", str(seq),
                   "--metrics-json", str(out), timeout=1800)
    assert done.returncode == 0, done.stderr
    block = json.loads(out.read_text())["bound"]
    assert [s["start"] for s in block["starts"]] == ["passive", "sequence commands_h0.05.csv"]
    assert block["starts"][1]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert block["j_bound"] <= row["j"] * (1 + 1e-12)
    assert block["j_bound"] <= min(s["replayed_j"] for s in block["starts"] if s["keeps_constraints"]) * (1 + 1e-12)
    # a file sim --commands would refuse is refused in one line, naming the option
    bad = tmp_path / "short.csv"
    bad.write_text("".join(seq.read_text().splitlines(keepends=True)[:3]))
    done = run_cli("susp_ros.bound", *CASE, "--start-from", str(bad))
    assert_one_line_error(done, "--start-from", "rows for a run of 200 control periods")


@pytest.mark.slow  # IPOPT and CasADi's compiled model: minutes (the fixture)
def test_a_run_again_on_its_folder_computes_nothing_and_other_settings_are_refused(preview, tmp_path):
    """The short horizon's folder, copied: the same command again reuses the stored horizon (its
    sequence replays to its J) and writes the same rows; a stored J its sequence does not replay to
    is not reused; --every of another value is refused in one line, the files untouched."""
    import shutil

    d, _, short = preview
    folder = tmp_path / "short"
    shutil.copytree(d / "short", folder)
    args = [*CASE, "--horizons", "0.05", "--every", "25", "--tail", "0.15", "--bound-from", str(d / "bound.json"),
            "--out", str(folder)]
    done = run_cli("susp_ros.bound", "preview", *args, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "h 0.05 s: stored in" in done.stderr and "window at row" not in done.stderr
    again = json.loads((folder / "preview.json").read_text())
    assert again["horizons"] == short["horizons"] and again["complete"]
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    done = run_cli("susp_ros.bound", "preview", *[a if a != "25" else "30" for a in args])
    assert_one_line_error(done, "--out", "another run", "every")
    assert done.returncode == 2 and {p.name: p.read_bytes() for p in folder.iterdir()} == before
    # a stored J that its sequence does not replay to is not reused (in-process: no IPOPT needed)
    from susp_ros.apps import bound_preview as app
    from susp_ros.model.params import load_params, with_overrides

    doc = json.loads((folder / "preview.json").read_text())
    head = {k: doc[k] for k in app.RESUME_KEYS}
    params = with_overrides(load_params(), {"road.first_bump_time": 0.02})
    assert list(app._stored_rows(str(folder), head, params, "same_time", 0.2, 200)) == [0.05]
    doc["horizons"][0]["j"] *= 1 + 1e-6
    (folder / "preview.json").write_text(json.dumps(doc))
    assert app._stored_rows(str(folder), head, params, "same_time", 0.2, 200) == {}


def test_a_bound_from_another_case_is_refused_in_one_line(tmp_path):
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"bound": {"j_bound": 1.0, "j_passive": 123.0}}))
    done = run_cli("susp_ros.bound", "preview", *CASE, "--bound-from", str(other), "--out", str(tmp_path))
    assert_one_line_error(done, "--bound-from", "not this case's")
    assert done.returncode == 2 and not (tmp_path / "preview.json").exists()


@pytest.mark.parametrize("contact", ["linear", "unilateral"])
def test_the_windows_tire_loads_are_the_metrics(contact):
    """run_tire_loads' RMS over the static load is the metric's dynamic tire load ratio, per tire, and
    with the unilateral tire the load the tire carries is never below 0 (it does not pull)."""
    import numpy as np

    from susp_ros.engine.experiment import run
    from susp_ros.model.params import load_params, with_overrides
    from susp_ros.studies.bound_preview import run_tire_loads

    params = with_overrides(load_params(), {"vehicle.tire_contact": contact})
    result, metrics = run(params, "different_time", "skyhook", duration_s=1.0)
    dyn = run_tire_loads(params, result)
    k_t, static = params.vehicle.tire_stiffness, params.static_tire_load_n
    raw = k_t * np.vstack([result["z_lr"] - result["z_lw"], result["z_rr"] - result["z_rw"]])
    want_dyn = np.maximum(raw, -static) if contact == "unilateral" else raw
    assert np.array_equal(dyn, want_dyn)
    ratio = np.sqrt(np.mean(dyn**2, axis=1)) / params.static_tire_load_n
    want = metrics["dynamic_tire_load_rms_ratio"]
    assert ratio == pytest.approx([want["left"], want["right"]], rel=1e-12)


def test_a_window_gets_the_evenly_shared_rest_of_the_runs_tire_allowance():
    import numpy as np

    from susp_ros.studies.bound_preview import tire_share

    lim = 3.0e3
    # nothing spent before the first window: the whole allowance over all rows, the limit's own level
    assert tire_share(np.zeros(2), 1000, 0, lim) == pytest.approx([1.0, 1.0], rel=1e-15)
    # the first 400 rows at the limit (left) and at half its mean square (right)
    spent = np.array([400 * lim**2, 200 * lim**2])
    assert tire_share(spent, 1000, 400, lim) == pytest.approx([1.0, 800 / 600], rel=1e-12)
    # overspent: below 0, the window's slack pays; no rows left: 0
    assert tire_share(np.array([1100 * lim**2, 0.0]), 1000, 500, lim)[0] == pytest.approx(-0.2, rel=1e-12)
    assert tire_share(np.zeros(2), 1000, 1000, lim) == pytest.approx([0.0, 0.0])


def test_the_price_search_grows_then_aims_at_passives_tire_load_and_keeps_the_best_kept_run(monkeypatch):
    """priced_horizon on a stand-in receding horizon whose tire load excess over passive's falls
    linearly with the price, e(p) = 0.5 - 0.1 p (kept from p = 5 on), and whose J rises with it:
    0, then 1, 4, 16 (the first kept), then the price where the line through (4, 0.1) and (16, -1.1)
    meets the aim, 5.02, which is within tolerance: done. The run returned is that one."""
    import numpy as np

    import susp_ros.studies.bound_preview as bp
    from susp_ros.studies.bound import Limits

    asked = []
    limit = 0.08

    def fake(params, scenario, duration_s, horizon_s, every, max_iter, tail_s, on_window, tire_price, slope=0.1):
        asked.append(tire_price)
        excess = 0.5 - slope * tire_price
        metrics = {"dynamic_tire_load_rms_ratio": {"max": limit * (1 + excess)}, "peak_strut_travel_ratio": 0.2}
        return bp.HorizonResult(horizon_s=horizon_s, every=every, j=1.0 + 0.01 * tire_price, metrics=metrics,
                                areas=np.zeros((2, 2)), keeps_constraints=excess <= 0,
                                windows=[{"status": "Solve_Succeeded"}, {"status": "Maximum_Iterations_Exceeded"}],
                                wall_s=2.0, limits=Limits(tire_rms_ratio=limit, travel_ratio=0.2))

    monkeypatch.setattr(bp, "receding_horizon", fake)
    seen = []
    res, price, tries = bp.priced_horizon(None, "same_time", 0.2, 0.05, 25, steps=3, on_try=seen.append)
    aimed = 4 + 12 * (0.1 - bp.PRICE_AIM) / 1.2
    assert asked == pytest.approx([0.0, 1.0, 4.0, 16.0, aimed], rel=1e-12), asked
    assert [t["keeps_constraints"] for t in tries] == [False, False, False, True, True]
    assert [t["tire_excess"] for t in tries] == pytest.approx([0.5 - 0.1 * p for p in asked], rel=1e-9)
    assert seen == tries and all(t["windows_solved"] == 1 for t in tries)
    assert price == pytest.approx(aimed) and res.j == pytest.approx(1.0 + 0.01 * aimed)
    # a curved excess, e(p^3): at most `steps` more prices, each inside the interval left
    asked.clear()
    monkeypatch.setattr(bp, "receding_horizon",
                        lambda *a, **k: fake(*a, **dict(k, tire_price=k["tire_price"] ** 3, slope=0.1)))
    res, price, tries = bp.priced_horizon(None, "same_time", 0.2, 0.05, 25, steps=2)
    assert [t["price"] for t in tries[:3]] == [0.0, 1.0, 4.0] and len(tries) == 3 + 2  # (64 kept: then 2 steps)
    assert all(t["keeps_constraints"] == (t["tire_excess"] <= 0) for t in tries)
    assert 1.0 < tries[3]["price"] < tries[4]["price"] < 4.0  # each inside the interval the last left
    assert res.keeps_constraints and res.j == min(t["j"] for t in tries if t["keeps_constraints"])
    # price 0 keeps the limits: nothing else is tried
    asked.clear()
    monkeypatch.setattr(bp, "receding_horizon", lambda *a, **k: fake(*a, **dict(k, tire_price=k["tire_price"] + 6)))
    res, price, tries = bp.priced_horizon(None, "same_time", 0.2, 0.05, 25)
    assert asked == [6.0] and price == 0.0 and len(tries) == 1
    # no price keeps them: the last tried is returned, marked
    monkeypatch.setattr(bp, "receding_horizon", lambda *a, **k: fake(*a, **dict(k, tire_price=min(k["tire_price"], 4))))
    res, price, tries = bp.priced_horizon(None, "same_time", 0.2, 0.05, 25)
    assert not res.keeps_constraints and len(tries) == 2 + bp.PRICE_GROW_MAX
    assert price == bp.PRICE_START * bp.PRICE_GROWTH**bp.PRICE_GROW_MAX


@pytest.mark.parametrize("value", ["-1", "nan", "cheap", "inf"])
def test_a_bad_tire_price_is_refused_in_one_line(tmp_path, value):
    done = run_cli("susp_ros.bound", "preview", *CASE, "--tire-price", value, "--out", str(tmp_path))
    assert_one_line_error(done, "--tire-price", "share, search or a finite number >= 0")
    assert done.returncode == 2 and not (tmp_path / "preview.json").exists()
