"""The robustness report of ``sweep report``: hand-made rows whose paired changes are worked out by
hand, the refusal of a study without the needed columns, and one small real study end to end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pyarrow.parquet")

from susp_ros.studies.store import read_sweep, write_parquet  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ["scenario", "controller", "road.speed", "valve.time_constant"]
ROAD = "iso8608:C:1"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["DASK_DISTRIBUTED__WORKER__DAEMON"] = "False"
    return env


def _report(parquet: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "susp_ros.sweep", "report", str(parquet), "--out", str(out)],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=180)


def _road(ctl: str, speed: float, tau: float, wk: float, tire: float, travel: float, lifts: int) -> dict:
    return {"scenario": ROAD, "controller": ctl, "road.speed": speed, "valve.time_constant": tau,
            "wk_rms_body_acceleration": wk, "dynamic_tire_load_rms_ratio.max": tire,
            "peak_strut_travel_ratio": travel, "wheel_lift_off_count": float(lifts), "error": None}


ENTRIES = [(m, k) for m in ("body_displacement", "body_acceleration", "suspension_deflection") for k in ("rms", "max")]


def _bump(ctl: str, tau: float, values: dict[tuple[str, str], float]) -> dict:
    row = {"scenario": "same_time", "controller": ctl, "road.speed": None, "valve.time_constant": tau, "error": None}
    for m, k in ENTRIES:
        row[f"{m}.{k}"] = values.get((m, k), 1.0)
    return row


def _hand_rows() -> list[dict]:
    rows = [
        _road("passive", 5.0, 0.0, 1.0, 0.20, 0.50, 0),
        _road("passive", 10.0, 0.0, 2.0, 0.40, 0.40, 2),
        # skyhook at 5 m/s: -20 %, -10 %, -10 %, +0 lift-offs: all four targets met
        _road("skyhook", 5.0, 0.0, 0.80, 0.18, 0.45, 0),
        # at 10 m/s: -5 % (Wk target missed), +25 % (missed), 0 % (met: equal), +1 lift-off (missed)
        _road("skyhook", 10.0, 0.0, 1.90, 0.50, 0.40, 3),
        # a case without its passive run: unpaired, meets none
        _road("skyhook", 5.0, 0.01, 0.10, 0.10, 0.10, 0),
        # hybrid at 5 m/s: +50 %, 0 %, +20 %, +2 lift-offs against passive's none
        _road("hybrid", 5.0, 0.0, 1.50, 0.20, 0.60, 2),
        # at 10 m/s: -20 %, -10 %, -25 %, -1 lift-off: all met
        _road("hybrid", 10.0, 0.0, 1.60, 0.36, 0.30, 1),
    ]
    rows += [_bump("passive", t, {}) for t in (0.0, 0.01)]
    # skyhook, tau 0: every entry -50 % but body displacement RMS -5 % (needs -8.3 %: margin +3.3) and
    # deflection max -2 % (needs < 0: met, margin -2); 5 of 6 met, worst margin +3.3 %.
    half = {e: 0.5 for e in ENTRIES}
    worse = {("body_displacement", "rms"): 0.95, ("suspension_deflection", "max"): 0.98}
    rows.append(_bump("skyhook", 0.0, {**half, **worse}))
    # tau 10 ms: all -50 %: margins -41.7, -50, -50, -42.3, -38.5, -50: worst -38.5 %, 6 of 6 met.
    rows.append(_bump("skyhook", 0.01, half))
    rows += [_bump("hybrid", t, half) for t in (0.0, 0.01)]
    return rows


@pytest.mark.slow
def test_hand_made_rows_give_the_hand_worked_changes(tmp_path):
    parquet = tmp_path / "hand.parquet"
    write_parquet(_hand_rows(), parquet, {"inputs": INPUTS, "study": "hand.yaml"})
    done = _report(parquet, tmp_path / "rep")
    assert done.returncode == 0, done.stderr
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert list(s["controllers"]) == ["skyhook", "hybrid"]
    sky = s["controllers"]["skyhook"]["roads"]
    assert (sky["cases"], sky["unpaired"]) == (3, 1)
    assert sky["wk"]["mean"] == pytest.approx(-12.5) and sky["wk"]["worst"] == pytest.approx(-5.0)
    assert sky["tire_load"]["mean"] == pytest.approx(7.5) and sky["tire_load"]["worst"] == pytest.approx(25.0)
    assert sky["travel"]["mean"] == pytest.approx(-5.0) and sky["travel"]["worst"] == pytest.approx(0.0)
    assert sky["lift_offs"]["mean"] == pytest.approx(0.5) and sky["lift_offs"]["worst"] == pytest.approx(1.0)
    assert sky["meets"] == {"wk": 1, "tire_load": 1, "travel": 2, "lift_offs": 1, "all": 1}
    hyb = s["controllers"]["hybrid"]["roads"]
    assert (hyb["cases"], hyb["unpaired"]) == (2, 0)
    assert hyb["wk"]["mean"] == pytest.approx(15.0) and hyb["wk"]["worst"] == pytest.approx(50.0)
    assert hyb["tire_load"]["mean"] == pytest.approx(-5.0) and hyb["tire_load"]["worst"] == pytest.approx(0.0)
    assert hyb["travel"]["mean"] == pytest.approx(-2.5) and hyb["travel"]["worst"] == pytest.approx(20.0)
    assert hyb["lift_offs"]["mean"] == pytest.approx(0.5) and hyb["lift_offs"]["worst"] == pytest.approx(2.0)
    assert hyb["meets"] == {"wk": 1, "tire_load": 1, "travel": 1, "lift_offs": 1, "all": 1}
    per_tau = s["controllers"]["skyhook"]["roads_per_tau"]
    assert list(per_tau) == ["0 ms", "10 ms"]
    assert per_tau["0 ms"]["cases"] == 2 and per_tau["0 ms"]["meets"]["all"] == 1
    assert per_tau["10 ms"] == {**per_tau["10 ms"], "cases": 1, "unpaired": 1}
    assert per_tau["10 ms"]["meets"]["all"] == 0 and per_tau["10 ms"]["wk"]["mean"] is None
    bumps = s["controllers"]["skyhook"]["bumps_per_tau"]
    assert bumps["0 ms"]["margin_pct"] == pytest.approx(-5.0 + 8.3)
    assert (bumps["0 ms"]["met"], bumps["0 ms"]["entries"]) == (5, 6)
    assert bumps["0 ms"]["worst_entry"] == "same_time body_displacement rms"
    assert bumps["10 ms"]["margin_pct"] == pytest.approx(-50.0 + 11.5) and bumps["10 ms"]["met"] == 6
    assert s["controllers"]["skyhook"]["bump_worst_margin_pct"] == pytest.approx(3.3)
    assert s["controllers"]["hybrid"]["bump_worst_margin_pct"] == pytest.approx(-38.5)
    md = (tmp_path / "rep" / "robustness.md").read_text()
    assert "| `skyhook` | 3 | -12.5 % / -5.0 % | +7.5 % / +25.0 % | -5.0 % / +0.0 % | +0.50 / +1.00 | - / - " \
           "| 1/3 | 1/3 | 2/3 | 1/3 | 1/3 |" in md
    assert "| `skyhook` | +3.3 % (5/6) | -38.5 % (6/6) | +3.3 % |" in md
    for ctl in ("skyhook", "hybrid"):
        assert (tmp_path / "rep" / f"robustness_{ctl}.png").stat().st_size > 5000
        assert f"robustness_{ctl}.png" in md


@pytest.mark.slow
def test_a_study_lacking_a_needed_column_is_refused_in_one_line(tmp_path):
    rows = [{k: v for k, v in r.items() if k != "peak_strut_travel_ratio"} for r in _hand_rows()]
    parquet = tmp_path / "old.parquet"
    write_parquet(rows, parquet, {"inputs": INPUTS, "study": "old.yaml"})
    done = _report(parquet, tmp_path / "rep")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"error: {parquet}: the robustness report needs the columns peak_strut_travel_ratio (missing)"]
    assert not (tmp_path / "rep").exists()


@pytest.mark.slow
def test_a_grid_sweep_gets_no_robustness_report(tmp_path):
    parquet = tmp_path / "grid.parquet"
    write_parquet(_hand_rows(), parquet, {"inputs": INPUTS})
    done = _report(parquet, tmp_path / "rep")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "rep" / "sweep.md").is_file() and not (tmp_path / "rep" / "summary.json").exists()


@pytest.mark.slow
def test_a_small_real_study_end_to_end(tmp_path):
    """2 speeds x 1 class x 1 seed x 2 controllers on the unilateral tire, plus one bump: the
    summary's figures are those worked out here from the study's own rows."""
    study = tmp_path / "tiny.yaml"
    study.write_text("controllers: [passive, skyhook]\ngrids:\n  roads:\n    roads: {classes: [D], seeds: [4]}\n"
                     "    set:\n      road.duration: 2.0\n      vehicle.tire_contact: unilateral\n"
                     "      road.speed: [10.0, 25.0]\n  bumps:\n    scenarios: [same_time]\n")
    parquet = tmp_path / "tiny.parquet"
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "--study", str(study), "--out", str(parquet),
                           "--workers", "1"], cwd=ROOT, env=_env(), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    rows, _ = read_sweep(parquet)
    assert len(rows) == 6 and all(r["error"] is None for r in rows)
    road = {(r["controller"], r["road.speed"]): r for r in rows if r["scenario"] == "iso8608:D:4"}
    assert all(r["lift_off_time_s.left"] is not None for r in road.values())
    assert all(r["lift_off_time_s.left"] is None for r in rows if r["scenario"] == "same_time")
    rep = _report(parquet, tmp_path / "rep")
    assert rep.returncode == 0, rep.stderr
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert s["road_tire_contact"] == ["unilateral"] and list(s["controllers"]) == ["skyhook"]
    sky = s["controllers"]["skyhook"]
    for key, col in (("wk", "wk_rms_body_acceleration"), ("tire_load", "dynamic_tire_load_rms_ratio.max"),
                     ("travel", "peak_strut_travel_ratio")):
        changes = [100 * (road[("skyhook", v)][col] / road[("passive", v)][col] - 1) for v in (10.0, 25.0)]
        assert sky["roads"][key]["mean"] == pytest.approx(sum(changes) / 2, rel=1e-12)
        assert sky["roads"][key]["worst"] == pytest.approx(max(changes), rel=1e-12)
    lifts = [road[("skyhook", v)]["wheel_lift_off_count"] - road[("passive", v)]["wheel_lift_off_count"]
             for v in (10.0, 25.0)]
    assert sky["roads"]["lift_offs"]["worst"] == max(lifts)
    off = [sum(road[("skyhook", v)][f"lift_off_time_s.{w}"] - road[("passive", v)][f"lift_off_time_s.{w}"]
               for w in ("left", "right")) for v in (10.0, 25.0)]
    assert sky["roads"]["lift_off_time_s"]["mean"] == pytest.approx(sum(off) / 2, rel=1e-12, abs=1e-12)
    wk_met = sum(road[("skyhook", v)]["wk_rms_body_acceleration"] <= 0.85 * road[("passive", v)][
        "wk_rms_body_acceleration"] for v in (10.0, 25.0))
    assert sky["roads"]["meets"]["wk"] == wk_met
    bump = {r["controller"]: r for r in rows if r["scenario"] == "same_time"}
    need = {("body_displacement", "rms"): 8.3, ("suspension_deflection", "rms"): 11.5,  # the paper's text
            ("body_acceleration", "max"): 7.7}
    margin = max(100 * (bump["skyhook"][f"{m}.{k}"] / bump["passive"][f"{m}.{k}"] - 1) + need.get((m, k), 0.0)
                 for m, k in ENTRIES)
    assert sky["bump_worst_margin_pct"] == pytest.approx(margin, rel=1e-12)
    assert list(sky["bumps_per_tau"]) == ["config"] and sky["bumps_per_tau"]["config"]["entries"] == 6
    assert (tmp_path / "rep" / "robustness_skyhook.png").stat().st_size > 5000
    assert (tmp_path / "rep" / "sweep.md").is_file()


@pytest.mark.slow
def test_the_script_refuses_an_existing_folder_and_replaces_it_only_when_done(tmp_path):
    study = tmp_path / "tiny.yaml"
    study.write_text("controllers: [passive, hybrid]\ngrids:\n  roads:\n    roads: {classes: [C], seeds: [1]}\n"
                     "    set: {road.duration: 1.0, road.speed: [10.0, 20.0]}\n")
    out = tmp_path / "rob"
    out.mkdir()
    (out / "old.txt").write_text("kept")

    def script(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["bash", str(ROOT / "scripts" / "robustness.sh"), "--out", str(out), *args],
                              cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)

    done = script("--study", str(study))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"error: --out {out}: exists (nothing is overwritten; --replace "
                                                "to regenerate it)"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("controllers: [nope]\ngrids: {a: {scenarios: [same_time]}}\n")
    done = script("--replace", "--study", str(bad))
    assert done.returncode == 2 and "--controllers 'nope'" in done.stderr
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".robustness")] == []
    assert (out / "old.txt").read_text() == "kept"
    done = script("--replace", "--study", str(study), "--workers", "1")
    assert done.returncode == 0, done.stderr[-2000:]
    assert not (out / "old.txt").exists()
    assert {"robustness.md", "summary.json", "robustness.parquet", "robustness_hybrid.png"} <= {
        p.name for p in out.iterdir()}
    rows, _ = read_sweep(out / "robustness.parquet")
    assert len(rows) == 4 and "updated README.md" not in done.stdout


def test_the_committed_report_is_the_report_of_its_rows():
    """report/robustness/summary.json is what the report makes of the committed rows
    (robustness.parquet), and the rows are the study file's grid."""
    from susp_ros.engine.study import load_study
    from susp_ros.files import json_safe
    from susp_ros.model.params import load_params
    from susp_ros.studies.robustness import markdown, summarize

    folder = ROOT / "report" / "robustness"
    rows, meta = read_sweep(folder / "robustness.parquet")
    specs, inputs = load_study(ROOT / meta["study"], load_params())
    assert meta["inputs"] == inputs and len(rows) == len(specs)
    assert [{k: r[k] for k in s} for r, s in zip(rows, specs, strict=True)] == specs
    assert all(r["error"] is None for r in rows)
    summary = summarize(rows, meta)
    assert json.loads((folder / "summary.json").read_text()) == json_safe(summary)
    pngs = {ctl: f"robustness_{ctl}.png" for ctl in summary["controllers"]}
    assert (folder / "robustness.md").read_text() == markdown(summary, pngs)
    assert all((folder / png).is_file() for png in pngs.values())
