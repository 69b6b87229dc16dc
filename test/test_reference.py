"""The reference results (report/): equal within round-off is left alone, a real change replaces them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from helpers import ROOT

from susp_ros.apps import reference as rf

COMMITTED = ROOT / "report"


def _copy_reference(dst: Path) -> Path:
    """The committed files the main job produces, copied to ``dst``."""
    for rel in rf.reference_files(COMMITTED):
        (dst / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(COMMITTED / rel, dst / rel)
    return dst


def _nudge(doc, factor: float) -> int:
    """Multiply every float of a parsed JSON document by ``factor`` in place; returns how many."""
    n = 0
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for k, v in list(items):
        if isinstance(v, float) and v != 0.0:
            doc[k] = v * factor
            n += 1
        elif isinstance(v, dict | list):
            n += _nudge(v, factor)
    return n


def test_committed_reference_holds_what_the_main_job_writes():
    files = {str(p) for p in rf.reference_files(COMMITTED)}
    assert {"metrics.json", "report.md", "ros/metrics.json", "ros/report.md"} <= files
    assert any(f.startswith("ros/") and f.endswith(".png") for f in files)
    assert rf.differences(COMMITTED, COMMITTED) == []


def test_round_off_leaves_the_reference_untouched(tmp_path):
    run, ref = _copy_reference(tmp_path / "run"), _copy_reference(tmp_path / "ref")
    for rel in ("metrics.json", "ros/metrics.json"):
        doc = json.loads((run / rel).read_text())
        assert _nudge(doc, 1 + 1e-12) > 50  # the 12th digit, as between CPUs
        (run / rel).write_text(json.dumps(doc))
    (run / "ros" / "same_time_fl_lqr.png").write_bytes(b"redrawn")  # a plot alone is no change
    before = {p: p.read_bytes() for p in ref.rglob("*") if p.is_file()}
    assert rf.update(run, ref) == []
    assert {p: p.read_bytes() for p in ref.rglob("*") if p.is_file()} == before  # nothing written
    (run / "ros" / "new.png").write_bytes(b"new plot")
    assert rf.differences(run, ref) == [f"{Path('ros/new.png')}: not in the reference"]  # a new file is


def test_a_change_beyond_round_off_replaces_the_reference(tmp_path):
    run, ref = _copy_reference(tmp_path / "run"), _copy_reference(tmp_path / "ref")
    doc = json.loads((run / "ros" / "metrics.json").read_text())
    key = next(iter(doc))
    doc[key]["body_acceleration"]["rms"] *= 1 + 1e-6
    (run / "ros" / "metrics.json").write_text(json.dumps(doc))
    found = rf.differences(run, ref)
    assert found == [
        f"{Path('ros/metrics.json')}: /{key}/body_acceleration/rms: "
        f"{doc[key]['body_acceleration']['rms']!r}, reference "
        f"{json.loads((ref / 'ros' / 'metrics.json').read_text())[key]['body_acceleration']['rms']!r}"
    ]
    assert rf.update(run, ref) == found
    assert (ref / "ros" / "metrics.json").read_text() == (run / "ros" / "metrics.json").read_text()
    assert rf.differences(run, ref) == []


@pytest.mark.parametrize(
    ("new", "old", "same"),
    [
        ("| rms | 1.24 | -3.5 % |", "| rms | 1.23 | -3.5 % |", True),  # a rounding step, after round-off
        ("| rms | 1.25 | -3.5 % |", "| rms | 1.23 | -3.5 % |", False),  # two steps: a real change
        ("| rms | 1.23 | -3.6 % |", "| rms | 1.23 | -3.5 % |", True),
        ("| rms | 1.23 | -3.7 % |", "| rms | 1.23 | -3.5 % |", False),
        ("| max | 1.23 | -3.5 % |", "| rms | 1.23 | -3.5 % |", False),  # the text changed
        ("x 4.51e-03 y", "x 4.50e-03 y", True),
        ("x 4.52e-03 y", "x 4.50e-03 y", False),
        ("| 1.23 | 7 |", "| 1.23 |", False),  # a number more
        ("from `config/params.yaml` (19.3 s).", "from `config/params.yaml` (0.8 s).", False),
    ],
)
def test_markdown_numbers_compare_to_their_printed_digit(new, old, same):
    assert (rf.markdown_differences(new, old) == []) is same
    assert rf.markdown_differences(new + "\nline", old) == ["2 lines, reference 1"]


@pytest.mark.parametrize(
    ("new", "old", "same"),
    [
        ({"a": 1.0 + 1e-12}, {"a": 1.0}, True),
        ({"a": 1.0 + 1e-8}, {"a": 1.0}, False),
        ({"a": 1e-17}, {"a": 0.0}, True),
        ({"a": 1e-12}, {"a": 0.0}, False),
        ({"a": 2}, {"a": 2.0}, True),
        ({"a": True}, {"a": 1}, False),
        ({"a": float("nan")}, {"a": float("nan")}, True),
        ({"a": float("nan")}, {"a": 1.0}, False),
        ({"a": [1.0, 2.0]}, {"a": [1.0]}, False),
        ({"a": "x"}, {"a": "y"}, False),
        ({"a": 1.0, "b": 1.0}, {"a": 1.0}, False),
        ({"a": {"b": 1.0}}, {"a": {"c": 1.0}}, False),
    ],
)
def test_json_numbers_compare_with_a_relative_tolerance(new, old, same):
    assert (rf.json_differences(new, old) == []) is same


def test_cli_check_update_and_refusals(tmp_path, capsys):
    run, ref = _copy_reference(tmp_path / "run"), _copy_reference(tmp_path / "ref")
    assert rf.main([str(run), "--reference", str(ref), "--check"]) == 0
    md = (run / "report.md").read_text()
    (run / "report.md").write_text(md.replace("# Passive", "# Active", 1))
    assert rf.main([str(run), "--reference", str(ref), "--check"]) == 1
    assert (ref / "report.md").read_text() == md  # --check writes nothing
    assert rf.main([str(run), "--reference", str(ref)]) == 0
    assert (ref / "report.md").read_text().startswith("# Active")
    capsys.readouterr()
    with pytest.raises(SystemExit) as err:
        rf.main([str(tmp_path / "none"), "--reference", str(ref)])
    assert err.value.code == 2 and "no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as err:
        rf.main([str(tmp_path / "empty"), "--reference", str(ref)])
    assert err.value.code == 2 and "no metrics.json" in capsys.readouterr().err
