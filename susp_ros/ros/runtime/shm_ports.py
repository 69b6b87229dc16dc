"""Fast DDS shared-memory ports of killed processes, held so that a new participant takes another.

Fast DDS 2.14 (rmw_fastrtps_cpp of the Jazzy wheels) gives a participant one shared-memory port
per user-data locator: a segment ``/dev/shm/fastrtps_port<P>`` that its reader owns, with an
``flock`` on ``/dev/shm/fastrtps_port<P>_el`` while it lives. A process that is killed (SIGKILL, a
crash) leaves both files behind, unlocked. A writer in another process keeps the segment mapped;
its watchdog declares the port broken, and reopens it by name, only when the dead reader was
waiting on the port or stopped inside a message. A reader killed between two messages is never
noticed. A participant that starts next in the domain takes the lowest free participant id, which
is the dead one's, so the same port number; it finds the port abandoned, removes the segment and
creates a new one under the same name, while the writer goes on pushing into the old mapping: the
new node is matched on every topic and receives nothing from that writer (eProsima/Fast-DDS#5053,
no fix in 2.14; read from Fast DDS 2.14.5's ``SharedMemGlobal.hpp``, not seen in a run here).

:func:`hold_dead_ports`, called before ``rclpy.init``, locks every such abandoned port of the
process's domain for the life of the process. Fast DDS then cannot open it for this process's
reader and moves that locator to the next port number (its port "mutation", as for a port in use),
a fresh segment that every writer opens anew. The stale segment stays as it was: a writer that
still has it mapped drops what it pushes there once the dead participant's lease has ended.
No rclpy import here (this runs before rclpy is initialized).
"""

from __future__ import annotations

import fcntl
import os
import re
from pathlib import Path

#: Where Fast DDS 2.14 keeps its segments and lock files on Linux (glibc's shm directory).
SHM_DIR = Path("/dev/shm")
#: The RTPS port formula of the Fast DDS defaults (PB and DG): domain ``d`` uses the ports
#: ``PB + DG * d`` up to, not including, ``PB + DG * (d + 1)``.
PORT_BASE = 7400
DOMAIN_GAIN = 250
_EXCLUSIVE_LOCK = re.compile(r"fastrtps_port(\d+)_el")
_FASTDDS_RMW = "rmw_fastrtps_cpp"

_held: list[tuple[int, int]] = []  # (port, the open file holding its lock)


def domain_ports(domain_id: int) -> range:
    """The RTPS port numbers of ``domain_id`` (Fast DDS's default port parameters)."""
    return range(PORT_BASE + DOMAIN_GAIN * domain_id, PORT_BASE + DOMAIN_GAIN * (domain_id + 1))


def hold_dead_ports(domain_id: int, shm_dir: Path = SHM_DIR) -> list[int]:
    """Lock, for the life of this process, every shared-memory port of ``domain_id`` whose reader
    has died (its ``_el`` lock file exists and no process holds its lock); the port numbers, in
    order. A port whose lock a live process holds, or whose file goes away meanwhile, is left."""
    ports = domain_ports(domain_id)
    held: list[int] = []
    try:
        names = sorted(os.listdir(shm_dir))
    except OSError:
        return held
    for name in names:
        match = _EXCLUSIVE_LOCK.fullmatch(name)
        if match is None or int(match.group(1)) not in ports:
            continue
        path = shm_dir / name
        try:
            fd = os.open(path, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            # a live participant testing the same port removes the file after its own test: a lock
            # on a file no longer under that name holds nothing
            if os.stat(path).st_ino != os.fstat(fd).st_ino:
                raise FileNotFoundError(path)
        except OSError:
            os.close(fd)
            continue
        held.append(int(match.group(1)))
        _held.append((held[-1], fd))
    return held


def held_ports() -> list[int]:
    """The ports this process holds (:func:`hold_dead_ports`), in the order they were taken."""
    return [port for port, _ in _held]


def hold_dead_ports_of_env(env: dict[str, str] | None = None) -> list[int]:
    """:func:`hold_dead_ports` for the domain of this process's environment, when its RMW is Fast
    DDS (``RMW_IMPLEMENTATION`` unset or ``rmw_fastrtps_cpp``); [] otherwise or for a domain id that
    is not a number (rcl refuses that one itself)."""
    env = os.environ if env is None else env
    if env.get("RMW_IMPLEMENTATION", _FASTDDS_RMW) != _FASTDDS_RMW:
        return []
    try:
        domain = int(env.get("ROS_DOMAIN_ID", "0"))
    except ValueError:
        return []
    return hold_dead_ports(domain) if domain >= 0 else []


def release_held_ports() -> None:
    """Let go of every port :func:`hold_dead_ports` holds (the process's exit does it too)."""
    while _held:
        os.close(_held.pop()[1])


__all__ = ["SHM_DIR", "domain_ports", "hold_dead_ports", "hold_dead_ports_of_env", "held_ports",
           "release_held_ports"]
