"""Shared-memory ports a killed process left: a node holds them, and Fast DDS gives it fresh ones."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT, Graph, next_domain, wait_for

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.ros.runtime import shm_ports
from susp_ros.ros.runtime.env import ros_env
from susp_ros.ros.runtime.shm_ports import SHM_DIR, domain_ports, hold_dead_ports, hold_dead_ports_of_env
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp

DDS_PROBE = Path(__file__).with_name("dds_probe_node.py")


def _locked(path: Path) -> bool:
    """True when some open file (of any process) holds the flock of ``path``."""
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


@pytest.fixture
def release():
    yield
    shm_ports.release_held_ports()


def test_only_unlocked_ports_of_the_domain_are_held(tmp_path, release):
    ports = domain_ports(5)
    assert (ports.start, ports.stop) == (7400 + 250 * 5, 7400 + 250 * 6)
    dead, live, other_domain = ports.start + 11, ports.start + 13, ports.stop + 11
    for port in (dead, live, other_domain):
        (tmp_path / f"fastrtps_port{port}_el").touch()
    (tmp_path / f"fastrtps_port{dead + 2}").touch()  # a segment, not a lock file
    (tmp_path / "fastrtps_0123abcd_el").touch()  # a data segment's lock
    live_fd = os.open(tmp_path / f"fastrtps_port{live}_el", os.O_RDONLY)
    fcntl.flock(live_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a live reader
    try:
        assert hold_dead_ports(5, tmp_path) == [dead]
        assert shm_ports.held_ports() == [dead]
        assert _locked(tmp_path / f"fastrtps_port{dead}_el")
        assert not _locked(tmp_path / f"fastrtps_port{other_domain}_el")
        shm_ports.release_held_ports()
        assert not _locked(tmp_path / f"fastrtps_port{dead}_el")
        assert shm_ports.held_ports() == []
    finally:
        os.close(live_fd)
    assert hold_dead_ports(5, tmp_path / "missing") == []


def test_held_only_for_fast_dds_and_a_numeric_domain(tmp_path, release):
    assert hold_dead_ports_of_env({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp", "ROS_DOMAIN_ID": "5"}) == []
    assert hold_dead_ports_of_env({"ROS_DOMAIN_ID": "five"}) == []


@pytest.mark.ros
def test_a_node_started_after_a_killed_reader_takes_a_fresh_port():
    """Fast DDS gives the first participant of a domain the port of participant id 0; a killed
    reader's lock file (there, unlocked) is taken over by a plain rclpy process, and not by a
    package node, which holds it and is moved to the next port."""
    domain = next_domain()
    first = domain_ports(domain).start + 11  # the user-data unicast port of participant id 0
    lock, fresh = SHM_DIR / f"fastrtps_port{first}_el", SHM_DIR / f"fastrtps_port{first + 2}_el"
    for path in (lock, fresh, SHM_DIR / f"fastrtps_port{first}", SHM_DIR / f"fastrtps_port{first + 2}"):
        path.unlink(missing_ok=True)
    env = ros_env(domain)
    try:
        lock.touch()  # what SIGKILL leaves of a reader: the file, no lock
        plain = subprocess.Popen([sys.executable, str(DDS_PROBE), "plain", "60"], cwd=ROOT, env=env,
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            assert json.loads(plain.stdout.readline()).get("ready") == "plain"
            assert wait_for(lambda: _locked(lock), 20)  # Fast DDS took the dead port over
        finally:
            plain.stdin.close()
            assert plain.wait(timeout=30) == 0
        assert not lock.exists()  # a clean exit removes its lock file
        lock.touch()
        node = subprocess.Popen(
            [sys.executable, "-m", "susp_ros.ros.nodes.controller", "--ros-args", "-p", "startup_timeout:=0"],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            assert wait_for(lambda: fresh.exists() and _locked(fresh), 30), "the node took no fresh port"
            assert _locked(lock)  # held by the node, not read through
        finally:
            node.send_signal(signal.SIGINT)
            err = node.communicate(timeout=30)[1]
        assert node.returncode == 0, err
        assert lock.exists() and not _locked(lock)  # let go at exit, left as it was
        assert not fresh.exists()
    finally:
        for path in (lock, fresh, SHM_DIR / f"fastrtps_port{first}", SHM_DIR / f"fastrtps_port{first + 2}"):
            path.unlink(missing_ok=True)


@pytest.mark.ros
def test_a_graph_runs_on_the_fresh_ports(tmp_path):
    """A lock-step graph started in a domain whose first two ports a killed reader left: every
    node is moved past them (one holds them), and the graph's data still flows both ways (the
    bag holds every period on the controller's command, and every command)."""
    domain = next_domain()
    first = domain_ports(domain).start + 11
    locks = [SHM_DIR / f"fastrtps_port{first + 2 * i}_el" for i in range(2)]
    for path in locks:
        path.touch()
        SHM_DIR.joinpath(path.name[:-3]).unlink(missing_ok=True)
    bag = tmp_path / "fresh_ports"
    nodes = {spec.name: spec.parameters for spec in graph_spec("different_time", "fl_lqr", "lockstep", 0.3, bag)}
    try:
        with Graph(nodes, domain, monitor=False) as g:
            assert wait_for(lambda: all(_locked(p) for p in locks), 30)
            assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")[-2000:]
            # no node read through a held port: Fast DDS never made its segment
            assert not any((SHM_DIR / f"fastrtps_port{first + 2 * i}").exists() for i in range(2))
            assert g.procs["recorder"].wait(timeout=60) == 0, g.log("recorder")[-2000:]
        cols = bag_columns(bag)
        assert len(cols["t"]) == 301
        assert not cols["fallback"].any()  # every period on the controller's command: it heard the plant
        assert len(read_bag(bag)[tp.ORIFICE_COMMAND.name]) == 301  # and the recorder heard it
    finally:
        for path in locks:
            path.unlink(missing_ok=True)
