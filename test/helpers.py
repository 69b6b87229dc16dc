"""Shared test helpers: running the project's CLIs as a user would, waiting on conditions, ROS graphs.

:class:`Graph` starts the nodes of one graph as separate processes on a leased domain, with a
monitor (``graph_probe.py monitor``) that collects what the nodes report on /diagnostics and
/suspension/config; :func:`probe` asks the graph what ``ros2`` CLI tools would.
"""

from __future__ import annotations

import collections
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from susp_ros.apps.run import node_command
from susp_ros.model.params import default_config_path
from susp_ros.ros.runtime.env import ros_env
from susp_ros.testing.domains import DomainLease

ROOT = Path(__file__).resolve().parents[1]


def cli_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra or {})
    return env


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 120.0, env=None) -> subprocess.CompletedProcess:
    """``python -m <args>`` from a user's shell: captured output, no exception on failure."""
    return subprocess.run(
        [sys.executable, "-m", *args],
        cwd=cwd or ROOT,
        env=env or cli_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def wait_for(condition: Callable[[], bool], timeout: float, interval: float = 0.02) -> bool:
    """Poll ``condition`` on a steady clock until it holds or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(interval)
    return condition()


def assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    """A user error: non-zero exit, one line on stderr naming what is wrong, no traceback."""
    assert proc.returncode != 0, proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


# The last KEEP_DOMAINS domains next_domain() handed out stay leased; an older one is released
# when a new one is claimed (its test, and the graph on it, ended long before).  Tests run one
# after the other and use at most two domains at once, so this bounds what a pytest process
# holds (susp_ros.testing.domains.MAX_LEASES_PER_PROCESS) however many graphs the suite starts.
KEEP_DOMAINS = 8
_recent_leases: collections.deque[DomainLease] = collections.deque()
_recent_lock = threading.Lock()


def next_domain() -> int:
    """A ROS_DOMAIN_ID of its own for each graph a test starts.

    Leased from :mod:`susp_ros.testing.domains` (1..232 without 0 and 77, exclusive on this host),
    so two pytest sessions, a benchmark and a CI clone never share one.
    """
    lease = DomainLease()
    with _recent_lock:
        _recent_leases.append(lease)
        old = _recent_leases.popleft() if len(_recent_leases) > KEEP_DOMAINS else None
    if old is not None:
        old.release()
    return lease.domain_id


PROBE = Path(__file__).with_name("graph_probe.py")
PLANT = "susp_ros: plant"  # the name of the plant's statuses on /diagnostics


class Graph:
    """Nodes started as separate processes on one domain; everything is killed on exit.

    With ``monitor=True`` a probe process records every /diagnostics and /suspension/config
    status (``self.events``), so tests wait on what the nodes report, not on log text.
    """

    def __init__(self, nodes: dict[str, dict], domain: int, *, monitor: bool = True) -> None:
        self.domain = domain
        self.env = cli_env(ros_env(domain))
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs = Path(tempfile.mkdtemp(prefix="susp_graph_"))
        self.events: list[dict] = []
        self._monitor = None
        if monitor:
            self._start_monitor()
        for name, overrides in nodes.items():
            self.start(name, overrides)

    def _start_monitor(self) -> None:
        self._monitor = subprocess.Popen(
            [sys.executable, str(PROBE), "monitor"], env=self.env, cwd=ROOT,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True,
        )
        ready = threading.Event()

        def pump():
            for line in self._monitor.stdout:
                row = json.loads(line)
                if row.get("ready"):
                    ready.set()
                else:
                    self.events.append(row)

        threading.Thread(target=pump, daemon=True).start()
        assert ready.wait(60), "diagnostics monitor did not start"

    def wait_event(self, predicate, timeout: float = 60.0) -> dict:
        """The first reported status for which ``predicate(status)`` holds (AssertionError after ``timeout``)."""
        found: list[dict] = []

        def check() -> bool:
            found.extend(e for e in list(self.events) if predicate(e))
            return bool(found)

        assert wait_for(check, timeout), f"no such event within {timeout} s; last: {self.events[-3:]}"
        return found[0]

    def plant_report(self, predicate, timeout: float = 60.0) -> dict:
        """The first status the plant reported for which ``predicate(status)`` holds.

        Every plant status carries its sim time ``t`` [s, text] and its event counts
        (``fallback_periods``, ``road_held_periods``, ...), so a test waits for the count or
        the event it is about rather than for a time it expects them by.
        """
        return self.wait_event(lambda e: e["name"] == PLANT and predicate(e), timeout)

    def sim_time(self) -> float:
        """The newest sim time the plant reported on /diagnostics [s] (0 before its first report)."""
        ts = [float(e["t"]) for e in list(self.events) if e["name"] == PLANT and "t" in e]
        return max(ts, default=0.0)

    def wait_sim_time(self, t: float, timeout: float = 60.0) -> float:
        """Wait for the plant's report of having run to sim time ``t`` [s] (its progress event)."""
        assert wait_for(lambda: self.sim_time() >= t, timeout), (self.sim_time(), self.log("plant")[-2000:])
        return self.sim_time()

    def start(self, name: str, overrides: dict, env: dict[str, str] | None = None) -> subprocess.Popen:
        log = open(self.logs / f"{name}.log", "a")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen(
            node_command(name, default_config_path(), overrides), env=env or self.env, cwd=ROOT,
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        )
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text()

    def kill_idle(self, name: str, hold: str = "plant", quiet_s: float = 0.15) -> None:
        """SIGKILL node ``name`` while it is idle: ``hold`` (the plant, whose states and clock drive
        the others) is stopped (SIGSTOP), ``name`` is killed once it has used no CPU for ``quiet_s``,
        then ``hold`` goes on (SIGCONT).

        Why not at any instant: with Fast DDS 2.14's shared-memory transport a node killed in the
        middle of a message is more likely to leave a port that a restarted node cannot use
        (docs/ros.md, "What happens when..."; a restart goes over UDP: :func:`udp_only_env`).
        """
        victim, held = self.procs[name], self.procs[hold]
        held.send_signal(signal.SIGSTOP)
        try:
            last = [_cpu_ticks(victim.pid), time.monotonic()]

            def quiet() -> bool:
                now = _cpu_ticks(victim.pid)
                if now != last[0]:
                    last[:] = [now, time.monotonic()]
                return time.monotonic() - last[1] >= quiet_s

            assert wait_for(quiet, 10.0, interval=0.01), f"{name} did not go idle with {hold} stopped"
            victim.kill()
            victim.wait()
        finally:
            held.send_signal(signal.SIGCONT)

    def probe(self, *args: str, timeout: float = 60.0) -> object:
        out = subprocess.run(
            [sys.executable, str(PROBE), *args], env=self.env, capture_output=True, text=True, timeout=timeout
        )
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    def close(self) -> None:
        if self._monitor is not None and self._monitor.poll() is None:
            self._monitor.kill()
            self._monitor.wait()
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def udp_only_env(env: dict[str, str], folder: Path) -> dict[str, str]:
    """``env`` with the loopback profile minus its shared-memory transport (written to ``folder``,
    checked loopback-only): a node started with it sends and receives over UDP on 127.0.0.1 only,
    and never opens a Fast DDS shared-memory port (docs/ros.md, "What happens when...")."""
    from susp_ros.ros.runtime.env import check_loopback_profile

    text = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text()
    used = "<transport_id>udp_loopback</transport_id>\n          <transport_id>shm_local</transport_id>\n"
    assert text.count(used) == 1, "the loopback profile's userTransports changed"
    path = folder / "fastdds_loopback_udp.xml"
    path.write_text(text.replace(used, "<transport_id>udp_loopback</transport_id>\n"))
    check_loopback_profile(path)
    return {**env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(path), "FASTDDS_DEFAULT_PROFILES_FILE": str(path)}


def _cpu_ticks(pid: int) -> int:
    """User + system CPU time of process ``pid`` so far, in clock ticks (/proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def probe(env: dict[str, str], *args: str, timeout: float = 60.0) -> object:
    """Run ``graph_probe.py <args>`` in ``env`` (a test's domain) and return its JSON answer."""
    out = subprocess.run([sys.executable, str(PROBE), *args], env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)
