"""ROS helpers of the graph sections: one recorded graph run on a leased domain, its plant's final
diagnostic, messages missing from its bag, and the environment of a lone ROS process.

Every graph (and every ROS process a section starts) runs on a ROS_DOMAIN_ID leased from
:mod:`susp_ros.testing.domains` for that graph alone, with the loopback-only DDS environment of
:func:`susp_ros.ros.runtime.env.ros_env`; the benchmark process itself never initializes rclpy.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
from pathlib import Path

from susp_ros.ros.runtime.env import ros_env
from susp_ros.testing.domains import DomainLease

from .common import ROOT

# Where the graph sections keep their bags (``bench/run.py --keep-bags DIR``); None: deleted once read.
KEEP_BAGS_IN: Path | None = None


def kept_bag(name: str) -> Path | None:
    """Where a section keeps its bag ``name`` with ``--keep-bags`` (None without: the bag is deleted)."""
    return None if KEEP_BAGS_IN is None else Path(KEEP_BAGS_IN) / name


def node_env(domain_id: int) -> dict[str, str]:
    """Environment of a ROS process of this checkout on ``domain_id`` (loopback-only)."""
    env = ros_env(domain_id)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def final_diag(bag: Path) -> dict:
    """Key/values of the plant's ``run complete`` diagnostic in ``bag`` (strings, as published)."""
    from susp_ros.bag.reader import read_bag

    for m in reversed(read_bag(bag)["/diagnostics"]):
        for st in m.msg.status:
            if st.name == "susp_ros: plant" and st.message == "run complete":
                return {kv.key: kv.value for kv in st.values}
    raise RuntimeError(f"{bag}: no 'run complete' diagnostic")


def graph_run(
    mode: str,
    duration: float,
    *,
    config: Path | None = None,
    timeout_s: float | None = None,
    keep_bag: Path | None = None,
    composed: bool = False,
    clock: str = "timer",
    python: tuple[str, ...] | None = None,
    foxglove: int | None = None,
    controller: str = "fl_lqr",
) -> tuple[dict, dict]:
    """One recorded ``different_time`` / ``fl_lqr`` (``controller``) graph run; (final plant diagnostic,
    counts per topic).

    ``config`` is the params file (default: the package's), ``timeout_s`` the bound of
    :func:`susp_ros.apps.run.run_graph` (default: its own), ``composed``: every node in one process
    (``run --composed``), else one process each; ``clock``: the realtime plant's; ``python``: what runs a
    node's module (:func:`susp_ros.apps.run.run_graph`'s; the budget probe); ``foxglove``: a port, to run
    the Foxglove bridge beside the graph (``run --foxglove PORT``). The bag is
    deleted once read, unless ``keep_bag`` names where it goes (it must not exist yet); a failed
    run keeps it, with the node logs, for a look.
    """
    from susp_ros.apps.run import run_graph
    from susp_ros.bag.reader import read_bag

    bag = keep_bag or Path(tempfile.mkdtemp(prefix="bench_ros_")) / f"{mode}"
    with DomainLease() as lease:  # a domain of its own for this one graph
        status = run_graph("different_time", controller, bag, mode=mode, duration_s=duration, config=config,
                           domain_id=lease.domain_id, timeout_s=timeout_s, quiet=True, composed=composed,
                           clock=clock, foxglove=foxglove, **({"python": python} if python else {}))
    if status != 0:
        raise RuntimeError(f"graph run ({mode}) failed; bag in {bag}")
    diag, counts = final_diag(bag), read_bag(bag).counts
    if keep_bag is None:
        shutil.rmtree(bag.parent, ignore_errors=True)
    return diag, counts


def _rss_mb(pid: int) -> float:
    """VmRSS of ``pid`` [MB = 1e6 bytes]; 0 for a process that has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024 / 1e6
    except OSError:
        pass
    return 0.0


def _graph_children() -> list[int]:
    """The ROS processes this one started (``python -m susp_ros.ros.<node>``: the graph's, as
    :func:`susp_ros.apps.run.run_graph` runs in-process; not, say, multiprocessing's resource tracker)."""
    me, out = os.getpid(), []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) != me:
                    continue
                words = (entry / "cmdline").read_bytes().split(b"\0")
            except (OSError, IndexError, ValueError):
                continue
            if b"-m" in words[:-1] and words[words.index(b"-m") + 1].startswith(b"susp_ros.ros."):
                out.append(int(entry.name))
    return out


class GraphRss:
    """The peak total RSS [MB] of the graph's processes (this process's ROS children, started by
    :func:`graph_run`) while the block runs, sampled every ``every_s``; ``processes`` is the most
    counted at once."""

    def __init__(self, every_s: float = 0.1) -> None:
        self.every_s = every_s
        self.peak_mb = 0.0
        self.processes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.wait(self.every_s):
            pids = _graph_children()
            self.peak_mb = max(self.peak_mb, sum(_rss_mb(pid) for pid in pids))
            self.processes = max(self.processes, len(pids))

    def __enter__(self) -> GraphRss:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def drops(diag: dict, counts: dict) -> int:
    """Messages the plant published or took in that the bag does not hold."""
    lost = 0
    for key, value in diag.items():
        if key.startswith(("published ", "received ")):
            topic = key.split(" ", 1)[1]
            lost += max(0, int(value) - counts.get(topic, 0))
    return lost
