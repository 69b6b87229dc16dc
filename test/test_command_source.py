"""Who may command the plant (susp_ros.ros.runtime.command_source): the run's controller, by node
name or the first to answer x_0, told apart from foreign publishers by gid; and the gid reader
(susp_ros.ros.runtime.gid_take) against a live publisher's gid in the graph."""

from __future__ import annotations

import struct
import subprocess
import sys

import pytest
from helpers import cli_env, next_domain

from susp_ros.ros.runtime.command_source import (
    ACCEPTED,
    FOREIGN,
    UNBOUND,
    UNKNOWN,
    CommandSource,
    check_node_name,
    header_stamp_ns,
    node_fqn,
    state_subscribers_missing,
)
from susp_ros.ros.runtime.env import ros_env

CTRL, STRAY, CTRL2 = b"c" * 16, b"s" * 16, b"d" * 16


def test_named_controller_is_accepted_and_any_other_publisher_is_foreign_and_counted():
    src = CommandSource("/controller")
    src.update([("/controller", CTRL), ("/stray_garbage", STRAY + b"\0" * 8)])  # (longer gids: the first 16 bytes)
    assert src.controller_present()
    assert [src.verdict(CTRL) for _ in range(3)] == [ACCEPTED] * 3
    assert [src.verdict(STRAY) for _ in range(2)] == [FOREIGN] * 2
    assert src.foreign == {"/stray_garbage": 2} and src.foreign_count() == 2
    assert src.foreign_text() == "/stray_garbage" and src.new_foreign(0) == ["/stray_garbage"]
    assert src.new_foreign(1) == []


def test_a_listed_publisher_is_named_foreign_before_it_speaks_once_the_controller_is_known():
    src = CommandSource("")
    src.update([("/stray_garbage", STRAY), ("/mine", CTRL)])
    src.announce_listed()
    assert src.announced == []  # no controller yet: any of them may be it
    assert src.verdict(CTRL, 0) == ACCEPTED
    src.announce_listed()
    assert src.announced == ["/stray_garbage"] and src.foreign == {"/stray_garbage": 0}
    assert src.verdict(STRAY, 9) == FOREIGN and src.foreign == {"/stray_garbage": 1}


def test_a_gid_the_graph_does_not_list_yet_is_held_then_decided():
    src = CommandSource("/controller")
    src.update([("/_NODE_NAME_UNKNOWN_", CTRL)])  # discovered before its node's name
    assert src.verdict(CTRL) == UNKNOWN and not src.controller_present()
    src.update([("/controller", CTRL)])
    assert src.verdict(CTRL) == ACCEPTED


def test_a_restarted_controller_has_a_new_gid_and_is_accepted_by_its_name():
    src = CommandSource("/controller")
    src.update([("/controller", CTRL)])
    assert src.verdict(CTRL) == ACCEPTED
    src.update([("/controller", CTRL2)])  # the old one left, a new one under the same name
    assert src.verdict(CTRL2) == ACCEPTED
    assert src.foreign == {}


def test_a_stray_alone_is_no_controller_the_start_up_does_not_wait_on_it():
    src = CommandSource("/controller")
    src.update([("/stray_garbage", STRAY)])
    assert not src.controller_present()
    assert src.verdict(STRAY) == FOREIGN


def test_without_a_name_the_first_to_answer_x0_is_the_controller():
    src = CommandSource("")
    src.update([("/stray_garbage", STRAY), ("/mine", CTRL)])
    assert src.controller_present()  # any publisher may be the one
    assert src.verdict(STRAY, 5_000_000) == UNBOUND  # not an answer to x_0: not applied, not counted
    assert src.foreign == {}
    assert src.verdict(CTRL, 0) == ACCEPTED and src.controller == "/mine"
    assert src.verdict(STRAY, 0) == FOREIGN  # too late: the controller is bound
    assert src.verdict(CTRL, 7) == ACCEPTED


def test_the_state_waits_for_the_controller_and_the_recorders_by_node_not_for_a_stray():
    js, rec = "/suspension/joint_states", {"/recorder", "/foxglove"}
    ready = state_subscribers_missing(js, ["/controller", "/recorder"], rec, 2, "/controller", 1)
    assert ready == []
    # a stray subscriber makes the count, not the recorder: still waiting for a recording subscriber
    assert state_subscribers_missing(js, ["/controller", "/stray"], rec, 2, "/controller", 1) == [
        f"{js}: 0 of 1 recording subscribers"]
    # nor for the controller
    assert state_subscribers_missing(js, ["/stray", "/recorder"], rec, 2, "/controller", 1) == [
        f"{js}: /controller not subscribed"]
    # every listed subscription matched, the stray's too: x_0 reaches the recorder
    assert state_subscribers_missing(js, ["/controller", "/recorder", "/stray"], rec, 2, "/controller", 1) == [
        f"{js}: 2 of 3 subscribers matched"]
    assert state_subscribers_missing(js, ["/controller", "/recorder", "/stray"], rec, 3, "/controller", 1) == []
    assert state_subscribers_missing(js, ["/controller"], set(), 1, "/controller", 0) == []


def test_node_names_and_stamps():
    assert node_fqn("/", "controller") == "/controller" and node_fqn("/ns", "c") == "/ns/c"
    assert check_node_name("my_ctrl", "--controller-node") == "/my_ctrl"
    assert check_node_name("/ns/my_ctrl", "x") == "/ns/my_ctrl" and check_node_name("", "x") == ""
    for bad in ("/", "a b", "/1abc", "//x", "/x/"):
        with pytest.raises(ValueError, match="--controller-node: must be a ROS node name"):
            check_node_name(bad, "--controller-node")
    le = b"\x00\x01\x00\x00" + struct.pack("<iI", 3, 250) + b"rest"
    be = b"\x00\x00\x00\x00" + struct.pack(">iI", 3, 250)
    assert header_stamp_ns(le) == header_stamp_ns(be) == 3_000_000_250
    assert header_stamp_ns(b"\x00\x01") == -1


# In a process of its own on a leased domain (loopback profile): two publishers on one topic, the
# gid reader's gid of each message equals the graph's endpoint_gid of the publisher that sent it.
_GIDS = r"""
import sys, time
import rclpy
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from susp_ros.ros.runtime.gid_take import GidReader

rclpy.init()
node = rclpy.create_node("gid_probe")
other = rclpy.create_node("gid_other")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
got = []
sub = node.create_subscription(String, "/susp_ros/gid_probe", lambda m: None, qos, raw=True)
reader = GidReader(node, sub, lambda data, gid: got.append((data, gid)))
assert sub not in list(node.subscriptions)
pubs = {"gid_probe": node.create_publisher(String, "/susp_ros/gid_probe", qos),
        "gid_other": other.create_publisher(String, "/susp_ros/gid_probe", qos)}
ex = EventsExecutor()
ex.add_node(node)
deadline = time.monotonic() + 20.0
while sub.get_publisher_count() < 2 and time.monotonic() < deadline:
    ex.spin_once(timeout_sec=0.05)
for i in range(3):
    for name, pub in pubs.items():
        pub.publish(String(data=f"{name} {i}"))
while len(got) < 6 and time.monotonic() < deadline:
    ex.spin_once(timeout_sec=0.05)
graph = {}
while len(graph) < 2 and time.monotonic() < deadline:
    graph = {bytes(i.endpoint_gid)[:16]: i.node_name for i in node.get_publishers_info_by_topic("/susp_ros/gid_probe")}
    ex.spin_once(timeout_sec=0.05)
from rclpy.serialization import deserialize_message
seen = [(deserialize_message(d, String).data.split()[0], graph.get(g)) for d, g in got]
print(sorted(seen))
reader.destroy()
rclpy.shutdown()
"""


@pytest.mark.ros
def test_gid_reader_gives_each_message_the_gid_the_graph_lists_for_its_publisher():
    proc = subprocess.run([sys.executable, "-c", _GIDS], env=cli_env(ros_env(next_domain())), capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    expected = sorted([("gid_other", "gid_other")] * 3 + [("gid_probe", "gid_probe")] * 3)
    assert proc.stdout.strip() == str(expected), proc.stdout + proc.stderr
