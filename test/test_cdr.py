"""Pre-serialized per-period messages: rclpy's serialization of the same message, byte for byte but padding."""

from __future__ import annotations

import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")

from susp_ros.ros.runtime import cdr  # noqa: E402
from susp_ros.ros.runtime import convert as cv  # noqa: E402
from susp_ros.wire import decode  # noqa: E402
from susp_ros.wire.markers import VehicleFrame, vehicle_shapes  # noqa: E402
from susp_ros.wire.topics import JOINT_NAMES  # noqa: E402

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
        (cdr.orifice(ns, *two, fallback=True), cv.orifice_msg(ns, *two, fallback=True)),
        (cdr.clock(ns), cv.clock_msg(ns)),
        (cdr.odometry(ns, x), cv.odometry_msg(ns, x)),
        (cdr.accel(ns, x[0], x[1]), cv.accel_msg(ns, x[0], x[1])),
        (cdr.pressure(ns, 9.25e6 + x[2], "left"), cv.pressure_msg(ns, 9.25e6 + x[2], "left_accumulator")),
        (cdr.pressure(ns, 9.1e6, "right"), cv.pressure_msg(ns, 9.1e6, "right_accumulator")),
    ]
    for n in (1, 2, 20):  # road previews of n periods (the last one ending at the largest stamp)
        first = min(ns, STAMPS[-1] - (n - 1) * 1_000_000)
        stamps = [first + i * 1_000_000 for i in range(n)]
        heights = [tuple(v) for v in rng.normal(size=(n, 2)) * 0.01]
        dist = list(rng.uniform(0.0, 100.0, size=n))
        cases.append((cdr.road(stamps, heights, dist, 1.0), cv.road_msg(stamps, heights, dist, 1.0)))
    frame = VehicleFrame(*(rng.normal(size=6) * 0.05), *rng.uniform(2.82e-6, 4.23e-5, size=2))
    shapes = vehicle_shapes(frame, 1.0, 2.82e-6, 4.23e-5)
    cases.append((cdr.markers(ns, shapes), cv.markers_msg(ns, shapes)))
    for fast, msg in cases:
        name = type(msg).__name__
        ref = serialize(msg)
        assert len(fast) == len(ref), name
        # rclpy (Fast CDR) leaves alignment padding uninitialized; ours is zero: every other byte is equal
        differ = [i for i, (a, b) in enumerate(zip(fast, ref, strict=True)) if a != b]
        # at most, the PoseStampeds of a Path having some, and the padding after a Marker's strings, bools and float32s
        padding = 16 + 8 * len(getattr(msg, "poses", ())) + 32 * len(getattr(msg, "markers", ()))
        assert all(fast[i] == 0 for i in differ) and len(differ) <= padding, (name, differ)
        assert deserialize_message(fast, type(msg)) == msg, name
        assert serialize(deserialize_message(fast, type(msg)))[:4] == fast[:4]  # same encapsulation


def test_rosbags_decodes_them_like_rclpy_messages():
    """The bag's other reader (rosbags) sees the same values."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    x = np.linspace(-1.0, 1.0, 8)
    js = store.deserialize_cdr(cdr.joint_states(7_000_000, x, (1.0, 2.0, 3.0, 4.0)), "sensor_msgs/msg/JointState")
    assert list(js.name) == list(JOINT_NAMES) and js.header.stamp.nanosec == 7_000_000
    np.testing.assert_array_equal(js.position, x[0::2])
    road = store.deserialize_cdr(cdr.road([0, 10**6], [(0.01, 0.02), (0.03, 0.04)], [3.0, 3.01], 1.0),
                                 "nav_msgs/msg/Path")
    assert [p.pose.position.z for p in road.poses] == [0.01, 0.02, 0.03, 0.04] and road.header.frame_id == "road"
    assert [p.header.stamp.nanosec for p in road.poses] == [0, 0, 10**6, 10**6]
    assert decode.road_from_msg(road) == [(0, (0.01, 0.02)), (10**6, (0.03, 0.04))]


def test_serialized_messages_decode_back_to_the_values():
    from sensor_msgs.msg import JointState

    x = np.arange(8.0) - 3.5
    msg = deserialize_message(cdr.joint_states(42_000_000, x, (1.0, 2.0, 3.0, 4.0)), JointState)
    assert decode.stamp_ns(msg) == 42_000_000
    np.testing.assert_array_equal(decode.joint_state_to_state(msg), x)


# -- readers: rclpy's serialization of messages built every other way, read back -------------


@pytest.mark.parametrize("ns", STAMPS)
def test_readers_agree_with_rclpy(ns):
    from sensor_msgs.msg import JointState

    rng = np.random.default_rng(ns % 997)
    assert cdr.read_clock(serialize(cv.clock_msg(ns))) == ns
    # any names and lengths, including empty arrays and non-ASCII names
    for names, n_eff in ((["a"], 0), (["left_orifice", "right_orifice"], 2), (["ä", "bb", "ccc", "dddd", "e"], 5)):
        msg = JointState(name=names, position=list(rng.normal(size=len(names))),
                         velocity=list(rng.normal(size=len(names))), effort=list(rng.normal(size=n_eff)))
        msg.header.stamp = cv.time_msg(ns)
        msg.header.frame_id = "some_frame"
        got = cdr.read_joint_state(serialize(msg))
        assert got.stamp_ns == ns and got.name == names
        assert got.position == tuple(msg.position) and got.velocity == tuple(msg.velocity)
        assert got.effort == tuple(msg.effort)
    stamps = [min(ns, STAMPS[-1] - 12_000_000) + i * 2_000_000 for i in range(7)]
    heights = [tuple(v) for v in rng.normal(size=(7, 2))]
    ref = cv.road_msg(stamps, heights, list(range(7)), 0.9)
    assert cdr.read_road(serialize(ref)) == decode.road_from_msg(ref) == list(zip(stamps, heights, strict=True))


def test_a_kept_joint_state_layout_reads_only_messages_that_have_it():
    """read_joint_state reads a message of a length and byte order it has seen with that message's
    layout: one of the same length with other names, or the same names and other array lengths,
    must still read as itself (rclpy's deserializer says what it holds)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    def js(names, n_pos, n_vel, stamp, n_eff=0):
        msg = JointState(name=names, position=[0.5 + i for i in range(n_pos)],
                         velocity=[-1.5 - i for i in range(n_vel)], effort=[2.5] * n_eff)
        msg.header.stamp = cv.time_msg(stamp)
        return serialize(msg)

    same_length = [js(["ab", "cd"], 2, 2, 7), js(["ab", "ce"], 2, 2, 8), js(["ab", "cd"], 3, 1, 9),
                   js(["ab", "cd"], 1, 3, 10), js(["ab", "cd"], 2, 1, 11, 1), js(["ab", "cd"], 2, 2, 12)]
    assert len({len(d) for d in same_length}) == 1
    for _ in range(2):  # the second time every one of them has a kept layout to be tried against
        for data in same_length:
            ref = deserialize_message(data, JointState)
            got = cdr.read_joint_state(data)
            assert got.stamp_ns == ref.header.stamp.nanosec and got.name == list(ref.name)
            assert got.position == tuple(ref.position) and got.velocity == tuple(ref.velocity)
            assert got.effort == tuple(ref.effort) and got == cdr._read_joint_state_fields(data)


def test_readers_refuse_what_is_not_their_message():
    good = cdr.joint_states(5, np.zeros(8), (0.0, 0.0, 0.0, 0.0))
    huge_length = good[:12] + b"\xff\xff\xff\x7f" + good[16:]
    for bad in (b"", b"\x00\x01\x00\x00", good[:30], b"\x07\x07" + good[2:], huge_length):
        with pytest.raises(ValueError):
            cdr.read_joint_state(bad)
    with pytest.raises(ValueError):
        cdr.read_clock(b"\x00\x01\x00\x00\x01")
    road = cv.road_msg([0, 1000], [(0.0, 0.0), (0.0, 0.0)], [0.0, 0.0], 1.0)
    with pytest.raises(ValueError):
        cdr.read_road(serialize(road)[:-9])
    road.poses[3].header.stamp.nanosec = 1001  # a pair of two times
    with pytest.raises(ValueError, match="two stamps"):
        cdr.read_road(serialize(road))
    with pytest.raises(ValueError, match="two stamps"):
        decode.road_from_msg(road)
    road.poses.pop()  # three poses
    with pytest.raises(ValueError, match="pairs"):
        cdr.read_road(serialize(road))
    with pytest.raises(ValueError, match="pairs"):
        decode.road_from_msg(road)
