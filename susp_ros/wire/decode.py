"""Messages -> plain values: the decoders that need neither rclpy nor a message package.

Each function reads attributes only, so it takes an rclpy message as well as a message
decoded from a bag (mcap_ros2, rosbags) or a hand-built stand-in; it returns numbers and
arrays of the core's conventions (state in equilibrium coordinates, SI units). The builders
of messages are :mod:`susp_ros.ros.runtime.convert`.
"""

from __future__ import annotations

import numpy as np

from susp_ros.wire.topics import JOINT_NAMES, ORIFICE_NAMES


def stamp_ns(msg) -> int:
    """header.stamp (or a Clock's clock) as integer nanoseconds."""
    t = msg.header.stamp if hasattr(msg, "header") else msg.clock
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def joint_state_to_state(msg) -> np.ndarray:
    """The state x of a JointState (inverse of :func:`susp_ros.ros.runtime.convert.state_to_joint_state`); the
    joints may come in any order.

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


def orifice_from_msg(msg) -> tuple[tuple[float, float], tuple[float, float]]:
    """(areas, u) of an orifice command; ValueError for wrong names or lengths."""
    if list(msg.name) != list(ORIFICE_NAMES):
        raise ValueError(f"orifice command: names must be {list(ORIFICE_NAMES)} (got {list(msg.name)})")
    if len(msg.position) != 2:
        raise ValueError(f"orifice command: 2 areas expected (got {len(msg.position)})")
    u = tuple(msg.effort) if len(msg.effort) == 2 else (0.0, 0.0)
    return (float(msg.position[0]), float(msg.position[1])), (float(u[0]), float(u[1]))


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
