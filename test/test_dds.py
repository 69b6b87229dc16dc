"""DDS on the loopback profile: discovery across processes, domain isolation, bound sockets."""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from helpers import wait_for

from susp_ros.ros.runtime.env import (
    apply_ros_env,
    check_loopback_profile,
    find_config_file,
    ros_env,
)
from susp_ros.testing.domains import LOCK_DIR_ENV, DomainLease

REPO = Path(__file__).resolve().parents[1]
PROBE = Path(__file__).with_name('dds_probe_node.py')
DISCOVERY_TIMEOUT = 20.0
PROBE_LIFETIME = 60.0  # hard upper bound on every probe process


@pytest.fixture
def lease_domain():
    """``lease_domain()`` -> a ROS_DOMAIN_ID leased for this test (released after it)."""
    leases: list[DomainLease] = []

    def claim() -> int:
        leases.append(DomainLease())
        return leases[-1].domain_id

    yield claim
    for lease in leases:
        lease.release()


class Probe:
    """One dds_probe_node.py process; a reader thread keeps what it reported."""

    def __init__(self, name: str, domain: int) -> None:
        self.name = name
        self.domain = domain
        self.lines = 0
        self.latest: set[str] = set()
        self.ever: set[str] = set()
        self.ready = False
        self.lock = threading.Lock()
        self.proc = subprocess.Popen(
            [sys.executable, str(PROBE), name, str(PROBE_LIFETIME)],
            cwd=REPO, env=ros_env(domain), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        self.stderr: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=lambda: self.stderr.extend(self.proc.stderr), daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            with self.lock:
                if 'ready' in rec:
                    self.ready = True
                    assert rec['pid'] == self.proc.pid and rec['domain'] == str(self.domain)
                elif 'names' in rec:
                    self.lines += 1
                    self.latest = set(rec['names'])
                    self.ever |= self.latest

    def sees(self, names: set[str]) -> bool:
        with self.lock:
            return names <= self.latest

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)


def _udp_sockets(pid: int) -> list[str]:
    """Local 'addr:port' of every UDP socket (v4 and v6) that process ``pid`` holds."""
    inodes = set()
    for fd in Path(f'/proc/{pid}/fd').iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    out = []
    for table, family in (('udp', socket.AF_INET), ('udp6', socket.AF_INET6)):
        path = Path(f'/proc/{pid}/net/{table}')
        if not path.exists():
            continue
        for row in path.read_text().splitlines()[1:]:
            cols = row.split()
            if cols[9] not in inodes:
                continue
            hex_addr, hex_port = cols[1].split(':')
            raw = bytes.fromhex(hex_addr)
            if family == socket.AF_INET:
                addr = socket.inet_ntop(family, struct.pack('<I', int(hex_addr, 16)))
            else:
                words = [raw[i:i + 4][::-1] for i in range(0, 16, 4)]
                addr = socket.inet_ntop(family, b''.join(words))
            out.append(f'{addr}:{int(hex_port, 16)}')
    return out


def _stop_all(probes: list[Probe]) -> None:
    for p in probes:
        try:
            p.stop()
        except Exception:  # noqa: BLE001 - keep killing the rest
            p.proc.kill()


# ---------------------------------------------------------------------------------------------
# environment (no DDS traffic)
# ---------------------------------------------------------------------------------------------

def test_ros_env_contents():
    env = ros_env(123, base={'AMENT_PREFIX_PATH': '/opt/x', 'ROS_LOCALHOST_ONLY': '0',
                             'KEEP': 'me'})
    profile = find_config_file('fastdds_loopback.xml')
    assert env['AMENT_PREFIX_PATH'].split(os.pathsep) == [sys.prefix, '/opt/x']
    assert env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
    assert env['ROS_DOMAIN_ID'] == '123'
    assert env['FASTDDS_DEFAULT_PROFILES_FILE'] == env['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert Path(env['FASTDDS_DEFAULT_PROFILES_FILE']) == profile and profile.is_file()
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert env['PYTHONUNBUFFERED'] == '1'
    assert env['KEEP'] == 'me' and 'ROS_LOCALHOST_ONLY' not in env
    assert ros_env(5, base={}, discovery_range='LOCALHOST')['ROS_AUTOMATIC_DISCOVERY_RANGE'] \
        == 'LOCALHOST'
    for bad in (-1, 233, 1.5, '7', True):
        with pytest.raises(ValueError, match='ROS_DOMAIN_ID'):
            ros_env(bad)
    with pytest.raises(ValueError, match='ROS_DOMAIN_ID'):
        apply_ros_env(500)


def test_profile_checker_rejects_non_loopback(tmp_path):
    good = find_config_file('fastdds_loopback.xml')
    check_loopback_profile(good)
    text = good.read_text()
    for bad in (text.replace('<useBuiltinTransports>false', '<useBuiltinTransports>true'),
                text.replace('<address>127.0.0.1</address>', '<address>0.0.0.0</address>', 1),
                text.replace('is_default_profile="true"', 'is_default_profile="false"'),
                text[: len(text) // 2]):
        p = tmp_path / 'bad.xml'
        p.write_text(bad)
        with pytest.raises(RuntimeError, match='bad.xml'):
            check_loopback_profile(p)


def test_probe_refuses_a_domain_nobody_leased(lease_domain, tmp_path):
    """The probe starts no ROS node on a domain without a lease (here: an empty lock directory)."""
    env = ros_env(lease_domain())
    env[LOCK_DIR_ENV] = str(tmp_path)
    proc = subprocess.run([sys.executable, str(PROBE), 'unleased', '5'], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'is not leased' in proc.stderr and not proc.stdout, proc.stderr


# ---------------------------------------------------------------------------------------------
# real DDS processes
# ---------------------------------------------------------------------------------------------

@pytest.mark.ros
def test_six_processes_discover_each_other_on_loopback_only(lease_domain):
    domain = lease_domain()
    names = {f'probe_{i}' for i in range(6)}
    probes: list[Probe] = []
    try:
        probes = [Probe(n, domain) for n in sorted(names)]
        ok = wait_for(lambda: all(p.sees(names) for p in probes), DISCOVERY_TIMEOUT)
        detail = {p.name: sorted(p.latest) for p in probes}
        assert ok, f'discovery incomplete after {DISCOVERY_TIMEOUT}s: {detail} ' \
                   f'stderr={[e for p in probes for e in p.stderr][:5]}'
        for p in probes:
            socks = _udp_sockets(p.proc.pid)
            assert socks, f'{p.name} has no UDP sockets?'
            off_loopback = [s for s in socks if not s.startswith('127.0.0.1:')]
            assert not off_loopback, f'{p.name} (pid {p.proc.pid}) bound {off_loopback}'
    finally:
        _stop_all(probes)
    assert all(p.proc.poll() is not None for p in probes)


@pytest.mark.ros
def test_different_domains_do_not_see_each_other(lease_domain):
    dom_a, dom_b = lease_domain(), lease_domain()
    assert dom_a != dom_b
    probes: list[Probe] = []
    try:
        a1, a2 = Probe('iso_a1', dom_a), Probe('iso_a2', dom_a)
        b1 = Probe('iso_b1', dom_b)
        probes = [a1, a2, b1]
        pair = {'iso_a1', 'iso_a2'}
        # Positive control: discovery works within domain A in this time frame ...
        assert wait_for(lambda: a1.sees(pair) and a2.sees(pair), DISCOVERY_TIMEOUT), \
            f'a1={sorted(a1.latest)} a2={sorted(a2.latest)}'
        # ... and b1 keeps reporting for another 30 polls (~3 s) after that.
        with b1.lock:
            mark = b1.lines
        assert wait_for(lambda: b1.lines >= mark + 30, DISCOVERY_TIMEOUT)
        with b1.lock, a1.lock, a2.lock:
            assert b1.ever == {'iso_b1'}, b1.ever
            assert a1.ever <= pair and a2.ever <= pair, (a1.ever, a2.ever)
    finally:
        _stop_all(probes)
    assert all(p.proc.poll() is not None for p in probes)
