"""The ROS_DOMAIN_ID allocator (susp_ros.testing.domains): exclusive across processes, reusable, bounded.

Every test leases from a lock directory of its own (tmp_path), so nothing here takes an id
another run of the suite could want (except test_next_domain..., which uses the real one
briefly, and the port test, which holds one real lease so nobody starts a graph there).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys

import pytest
from helpers import KEEP_DOMAINS, ROOT, cli_env, next_domain

from susp_ros.testing import domains
from susp_ros.testing.domains import (
    ALLOC_MAX,
    ALLOC_MIN,
    MAX_LEASES_PER_PROCESS,
    RESERVED,
    DomainError,
    DomainLease,
    claim_domain,
    discovery_ports,
    domain_is_leased,
    held_domains,
    release_domain,
)

# A child process: waits for "go" on stdin, claims N ids of LO..HI from DIR, prints them as JSON,
# then holds them until stdin closes.
CLAIMER = """
import json, sys
from susp_ros.testing.domains import DomainError, claim_domain
directory, lo, hi, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
print(json.dumps({"ready": True}), flush=True)
sys.stdin.readline()
got, err = [], None
for _ in range(n):
    try:
        got.append(claim_domain(lo, hi, directory=directory, check_ports=False))
    except DomainError as exc:
        err = str(exc)
        break
print(json.dumps({"ids": got, "error": err}), flush=True)
sys.stdin.read()
"""


def _claimers(directory, lo: int, hi: int, n: int, count: int) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-c", CLAIMER, str(directory), str(lo), str(hi), str(n)],
                              cwd=ROOT, env=cli_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True) for _ in range(count)]
    for p in procs:
        assert json.loads(p.stdout.readline()) == {"ready": True}
    return procs


def _finish(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            try:
                p.stdin.close()
            except OSError:
                pass
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


def test_range_leaves_out_0_and_the_run_default():
    from susp_ros.apps.run import DEFAULT_DOMAIN_ID

    assert RESERVED == {0, DEFAULT_DOMAIN_ID}
    assert (ALLOC_MIN, ALLOC_MAX) == (1, 232)
    ids = domains.candidates(ALLOC_MIN, ALLOC_MAX)
    assert ids == [d for d in range(1, 233) if d != 77]
    assert max(discovery_ports(ALLOC_MAX)) < 65536
    for lo, hi in ((0, 10), (1, 233), (10, 5), (1.0, 5)):
        with pytest.raises(DomainError, match="domain range"):
            DomainLease(lo, hi, check_ports=False)
    with pytest.raises(DomainError, match="only reserved"):
        DomainLease(77, 77, check_ports=False)


def test_reserved_ids_are_never_leased(tmp_path):
    leases = [DomainLease(76, 78, directory=tmp_path, check_ports=False) for _ in range(2)]
    try:
        assert sorted(lease.domain_id for lease in leases) == [76, 78]
        with pytest.raises(DomainError, match=r"no free ROS domain id in 76\.\.78"):
            DomainLease(76, 78, directory=tmp_path, check_ports=False)
    finally:
        for lease in leases:
            lease.release()


def test_processes_claiming_at_once_never_share_an_id(tmp_path):
    """6 processes x 5 claims on exactly 30 ids, released together: each id goes to exactly one."""
    lo, hi, n, count = 101, 130, 5, 6
    for _round in range(3):
        procs = _claimers(tmp_path, lo, hi, n, count)
        try:
            for p in procs:
                p.stdin.write("go\n")
            for p in procs:
                p.stdin.flush()
            results = [json.loads(p.stdout.readline()) for p in procs]
            ids = [d for r in results for d in r["ids"]]
            assert all(r["error"] is None for r in results), results
            assert sorted(ids) == list(range(lo, hi + 1)), results
            # ... and while they hold all 30, this process gets none
            assert all(domain_is_leased(d, directory=tmp_path) for d in ids)
            with pytest.raises(DomainError, match=r"30 leased by other processes"):
                DomainLease(lo, hi, directory=tmp_path, check_ports=False)
        finally:
            _finish(procs)
        assert not any(domain_is_leased(d, directory=tmp_path) for d in range(lo, hi + 1))


def test_released_lease_is_reusable(tmp_path):
    with DomainLease(150, 150, directory=tmp_path, check_ports=False) as lease:
        assert lease.domain_id == 150 and int(lease) == 150 and not lease.released
        assert domain_is_leased(150, directory=tmp_path)
        assert 150 in held_domains()
        with pytest.raises(DomainError, match="no free ROS domain id"):
            DomainLease(150, 150, directory=tmp_path, check_ports=False)  # exclusive in-process too
    assert lease.released and 150 not in held_domains()
    assert not domain_is_leased(150, directory=tmp_path)
    lease.release()  # idempotent
    again = claim_domain(150, 150, directory=tmp_path, check_ports=False)
    assert again == 150 and 150 in held_domains()
    release_domain(150)
    assert 150 not in held_domains()
    # another process gets it once this one let go
    procs = _claimers(tmp_path, 150, 150, 1, 1)
    try:
        procs[0].stdin.write("go\n")
        procs[0].stdin.flush()
        assert json.loads(procs[0].stdout.readline()) == {"ids": [150], "error": None}
    finally:
        _finish(procs)


def test_exhaustion_and_per_process_bound_are_clear_errors(tmp_path):
    leases = [DomainLease(160, 163, directory=tmp_path, check_ports=False) for _ in range(4)]
    try:
        assert sorted(lease.domain_id for lease in leases) == [160, 161, 162, 163]
        with pytest.raises(DomainError) as exc:
            DomainLease(160, 163, directory=tmp_path, check_ports=False)
        msg = str(exc.value)
        assert "no free ROS domain id in 160..163" in msg and str(tmp_path) in msg, msg
        assert "this process holds" in msg
    finally:
        for lease in leases:
            lease.release()
    held = []
    try:
        with pytest.raises(DomainError, match=r"already holds \d+ ROS domain leases.*MAX_LEASES_PER_PROCESS"):
            for _ in range(MAX_LEASES_PER_PROCESS + 1):
                held.append(DomainLease(1, 100, directory=tmp_path, check_ports=False))
        assert len(held_domains()) == MAX_LEASES_PER_PROCESS
    finally:
        for lease in held:
            lease.release()


def test_lock_of_a_killed_process_is_free_again(tmp_path):
    procs = _claimers(tmp_path, 170, 170, 1, 1)
    try:
        procs[0].stdin.write("go\n")
        procs[0].stdin.flush()
        assert json.loads(procs[0].stdout.readline())["ids"] == [170]
        assert domain_is_leased(170, directory=tmp_path)
        with pytest.raises(DomainError, match="1 leased by other processes"):
            DomainLease(170, 170, directory=tmp_path, check_ports=False)
        procs[0].send_signal(signal.SIGKILL)
        procs[0].wait(timeout=10)
        assert not domain_is_leased(170, directory=tmp_path)
        with DomainLease(170, 170, directory=tmp_path, check_ports=False) as lease:
            assert lease.domain_id == 170
    finally:
        _finish(procs)


def test_forked_child_does_not_release_the_parents_lease(tmp_path):
    with DomainLease(171, 171, directory=tmp_path, check_ports=False) as lease:
        pid = os.fork()
        if pid == 0:  # child: it sees no leases of its own; releasing is a no-op
            ok = held_domains() == [] and lease.released
            lease.release()
            os._exit(0 if ok else 1)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        assert not lease.released and domain_is_leased(171, directory=tmp_path)


def test_domain_with_a_bound_discovery_port_is_skipped(tmp_path):
    """An id whose DDS discovery port is taken (a graph running without a lease) is not handed out."""
    with DomainLease() as real:  # real lock dir: no allocator user starts a graph on it meanwhile
        d = real.domain_id
        port = discovery_ports(d)[3]  # participant 3 of that domain
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", port))
            assert domains.busy_port(d) == port
            with pytest.raises(DomainError, match=rf"1 with a DDS graph already running: {d} \(port {port}\)"):
                DomainLease(d, d, directory=tmp_path)
            assert not domain_is_leased(d, directory=tmp_path)  # the skipped id was let go
            with DomainLease(d, d, directory=tmp_path, check_ports=False):
                pass
        assert domains.busy_port(d) is None


def test_range_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(domains.LOCK_DIR_ENV, str(tmp_path))
    monkeypatch.setenv(domains.RANGE_ENV, "140-142")
    got = [DomainLease(check_ports=False) for _ in range(3)]
    try:
        assert sorted(lease.domain_id for lease in got) == [140, 141, 142]
        assert all(lease.path.parent == tmp_path for lease in got)
        with pytest.raises(DomainError, match=r"140\.\.142"):
            DomainLease(check_ports=False)
        assert DomainLease(143, 143, check_ports=False).domain_id == 143  # explicit range wins
        release_domain(143)
    finally:
        for lease in got:
            lease.release()
    monkeypatch.setenv(domains.RANGE_ENV, "many")
    with pytest.raises(DomainError, match="expected LO-HI"):
        DomainLease(check_ports=False)


def test_lock_files_are_usable_by_every_user(tmp_path):
    old = os.umask(0o077)
    try:
        with DomainLease(120, 120, directory=tmp_path, check_ports=False) as lease:
            assert (lease.path.stat().st_mode & 0o777) == 0o666
            assert lease.path.read_text().strip() == str(os.getpid())
    finally:
        os.umask(old)


def test_next_domain_hands_out_fresh_leases_and_bounds_what_it_keeps():
    # (what a lease costs: bench node_startup.domain_lease_ms)
    ids = [next_domain() for _ in range(KEEP_DOMAINS + 2)]
    assert len(set(ids)) == len(ids)
    assert all(ALLOC_MIN <= d <= ALLOC_MAX and d not in RESERVED for d in ids)
    held = held_domains()
    assert set(ids[-KEEP_DOMAINS:]) <= set(held)
    assert not set(ids[:2]) & set(held)  # the oldest were released
    assert len(held) <= MAX_LEASES_PER_PROCESS
