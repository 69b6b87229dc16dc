"""Messages <-> plain values, in one place (tested with hand-built messages).

Every function takes or returns numbers and arrays of the core's conventions
(state in equilibrium coordinates, SI units) on one side and message objects
on the other. Decoded bag messages (attribute access, from the mcap/rosbags
decoders) work with the ``from_*`` functions as well as rclpy messages.
"""

from __future__ import annotations

import math

import numpy as np

from .topics import JOINT_NAMES, ORIFICE_NAMES, STRUT_NAMES

FRAME_BODY = "body"
FRAME_EQUILIBRIUM = "body_equilibrium"
FRAME_ROAD = "road"


def stamp_ns(msg) -> int:
    """header.stamp (or a Clock's clock) as integer nanoseconds."""
    t = msg.header.stamp if hasattr(msg, "header") else msg.clock
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def time_msg(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _header(ns: int, frame: str = ""):
    from std_msgs.msg import Header

    return Header(stamp=time_msg(ns), frame_id=frame)


def clock_msg(ns: int):
    from rosgraph_msgs.msg import Clock

    return Clock(clock=time_msg(ns))


def _joint_state(ns: int, names, position=(), velocity=(), effort=()):
    from sensor_msgs.msg import JointState

    return JointState(
        header=_header(ns),
        name=list(names),
        position=[float(v) for v in position],
        velocity=[float(v) for v in velocity],
        effort=[float(v) for v in effort],
    )


def state_to_joint_state(ns: int, x: np.ndarray, spring_efforts: tuple[float, float, float, float]):
    """State x = (z_lw, dz_lw, z_rw, dz_rw, z_b, dz_b, theta, dtheta) -> JointState of 4 joints.

    ``spring_efforts``: generalized spring (and end-stop) forces on each joint
    (-Fs_l, -Fs_r on the wheels [N], Fs_l + Fs_r on the heave [N], a (Fs_l - Fs_r) on the roll [N m]).
    Every array of a JointState is filled: rosbags rejects rclpy's encoding of a trailing empty one.
    """
    return _joint_state(ns, JOINT_NAMES, position=x[0::2], velocity=x[1::2], effort=spring_efforts)


def joint_state_to_state(msg) -> np.ndarray:
    """Inverse of :func:`state_to_joint_state`; the joints may come in any order.

    Raises ValueError naming the problem when a joint is missing or the arrays are short.
    """
    names = list(msg.name)
    pos, vel = list(msg.position), list(msg.velocity)
    if len(pos) != len(names) or len(vel) != len(names):
        raise ValueError(f"joint_states: {len(names)} names but {len(pos)} positions and {len(vel)} velocities")
    x = np.empty(8)
    for i, joint in enumerate(JOINT_NAMES):
        try:
            j = names.index(joint)
        except ValueError:
            raise ValueError(f"joint_states: joint {joint!r} missing") from None
        x[2 * i], x[2 * i + 1] = pos[j], vel[j]
    return x


def odometry_msg(ns: int, x: np.ndarray):
    """Body pose and twist (heave z_b, roll theta about x) relative to its equilibrium frame."""
    from nav_msgs.msg import Odometry

    msg = Odometry(header=_header(ns, FRAME_EQUILIBRIUM), child_frame_id=FRAME_BODY)
    msg.pose.pose.position.z = float(x[4])
    half = 0.5 * float(x[6])
    msg.pose.pose.orientation.x = math.sin(half)
    msg.pose.pose.orientation.w = math.cos(half)
    msg.twist.twist.linear.z = float(x[5])
    msg.twist.twist.angular.x = float(x[7])
    return msg


def accel_msg(ns: int, ddz_b: float, ddtheta: float):
    from geometry_msgs.msg import AccelStamped

    msg = AccelStamped(header=_header(ns, FRAME_BODY))
    msg.accel.linear.z = float(ddz_b)
    msg.accel.angular.x = float(ddtheta)
    return msg


def pressure_msg(ns: int, pressure_pa: float, frame: str):
    from sensor_msgs.msg import FluidPressure

    return FluidPressure(header=_header(ns, frame), fluid_pressure=float(pressure_pa), variance=0.0)


def struts_msg(ns: int, s: tuple[float, float], ds: tuple[float, float], force: tuple[float, float]):
    return _joint_state(ns, STRUT_NAMES, position=s, velocity=ds, effort=force)


def orifice_msg(ns: int, areas_m2: tuple[float, float], strut_rates: tuple[float, float], u: tuple[float, float]):
    """An orifice command (or the applied one): position = areas [m^2], velocity = the strut
    rates ds/dt it was computed for [m/s], effort = u1/u2 = k sign(ds/dt) [N s^2/m^2]."""
    return _joint_state(ns, ORIFICE_NAMES, position=areas_m2, velocity=strut_rates, effort=u)


def orifice_from_msg(msg) -> tuple[tuple[float, float], tuple[float, float]]:
    """(areas, u) of an orifice command; ValueError for wrong names or lengths."""
    if list(msg.name) != list(ORIFICE_NAMES):
        raise ValueError(f"orifice command: names must be {list(ORIFICE_NAMES)} (got {list(msg.name)})")
    if len(msg.position) != 2:
        raise ValueError(f"orifice command: 2 areas expected (got {len(msg.position)})")
    u = tuple(msg.effort) if len(msg.effort) == 2 else (0.0, 0.0)
    return (float(msg.position[0]), float(msg.position[1])), (float(u[0]), float(u[1]))


def road_msg(stamps_ns, heights_m, distance_m, half_track_m: float):
    """A preview of the road: nav_msgs/Path in frame ``road`` holding, for each time of
    ``stamps_ns``, the two tire contact points [left, right] as PoseStamped stamped with that
    time: position.x = distance travelled past the road start [m], y = +-a [m], z = road
    height [m]. ``heights_m`` and ``distance_m`` are per time: (z_left, z_right) and x."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    poses = []
    for ns, (z_l, z_r), dist in zip(stamps_ns, heights_m, distance_m, strict=True):
        for height, y in ((z_l, half_track_m), (z_r, -half_track_m)):
            p = PoseStamped(header=_header(ns, FRAME_ROAD))
            p.pose.position.x, p.pose.position.y, p.pose.position.z = float(dist), float(y), float(height)
            p.pose.orientation.w = 1.0
            poses.append(p)
    return Path(header=_header(stamps_ns[0] if len(stamps_ns) else 0, FRAME_ROAD), poses=poses)


def road_pairs(heights) -> list[tuple[int, tuple[float, float]]]:
    """Road preview poses, as [(stamp [ns], z [m]), ...] in message order, paired into samples
    [(t [ns], (z_left, z_right)), ...]; ValueError when they are not [left, right] pairs of one stamp."""
    if len(heights) % 2:
        raise ValueError(f"road: poses must come in [left, right] pairs (got {len(heights)})")
    out = []
    for i in range(0, len(heights), 2):
        (ns, z_l), (ns_r, z_r) = heights[i], heights[i + 1]
        if ns_r != ns:
            raise ValueError(f"road: pair {i // 2} has two stamps ({ns} and {ns_r} ns)")
        out.append((ns, (float(z_l), float(z_r))))
    return out


def road_from_msg(msg) -> list[tuple[int, tuple[float, float]]]:
    """The samples of a road preview message: :func:`road_pairs` of its poses."""
    return road_pairs([(stamp_ns(p), p.pose.position.z) for p in msg.poses])


def diagnostic_msg(ns: int, name: str, level: int, message: str, values: dict):
    """DiagnosticArray with one status; ``level`` 0 OK, 1 WARN, 2 ERROR."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    status = DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id="susp_ros",
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=_header(ns), status=[status])
