"""The package's uses of rclpy's private API (susp_ros.ros.runtime.rclpy_private: take, unlisted): if an rclpy
upgrade changes it, this test says so first, by name, instead of a node failing mid-run."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import cli_env, next_domain

from susp_ros.ros.runtime.env import ros_env

# Both probe scripts: the three messages published on ``sub``, taken one by one (``taken``).
_TAKE_THREE = r"""taken = []
while len(taken) < 3 and time.monotonic() < deadline:
    msg = take(sub)
    if msg is None:
        time.sleep(0.005)
        continue
    assert isinstance(msg, String), type(msg)
    taken.append(msg.data)
"""

# In a process of its own (rclpy.init per process, the graph on a leased domain, loopback only):
# messages published on a topic are taken one by one, in order, then None when none is left.
_TAKE = r"""
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from susp_ros.ros.runtime.rclpy_private import take

rclpy.init()
node = rclpy.create_node("take_probe")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
got = []
sub = node.create_subscription(String, "/susp_ros/take_probe", got.append, qos)
pub = node.create_publisher(String, "/susp_ros/take_probe", qos)
deadline = time.monotonic() + 20.0
while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.01)
assert pub.get_subscription_count() == 1, "publisher never matched its own node's subscription"
for text in ("one", "two", "three"):
    pub.publish(String(data=text))
""" + _TAKE_THREE + r"""print(",".join(taken), take(sub) is None, got == [])
node.destroy_node()
rclpy.shutdown()
"""


def _probe(script: str, function: str) -> subprocess.CompletedProcess:
    """Run a probe script on a domain of its own; it must exit 0 (an AttributeError or TypeError
    there: rclpy changed the private API ``susp_ros.ros.runtime.rclpy_private.<function>`` uses)."""
    from importlib.metadata import version

    proc = subprocess.run(
        [sys.executable, "-c", script], env=cli_env(ros_env(next_domain())), capture_output=True, text=True, timeout=60
    )
    private = f"susp_ros.ros.runtime.rclpy_private.{function}"
    assert proc.returncode == 0, f"{private} fails with rclpy {version('rclpy')}:\n{proc.stderr}"
    return proc


@pytest.mark.ros
def test_take_reads_waiting_messages_through_the_subscription_handle():
    proc = _probe(_TAKE, "take")
    # in publish order, nothing left after them, and no callback ran (take bypasses the executor)
    assert proc.stdout.split() == ["one,two,three", "True", "True"], (proc.stdout, proc.stderr)


_UNLISTED = r"""
import time
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from susp_ros.ros.runtime.rclpy_private import take, unlisted

rclpy.init()
node = rclpy.create_node("unlisted_probe")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
got, ticks = [], []
sub = unlisted(node, node.create_subscription(String, "/susp_ros/unlisted_probe", got.append, qos))
pub = node.create_publisher(String, "/susp_ros/unlisted_probe", qos)
node.create_timer(0.005, lambda: ticks.append(1))
executor = EventsExecutor()
executor.add_node(node)
deadline = time.monotonic() + 20.0
while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
    executor.spin_once(timeout_sec=0.01)
for text in ("one", "two", "three"):
    pub.publish(String(data=text))
while len(ticks) < 20 and time.monotonic() < deadline:  # the executor runs, 0.1 s of it
    executor.spin_once(timeout_sec=0.05)
""" + _TAKE_THREE + r"""print(",".join(taken), got == [], sub not in list(node.subscriptions), len(ticks) >= 20)
sub.destroy()
executor.shutdown()
node.destroy_node()
rclpy.shutdown()
"""


@pytest.mark.ros
def test_an_unlisted_subscription_is_never_run_by_an_executor_and_is_taken_from():
    proc = _probe(_UNLISTED, "unlisted")
    # the executor ran (its timer did) but never the subscription's callback; take() had every message
    assert proc.stdout.split() == ["one,two,three", "True", "True", "True"], (proc.stdout, proc.stderr)


def test_the_events_executor_class_is_the_one_rclpys_factory_makes():
    """SpinExecutor extends the class rclpy's EventsExecutor() returns (its factory is a function)."""
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor

    from susp_ros.ros.runtime.node_main import SpinExecutor
    from susp_ros.ros.runtime.rclpy_private import EventsExecutorBase, events_executor

    rclpy.init(args=[])
    try:
        plain, ours = EventsExecutor(), events_executor(SpinExecutor)
        assert type(plain) is EventsExecutorBase and isinstance(ours, EventsExecutorBase)
        assert ours.polled == [] and ours.spin_once(timeout_sec=0) is None  # no clock: a short wait, nothing taken
        plain.shutdown()
        ours.shutdown()
    finally:
        rclpy.shutdown()
