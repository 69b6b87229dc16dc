"""Docs that are made from what the project holds: the benchmark page from the committed runs
(``scripts/update_readme.py``), the map of where things are from the package's tree."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys

import pytest
from helpers import ROOT


def _update_readme():
    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmark_page_is_the_committed_runs():
    mod = _update_readme()
    runs = mod.bench_runs()
    assert runs, "no committed benchmark run in bench/results/"
    text = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    made = mod.replace_block(text, "bench", mod.bench_table(runs), "docs/benchmarks.md")
    assert made == text, "run python scripts/update_readme.py"


def _run(date: str, **figures) -> dict:
    return {"machine": {"cpu_model": "X", "cores": 2}, "date": date, "quick": False, **figures}


def test_each_figure_comes_from_the_newest_run_that_measured_it(tmp_path):
    """Three runs written by hand: a full run, a newer ``--only ros_lockstep`` run, and a newest one
    whose section failed; each row must name the run its value is from."""
    old = _run("2026-01-01T10:00:00+00:00", engine_rtf=500.0, ros_lockstep_rtf=1.5, node_discovery_max_s=0.7,
               skipped=[], engine={}, ros_lockstep={}, node_startup={})
    newer = _run("2026-01-02T10:00:00+00:00", ros_lockstep_rtf=1.9, skipped=["engine_rtf", "node_discovery_max_s"],
                 ros_lockstep={})
    failed = _run("2026-01-03T10:00:00+00:00", skipped=["engine_rtf", "ros_lockstep_rtf"],
                  unmeasured={"node_discovery_max_s": "section node_startup failed: boom"},
                  node_startup={"error": "boom"})
    for name, doc in (("a.json", newer), ("b.json", failed), ("c.json", old), ("latest.json", _run(
            "2026-02-01T00:00:00+00:00", engine_rtf=1.0))):
        (tmp_path / name).write_text(json.dumps(doc))
    mod = _update_readme()
    runs = mod.bench_runs(tmp_path)
    assert [name for name, _ in runs] == ["b.json", "a.json", "c.json"]  # newest first, latest.json left out
    table = mod.bench_table(runs)
    rows = {line.split(" | ")[0].strip("| `"): line for line in table.splitlines() if line.startswith("| `")}
    assert set(rows) == {"engine_rtf", "ros_lockstep_rtf", "node_discovery_max_s"}
    runs_listed = {}  # file stem -> (its [n], its command)
    for line in table.splitlines():
        if "`bench/results/" in line:
            cells = line.strip("|").split(" | ")
            runs_listed[re.search(r"`bench/results/(\w+)\.json`", cells[0]).group(1)] = (cells[0].split()[0], cells[2])
    assert rows["engine_rtf"] == f"| `engine_rtf` | 500 | >= 200x | yes | {runs_listed['c'][0]} |"
    assert rows["ros_lockstep_rtf"] == f"| `ros_lockstep_rtf` | 1.9 | >= 1.5x | yes | {runs_listed['a'][0]} |"
    assert rows["node_discovery_max_s"] == \
        f"| `node_discovery_max_s` | not measured | <= 2 s | **no** | {runs_listed['b'][0]} |"
    assert {k: cmd for k, (_, cmd) in runs_listed.items()} == {
        "a": "`python bench/run.py --only ros_lockstep`",
        "b": "`python bench/run.py --only node_startup`",
        "c": "`python bench/run.py`",
    }


def test_add_bench_copies_a_run_under_its_date_and_refuses_the_rest(tmp_path):
    mod = _update_readme()
    src = tmp_path / "latest.json"
    src.write_text(json.dumps(_run("2026-03-04T05:06:07+00:00", engine_rtf=400.0)))
    dest = mod.add_bench(src, tmp_path / "results")
    assert dest == tmp_path / "results" / "2026-03-04T0506Z.json" and dest.read_text() == src.read_text()
    with pytest.raises(ValueError, match="exists"):
        mod.add_bench(src, tmp_path / "results")
    src.write_text(json.dumps({**_run("2026-03-04T06:00:00+00:00"), "quick": True}))
    with pytest.raises(ValueError, match="--quick"):
        mod.add_bench(src, tmp_path / "results")
    src.write_text("{}")
    with pytest.raises(ValueError, match="date"):
        mod.add_bench(src, tmp_path / "results")
    assert [p.name for p in (tmp_path / "results").iterdir()] == ["2026-03-04T0506Z.json"]


def test_add_bench_of_a_quick_run_is_one_line_and_exit_2_before_anything_is_written(tmp_path):
    src = tmp_path / "quick.json"
    src.write_text(json.dumps({**_run("2026-03-04T05:06:07+00:00"), "quick": True}))
    before = {p: p.read_bytes() for p in [*(ROOT / "bench" / "results").glob("*"), ROOT / "docs" / "benchmarks.md"]}
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "update_readme.py"), "--add-bench", str(src)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "quick.json" in proc.stderr and "--quick" in proc.stderr
    assert not proc.stdout
    after = {p: p.read_bytes() for p in [*(ROOT / "bench" / "results").glob("*"), ROOT / "docs" / "benchmarks.md"]}
    assert after == before


def test_where_things_are_names_what_exists_and_every_subpackage():
    """docs/where.md: every path it names exists (``name.py`` in a folder's parentheses is that
    folder's module), and every subpackage of susp_ros has a row."""
    text = (ROOT / "docs" / "where.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| concept")]
    assert len(rows) >= 10, rows
    named = set()
    for row in rows:
        code = row.strip("|").split(" | ")[-1]
        folder = None
        for token in re.findall(r"`([^`]+)`", code):
            if "<" in token or " " in token:  # a pattern (susp_ros/<program>.py) or a command
                continue
            if token.endswith("/"):
                folder = token
            if "/" in token:
                path = ROOT / token
            elif re.fullmatch(r"\w+\.py", token):
                assert folder is not None, (token, row)
                path = ROOT / folder / token
            else:
                continue
            assert path.exists(), f"docs/where.md names {token} ({path.relative_to(ROOT)}), which does not exist"
            named.add(path.relative_to(ROOT).as_posix().rstrip("/"))
    packages = {p.parent.relative_to(ROOT).as_posix() for p in (ROOT / "susp_ros").glob("*/**/__init__.py")}
    missing = sorted(p for p in packages if p not in named and not any(n.startswith(p + "/") for n in named))
    assert not missing, f"docs/where.md has no row for {missing}"
