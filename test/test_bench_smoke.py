"""bench/run.py --quick (what CI runs): exits 0 and writes the JSON keys later sections and reports read."""

from __future__ import annotations

import json
import subprocess
import sys

from helpers import ROOT, cli_env

KEYS = ("machine", "date", "engine_rtf", "engine_vs_best_scipy", "engine_vs_python_control")


def test_quick_bench_writes_json(tmp_path):
    out = tmp_path / "latest.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "run.py"), "--quick", "--out", str(out)],
        cwd=ROOT,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(out.read_text())
    for key in KEYS:
        assert key in data, key
    for key in ("cpu_model", "cores", "ram_gb", "python", "numpy", "numba"):
        assert key in data["machine"], key
