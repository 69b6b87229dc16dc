"""``python -m susp_ros.bags info|export`` and ``susp_ros.bag.series.read_frame``, on the frozen bag
(a lock-step run of the graph) against rosbags' counts and against ``sim --csv`` of the same case."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from susp_ros.apps.bags import main
from susp_ros.apps.sim import csv_text
from susp_ros.bag.series import EXPORT_COLUMNS, read_frame
from susp_ros.engine.experiment import run
from susp_ros.model.layout import CSV_COLUMNS, SIM_CSV_COLUMNS
from susp_ros.model.params import load_params

RESOURCES = Path(__file__).with_name("resources")
FROZEN = RESOURCES / "frozen_bag"
EXPECTED = json.loads((RESOURCES / "frozen_bag.json").read_text())


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_info_prints_what_ros2_bag_info_does_and_agrees_with_rosbags(capsys):
    from rosbags.highlevel import AnyReader

    code, out, err = _run(capsys, "info", str(FROZEN))
    assert code == 0 and not err
    with AnyReader([FROZEN]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        duration = reader.duration - 1  # rosbags counts both ends
        total = reader.message_count
    assert counts == EXPECTED["whole"]["counts"]
    assert f"Messages:          {total}\n" in out
    assert f"Duration:          {duration / 1e9:.9f}".rstrip("0") in out
    for topic, n in counts.items():
        assert f"Topic: {topic} | Type: {types[topic]} | Count: {n} | Serialization Format: cdr | QoS: " in out
    assert "QoS: unknown, reliable, transient_local" in out  # the latched configuration topic
    rec = EXPECTED["recorded"]
    assert f"Run:               scenario: {rec['scenario']}\n" in out
    assert f"controller: {rec['controller']}\n" in out


def test_export_of_a_lockstep_bag_is_sim_csv_of_the_same_case(tmp_path, capsys):
    """The frozen bag is iso8608:C:1 / fl_lqr for 0.05 s at 1 kHz, recorded from the ROS graph:
    its export holds sim's CSV columns as the offline engine computes them (to 1e-9), and the
    commanded areas (which the plant applied unclamped)."""
    rec = EXPECTED["recorded"]
    result, _ = run(load_params(), rec["scenario"], rec["controller"], duration_s=rec["duration_s"])
    offline = pd.read_csv(io.StringIO(csv_text(result)))
    out = tmp_path / "run.csv"
    code, _, err = _run(capsys, "export", str(FROZEN), "--csv", str(out))
    assert code == 0 and f"wrote {out} ({len(offline)} rows" in err
    exported = pd.read_csv(out)
    assert list(exported.columns) == list(SIM_CSV_COLUMNS)  # sim --csv's columns, in its order
    np.testing.assert_allclose(exported[list(CSV_COLUMNS)].to_numpy(), offline[list(CSV_COLUMNS)].to_numpy(),
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(exported[["cmd_area_l", "cmd_area_r"]].to_numpy(),
                               offline[["area_l", "area_r"]].to_numpy(), rtol=1e-9, atol=0)
    frame = read_frame(FROZEN)  # the documented Python entry: the same table
    assert list(frame.columns) == list(EXPORT_COLUMNS)
    np.testing.assert_array_equal(frame.to_numpy(), exported.to_numpy())
    parquet = tmp_path / "run.parquet"
    assert _run(capsys, "export", str(FROZEN), "--parquet", str(parquet))[0] == 0
    pd.testing.assert_frame_equal(pd.read_parquet(parquet), frame)


def test_export_of_topics_is_a_long_table(tmp_path, capsys):
    out = tmp_path / "clock.parquet"
    code, _, _ = _run(capsys, "export", str(FROZEN), "--parquet", str(out), "--topics", "/clock")
    assert code == 0
    table = pd.read_parquet(out)
    n = EXPECTED["whole"]["counts"]["/clock"]
    assert len(table) == 2 * n and set(table["field"]) == {"clock.sec", "clock.nanosec"}
    ns = table[table["field"] == "clock.sec"]["value"].to_numpy() * 1e9 + \
        table[table["field"] == "clock.nanosec"]["value"].to_numpy()
    np.testing.assert_array_equal(ns, np.arange(n) * 1_000_000.0)  # /clock of a 1 kHz lock-step run


@pytest.mark.parametrize("argv", [
    ["export", "{bag}"],  # no output named
    ["export", "{bag}", "--csv", "{tmp}/x.csv", "--topics", "/nope"],
    ["export", "{bag}", "--csv", "{tmp}"],  # a directory
    ["info", "{tmp}/missing"],
    ["info", "{damaged}"],
])
def test_bad_input_is_one_line_and_nothing_written(tmp_path, capsys, argv):
    damaged = tmp_path / "damaged"
    shutil.copytree(FROZEN, damaged)
    mcap = next(damaged.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0x01  # inside a chunk
    mcap.write_bytes(bytes(data))
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = _run(capsys, *(a.format(bag=FROZEN, tmp=tmp_path, damaged=damaged) for a in argv))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and not out and len(lines) == 1 and lines[0].startswith("error: "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    if argv[-1] == "{damaged}":
        assert "damaged: chunk" in lines[0] and str(mcap) in lines[0]


@pytest.mark.ros
def test_the_player_refuses_a_damaged_bag_before_it_publishes(tmp_path):
    import subprocess
    import sys

    from helpers import ROOT, cli_env, next_domain

    from susp_ros.ros.runtime.env import ros_env

    damaged = tmp_path / "damaged"
    shutil.copytree(FROZEN, damaged)
    mcap = next(damaged.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0x01
    mcap.write_bytes(bytes(data))
    player = subprocess.run(
        [sys.executable, "-m", "susp_ros.ros.nodes.player", "--ros-args", "-p", f"bag:={damaged}"],
        cwd=ROOT, env=cli_env(ros_env(next_domain())), capture_output=True, text=True, timeout=120,
    )
    lines = [line for line in player.stderr.splitlines() if line.strip()]
    assert player.returncode == 2, player.stderr
    assert any(f"{mcap}: damaged: chunk" in line for line in lines), player.stderr
    assert "Traceback" not in player.stderr


def test_python_m_susp_ros_bag_is_the_same_program_and_read_frame_is_the_packages_entry(tmp_path):
    """``python -m susp_ros.bag`` as the issue names it: the same output as ``python -m susp_ros.bags``
    and its own name in a refusal; ``from susp_ros.bag import read_frame`` is series.read_frame,
    loaded on first use only (a node importing the writer does not load the reader and pandas)."""
    import subprocess
    import sys

    from helpers import assert_one_line_error, run_cli

    import susp_ros.bag
    from susp_ros.bag import series

    alias, program = (run_cli(m, "info", str(FROZEN)) for m in ("susp_ros.bag", "susp_ros.bags"))
    assert alias.returncode == program.returncode == 0, alias.stderr + program.stderr
    assert alias.stdout == program.stdout and f"Messages:          {sum(EXPECTED['whole']['counts'].values())}\n" \
        in alias.stdout
    out = tmp_path / "run.csv"
    exported = run_cli("susp_ros.bag", "export", str(FROZEN), "--csv", str(out))
    assert exported.returncode == 0, exported.stderr
    pd.testing.assert_frame_equal(pd.read_csv(out), susp_ros.bag.read_frame(FROZEN), check_exact=False, rtol=0,
                                  atol=0)
    refused = run_cli("susp_ros.bag", "info", str(tmp_path / "missing"))
    assert_one_line_error(refused, str(tmp_path / "missing"))
    assert "(see python -m susp_ros.bag --help)" in run_cli("susp_ros.bag", "nope").stderr
    assert susp_ros.bag.read_frame is series.read_frame and "read_frame" in dir(susp_ros.bag)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        susp_ros.bag.nope  # noqa: B018
    probe = ("import sys, susp_ros.bag.writer; "
             "print(sorted(m for m in ('susp_ros.bag.series', 'pandas') if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert loaded.returncode == 0 and loaded.stdout.strip() == "[]", loaded.stdout + loaded.stderr
