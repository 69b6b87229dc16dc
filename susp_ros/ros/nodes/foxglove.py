"""Foxglove bridge node: the graph's topics served live over the Foxglove WebSocket protocol.

Built on the Foxglove SDK (``foxglove-sdk`` from PyPI), so Foxglove Studio connects to a
running graph without a system ROS install (foxglove_bridge is not in the wheels). The server
binds 127.0.0.1 only (``ws://127.0.0.1:<port>``; no parameter changes the address). Every topic
of :mod:`susp_ros.wire.topics` is one channel of the same name, message encoding ``cdr``,
schema ``ros2msg`` with the type's full definition text (what the bags store), so
``config/foxglove_layout.json`` resolves on the live view as on a bag. Messages are forwarded as
received (the serialized bytes, not re-encoded), stamped with their receive time.

It is not on the control path: its own process, best-effort keep-last subscriptions (a slow
bridge or client loses samples, never holds a publisher back; only the latched configuration
reports are taken reliably, as transient local needs), and the SDK's per-client backlog drops
the oldest message when a client is slow.
"""

from __future__ import annotations

import time

from susp_ros.bag.writer import message_definition
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime.node import SuspNode
from susp_ros.ros.runtime.node_main import run_node
from susp_ros.ros.runtime.parameters import NodeParam
from susp_ros.ros.runtime.topics import message_class
from susp_ros.wire.conventions import DEFAULT_FOXGLOVE_PORT
from susp_ros.wire.topics import ALL_TOPICS, Topic

HOST = "127.0.0.1"  # the network rule: loopback only
NODE_PARAMS = (
    NodeParam("port", DEFAULT_FOXGLOVE_PORT, "TCP port of the Foxglove WebSocket server, on 127.0.0.1 only",
              rule=Rule.integer(1, 65535)),
)
KEEP = 10  # samples a best-effort subscription keeps


def bridge_qos(topic: Topic):
    """Best-effort keep-last KEEP; a latched topic reliable, transient local, keep all (a few reports)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if topic.latched:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=KEEP, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


class FoxgloveNode(SuspNode):
    NODE_PARAMS = NODE_PARAMS

    def __init__(self) -> None:
        import foxglove

        super().__init__("foxglove")
        values = self.values
        self.server = foxglove.start_server(name="susp_ros", host=HOST, port=values["port"])
        self.port = self.server.port
        self.forwarded = 0
        self.channels = {}
        self.subs = []
        for topic in ALL_TOPICS:
            schema = foxglove.Schema(name=topic.type, encoding="ros2msg",
                                     data=message_definition(topic.type).encode())
            channel = foxglove.Channel(topic.name, schema=schema, message_encoding="cdr")
            self.channels[topic.name] = channel
            self.subs.append(self.create_subscription(
                message_class(topic.type), topic.name, lambda data, ch=channel: self._forward(ch, data),
                bridge_qos(topic), raw=True,
            ))
        self.log_at_start(
            f"Foxglove WebSocket server on ws://{HOST}:{self.port} ({len(self.channels)} channels); "
            "in Foxglove: Open connection -> Foxglove WebSocket"
        )

    def _forward(self, channel, data: bytes) -> None:
        channel.log(data, log_time=time.time_ns())
        self.forwarded += 1

    def close(self) -> None:
        self.server.stop()

    def summary(self) -> str:
        return f"foxglove: forwarded {self.forwarded} messages, server on {HOST}:{self.port} stopped"


def main(args: list[str] | None = None) -> int:
    return run_node(FoxgloveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
