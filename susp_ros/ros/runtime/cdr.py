"""Pre-serialized messages for the per-period topics: CDR bytes without building a message.

Each per-period message of the graph has a fixed layout (the joint names, frame ids and
array lengths never change), so its CDR encoding (XCDR1, little endian, as rmw_fastrtps
writes it) is a constant template with the numbers at fixed offsets. A serializer here
copies the template and packs the stamp and the numbers into it, then the node hands the
``bytes`` to ``Publisher.publish`` (rclpy publishes serialized messages as they are): a
fraction of the cost of building a message and having rclpy serialize it (docs/benchmarks.md).
``test_cdr.py`` checks every serializer against ``rclpy.serialization.serialize_message`` byte
for byte.

The readers at the end do the reverse for the messages a node takes in every period
(``/clock``, a JointState, the road preview), so that those subscriptions can be raw: cheaper
than the message object rclpy would build (and its conversion to arrays).

No rclpy here: the templates are written by the small CDR writer below.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NamedTuple

from susp_ros.wire import markers as mk
from susp_ros.wire.decode import road_pairs
from susp_ros.wire.topics import (
    FRAME_BODY,
    FRAME_EQUILIBRIUM,
    FRAME_PASSIVE_FALLBACK,
    FRAME_ROAD,
    JOINT_NAMES,
    ORIFICE_NAMES,
    STRUT_NAMES,
)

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


def _joint_state_layout(names: Sequence[str], frame: str = "") -> _Layout:
    w = _Writer()
    stamp = w.header(frame)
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


class _PathLayout:
    """nav_msgs/Path of ``n`` PoseStamped in one frame: each pose has its own stamp."""

    def __init__(self, frame: str, n: int) -> None:
        w = _Writer()
        self.stamp_at = w.header(frame)
        w.u32(n)
        self.poses = [(w.header(frame), w.doubles(7, sequence=False)) for _ in range(n)]
        self.template = bytes(w.buf)


_POSE = struct.Struct("<7d")
_PATHS: dict[int, _PathLayout] = {}


_JOINTS = _joint_state_layout(JOINT_NAMES)
_STRUTS = _joint_state_layout(STRUT_NAMES)
_ORIFICES = _joint_state_layout(ORIFICE_NAMES)
_ORIFICES_FALLBACK = _joint_state_layout(ORIFICE_NAMES, FRAME_PASSIVE_FALLBACK)
_CLOCK = _clock_layout()
# Odometry: pose (position 3, orientation 4), pose covariance 36, twist (6), twist covariance 36.
_ODOM = _stamped_doubles_layout(FRAME_EQUILIBRIUM, 85, child=FRAME_BODY)
_ACCEL = _stamped_doubles_layout(FRAME_BODY, 6)
_PRESSURE = {side: _stamped_doubles_layout(f"{side}_accumulator", 2) for side in ("left", "right")}
_ZEROS_36 = (0.0,) * 36


def joint_states(ns: int, x: Sequence[float], spring_efforts: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.state_to_joint_state`."""
    return _JOINTS.pack(ns, x[0::2], x[1::2], spring_efforts)


def struts(ns: int, s: Sequence[float], ds: Sequence[float], force: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.struts_msg`."""
    return _STRUTS.pack(ns, s, ds, force)


def orifice(
    ns: int, areas_m2: Sequence[float], strut_rates: Sequence[float], u: Sequence[float], fallback: bool = False
) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.orifice_msg` (``fallback``: the passive fallback's frame id)."""
    return (_ORIFICES_FALLBACK if fallback else _ORIFICES).pack(ns, areas_m2, strut_rates, u)


def clock(ns: int) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.clock_msg`."""
    return _CLOCK.pack(ns)


def odometry(ns: int, x: Sequence[float]) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.odometry_msg`."""
    half = 0.5 * float(x[6])
    pose = (0.0, 0.0, float(x[4]), math.sin(half), 0.0, 0.0, math.cos(half))
    twist = (0.0, 0.0, float(x[5]), float(x[7]), 0.0, 0.0)
    return _ODOM.pack(ns, pose + _ZEROS_36 + twist + _ZEROS_36)


def accel(ns: int, ddz_b: float, ddtheta: float) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.accel_msg`."""
    return _ACCEL.pack(ns, (0.0, 0.0, float(ddz_b), float(ddtheta), 0.0, 0.0))


def pressure(ns: int, pressure_pa: float, side: str) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.pressure_msg` with frame ``<side>_accumulator``."""
    return _PRESSURE[side].pack(ns, (float(pressure_pa), 0.0))


def road(
    stamps_ns: Sequence[int], heights_m: Sequence[Sequence[float]], distance_m: Sequence[float], half_track_m: float
) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.road_msg` (a preview of len(stamps_ns) times)."""
    n = len(stamps_ns)
    layout = _PATHS.get(n)
    if layout is None:
        layout = _PATHS[n] = _PathLayout(FRAME_ROAD, 2 * n)
    buf = bytearray(layout.template)
    first = stamps_ns[0] if n else 0
    _STAMP.pack_into(buf, layout.stamp_at, first // 1_000_000_000, first % 1_000_000_000)
    poses = iter(layout.poses)
    for ns, (z_l, z_r), dist in zip(stamps_ns, heights_m, distance_m, strict=True):
        sec, nsec = ns // 1_000_000_000, ns % 1_000_000_000
        for height, y in ((z_l, half_track_m), (z_r, -half_track_m)):
            stamp_at, pose_at = next(poses)
            _STAMP.pack_into(buf, stamp_at, sec, nsec)
            _POSE.pack_into(buf, pose_at, dist, y, height, 0.0, 0.0, 0.0, 1.0)
    return bytes(buf)


# visualization_msgs/Marker type constants of the shapes' kinds, and its ADD action.
MARKER_TYPES = {mk.CUBE: 1, mk.CYLINDER: 3, mk.LINE_STRIP: 4}
_MARKER_ADD = 0


class _Packer:
    """A CDR writer of values (a message whose layout changes with its contents)."""

    def __init__(self) -> None:
        self.buf = bytearray(_ENCAPSULATION)

    def align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - 4)) % n)

    def pack(self, align: int, fmt: str, *values) -> None:
        self.align(align)
        self.buf += struct.pack("<" + fmt, *values)

    def string(self, text: bytes) -> None:
        self.pack(4, "I", len(text) + 1)
        self.buf += text + b"\x00"

    def stamp(self, ns: int, frame: bytes) -> None:
        self.pack(4, "iI", ns // 1_000_000_000, ns % 1_000_000_000)
        self.string(frame)


class _MarkersLayout:
    """A MarkerArray of shapes of given ids, kinds and point counts: its template (written by
    :class:`_Packer`) and where each marker's stamp, pose and scale, colour and points go."""

    def __init__(self, shapes: Sequence[mk.Shape]) -> None:
        w = _Packer()
        frame, namespace = FRAME_ROAD.encode(), mk.NAMESPACE.encode()
        w.pack(4, "I", len(shapes))
        self.at = []
        for s in shapes:
            w.align(4)
            stamp_at = len(w.buf)
            w.stamp(0, frame)
            w.string(namespace)
            w.pack(4, "3i", s.id, MARKER_TYPES[s.kind], _MARKER_ADD)
            w.align(8)
            pose_at = len(w.buf)
            w.pack(8, "10d", *s.position, *s.orientation, *s.scale)
            w.align(4)
            colour_at = len(w.buf)
            w.pack(4, "4f", *s.colour)
            w.pack(4, "iI?", 0, 0, False)  # lifetime 0 (forever), frame_locked
            w.pack(4, "I", len(s.points))
            if s.points:
                w.align(8)
            points_at = len(w.buf)
            w.buf += b"\x00" * (24 * len(s.points))
            w.pack(4, "I", 0)  # colors
            w.string(b"")  # texture_resource
            w.stamp(0, b"")  # texture: header, format, data
            w.string(b"")
            w.pack(4, "I", 0)
            w.pack(4, "I", 0)  # uv_coordinates
            w.string(b"")  # text
            w.string(b"")  # mesh_resource
            w.string(b"")  # mesh_file: filename, data
            w.pack(4, "I", 0)
            w.pack(1, "?", False)  # mesh_use_embedded_materials
            self.at.append((stamp_at, pose_at, colour_at, points_at, struct.Struct(f"<{3 * len(s.points)}d")))
        self.template = bytes(w.buf)


_POSE_SCALE = struct.Struct("<10d")
_COLOUR = struct.Struct("<4f")
_MARKERS: dict[tuple, _MarkersLayout] = {}


def markers(ns: int, shapes: Sequence[mk.Shape]) -> bytes:
    """The CDR of :func:`susp_ros.ros.runtime.convert.markers_msg` (a MarkerArray in frame road)."""
    key = tuple((s.id, s.kind, len(s.points)) for s in shapes)
    layout = _MARKERS.get(key)
    if layout is None:
        layout = _MARKERS[key] = _MarkersLayout(shapes)
    buf = bytearray(layout.template)
    sec, nsec = ns // 1_000_000_000, ns % 1_000_000_000
    for s, (stamp_at, pose_at, colour_at, points_at, points) in zip(shapes, layout.at, strict=True):
        _STAMP.pack_into(buf, stamp_at, sec, nsec)
        _POSE_SCALE.pack_into(buf, pose_at, *s.position, *s.orientation, *s.scale)
        _COLOUR.pack_into(buf, colour_at, *s.colour)
        if s.points:
            points.pack_into(buf, points_at, *(v for p in s.points for v in p))
    return bytes(buf)


# -- readers -----------------------------------------------------------------------------------


class JointStateFields(NamedTuple):
    """What a node reads of a JointState: its stamp and its arrays (names as str)."""

    stamp_ns: int
    name: list[str]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def _order(data: bytes) -> str:
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError("not a plain CDR message (encapsulation header)")
    return "<" if data[1] == 1 else ">"


def read_clock(data: bytes) -> int:
    """The time of a serialized rosgraph_msgs/Clock [ns]."""
    order = _order(data)
    try:
        sec, nsec = struct.unpack_from(order + "iI", data, 4)
    except struct.error:
        raise ValueError(f"Clock: {len(data)} bytes is too short") from None
    return sec * 1_000_000_000 + nsec


class _Reader:
    """Just enough of a CDR reader for the messages taken in every period."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data, self.what, self.at = data, what, 4
        order = _order(data)
        self.u32, self.stamp_fmt, self.f64 = struct.Struct(order + "I"), struct.Struct(order + "iI"), order + "{}d"

    def align(self, n: int) -> None:
        self.at += (-(self.at - 4)) % n

    def stamp(self) -> int:
        self.align(4)
        sec, nsec = self.stamp_fmt.unpack_from(self.data, self.at)
        self.at += 8
        return sec * 1_000_000_000 + nsec

    def count(self) -> int:
        self.align(4)
        (n,) = self.u32.unpack_from(self.data, self.at)
        self.at += 4
        if n > len(self.data):
            raise ValueError(f"{self.what}: a length of {n} in a message of {len(self.data)} bytes")
        return n

    def text(self) -> str:
        n = self.count()
        raw = self.data[self.at : self.at + n]
        if len(raw) != n:
            raise ValueError(f"{self.what}: a string runs past the end")
        self.at += n
        return raw[:-1].decode() if n else ""

    def doubles(self, n: int | None = None) -> tuple[float, ...]:
        if n is None:
            n = self.count()
        if n:
            self.align(8)
        values = struct.unpack_from(self.f64.format(n), self.data, self.at)
        self.at += 8 * n
        return values


class _JointStateLayout(NamedTuple):
    """Where the numbers of one kind of JointState message are (see :func:`read_joint_state`)."""

    prefix: bytes  # the message from after the stamp to the position count: frame_id and names
    start: int  # the offset of the position count
    body: struct.Struct  # the three counts and arrays, padding skipped
    counts: tuple[int, int, int]
    names: tuple[str, ...]
    stamp: struct.Struct


#: Layouts of the JointState messages read so far, by (length, encapsulation header); a topic's
#: messages all have one (the same names), so each is parsed field by field only once.
_JOINT_STATE_LAYOUTS: dict[tuple[int, bytes], _JointStateLayout] = {}
_MAX_LAYOUTS = 64


def read_joint_state(data: bytes) -> JointStateFields:
    """A serialized sensor_msgs/JointState (any names and lengths, either byte order).

    A message of a length and byte order seen before whose frame_id, names and array lengths are
    the bytes of that one (a topic's every message, once its first has been read) is read with one
    ``unpack`` of its numbers; any other is read field by field."""
    layout = _JOINT_STATE_LAYOUTS.get((len(data), data[:4]))
    if layout is not None and data[12 : layout.start] == layout.prefix:
        values = layout.body.unpack_from(data, layout.start)
        n0, n1, n2 = layout.counts
        if values[0] == n0 and values[1 + n0] == n1 and values[2 + n0 + n1] == n2:
            sec, nsec = layout.stamp.unpack_from(data, 4)
            return JointStateFields(sec * 1_000_000_000 + nsec, list(layout.names), values[1 : 1 + n0],
                                    values[2 + n0 : 2 + n0 + n1], values[3 + n0 + n1 :])
    return _read_joint_state_fields(data)


def _read_joint_state_fields(data: bytes) -> JointStateFields:
    """:func:`read_joint_state` field by field; the message's layout is kept for the next one."""
    r = _Reader(data, "JointState")
    try:
        ns = r.stamp()
        r.text()  # frame_id
        names = [r.text() for _ in range(r.count())]
        r.align(4)
        start = cursor = r.at
        fmt, arrays, counts = r.u32.format[0], [], []
        for _ in range(3):  # position, velocity, effort: each a count, then (8-aligned) its doubles
            r.align(4)
            fmt += f"{r.at - cursor}xI"
            n = r.count()
            cursor = r.at
            if n:
                r.align(8)
            fmt += f"{r.at - cursor}x{n}d"
            arrays.append(r.doubles(n))
            counts.append(n)
            cursor = r.at
    except struct.error:
        raise ValueError(f"JointState: {len(data)} bytes is too short") from None
    except UnicodeDecodeError:
        raise ValueError("JointState: a name is not UTF-8") from None
    if len(_JOINT_STATE_LAYOUTS) >= _MAX_LAYOUTS:
        _JOINT_STATE_LAYOUTS.clear()
    _JOINT_STATE_LAYOUTS[(len(data), data[:4])] = _JointStateLayout(
        data[12:start], start, struct.Struct(fmt), (counts[0], counts[1], counts[2]), tuple(names), r.stamp_fmt)
    return JointStateFields(ns, names, *arrays)


def read_path(data: bytes) -> list[tuple[int, tuple[float, ...]]]:
    """A serialized nav_msgs/Path: [(stamp [ns], (x, y, z, qx, qy, qz, qw)), ...] per pose."""
    r = _Reader(data, "Path")
    try:
        r.stamp()
        r.text()
        poses = []
        for _ in range(r.count()):
            ns = r.stamp()
            r.text()
            poses.append((ns, r.doubles(7)))
    except struct.error:
        raise ValueError(f"Path: {len(data)} bytes is too short") from None
    except UnicodeDecodeError:
        raise ValueError("Path: a frame id is not UTF-8") from None
    return poses


def read_road(data: bytes) -> list[tuple[int, tuple[float, float]]]:
    """The samples of a serialized road preview, as :func:`susp_ros.wire.decode.road_from_msg`."""
    return road_pairs([(ns, pose[2]) for ns, pose in read_path(data)])
