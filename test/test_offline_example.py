"""examples/offline_law.py: the package's laws and a user-defined one run offline, metrics printed.

The printed values are checked against the offline engine run here; the example's own law is
checked period by period against its rule, computed here from the run's state columns.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, cli_env

from susp_ros.engine.experiment import run
from susp_ros.model.params import load_params

EXAMPLE = ROOT / "examples" / "offline_law.py"
SCENARIO, DURATION_S = "different_time", 1.0
SHOWN = (("body_acceleration", "rms"), ("roll_acceleration", "rms"), ("suspension_deflection", "max"))


def _example():
    spec = importlib.util.spec_from_file_location("offline_law", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _table(stdout: str) -> dict[str, list[float]]:
    rows = {}
    for line in stdout.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and cells[0] not in ("controller",) and not cells[0].startswith("---"):
            rows[cells[0]] = [float(c.split(" ")[0]) for c in cells[1:]]
    return rows


@pytest.mark.slow
def test_the_example_prints_the_engine_metrics_of_each_law(tmp_path):
    proc = subprocess.run([sys.executable, str(EXAMPLE), "--scenario", SCENARIO, "--duration", str(DURATION_S)],
                          cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = _table(proc.stdout)
    assert list(rows) == ["passive", "skyhook", "on_off_skyhook"], proc.stdout
    params = load_params()
    laws = {"passive": "passive", "skyhook": "skyhook", "on_off_skyhook": _example().OnOffSkyhook(params)}
    for name, law in laws.items():
        metrics = run(params, SCENARIO, law, duration_s=DURATION_S)[1]
        expected = [float(f"{metrics[key][kind]:.6g}") for key, kind in SHOWN]
        assert rows[name] == expected, (name, rows[name], expected)
    assert rows["skyhook"] != rows["passive"] != rows["on_off_skyhook"]


def test_the_user_defined_law_runs_its_rule_in_the_engine():
    params = load_params()
    law = _example().OnOffSkyhook(params)
    assert law.kernel is None  # a law of its own: the engine's Python loop runs it
    result, _ = run(params, SCENARIO, law, duration_s=DURATION_S)
    cols = result.columns
    a, lo, hi = params.vehicle.half_track, params.valve.orifice_area_min, params.valve.orifice_area_max
    for side, sign, wheel in (("area_l", 1.0, "dz_lw"), ("area_r", -1.0, "dz_rw")):
        body = cols["dz_b"] + sign * a * cols["dtheta"]
        hard = body * (cols[wheel] - body) < 0.0
        expected = np.where(hard, lo, hi)
        np.testing.assert_array_equal(cols[side][:-1], expected[:-1], err_msg=side)  # the last row holds its last
        assert 0.1 < np.mean(hard) < 0.9, side  # both states occur
