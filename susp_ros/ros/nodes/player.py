"""Player node: a recorded bag back onto its original topics (with its /clock), at a rate factor.

Messages are sent as stored (serialized CDR, not re-encoded), paced by their recorded
receive times divided by ``rate``; ``rate: 0`` sends as fast as the subscribers take them
(the player waits for acknowledgements often enough that no publisher's history, of
DEPTH samples, is ever overwritten before every subscriber has it).

Before the first message the player waits, logging what it waits for, until every topic
it will publish has matched all the subscriptions the graph knows of (at least
``min_subscribers`` each, and never before ``discovery_wait`` has passed, so that a
subscriber that was there first is discovered and gets every message); it gives up after
``startup_timeout``. The bag is checked (metadata.yaml and MCAP) before anything is published.
"""

from __future__ import annotations

import time
from pathlib import Path

from mcap.reader import make_reader
from rclpy.duration import Duration
from rclpy.node import Node

from susp_ros.bag.reader import read_bag
from susp_ros.errors import InputError
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime.node_main import CPU_AFFINITY, GraphWait, finish_run, run_node, stop_requested, wait_acked
from susp_ros.ros.runtime.parameters import NodeParam, declare_node_parameters
from susp_ros.ros.runtime.topics import publisher

NODE_PARAMS = (
    NodeParam("bag", "", "bag directory to play"),
    NodeParam("rate", 1.0, "playback rate factor (0 = as fast as the subscribers take the messages)",
              rule=Rule.between(0.0, 1000.0)),
    NodeParam("min_subscribers", 0, "subscriptions every played topic needs before playback starts",
              rule=Rule.integer(0, 64)),
    NodeParam("discovery_wait", 1.5, "wall time [s] given to discovery before playback starts, so that "
              "subscribers already running are found", rule=Rule.between(0.0, 60.0)),
    NodeParam("startup_timeout", 60.0, "wall time [s] to wait for the subscribers before giving up with an "
              "error; 0 = wait forever", rule=Rule.between(0.0, 86400.0)),
    CPU_AFFINITY,
)
ACK_EVERY = 1000  # messages between acknowledgement waits at rate 0 (well below interface.topics.DEPTH per topic)


class PlayerNode(Node):
    def __init__(self) -> None:
        super().__init__("player")
        values = declare_node_parameters(self, NODE_PARAMS)
        if not values["bag"]:
            raise InputError("bag: parameter required (e.g. -p bag:=bags/run1)")
        self.rate = values["rate"]
        self.min_subscribers = values["min_subscribers"]
        self.discovery_wait_s = values["discovery_wait"]
        self.bag = read_bag(Path(values["bag"]))  # BagError names the file and the problem
        # keep-last DEPTH, reliable; the configuration topic latched, like its original publishers
        self.pubs = {name: publisher(self, name, t) for name, t in self.bag.topics.items()}
        self.sent = 0
        self.created = time.monotonic()
        self.wait = GraphWait(self, self._missing, values["startup_timeout"])
        self.timer = self.create_timer(0.01, self._start)
        self.get_logger().info(
            f"playing {self.bag.path} ({self.bag.message_count} messages) at rate {self.rate:g}; "
            f"waiting for subscribers"
        )

    def _missing(self) -> list[str]:
        missing = []
        waited = time.monotonic() - self.created
        if waited < self.discovery_wait_s:
            missing.append(f"discovery ({waited:.1f} of {self.discovery_wait_s:g} s)")
        for name, pub in self.pubs.items():
            need = max(self.min_subscribers, self.count_subscribers(name))
            have = pub.get_subscription_count()
            if have < need:
                missing.append(f"{name}: {have} of {need} subscribers")
        return missing

    def _start(self) -> None:
        if not self.wait.check():
            return
        self.timer.cancel()
        t0_log = None
        t0_wall = time.monotonic()
        since_ack = 0
        for path in self.bag.files:
            with open(path, "rb") as fh:
                for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                    if stop_requested():
                        break
                    if t0_log is None:
                        t0_log = message.log_time
                    if self.rate > 0:
                        due = t0_wall + (message.log_time - t0_log) / 1e9 / self.rate
                        delay = due - time.monotonic()
                        if delay > 0:
                            time.sleep(delay)
                    pub = self.pubs.get(channel.topic)
                    if pub is None:
                        continue
                    pub.publish(bytes(message.data))
                    self.sent += 1
                    since_ack += 1
                    if since_ack >= ACK_EVERY:
                        since_ack = 0
                        for p in self.pubs.values():
                            p.wait_for_all_acked(Duration(seconds=10.0))
        self.get_logger().info(f"played {self.sent} messages")
        finish_run()

    def close(self) -> None:
        wait_acked(self.pubs.values(), 10.0)


def main(args: list[str] | None = None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
