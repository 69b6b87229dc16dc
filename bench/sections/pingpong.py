"""The rclpy floor: a ping-pong of one ``std_msgs/Float64MultiArray`` each way between two nodes,
each spun by an ``EventsExecutor``, on the project's loopback DDS profile (the caller's environment).

    python bench/sections/pingpong.py pong                 # the echo node, in a process of its own
    python bench/sections/pingpong.py ping --seconds 5     # the pinging node: round trips/s as JSON
    python bench/sections/pingpong.py both --seconds 5     # both nodes in one process, one executor

A round trip is what a lock-step period needs at least: a message to the other node, its answer
back, each handed to a callback by the executor (the plant's state and the controller's command).
``ping`` waits until both directions are matched, sends the first ping, sends the next one from the
callback that receives each pong, and prints ``{"round_trips": n, "seconds": s, "per_s": n / s}``
after ``--seconds`` of wall time (counted from the first pong). ``pong`` runs until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

N_VALUES = 8  # a joint state's worth of numbers


def _nodes(executor, ping: bool, pong: bool):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    made = {}
    if pong:
        node = Node("pong")
        pub = node.create_publisher(Float64MultiArray, "pong", qos)
        node.create_subscription(Float64MultiArray, "ping", pub.publish, qos)
        executor.add_node(node)
        made["pong"] = node
    if ping:
        node = Node("ping")
        pub = node.create_publisher(Float64MultiArray, "ping", qos)
        state = {"n": 0, "first": None}
        msg = Float64MultiArray(data=[0.0] * N_VALUES)

        def on_pong(reply) -> None:
            if state["first"] is None:
                state["first"] = time.perf_counter()
            state["n"] += 1
            msg.data[0] = float(state["n"])
            pub.publish(msg)

        sub = node.create_subscription(Float64MultiArray, "pong", on_pong, qos)
        executor.add_node(node)
        made["ping"] = (node, pub, sub, state, msg)
    return made


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", choices=("ping", "pong", "both"))
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--match-timeout", type=float, default=30.0)
    args = ap.parse_args(argv)
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor

    rclpy.init(args=[])
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    executor = EventsExecutor()
    made = _nodes(executor, ping=args.role in ("ping", "both"), pong=args.role in ("pong", "both"))
    status = 0
    try:
        if args.role == "pong":
            while not stop["now"]:
                executor.spin_once(timeout_sec=0.1)
            return 0
        node, pub, sub, state, msg = made["ping"]
        deadline = time.monotonic() + args.match_timeout
        while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > deadline:
                print(json.dumps({"error": "the pong node never matched"}))
                return 2
        pub.publish(msg)
        while not stop["now"]:
            executor.spin_once(timeout_sec=0.1)
            first = state["first"]
            if first is not None and time.perf_counter() - first >= args.seconds:
                break
        seconds = time.perf_counter() - (state["first"] or time.perf_counter())
        n = state["n"] - 1  # round trips completed after the first pong started the count
        print(json.dumps({"round_trips": n, "seconds": seconds, "per_s": n / seconds if seconds > 0 else 0.0}))
    finally:
        for name in list(made):
            entry = made[name]
            the_node = entry[0] if isinstance(entry, tuple) else entry
            executor.remove_node(the_node)
            the_node.destroy_node()
        executor.shutdown()
        rclpy.shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
