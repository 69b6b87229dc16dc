"""Plain values -> messages: the builders of the graph's messages (tested with hand-built messages).

Every function takes numbers and arrays of the core's conventions (state in equilibrium
coordinates, SI units) and returns a message object of the ROS message packages. The
inverse, message -> values, needs no message package and is :mod:`susp_ros.wire.decode`.
"""

from __future__ import annotations

import math

import numpy as np

from susp_ros.wire import markers as mk
from susp_ros.wire.topics import (
    FRAME_BODY,
    FRAME_EQUILIBRIUM,
    FRAME_PASSIVE_FALLBACK,
    FRAME_ROAD,
    JOINT_NAMES,
    ORIFICE_NAMES,
    STRUT_NAMES,
)


def time_msg(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _header(ns: int, frame: str = ""):
    from std_msgs.msg import Header

    return Header(stamp=time_msg(ns), frame_id=frame)


def clock_msg(ns: int):
    from rosgraph_msgs.msg import Clock

    return Clock(clock=time_msg(ns))


def _joint_state(ns: int, names, position=(), velocity=(), effort=(), frame: str = ""):
    from sensor_msgs.msg import JointState

    return JointState(
        header=_header(ns, frame),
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


def orifice_msg(ns: int, areas_m2: tuple[float, float], strut_rates: tuple[float, float], u: tuple[float, float],
                fallback: bool = False):
    """An orifice command (or the applied one): position = areas [m^2], velocity = the strut
    rates ds/dt it was computed for [m/s], effort = u1/u2 = k sign(ds/dt) [N s^2/m^2]; the frame
    id :data:`~susp_ros.wire.topics.FRAME_PASSIVE_FALLBACK` for the plant's passive fallback."""
    return _joint_state(ns, ORIFICE_NAMES, position=areas_m2, velocity=strut_rates, effort=u,
                        frame=FRAME_PASSIVE_FALLBACK if fallback else "")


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


def markers_msg(ns: int, shapes):
    """The picture of the vehicle (:func:`susp_ros.wire.markers.vehicle_shapes`) as a
    visualization_msgs/MarkerArray in frame ``road``, every marker stamped ``ns`` (sim time)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    kinds = {mk.CUBE: Marker.CUBE, mk.CYLINDER: Marker.CYLINDER, mk.LINE_STRIP: Marker.LINE_STRIP}
    header = _header(ns, FRAME_ROAD)
    markers = []
    for s in shapes:
        m = Marker(header=header, ns=mk.NAMESPACE, id=s.id, type=kinds[s.kind], action=Marker.ADD)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = s.position
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = s.orientation
        m.scale.x, m.scale.y, m.scale.z = s.scale
        m.color.r, m.color.g, m.color.b, m.color.a = (float(np.float32(c)) for c in s.colour)  # float32 fields
        m.points = [Point(x=p[0], y=p[1], z=p[2]) for p in s.points]
        markers.append(m)
    return MarkerArray(markers=markers)
