"""ROS_DOMAIN_ID allocation that cannot collide between processes on this host.

Every process that starts a ROS graph (a test, the benchmark, a CI clone) leases the domain id
of that graph here instead of deriving one from its pid.  A lease is an exclusive, non-blocking
``fcntl.flock`` on ``<lock dir>/<id>.lock``; the kernel drops it when the lease is released or
the holding process dies (even by SIGKILL), so a crashed process never leaves a domain taken.

Range: the allocator hands out ``ALLOC_MIN..ALLOC_MAX`` = 1..232, the whole range rcl /
rmw_fastrtps accept (the RTPS port formula 7400 + 250 * id must stay below 65536), except the
ids in :data:`RESERVED`: 0 (the ROS default, where any stray ``ros2`` command lands) and 77
(``susp_ros.wire.conventions.DEFAULT_DOMAIN_ID``, the domain ``python -m susp_ros.run`` and the README's
``ros2 topic echo`` instructions use).  Those two are never leased, so a graph a user starts by
hand on them cannot meet a leased one.  ``SUSP_ROS_DOMAIN_RANGE=LO-HI`` narrows the default
range (for a machine where other software owns some ids); explicit ``lo``/``hi`` arguments win.

Lock files live in ``$SUSP_ROS_DOMAIN_LOCK_DIR`` or else ``/tmp/susp_ros_domains`` (one
directory per host, not per user: DDS ports are shared by all users, so the directory is
created world-writable and sticky and the lock files mode 0666).  Processes that do not share
that directory (two containers on one network namespace) cannot see each other's leases; the
port check below still catches a graph that is already running.

A candidate id is also skipped when one of its participants' discovery ports
(127.0.0.1:7410 + 250 * id + 2 * p, p = 0..31) is already bound: that catches a graph started
outside the allocator (by hand with ``--domain-id``, or orphaned nodes of a killed test whose
lease the kernel already dropped).  It cannot catch a graph that starts after the check without
a lease of its own: only leased domains are safe.

One domain carries one graph at a time.  Leases are cheap: a process that starts many graphs one
after the other claims one per graph and releases it afterwards (``with DomainLease() as lease``);
one process may hold at most :data:`MAX_LEASES_PER_PROCESS` at once.

No rclpy import here (this runs in test drivers and the benchmark before any ROS process exists).
"""

from __future__ import annotations

import errno
import fcntl
import os
import random
import socket
import stat
import threading
from pathlib import Path

from susp_ros.ros.runtime.env import DOMAIN_ID_MAX, DOMAIN_ID_MIN
from susp_ros.wire.conventions import DEFAULT_DOMAIN_ID

ALLOC_MIN = 1
ALLOC_MAX = DOMAIN_ID_MAX
# 0: ROS default domain; DEFAULT_DOMAIN_ID (77): the domain of python -m susp_ros.run.
RESERVED = frozenset({0, DEFAULT_DOMAIN_ID})
MAX_LEASES_PER_PROCESS = 16
LOCK_DIR_ENV = 'SUSP_ROS_DOMAIN_LOCK_DIR'
RANGE_ENV = 'SUSP_ROS_DOMAIN_RANGE'
DEFAULT_LOCK_DIR = Path('/tmp/susp_ros_domains')
# Fast DDS default port parameters (PB, DG, d0, PG) and maxInitialPeersRange of the profile.
_PORT_BASE, _DOMAIN_GAIN, _D0, _PARTICIPANT_GAIN = 7400, 250, 10, 2
_PARTICIPANTS = 32


class DomainError(RuntimeError):
    """No domain id could be leased (range exhausted, per-process bound reached, bad range)."""


_state_lock = threading.Lock()
_held: dict[int, DomainLease] = {}  # every unreleased lease of this process, by domain id
_kept: dict[int, DomainLease] = {}  # the ones claim_domain() keeps for the life of the process
_cursor = 0  # position in this process's candidate order where the next claim starts


def lock_dir() -> Path:
    """Directory of the lock files (``$SUSP_ROS_DOMAIN_LOCK_DIR`` or ``/tmp/susp_ros_domains``)."""
    value = os.environ.get(LOCK_DIR_ENV, '').strip()
    return Path(value) if value else DEFAULT_LOCK_DIR


def default_range() -> tuple[int, int]:
    """(lo, hi) the allocator uses when none is given: 1..232, or ``$SUSP_ROS_DOMAIN_RANGE``."""
    value = os.environ.get(RANGE_ENV, '').strip()
    if not value:
        return ALLOC_MIN, ALLOC_MAX
    try:
        lo_text, hi_text = value.split('-')
        lo, hi = int(lo_text), int(hi_text)
    except ValueError:
        raise DomainError(f'{RANGE_ENV}={value!r}: expected LO-HI, e.g. 100-150') from None
    return lo, hi


def candidates(lo: int, hi: int) -> list[int]:
    """The ids ``lo..hi`` minus :data:`RESERVED`, after checking the bounds."""
    for name, value in (('lo', lo), ('hi', hi)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise DomainError(f'domain range {name} must be an int, got {value!r}')
    if not ALLOC_MIN <= lo <= hi <= ALLOC_MAX:
        raise DomainError(f'domain range {lo}..{hi} must lie within {ALLOC_MIN}..{ALLOC_MAX} '
                          f'(ROS_DOMAIN_ID {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}, 0 kept out)')
    return [d for d in range(lo, hi + 1) if d not in RESERVED]


def discovery_ports(domain_id: int) -> list[int]:
    """Metatraffic unicast ports of participants 0..31 of ``domain_id`` (Fast DDS port formula)."""
    base = _PORT_BASE + _DOMAIN_GAIN * domain_id + _D0
    return [base + _PARTICIPANT_GAIN * p for p in range(_PARTICIPANTS)]


def busy_port(domain_id: int) -> int | None:
    """First discovery port of ``domain_id`` already bound on 127.0.0.1, or None."""
    for port in discovery_ports(domain_id):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            try:
                sock.bind(('127.0.0.1', port))
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    return port
                raise
    return None


def _ensure_dir(path: Path) -> None:
    path.mkdir(parents=True, exist_ok=True)
    if path == DEFAULT_LOCK_DIR:  # the host-wide one in /tmp: a real directory every user can use
        st = path.lstat()
        if not stat.S_ISDIR(st.st_mode):
            raise DomainError(f'{path}: domain lock directory is not a directory')
        if st.st_uid == os.geteuid() and stat.S_IMODE(st.st_mode) != 0o1777:
            os.chmod(path, 0o1777)


def _open_lock(path: Path) -> int:
    """An fd on the lock file, created 0666 if missing (read-only if another user owns it)."""
    flags = os.O_CLOEXEC | os.O_NOFOLLOW
    while True:
        try:
            return os.open(path, os.O_RDWR | flags)
        except FileNotFoundError:
            pass
        except PermissionError:
            return os.open(path, os.O_RDONLY | flags)  # flock works on a read-only fd
        try:
            # O_EXCL: never O_CREAT an existing file (fs.protected_regular refuses that in /tmp).
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | flags, 0o666)
        except FileExistsError:
            continue
        os.fchmod(fd, 0o666)  # regardless of the umask
        return fd


def _try_lock(path: Path) -> int | None:
    fd = _open_lock(path)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    try:  # who holds it, for a human looking at the directory; best effort
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
    except OSError:
        pass
    return fd


class DomainLease:
    """An exclusive lease on one ROS_DOMAIN_ID; released by :meth:`release`, ``with`` or exit.

    ``DomainLease()`` claims a free id of the default range; ``lo``/``hi`` narrow it,
    ``directory`` overrides the lock directory, ``check_ports=False`` skips the bound-port check.
    Raises :class:`DomainError` when no id is free or this process holds
    :data:`MAX_LEASES_PER_PROCESS` leases already.
    """

    def __init__(self, lo: int | None = None, hi: int | None = None, *,
                 directory: Path | str | None = None, check_ports: bool = True) -> None:
        global _cursor
        dlo, dhi = default_range()
        lo, hi = dlo if lo is None else lo, dhi if hi is None else hi
        ids = candidates(lo, hi)
        if not ids:
            raise DomainError(f'domain range {lo}..{hi} holds only reserved ids {sorted(RESERVED)}')
        folder = Path(directory) if directory is not None else lock_dir()
        # A pid-dependent permutation, walked on from where this process's last claim stopped:
        # processes starting together try different ids first, and an id this process just
        # released is the last it tries again.
        random.Random(os.getpid()).shuffle(ids)
        with _state_lock:
            if len(_held) >= MAX_LEASES_PER_PROCESS:
                raise DomainError(
                    f'this process already holds {len(_held)} ROS domain leases '
                    f'({sorted(_held)}; bound MAX_LEASES_PER_PROCESS={MAX_LEASES_PER_PROCESS}): '
                    f'release one (DomainLease.release or a with block) before claiming another')
            _ensure_dir(folder)
            start = _cursor % len(ids)
            taken, busy = 0, []
            for k in range(len(ids)):
                domain = ids[(start + k) % len(ids)]
                path = folder / f'{domain}.lock'
                fd = _try_lock(path)
                if fd is None:
                    taken += 1
                    continue
                port = busy_port(domain) if check_ports else None
                if port is not None:
                    fcntl.flock(fd, fcntl.LOCK_UN)
                    os.close(fd)
                    busy.append(f'{domain} (port {port})')
                    continue
                _cursor = start + k + 1
                self.domain_id = domain
                self.path = path
                self._fd: int | None = fd
                self._pid = os.getpid()
                _held[domain] = self
                return
        raise DomainError(
            f'no free ROS domain id in {lo}..{hi} (reserved {sorted(RESERVED)} excluded): '
            f'{taken} leased by other processes under {folder}'
            + (f', {len(busy)} with a DDS graph already running: {", ".join(busy)}' if busy else '')
            + f'; this process holds {len(_held)}. Wait for other test or benchmark runs to end, '
            f'or widen the range ({RANGE_ENV}).')

    @property
    def released(self) -> bool:
        return self._fd is None

    def release(self) -> None:
        """Drop the lock (idempotent); the id is free for any process at once."""
        with _state_lock:
            fd, self._fd = self._fd, None
            if fd is None:
                return
            if _held.get(self.domain_id) is self:
                del _held[self.domain_id]
            _kept.pop(self.domain_id, None)
            if self._pid == os.getpid():
                fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __int__(self) -> int:
        return self.domain_id

    def __repr__(self) -> str:
        state = 'released' if self.released else f'held by {self._pid}'
        return f'DomainLease({self.domain_id}, {state})'


def claim_domain(lo: int | None = None, hi: int | None = None, **kwargs) -> int:
    """Lease a free domain id for the rest of this process's life (or :func:`release_domain`).

    Same arguments as :class:`DomainLease`; returns the id.
    """
    lease = DomainLease(lo, hi, **kwargs)
    with _state_lock:
        _kept[lease.domain_id] = lease
    return lease.domain_id


def release_domain(domain_id: int) -> None:
    """Release an id :func:`claim_domain` returned (no effect if it is not held)."""
    with _state_lock:
        lease = _kept.get(domain_id)
    if lease is not None:
        lease.release()


def held_domains() -> list[int]:
    """Ids this process holds leases on, sorted."""
    with _state_lock:
        return sorted(_held)


def domain_is_leased(domain_id: int, *, directory: Path | str | None = None) -> bool:
    """Whether some process (this one included) holds the lease on ``domain_id`` right now."""
    path = (Path(directory) if directory is not None else lock_dir()) / f'{domain_id}.lock'
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def _forget_in_child() -> None:
    """A forked child shares the parent's lock fds: close its copies, leave the locks to the parent."""
    global _cursor, _state_lock
    _state_lock = threading.Lock()  # another thread may have held it at the fork
    for lease in list(_held.values()):
        fd, lease._fd = lease._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
    _held.clear()
    _kept.clear()
    _cursor = 0


if hasattr(os, 'register_at_fork'):
    os.register_at_fork(after_in_child=_forget_in_child)


__all__ = ['ALLOC_MAX', 'ALLOC_MIN', 'MAX_LEASES_PER_PROCESS', 'RESERVED', 'DomainError',
           'DomainLease', 'busy_port', 'claim_domain', 'domain_is_leased', 'held_domains',
           'lock_dir', 'release_domain']
