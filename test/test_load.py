"""Long load runs (not in CI): `bash scripts/load.sh`, or `pytest -m load test/test_load.py`.

Lock-step for LOAD_LOCKSTEP_S of sim time (default 600 s) and realtime for LOAD_REALTIME_S
(default 60 s) at 1 kHz: nothing the plant published or took in is missing from the bag,
every node's peak RSS is flat from the first to the last quarter of the run, no NaN.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from helpers import ROOT, cli_env, next_domain

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns

pytestmark = [pytest.mark.load, pytest.mark.ros]


def _rss_kb(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def _children(pid: int) -> dict[int, str]:
    out = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        p, _, args = line.strip().partition(" ")
        for node in ("plant", "controller", "road", "recorder"):
            if f"susp_ros.ros.nodes.{node}" in args:
                found[int(p)] = node
    return found


@pytest.mark.parametrize(
    "mode,duration",
    [
        ("lockstep", float(os.environ.get("LOAD_LOCKSTEP_S", 600))),
        ("realtime", float(os.environ.get("LOAD_REALTIME_S", 60))),
    ],
)
def test_long_run_no_drops_flat_memory_no_nan(tmp_path, mode, duration):
    bag = tmp_path / mode
    cmd = [sys.executable, "-m", "susp_ros.run", "--scenario", "iso8608:D:1", "--controller", "fl_lqr",
           "--bag", str(bag), "--mode", mode, "--duration", str(duration),
           "--domain-id", str(next_domain())]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    samples: dict[str, list[tuple[float, int]]] = {}

    def watch():
        while proc.poll() is None:
            for pid, node in _children(proc.pid).items():
                samples.setdefault(node, []).append((time.monotonic(), _rss_kb(pid)))
            time.sleep(1.0)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    out, _ = proc.communicate(timeout=duration * 20 + 600)
    assert proc.returncode == 0, out
    meta = read_bag(bag)
    final = None
    for m in meta.messages(["/diagnostics"]):  # streamed: the bag holds millions of messages
        for st in m.msg.status:
            if st.message == "run complete":
                final = {kv.key: kv.value for kv in st.values}
    assert final is not None
    for key, value in final.items():
        if key.startswith(("published ", "received ")):
            topic = key.split(" ", 1)[1]
            assert meta.counts[topic] >= int(value), (topic, meta.counts[topic], value)
    cols = bag_columns(bag)
    for name, col in cols.items():
        if name in ("z_lr", "z_rr"):  # road samples: absent (NaN) where realtime started before the road node
            continue
        assert np.all(np.isfinite(col)), name
    report = []
    for node, series in samples.items():
        rss = [r for _, r in series if r > 0]
        if len(rss) < 8:
            continue
        q = len(rss) // 4
        start, end = max(rss[:q]), max(rss[-q:])
        report.append(f"{node}: peak RSS {start / 1024:.0f} MB (first quarter) -> {end / 1024:.0f} MB (last)")
        assert end <= start * 1.10 + 10 * 1024, report[-1]
    print("\n".join(report))
