"""One-line refusals everywhere: the cases of the reliability probe, each an exit 2 with one
``error:`` line, no traceback and nothing written; and finite numbers read alike in every decimal
and exponent form by ``--set``, study files and the params loader.

Real subprocess runs from a user's shell (test/helpers.py run_cli), in an empty folder each.
"""

from __future__ import annotations

import os
import stat

import pytest
import yaml
from helpers import assert_one_line_error, run_cli

from susp_ros.engine.study import parse_value, study_specs
from susp_ros.files import write_atomic
from susp_ros.model.params import YamlValueLoader, default_config_path, load_params

FORMS = ("3e6", "3.0e6", "3.0e+6", "3E6", "3000000", "3000000.0", "+3.0e6", "30.0e5")


def _files(folder) -> dict[str, tuple[bytes, int]]:
    """Every file under ``folder`` with its bytes and mode (what 'nothing written' compares)."""
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mode) for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize("form", FORMS)
def test_a_number_reads_the_same_in_every_form(tmp_path, form):
    assert parse_value(form) == 3e6  # --set
    text = default_config_path().read_text()
    assert text.count("tire_stiffness: 3.0e6 ") == 1
    config = tmp_path / "params.yaml"
    config.write_text(text.replace("tire_stiffness: 3.0e6 ", f"tire_stiffness: {form} "))
    params = load_params(config)  # the params loader
    assert params.vehicle.tire_stiffness == 3e6
    study = yaml.load(f"controllers: [passive]\ngrids:\n  g:\n    scenarios: [same_time]\n    set:\n"
                      f"      vehicle.tire_stiffness: [{form}]\n", Loader=YamlValueLoader)
    specs, _ = study_specs(study, params)  # a study file, as load_study reads it
    assert [s["vehicle.tire_stiffness"] for s in specs] == [3e6]


def test_exponent_forms_accepted_by_sim(tmp_path):
    proc = run_cli("susp_ros.sim", "--scenario", "same_time", "--duration", "0.01",
                   "--set", "vehicle.tire_stiffness=3.0e6", "--set", "road.speed=1e1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.slow  # a Dask cluster's start
def test_exponent_forms_accepted_by_a_study_file(tmp_path):
    study = tmp_path / "study.yaml"
    study.write_text("controllers: [passive]\ngrids:\n  g:\n    scenarios: [same_time]\n    set:\n"
                     "      road.speed: [2.0e1]\n      road.duration: [0.02]\n")
    proc = run_cli("susp_ros.sweep", "--study", str(study), "--out", "s.parquet", "--workers", "1", cwd=tmp_path,
                   timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "s.parquet").is_file()


STUDY_1E9 = ("controllers: [passive]\ngrids:\n  g:\n    scenarios: [same_time]\n    set:\n"
             "      road.duration: [1.0e+9]\n")

CASES = {
    "sweep_duration_1e9": (("susp_ros.sweep", "--scenarios", "same_time", "--controllers", "passive",
                            "--duration", "1e9", "--out", "s.parquet"), ("--duration", "memory")),
    "study_duration_1e9": (("susp_ros.sweep", "--study", "study.yaml", "--out", "s.parquet"),
                           ("road.duration of the run same_time/passive", "memory")),
    "run_domain_999": (("susp_ros.run", "--scenario", "same_time", "--duration", "0.1", "--bag", "b",
                        "--domain-id", "999"), ("--domain-id 999", "0..232")),
    "run_timeout_-5": (("susp_ros.run", "--scenario", "same_time", "--duration", "0.1", "--bag", "b",
                        "--timeout", "-5"), ("--timeout -5", "> 0")),
    "run_duration_1e-9": (("susp_ros.run", "--scenario", "same_time", "--duration", "1e-9", "--bag", "b"),
                          ("--duration", "one control period")),
    "sim_duration_1e-9": (("susp_ros.sim", "--scenario", "same_time", "--duration", "1e-9", "--csv", "r.csv"),
                          ("--duration", "one control period")),
    "sweep_duration_1e-9": (("susp_ros.sweep", "--scenarios", "same_time", "--controllers", "passive",
                             "--duration", "1e-9", "--out", "s.parquet"), ("--duration", "one control period")),
    "sim_csv_read_only": (("susp_ros.sim", "--scenario", "same_time", "--duration", "0.01", "--csv", "ro.csv"),
                          ("--csv ro.csv", "read-only")),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_refused_in_one_line_with_exit_2_and_nothing_written(tmp_path, case):
    args, needles = CASES[case]
    (tmp_path / "study.yaml").write_text(STUDY_1E9)
    ro = tmp_path / "ro.csv"
    ro.write_text("kept\n")
    ro.chmod(0o444)
    before = _files(tmp_path)
    proc = run_cli(*args, cwd=tmp_path, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert_one_line_error(proc, *needles)
    assert proc.stderr.startswith("error: "), proc.stderr
    assert _files(tmp_path) == before  # nothing written, nothing overwritten, no folder's file added
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro.csv", "study.yaml"]


def test_csv_onto_an_existing_file_keeps_its_mode(tmp_path):
    csv = tmp_path / "r.csv"
    csv.write_text("old\n")
    csv.chmod(0o644)
    proc = run_cli("susp_ros.sim", "--scenario", "same_time", "--duration", "0.01", "--csv", "r.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_IMODE(csv.stat().st_mode) == 0o644
    assert csv.read_text().startswith("t") and "old" not in csv.read_text()


def test_write_atomic_keeps_an_existing_mode_and_gives_a_new_file_the_umask(tmp_path):
    old = tmp_path / "old.txt"
    old.write_text("x")
    old.chmod(0o640)
    write_atomic(old, "y")
    assert stat.S_IMODE(old.stat().st_mode) == 0o640 and old.read_text() == "y"
    mask = os.umask(0o027)
    try:
        write_atomic(tmp_path / "new.txt", "z")
    finally:
        os.umask(mask)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o640
