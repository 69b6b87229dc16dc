"""A subscriber of the player's topics that drives its pause/resume services (test helper).

    python test/player_probe.py OUT.json TOPIC[,TOPIC...] STEPS

STEPS: comma-separated, run in order: ``count:N`` waits until N messages (all topics) arrived;
``idle:S`` spins S seconds; ``pause`` / ``resume`` call the player's services; ``mark`` records
the count so far. Writes {"messages": {topic: [hex, ...]}, "marks": [...], "responses": [...]}.
"""

from __future__ import annotations

import json
import signal
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from susp_ros.ros.runtime.topics import message_class
from susp_ros.wire.topics import BY_NAME


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    out, topics, steps = sys.argv[1], sys.argv[2].split(","), sys.argv[3].split(",")
    rclpy.init()
    node = rclpy.create_node("player_probe")
    got: dict[str, list[str]] = {t: [] for t in topics}
    subs = []
    for t in topics:
        latched = BY_NAME[t].latched
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        subs.append(node.create_subscription(message_class(BY_NAME[t].type), t,
                                             lambda m, t=t: got[t].append(m.hex()), qos, raw=True))
    clients = {name: node.create_client(Trigger, f"/player/{name}") for name in ("pause", "resume")}
    marks, responses = [], []

    def total() -> int:
        return sum(len(v) for v in got.values())

    for step in steps:
        kind, _, arg = step.partition(":")
        if kind == "count":
            end = time.monotonic() + 120
            while total() < int(arg) and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        elif kind == "idle":
            end = time.monotonic() + float(arg)
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        elif kind == "mark":
            marks.append(total())
        else:
            client = clients[kind]
            assert client.wait_for_service(timeout_sec=60)
            future = client.call_async(Trigger.Request())
            rclpy.spin_until_future_complete(node, future, timeout_sec=60)
            responses.append([future.result().success, future.result().message])
    with open(out, "w") as fh:
        json.dump({"messages": got, "marks": marks, "responses": responses}, fh)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
