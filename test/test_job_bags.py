"""``python -m susp_ros.bag info|export`` on the bags of the main job (``scripts/main.sh``: passive,
fl_lqr and bounded_hybrid on both paper scenarios, lock-step, in ``bags/<stamp>/``; ``bags/latest``
points at the newest set) against what ``rosbags`` reads from the same files, and against
``python -m susp_ros.sim --csv`` of the same case.

The bag set is ``$SUSP_ROS_JOB_BAGS`` or else this checkout's ``bags/latest``; without one the tests
say so and skip (the frozen bag's version of the same checks is ``test_bags.py``). Per bag:

- ``info``: the message count, duration, start and end, and per topic the type and count are
  rosbags' (``AnyReader``) own;
- ``export --csv``: one row per distinct ``/suspension/joint_states`` stamp rosbags decodes, the state
  columns equal to its positions and velocities and the commanded areas to its
  ``/suspension/orifice/command`` (bit for bit: the CSV has 17 digits); and, for a lock-step bag,
  every column equal to ``sim --csv`` of the bag's scenario, controller and duration to 1e-9 (relative,
  and absolute for the values near 0: the pressures, ~1e7 Pa, differ in their last bits).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import ROOT, cli_env

from susp_ros.apps.bags import main
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import run_info
from susp_ros.model.layout import SIM_CSV_COLUMNS, STATE_NAMES
from susp_ros.wire import topics as tp

JOB_BAGS = Path(os.environ.get("SUSP_ROS_JOB_BAGS") or ROOT / "bags" / "latest")
BAGS = sorted(p for p in JOB_BAGS.iterdir() if (p / "metadata.yaml").is_file()) if JOB_BAGS.is_dir() else []

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not BAGS, reason=f"no bags of the main job in {JOB_BAGS} (run scripts/main.sh, or set "
                                        "SUSP_ROS_JOB_BAGS to a bag set; test_bags.py checks the frozen bag)"),
]


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _rosbags(bag: Path) -> dict:
    """What rosbags reads: counts and types per topic, totals, times, and the decoded states and commands."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        out = {"counts": {c.topic: c.msgcount for c in reader.connections},
               "types": {c.topic: c.msgtype for c in reader.connections},
               "messages": reader.message_count, "start": reader.start_time, "end": reader.end_time - 1,
               "states": {}, "commands": {}}
        conns = [c for c in reader.connections if c.topic in (tp.JOINT_STATES.name, tp.ORIFICE_COMMAND.name)]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == tp.JOINT_STATES.name:
                pos = dict(zip(msg.name, msg.position, strict=True))
                vel = dict(zip(msg.name, msg.velocity, strict=True))
                out["states"][_ns(msg.header.stamp)] = [v for j in tp.JOINT_NAMES for v in (pos[j], vel[j])]
            else:
                out["commands"][_ns(msg.header.stamp)] = list(msg.position[:2])  # the last of a stamp wins
    return out


@pytest.fixture(scope="module", params=BAGS, ids=[p.name for p in BAGS])
def bag(request):
    return request.param, _rosbags(request.param)


def _run(capsys, *argv: str) -> tuple[int, str]:
    capsys.readouterr()
    code = main(list(argv))
    out = capsys.readouterr()
    assert code == 0 and not out.out.startswith("error"), out.err
    return code, out.out


def test_info_agrees_with_rosbags(bag, capsys):
    path, rb = bag
    _, out = _run(capsys, "info", str(path))
    assert re.search(r"^Messages: +(\d+)$", out, re.M).group(1) == str(rb["messages"])
    listed = {m.group(1): (m.group(2), int(m.group(3))) for m in re.finditer(
        r"Topic: (\S+) \| Type: (\S+) \| Count: (\d+) \|", out)}
    assert listed == {t: (rb["types"][t], n) for t, n in rb["counts"].items()}
    start, end = (re.search(rf"^{k}: .*\((\d+)\.(\d{{9}})\)$", out, re.M) for k in ("Start", "End"))
    assert int(start.group(1)) * 10**9 + int(start.group(2)) == rb["start"]
    assert int(end.group(1)) * 10**9 + int(end.group(2)) == rb["end"]
    duration = re.search(r"^Duration: +([\d.]+)s$", out, re.M).group(1)
    assert round(float(duration) * 1e9) == rb["end"] - rb["start"]
    assert rb["counts"][tp.JOINT_STATES.name] >= rb["counts"][tp.ORIFICE_APPLIED.name] > 0


def test_export_agrees_with_rosbags_and_with_sim_csv(bag, capsys, tmp_path):
    path, rb = bag
    out = tmp_path / "export.csv"
    _run(capsys, "export", str(path), "--csv", str(out))
    exported = pd.read_csv(out)
    assert list(exported.columns) == list(SIM_CSV_COLUMNS)
    stamps = sorted(rb["states"])
    assert len(exported) == len(stamps)
    np.testing.assert_array_equal(np.round(exported["t"].to_numpy() * 1e9), stamps)
    np.testing.assert_array_equal(exported[list(STATE_NAMES)].to_numpy(), np.array([rb["states"][s] for s in stamps]))
    commanded = np.array([rb["commands"].get(s, [np.nan, np.nan]) for s in stamps])
    np.testing.assert_array_equal(exported[["cmd_area_l", "cmd_area_r"]].to_numpy(), commanded)

    label = run_info(read_bag(path))
    if label.get("mode") != "lockstep":
        return
    sim_csv = tmp_path / "sim.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "susp_ros.sim", "--scenario", label["scenario"], "--controller", label["controller"],
         "--duration", label["duration_requested"], "--csv", str(sim_csv)],
        cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    offline = pd.read_csv(sim_csv)
    assert list(offline.columns) == list(SIM_CSV_COLUMNS) and len(offline) == len(exported)
    for name in SIM_CSV_COLUMNS:
        np.testing.assert_allclose(exported[name].to_numpy(), offline[name].to_numpy(), rtol=1e-9, atol=1e-9,
                                   err_msg=f"{path.name}: {name}")
