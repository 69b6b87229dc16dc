"""node_startup: how long each node takes to appear in the graph, and its memory once idle.

For each executable (plant, controller, road, recorder, player), started alone as
:func:`susp_ros.ros.spec.node_command` starts it in a graph run (the package's params file plus the
node parameters it needs: the recorder a fresh bag directory, the player a 0.1 s bag recorded
first by a lock-step graph run):

discovery
    Wall time from just before the process is spawned until its node name is in the graph seen
    by a separate observer process (``bench/observe.py``: rclpy ``get_node_names()`` every
    10 ms), which was started, and had found its own node in the graph, before the node process
    was launched. Both read ``time.monotonic()`` (one steady clock for the whole host). This is
    interpreter start, imports, ``rclpy.init``, node creation and DDS discovery together.
RSS
    ``VmRSS`` (and ``VmHWM``, the peak) of ``/proc/<pid>/status`` once the node is up and has
    been idle for 1 s: alone on its domain, every node waits for its graph (the player for a
    subscriber that never comes), so nothing else runs in it. MB = 10^6 bytes.

The pid spawned is the node's interpreter: the ROS wheels' ``.pth`` bootstrapper re-executes
the interpreter once to set ``LD_LIBRARY_PATH`` only when ``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` is
unset (it is set in the benchmark's own environment, which the nodes inherit), and execve keeps
the pid anyway; the section checks that ``/proc/<pid>/cmdline`` runs the node's module, that its
environment has been through the bootstrapper, and counts its child processes (none expected),
and records whether a re-exec took place (``bootstrap_reexec``).

Per node: ``node_discovery_s.<node>`` and ``node_rss_mb.<node>`` (the worst of the repeats:
1 in ``--quick``, 3 in a full run), ``node_hwm_mb.<node>``; headline figures
``node_discovery_max_s`` (all nodes) and ``node_rss_max_mb_road_recorder_player``. Targets
(docs/benchmarks.md): every node discoverable within 2 s of its start; road, recorder and player under
100 MB RSS.

Domain leases (``domain_lease_ms``): claiming and releasing one ``ROS_DOMAIN_ID`` lease of
:mod:`susp_ros.testing.domains` (lock file and discovery-port check), the mean of 20; every graph of
the tests and of this benchmark takes one.

Bounds: every node gets ``startup_timeout`` 30 s (it gives up by itself) except the recorder,
which is stopped with SIGINT (SIGKILL after 10 s); all of them, and the observer, get SIGTERM
from the kernel if the benchmark dies (``PR_SET_PDEATHSIG``); the observer also ends when its
lifetime is over or its stdin closes.
"""

from __future__ import annotations

import ctypes
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from susp_ros.model.params import default_config_path
from susp_ros.testing.domains import DomainLease

from .common import ROOT, Output
from .rosgraph import graph_run, node_env

NAME = "node_startup"
FIGURES = ("node_discovery_max_s", "node_rss_max_mb_road_recorder_player")
NODES = ("plant", "controller", "road", "recorder", "player")
SMALL_NODES = ("road", "recorder", "player")  # the RSS target applies to these
IDLE_S = 1.0
LEASES = 20  # domain leases timed one after the other
DISCOVERY_TIMEOUT_S = 30.0
NODE_STARTUP_TIMEOUT_S = 30.0
BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"

_libc = ctypes.CDLL(None, use_errno=True)
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # runs in the child between fork and exec; execve keeps it
    _libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


class Observer:
    """The observer process and the node-name events it reports (``up``/``down``, name, monotonic t)."""

    def __init__(self, env: dict[str, str], lifetime_s: float) -> None:
        self.events: list[tuple[str, str, float]] = []
        self.ready_at: float | None = None
        self._cond = threading.Condition()
        self.started_at = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, str(ROOT / "bench" / "observe.py"), str(lifetime_s)], env=env,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=_die_with_parent,
        )
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            parts = line.split()
            with self._cond:
                if parts[:1] == ["ready"]:
                    self.ready_at = float(parts[1])
                elif len(parts) == 3 and parts[0] in ("up", "down"):
                    self.events.append((parts[0], parts[1], float(parts[2])))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_ready(self, timeout_s: float) -> float:
        """Seconds the observer took to see itself in the graph."""
        with self._cond:
            self._cond.wait_for(lambda: self.ready_at is not None or self.proc.poll() is not None, timeout_s)
        if self.ready_at is None:
            raise RuntimeError(f"observer not ready after {timeout_s:g} s: {self._stderr()}")
        return self.ready_at - self.started_at

    def wait_event(self, kind: str, name: str, after: float, timeout_s: float, alive=None) -> float | None:
        """Monotonic time of the first ``kind`` event of ``name`` at or after ``after`` (None: timed out
        or ``alive()`` went false)."""
        deadline = time.monotonic() + timeout_s

        def found():
            return next((t for k, n, t in self.events if k == kind and n == name and t >= after), None)

        with self._cond:
            while True:
                t = found()
                if t is not None:
                    return t
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None or (alive is not None and not alive()):
                    return None
                self._cond.wait(min(left, 0.05))

    def _stderr(self) -> str:
        if self.proc.poll() is None:
            return "(still running)"
        return (self.proc.stderr.read() or "").strip()[-500:]

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()  # the observer ends at EOF
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


def _status_mb(pid: int) -> dict[str, float]:
    """VmRSS and VmHWM of ``pid`` [MB = 1e6 bytes]."""
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0]) * 1024 / 1e6  # the kernel's "kB" are KiB
    return out


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(k) for k in (task / "children").read_text().split()]
    return kids


def _stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    return proc.returncode


def _node_parameters(node: str, tmp: Path, player_bag: Path, rep: int) -> dict[str, object]:
    if node == "recorder":  # no startup timeout of its own: stopped by _stop
        return {"bag": str(tmp / f"recorder_{rep}")}
    params: dict[str, object] = {"startup_timeout": NODE_STARTUP_TIMEOUT_S}
    if node == "road":
        params["scenario"] = "different_time"
    elif node == "player":  # waits for a subscriber that never comes: idle, never plays
        params.update(bag=str(player_bag), min_subscribers=1)
    return params


def _measure(node: str, params: dict, env: dict[str, str], observer: Observer, log: Path) -> dict:
    from susp_ros.ros.spec import node_command

    cmd = node_command(node, default_config_path(), params)
    with open(log, "w") as fh:
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
    try:
        t_up = observer.wait_event("up", node, t0, DISCOVERY_TIMEOUT_S, alive=lambda: proc.poll() is None)
        if t_up is None:
            raise RuntimeError(f"{node}: not in the graph after {DISCOVERY_TIMEOUT_S:g} s (exit {proc.poll()}): "
                               + log.read_text()[-500:])
        time.sleep(max(0.0, t_up + IDLE_S - time.monotonic()))
        if proc.poll() is not None:
            raise RuntimeError(f"{node}: exited with {proc.returncode} while idle: " + log.read_text()[-500:])
        cmdline = Path(f"/proc/{proc.pid}/cmdline").read_bytes().split(b"\0")
        environ = Path(f"/proc/{proc.pid}/environ").read_bytes().split(b"\0")
        mem = _status_mb(proc.pid)
        children = _children(proc.pid)
    finally:
        t_stop = time.monotonic()
        code = _stop(proc)
    gone = observer.wait_event("down", node, t_stop, 10.0)  # a clean graph for the next node
    if f"susp_ros.ros.nodes.{node}".encode() not in cmdline:
        raise RuntimeError(f"{node}: pid {proc.pid} runs {cmdline!r}, not the node")
    if not any(v.startswith(BOOTSTRAP_GUARD.encode() + b"=") for v in environ):
        raise RuntimeError(f"{node}: pid {proc.pid} has not been through the ROS wheels' bootstrapper")
    if code not in (0, -signal.SIGINT):
        raise RuntimeError(f"{node}: exited with {code} on SIGINT: " + log.read_text()[-500:])
    return {
        "discovery_s": t_up - t0,
        "rss_mb": mem["VmRSS"],
        "hwm_mb": mem["VmHWM"],
        "children": len(children),
        "left_graph_s": None if gone is None else gone - t_stop,  # SIGINT -> name gone from the graph
        "exit_code": code,
    }


def run(quick: bool, out: Output) -> dict:
    repeats = 1 if quick else 3
    tmp = Path(tempfile.mkdtemp(prefix="bench_nodes_"))
    samples: dict[str, list[dict]] = {node: [] for node in NODES}
    try:
        player_bag = tmp / "player_bag"
        graph_run("lockstep", 0.1, keep_bag=player_bag)  # on a domain of its own, before the observer's
        with DomainLease() as lease:  # one domain for the observer and the nodes, one node at a time
            env = node_env(lease.domain_id)
            reexec = BOOTSTRAP_GUARD not in env  # the node's interpreter then re-executes itself once
            observer = Observer(env, lifetime_s=60.0 + repeats * len(NODES) * 60.0)
            try:
                observer_ready_s = observer.wait_ready(60.0)
                for rep in range(repeats):
                    for node in NODES:
                        params = _node_parameters(node, tmp, player_bag, rep)
                        samples[node].append(_measure(node, params, env, observer, tmp / f"{node}_{rep}.log"))
            finally:
                observer.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    t0 = time.perf_counter()
    for _ in range(LEASES):
        DomainLease().release()
    lease_ms = 1e3 * (time.perf_counter() - t0) / LEASES
    discovery = {n: max(s["discovery_s"] for s in samples[n]) for n in NODES}
    rss = {n: max(s["rss_mb"] for s in samples[n]) for n in NODES}
    hwm = {n: max(s["hwm_mb"] for s in samples[n]) for n in NODES}
    worst_discovery = max(discovery.values())
    worst_small = max(rss[n] for n in SMALL_NODES)
    out.figure("node_discovery_max_s", worst_discovery)
    out.figure("node_rss_max_mb_road_recorder_player", worst_small)
    for n in NODES:
        out.row(f"{n}: discovered after / RSS / peak", f"{discovery[n]:.3f} s / {rss[n]:.1f} / {hwm[n]:.1f} MB")
    out.row("slowest discovery (target 2 s)", worst_discovery, "s")
    out.row("largest RSS of road, recorder, player (target < 100)", worst_small, "MB")
    out.row("ROS_DOMAIN_ID lease, claim + release", lease_ms, "ms")
    return {
        "repeats": repeats,
        "idle_s": IDLE_S,
        "observer_ready_s": observer_ready_s,
        "bootstrap_reexec": reexec,
        "node_discovery_s": discovery,
        "node_rss_mb": rss,
        "node_hwm_mb": hwm,
        "samples": samples,
        "domain_lease_ms": lease_ms,
        "domain_leases": LEASES,
    }
