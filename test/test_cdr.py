"""Pre-serialized per-period messages: rclpy's serialization of the same message, byte for byte but padding."""

from __future__ import annotations

import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")

from susp_ros.ros import cdr  # noqa: E402
from susp_ros.ros import convert as cv  # noqa: E402

serialize = rclpy_serialization.serialize_message
deserialize_message = rclpy_serialization.deserialize_message
STAMPS = [0, 1_000_000, 1_234_567_891_011, 2**31 * 1_000_000_000 - 1]


@pytest.mark.parametrize("ns", STAMPS)
def test_every_per_period_message_matches_rclpy(ns):
    rng = np.random.default_rng(ns % 1000)
    x = rng.normal(size=8)
    eff = tuple(rng.normal(size=4) * 1e5)
    two = [tuple(rng.normal(size=2)) for _ in range(3)]
    cases = [
        (cdr.joint_states(ns, x, eff), cv.state_to_joint_state(ns, x, eff)),
        (cdr.struts(ns, *two), cv.struts_msg(ns, *two)),
        (cdr.orifice(ns, *two), cv.orifice_msg(ns, *two)),
        (cdr.clock(ns), cv.clock_msg(ns)),
        (cdr.odometry(ns, x), cv.odometry_msg(ns, x)),
        (cdr.accel(ns, x[0], x[1]), cv.accel_msg(ns, x[0], x[1])),
        (cdr.pressure(ns, 9.25e6 + x[2], "left"), cv.pressure_msg(ns, 9.25e6 + x[2], "left_accumulator")),
        (cdr.pressure(ns, 9.1e6, "right"), cv.pressure_msg(ns, 9.1e6, "right_accumulator")),
        (cdr.road(ns, two[0], two[1], 1.0), cv.road_msg(ns, two[0], two[1], 1.0)),
    ]
    for fast, msg in cases:
        name = type(msg).__name__
        ref = serialize(msg)
        assert len(fast) == len(ref), name
        # rclpy (Fast CDR) leaves alignment padding uninitialized; ours is zero: every other byte is equal
        differ = [i for i, (a, b) in enumerate(zip(fast, ref, strict=True)) if a != b]
        assert all(fast[i] == 0 for i in differ) and len(differ) <= 16, (name, differ)
        assert deserialize_message(fast, type(msg)) == msg, name
        assert serialize(deserialize_message(fast, type(msg)))[:4] == fast[:4]  # same encapsulation


def test_rosbags_decodes_them_like_rclpy_messages():
    """The bag's other reader (rosbags) sees the same values."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    x = np.linspace(-1.0, 1.0, 8)
    js = store.deserialize_cdr(cdr.joint_states(7_000_000, x, (1.0, 2.0, 3.0, 4.0)), "sensor_msgs/msg/JointState")
    assert list(js.name) == list(cv.JOINT_NAMES) and js.header.stamp.nanosec == 7_000_000
    np.testing.assert_array_equal(js.position, x[0::2])
    road = store.deserialize_cdr(cdr.road(0, (0.01, 0.02), (3.0, 3.0), 1.0), "geometry_msgs/msg/PoseArray")
    assert [p.position.z for p in road.poses] == [0.01, 0.02] and road.header.frame_id == "road"


def test_serialized_messages_decode_back_to_the_values():
    from sensor_msgs.msg import JointState

    x = np.arange(8.0) - 3.5
    msg = deserialize_message(cdr.joint_states(42_000_000, x, (1.0, 2.0, 3.0, 4.0)), JointState)
    assert cv.stamp_ns(msg) == 42_000_000
    np.testing.assert_array_equal(cv.joint_state_to_state(msg), x)
