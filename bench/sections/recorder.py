"""recorder: flood one topic into the recorder node.

``bench/flood.py`` publishes JointState on ``/suspension/joint_states`` as fast as the recorder
takes it: the rate the recorder sustains with reliable keep-all QoS (no drops: the publisher is
held back instead), and MB/s into MCAP.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from susp_ros.model.params import default_config_path
from susp_ros.testing.domains import DomainLease

from .common import ROOT, Output
from .rosgraph import kept_bag, node_env

NAME = "recorder"
FIGURES = ("recorder_max_msgs_per_s",)


def run(quick: bool, out: Output) -> dict:
    from susp_ros.bag.reader import read_bag
    from susp_ros.ros.spec import node_command

    seconds = 2.0 if quick else 10.0
    keep = kept_bag("recorder_flood")
    bag = keep or Path(tempfile.mkdtemp(prefix="bench_rec_")) / "flood"
    with DomainLease() as lease:  # held until both processes are gone
        env = node_env(lease.domain_id)
        rec = subprocess.Popen(node_command("recorder", default_config_path(), {"bag": str(bag)}), env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            flood = subprocess.run([sys.executable, str(ROOT / "bench" / "flood.py"), str(seconds)], env=env,
                                   capture_output=True, text=True, timeout=120)
            if flood.returncode != 0:
                raise RuntimeError(flood.stderr[-500:])
            sent = json.loads(flood.stdout)
        finally:
            rec.send_signal(2)
            try:
                rec.wait(timeout=30)
            except subprocess.TimeoutExpired:
                rec.kill()
                rec.wait(timeout=10)
    recorded = read_bag(bag).counts.get("/suspension/joint_states", 0)
    size_mb = sum(f.stat().st_size for f in bag.glob("*.mcap")) / 1e6
    if keep is None:
        shutil.rmtree(bag.parent, ignore_errors=True)
    rate = recorded / sent["seconds"]
    out.figure("recorder_max_msgs_per_s", rate)
    out.row("sustained into MCAP (JointState, keep-all)", rate, "msg/s")
    out.row("throughput", size_mb / sent["seconds"], "MB/s")
    out.row("dropped in the flood", sent["sent"] - recorded)
    details = {"sent": sent["sent"], "recorded": recorded, "seconds": sent["seconds"], "mb": size_mb,
               "msgs_per_s": rate, "mb_per_s": size_mb / sent["seconds"],
               "dropped": sent["sent"] - recorded}
    if keep is not None:
        details["bag"] = str(keep)
    return details

