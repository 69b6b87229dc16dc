"""A full disk while recording: the recorder stops with one line, its complete chunks stay on disk.

The bag is written on a small tmpfs of its own (mounted by the test, so it needs root; skipped,
saying why, elsewhere), which fills during a lock-step run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from helpers import Graph, next_domain, run_cli, wait_for

from susp_ros.bag.reader import read_bag
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp

pytestmark = pytest.mark.ros
DISK_BYTES = 1 << 20  # 1 MiB: about a second of a run's messages
CHUNK_BYTES = 64 * 1024


def _mount_small_disk(path: Path) -> bool:
    path.mkdir()
    if os.geteuid() != 0:
        return False
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs", str(path)],
                          capture_output=True, text=True)
    return done.returncode == 0


def test_full_disk_stops_the_recorder_with_one_line_and_keeps_its_chunks(tmp_path):
    disk = tmp_path / "disk"
    if not _mount_small_disk(disk):
        pytest.skip("mounting a small tmpfs needs root (mount -t tmpfs), which this machine does not give")
    try:
        bag = disk / "bag"
        nodes = {s.name: s.parameters for s in graph_spec("different_time", "passive", "lockstep", 20.0, bag)}
        nodes["recorder"]["chunk_size"] = CHUNK_BYTES
        with Graph(nodes, next_domain()) as g:
            recorder = g.procs["recorder"]
            assert wait_for(lambda: recorder.poll() is not None, 120), "the recorder never stopped"
            assert recorder.returncode == 2, g.log("recorder")[-3000:]
            errors = [line for line in g.log("recorder").splitlines() if line.startswith("error:")]
            assert len(errors) == 1, g.log("recorder")[-3000:]
            assert "cannot write" in errors[0] and "No space left on device" in errors[0], errors[0]
            assert f"--recover {bag}" in errors[0] and "Traceback" not in g.log("recorder")
        assert not (bag / "metadata.yaml").exists()  # nothing claims more than is on disk
        # Once there is room (a copy elsewhere), --recover repairs it: the complete chunks, labelled.
        copy = tmp_path / "copy"
        shutil.copytree(bag, copy)
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)
    done = run_cli("susp_ros.report", "--recover", str(copy))
    assert done.returncode == 0, done.stderr
    repaired = read_bag(copy)
    label = repaired.metadata["custom_data"]
    assert label["status"].startswith("recovered"), label
    states = repaired[tp.JOINT_STATES.name]
    assert len(states) == int(label["periods"]) > 0
    assert float(label["last_stamp"]) < 20.0  # the disk filled long before the run's end
