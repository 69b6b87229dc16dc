"""Recorder node: every topic of the graph into a rosbag2-layout MCAP bag, serialized as received.

The bag directory is checked (creatable, empty, writable) at start, not after the run.
The bag is closed cleanly on SIGINT/SIGTERM, and by itself once the plant reports
``run complete`` and every message the plant counted has arrived.
"""

from __future__ import annotations

import time
from pathlib import Path

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from ..bag.writer import BagWriter, qos_profile, qos_profiles_yaml
from . import topics as tp
from .node_main import RunFinished, run_node
from .parameters import declare_node_parameter

RUN_COMPLETE = "run complete"


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        bag = declare_node_parameter(self, "bag", "", "bag directory to create (must not exist or be empty)")
        if not bag:
            raise ValueError("recorder: parameter bag is required (e.g. -p bag:=bags/run1)")
        self.chunk_size = declare_node_parameter(
            self, "chunk_size", 256 * 1024, "MCAP chunk size [bytes]: at most this much is lost on SIGKILL",
            int_range=(1024, 1 << 30),
        )  # fmt: skip
        compression = declare_node_parameter(
            self, "compression", "none", "MCAP chunk compression", choices=("none", "zstd")
        )
        self.stop_on_complete = declare_node_parameter(
            self, "stop_on_run_complete", True, "close the bag and exit when the plant reports its run complete"
        )
        self.grace_s = declare_node_parameter(
            self, "grace", 0.2, "wall time [s] to keep recording after the plant's counts are reached",
            float_range=(0.0, 60.0),
        )  # fmt: skip
        custom = declare_node_parameter(
            self, "custom_data", "", "key=value pairs separated by ';' for metadata.yaml custom_data"
        )
        self.writer = BagWriter(Path(bag), chunk_size=self.chunk_size, compression=compression)
        self.writer.custom_data = dict(kv.split("=", 1) for kv in custom.split(";") if "=" in kv)
        qos_yaml = qos_profiles_yaml([qos_profile(reliability="reliable", durability="volatile")])
        self.counts: dict[str, int] = {}
        self.expected: dict[str, int] | None = None
        self.complete_at: float | None = None
        for topic in tp.ALL_TOPICS:
            self.writer.add_topic(topic.name, topic.type, qos_yaml)
            self.counts[topic.name] = 0
            tp.subscription(self, topic, self._writer_for(topic.name), raw=True)
        self.diag_class = tp.message_class(tp.DIAGNOSTICS.type)
        self.create_timer(0.05, self._check_done)
        self.get_logger().info(f"recording {len(tp.ALL_TOPICS)} topics to {self.writer.mcap_path}")

    def _writer_for(self, name: str):
        write = self.writer.write
        counts = self.counts
        is_diag = name == tp.DIAGNOSTICS.name

        def callback(data: bytes) -> None:
            now = time.time_ns()
            write(name, data, now, now)
            counts[name] += 1
            if is_diag and self.stop_on_complete:
                self._on_diagnostics(data)

        return callback

    def _on_diagnostics(self, data: bytes) -> None:
        msg = deserialize_message(data, self.diag_class)
        for status in msg.status:
            if status.name == "susp_ros: plant" and status.message == RUN_COMPLETE:
                self.expected = {
                    kv.key.split(" ", 1)[1]: int(kv.value)
                    for kv in status.values
                    if kv.key.startswith(("published ", "received "))
                }

    def _check_done(self) -> None:
        if self.expected is None:
            return
        if any(self.counts.get(name, 0) < n for name, n in self.expected.items()):
            return
        if self.complete_at is None:
            self.complete_at = time.monotonic()
        if time.monotonic() - self.complete_at >= self.grace_s:
            self.get_logger().info(f"run complete: {self.writer.message_count} messages recorded")
            raise RunFinished

    def close(self) -> None:
        self.writer.close()


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
