"""Whether this process's IP sockets are all on loopback (the network rule of the package).

The loopback profile (``config/fastdds_loopback.xml``) binds DDS to 127.0.0.1 and shared memory;
an environment that bypasses it (another profile file, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
which adds a UDP transport on every interface) opens sockets on the machine's other addresses.
A node says so in one line at start-up (:func:`non_loopback_line`).

The process's sockets are read from Linux's ``/proc``: ``/proc/self/fd`` names each socket it
holds by inode (``socket:[12345]``) and ``/proc/self/net/{udp,udp6,tcp,tcp6}`` gives each inode's
local address (the table holds every socket of the network namespace: only the process's own
inodes count). No rclpy here; the parsing takes the files' text as data, so that it can be
checked on given addresses.
"""

from __future__ import annotations

import ipaddress
import os
import sys
from collections.abc import Iterable, Mapping

#: The tables of ``/proc/self/net`` that list IP sockets, and the protocol each one is.
PROC_TABLES = {"udp": "UDP", "udp6": "UDP", "tcp": "TCP", "tcp6": "TCP"}


def _address(hex_addr: str) -> str:
    """``0100007F`` (IPv4) or 32 hex digits (IPv6), as the kernel prints them (words in host
    byte order), as text: ``127.0.0.1``, ``::1``."""
    words = [int(hex_addr[i : i + 8], 16).to_bytes(4, sys.byteorder) for i in range(0, len(hex_addr), 8)]
    return str(ipaddress.ip_address(b"".join(words)))


def parse_table(text: str, protocol: str) -> dict[int, tuple[str, str, int]]:
    """The sockets of one ``/proc/net/{udp,tcp}[6]`` table: inode -> (protocol, local address, port)."""
    out: dict[int, tuple[str, str, int]] = {}
    for line in text.splitlines()[1:]:
        fields = line.split()
        if len(fields) < 10 or ":" not in fields[1]:
            continue
        addr, _, port = fields[1].rpartition(":")
        try:
            out[int(fields[9])] = (protocol, _address(addr), int(port, 16))
        except ValueError:
            continue
    return out


def socket_inodes(fd_links: Iterable[str]) -> set[int]:
    """The socket inodes among a process's file-descriptor links (``socket:[12345]``)."""
    inodes = set()
    for link in fd_links:
        if link.startswith("socket:[") and link.endswith("]"):
            inodes.add(int(link[len("socket:[") : -1]))
    return inodes


def is_loopback(address: str) -> bool:
    """127.0.0.0/8 or ::1 (an IPv4-mapped loopback too); 0.0.0.0 or :: is every interface: not loopback."""
    ip = ipaddress.ip_address(address)
    mapped = getattr(ip, "ipv4_mapped", None)
    return (mapped or ip).is_loopback


def non_loopback(tables: Mapping[str, str], fd_links: Iterable[str]) -> list[tuple[str, str, int]]:
    """The process's sockets whose local address is not loopback, sorted: (protocol, address, port).
    ``tables``: table name (a key of :data:`PROC_TABLES`) -> its text; ``fd_links``: the targets of
    the process's file descriptors."""
    mine = socket_inodes(fd_links)
    found = set()
    for name, text in tables.items():
        for inode, sock in parse_table(text, PROC_TABLES[name]).items():
            if inode in mine and not is_loopback(sock[1]):
                found.add(sock)
    return sorted(found)


def describe(sockets: list[tuple[str, str, int]], limit: int = 6) -> str:
    """``UDP 0.0.0.0:7400, UDP 10.0.0.5:7410`` (at most ``limit``, then how many more)."""
    shown = [f"{proto} {addr if ':' not in addr else f'[{addr}]'}:{port}" for proto, addr, port in sockets[:limit]]
    more = len(sockets) - limit
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")


def read_process_sockets(proc: str = "/proc/self") -> tuple[dict[str, str], list[str]] | None:
    """(tables, fd links) of the process at ``proc``; None where ``/proc`` cannot tell (not Linux)."""
    tables = {}
    for name in PROC_TABLES:
        try:
            with open(os.path.join(proc, "net", name)) as fh:
                tables[name] = fh.read()
        except OSError:
            continue
    try:
        fds = os.listdir(os.path.join(proc, "fd"))
    except OSError:
        return None
    links = []
    for fd in fds:
        try:
            links.append(os.readlink(os.path.join(proc, "fd", fd)))
        except OSError:  # closed meanwhile
            continue
    return (tables, links) if tables else None


def non_loopback_line(proc: str = "/proc/self") -> str | None:
    """The one line a node says when some of its process's IP sockets are not on loopback (None:
    all are, or ``/proc`` cannot tell)."""
    found = read_process_sockets(proc)
    if found is None:
        return None
    sockets = non_loopback(*found)
    if not sockets:
        return None
    return (f"not on loopback: this process has {len(sockets)} socket(s) bound beyond 127.0.0.1 ({describe(sockets)}); "
            "its DDS traffic can leave the machine (run it with the loopback profile: "
            "susp_ros.ros.runtime.env.ros_env)")
