"""Player node: a recorded bag back onto its original topics (with its /clock), at a rate factor.

Messages are sent as stored (serialized CDR, not re-encoded), paced by their recorded
receive times divided by ``rate``; ``rate: 0`` sends as fast as the subscribers take them.
The bag is checked (metadata.yaml and MCAP) before anything is published.
"""

from __future__ import annotations

import time
from pathlib import Path

from mcap.reader import make_reader
from rclpy.node import Node

from ..bag.reader import read_bag
from . import topics as tp
from .node_main import RunFinished, run_node, stop_requested, wait_acked
from .parameters import declare_node_parameter


class PlayerNode(Node):
    def __init__(self) -> None:
        super().__init__("player")
        bag = declare_node_parameter(self, "bag", "", "bag directory to play")
        if not bag:
            raise ValueError("player: parameter bag is required (e.g. -p bag:=bags/run1)")
        self.rate = declare_node_parameter(
            self, "rate", 1.0, "playback rate factor (0 = as fast as possible)", float_range=(0.0, 1000.0)
        )
        self.min_subscribers = declare_node_parameter(
            self, "min_subscribers", 0, "subscriptions /clock needs before playback starts", int_range=(0, 64)
        )
        self.bag = read_bag(Path(bag))  # BagError names the file and the problem
        self.pubs = {name: tp.publisher(self, name, t) for name, t in self.bag.topics.items()}
        self.sent = 0
        self.timer = self.create_timer(0.01, self._start)
        self.get_logger().info(f"playing {self.bag.path} ({self.bag.message_count} messages) at rate {self.rate:g}")

    def _start(self) -> None:
        clock = self.pubs.get(tp.CLOCK.name)
        if clock is not None and clock.get_subscription_count() < self.min_subscribers:
            return
        self.timer.cancel()
        t0_log = None
        t0_wall = time.monotonic()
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
                    if pub is not None:
                        pub.publish(bytes(message.data))
                        self.sent += 1
        self.get_logger().info(f"played {self.sent} messages")
        raise RunFinished

    def close(self) -> None:
        wait_acked(self.pubs.values(), 10.0)


def main(args: list[str] | None = None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
