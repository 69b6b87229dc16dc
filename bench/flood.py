"""Publish JointState messages on /suspension/joint_states as fast as the subscribers take them.

    python bench/flood.py SECONDS [MIN_SUBSCRIBERS]   -> prints {"sent": n, "seconds": s} as JSON

Used by bench/run.py to measure how many messages per second the recorder sustains. The node
also offers /suspension/orifice/command (it never publishes there), as a controller does: the
recorder subscribes to /suspension/joint_states only once it has matched a command publisher.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy

from susp_ros.ros.runtime import convert as cv
from susp_ros.ros.runtime.topics import publisher
from susp_ros.wire import topics as tp


def main() -> int:
    seconds = float(sys.argv[1])
    min_subs = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    rclpy.init()
    node = rclpy.create_node("flood")
    pub = publisher(node, tp.JOINT_STATES)
    # a commander, as a controller is: the recorder joins joint_states once it has matched one
    commander = publisher(node, tp.ORIFICE_COMMAND)  # noqa: F841 - kept for the run, never published on
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < min_subs and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    x = [0.001 * i for i in range(8)]
    sent = 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        pub.publish(cv.state_to_joint_state(sent * 1_000_000, x, (0.0, 0.0, 0.0, 0.0)))
        sent += 1
    elapsed = time.monotonic() - t0
    from rclpy.duration import Duration

    pub.wait_for_all_acked(Duration(seconds=10.0))
    print(json.dumps({"sent": sent, "seconds": elapsed}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
