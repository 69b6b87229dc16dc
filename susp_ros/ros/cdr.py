"""Pre-serialized messages for the per-period topics: CDR bytes without building a message.

Each per-period message of the graph has a fixed layout (the joint names, frame ids and
array lengths never change), so its CDR encoding (XCDR1, little endian, as rmw_fastrtps
writes it) is a constant template with the numbers at fixed offsets. A serializer here
copies the template and packs the stamp and the numbers into it, then the node hands the
``bytes`` to ``Publisher.publish`` (rclpy publishes serialized messages as they are).
Measured on this machine: about 2 µs instead of about 25 µs for building a message and
having rclpy serialize it (plus a cheaper publish). ``test_cdr.py`` checks every
serializer against ``rclpy.serialization.serialize_message`` byte for byte.

No rclpy here: the templates are written by the small CDR writer below.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from .convert import FRAME_BODY, FRAME_EQUILIBRIUM, JOINT_NAMES, ORIFICE_NAMES, STRUT_NAMES

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_STAMP = struct.Struct("<iI")


class _Writer:
    """Just enough of a CDR writer to lay out a template; offsets are of the final bytes."""

    def __init__(self) -> None:
        self.buf = bytearray(_ENCAPSULATION)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n  # alignment is relative to the end of the encapsulation
        self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def stamp(self) -> int:
        self.align(4)
        at = len(self.buf)
        self.buf += b"\x00" * 8
        return at

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def doubles(self, n: int, *, sequence: bool) -> int:
        if sequence:
            self.u32(n)
        if n:
            self.align(8)
        at = len(self.buf)
        self.buf += b"\x00" * (8 * n)
        return at

    def header(self, frame: str) -> int:
        at = self.stamp()
        self.string(frame)
        return at


class _Layout:
    """A template and where its stamp and its blocks of float64 go."""

    def __init__(self, w: _Writer, stamp_at: int, blocks: Sequence[tuple[int, int]]) -> None:
        self.template = bytes(w.buf)
        self.stamp_at = stamp_at
        self.blocks = [(at, struct.Struct(f"<{n}d")) for at, n in blocks]

    def pack(self, ns: int, *blocks: Sequence[float]) -> bytes:
        buf = bytearray(self.template)
        _STAMP.pack_into(buf, self.stamp_at, ns // 1_000_000_000, ns % 1_000_000_000)
        for (at, fmt), values in zip(self.blocks, blocks, strict=True):
            fmt.pack_into(buf, at, *values)
        return bytes(buf)


def _joint_state_layout(names: Sequence[str]) -> _Layout:
    w = _Writer()
    stamp = w.header("")
    w.u32(len(names))
    for name in names:
        w.string(name)
    n = len(names)
    blocks = [(w.doubles(n, sequence=True), n) for _ in range(3)]  # position, velocity, effort
    return _Layout(w, stamp, blocks)


def _stamped_doubles_layout(frame: str, n: int, child: str | None = None) -> _Layout:
    w = _Writer()
    stamp = w.header(frame)
    if child is not None:
        w.string(child)
    return _Layout(w, stamp, [(w.doubles(n, sequence=False), n)])


def _clock_layout() -> _Layout:
    w = _Writer()
    return _Layout(w, w.stamp(), [])


def _pose_array_layout(frame: str, n_poses: int) -> _Layout:
    w = _Writer()
    stamp = w.header(frame)
    w.u32(n_poses)
    return _Layout(w, stamp, [(w.doubles(7 * n_poses, sequence=False), 7 * n_poses)])


_JOINTS = _joint_state_layout(JOINT_NAMES)
_STRUTS = _joint_state_layout(STRUT_NAMES)
_ORIFICES = _joint_state_layout(ORIFICE_NAMES)
_CLOCK = _clock_layout()
# Odometry: pose (position 3, orientation 4), pose covariance 36, twist (6), twist covariance 36.
_ODOM = _stamped_doubles_layout(FRAME_EQUILIBRIUM, 85, child=FRAME_BODY)
_ACCEL = _stamped_doubles_layout(FRAME_BODY, 6)
_PRESSURE = {side: _stamped_doubles_layout(f"{side}_accumulator", 2) for side in ("left", "right")}
_ROAD = _pose_array_layout("road", 2)
_ZEROS_36 = (0.0,) * 36


def joint_states(ns: int, x: Sequence[float], spring_efforts: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.state_to_joint_state`."""
    return _JOINTS.pack(ns, x[0::2], x[1::2], spring_efforts)


def struts(ns: int, s: Sequence[float], ds: Sequence[float], force: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.struts_msg`."""
    return _STRUTS.pack(ns, s, ds, force)


def orifice(ns: int, areas_m2: Sequence[float], strut_rates: Sequence[float], u: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.orifice_msg`."""
    return _ORIFICES.pack(ns, areas_m2, strut_rates, u)


def clock(ns: int) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.clock_msg`."""
    return _CLOCK.pack(ns)


def odometry(ns: int, x: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.odometry_msg`."""
    half = 0.5 * float(x[6])
    pose = (0.0, 0.0, float(x[4]), math.sin(half), 0.0, 0.0, math.cos(half))
    twist = (0.0, 0.0, float(x[5]), float(x[7]), 0.0, 0.0)
    return _ODOM.pack(ns, pose + _ZEROS_36 + twist + _ZEROS_36)


def accel(ns: int, ddz_b: float, ddtheta: float) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.accel_msg`."""
    return _ACCEL.pack(ns, (0.0, 0.0, float(ddz_b), float(ddtheta), 0.0, 0.0))


def pressure(ns: int, pressure_pa: float, side: str) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.pressure_msg` with frame ``<side>_accumulator``."""
    return _PRESSURE[side].pack(ns, (float(pressure_pa), 0.0))


def road(ns: int, heights_m: Sequence[float], distance_m: Sequence[float], half_track_m: float) -> bytes:
    """The CDR of :func:`susp_ros.ros.convert.road_msg`."""
    (zl, zr), (dl, dr) = heights_m, distance_m
    return _ROAD.pack(ns, (dl, half_track_m, zl, 0.0, 0.0, 0.0, 1.0, dr, -half_track_m, zr, 0.0, 0.0, 0.0, 1.0))
