"""The README's commands and figures, as a user meets them.

Every command line in the README's shell blocks is either run here, from a fresh directory, with
the outputs it names checked against values derived independently (the offline engine, the
committed reference results), or named in ``NOT_RUN_HERE`` with the reason. The generated
results table must be what ``scripts/update_readme.py`` makes from ``report/metrics.json``, the
robustness table what it makes from ``report/robustness/summary.json``.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT, cli_env, next_domain

from susp_ros.bag.reader import read_bag

README = ROOT / "README.md"
# Commands the suite cannot run inside itself, with the reason (CI runs the second; the first is
# the main job, checked from a fresh clone before every landing and by its own tests of job.py).
NOT_RUN_HERE = {
    "bash scripts/main.sh": "the main job (6 graph runs, about 90 s); its parts are tested in test_reference.py",
    "bash scripts/test.sh": "this test suite itself",
}


def _commands() -> list[str]:
    """Every command line of the README's ```bash blocks, comments stripped."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(encoding="utf-8"), re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #", 1)[0].strip()
            if line:
                out.append(line)
    return out


def _python_commands() -> list[str]:
    return [c for c in _commands() if c.startswith(".venv/bin/python ")]


def test_every_readme_command_is_run_here_or_says_why_not():
    commands = _commands()
    assert commands, "the README shows no command"
    for c in commands:
        assert c in NOT_RUN_HERE or c.startswith(".venv/bin/python -m susp_ros."), c
    for c in NOT_RUN_HERE:
        assert c in commands, f"NOT_RUN_HERE names {c!r}, which the README no longer shows"
        assert (ROOT / shlex.split(c)[1]).is_file(), c


def _run(command: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    argv = shlex.split(command)
    argv[0] = sys.executable  # the README's .venv/bin/python is this interpreter
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _reference(key: str) -> dict:
    return json.loads((ROOT / "report" / "metrics.json").read_text())[key]


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


@pytest.mark.ros
def test_readme_single_runs_give_the_reference_results(tmp_path):
    """The README's single offline run and single recorded ROS run, from a directory outside the
    repository: the offline metrics equal the reference results the README's table is made from,
    and the bag holds the whole run, labelled complete."""
    env = cli_env({"ROS_DOMAIN_ID": str(next_domain())})
    commands = _python_commands()
    assert any("susp_ros.sim" in c for c in commands) and any("susp_ros.run" in c for c in commands)
    for command in commands:
        done = _run(command, tmp_path, env)
        assert done.returncode == 0, (command, done.stderr[-3000:])
        argv = shlex.split(command)
        opts = dict(zip(argv[3::2], argv[4::2], strict=False))
        scenario, controller = opts["--scenario"], opts["--controller"]
        if argv[2] == "susp_ros.sim":
            metrics = json.loads((tmp_path / opts["--metrics-json"]).read_text())
            ref = _reference(f"{scenario}/{controller}")
            for name in ("body_displacement", "body_acceleration", "roll_angle", "suspension_deflection"):
                for kind in ("rms", "max"):
                    assert _close(metrics[name][kind], ref[name][kind]), (name, kind)
            with open(tmp_path / opts["--csv"], newline="") as fh:
                rows = list(csv.DictReader(fh))
            assert len(rows) == metrics["run"]["duration_s"] / metrics["run"]["period_s"] + 1
            assert float(rows[-1]["t"]) == pytest.approx(metrics["run"]["duration_s"])
        else:
            bag = read_bag(tmp_path / opts["--bag"])
            label = bag.metadata["custom_data"]
            assert (label["scenario"], label["controller"], label["status"]) == (scenario, controller, "complete")
            assert int(label["periods"]) == len(bag["/suspension/joint_states"])


def test_readme_results_table_is_the_reference_results():
    """The README's generated results table equals what update_readme.py makes of report/metrics.json."""
    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = mod.results_table(json.loads((ROOT / "report" / "metrics.json").read_text()))
    text = README.read_text(encoding="utf-8")
    assert mod.replace_block(text, "results", table, "README.md") == text, "run python scripts/update_readme.py"


def test_readme_robustness_table_is_the_robustness_summary():
    """The README's generated robustness table equals what update_readme.py makes of
    report/robustness/summary.json."""
    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = mod.robustness_table(json.loads((ROOT / "report" / "robustness" / "summary.json").read_text()))
    text = README.read_text(encoding="utf-8")
    assert "<!-- robustness:begin -->" in text
    assert mod.replace_block(text, "robustness", table, "README.md") == text, "run python scripts/update_readme.py"
