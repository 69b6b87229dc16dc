"""A separate ROS process the node tests use to look at a running graph as `ros2` CLI tools would.

    python graph_probe.py topics <expected_topic>...        -> JSON {topic: [types]} once all are seen
    python graph_probe.py set-param <node> <name> <json>    -> JSON {"successful": bool, "reason": str}
    python graph_probe.py get-param <node> <name>           -> JSON value
    python graph_probe.py nodes <n>                         -> JSON [node names] once n are seen

The environment (domain, loopback profile) comes from the test via susp_ros.ros.env.ros_env.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

TIMEOUT_S = 30.0


def _spin_until(node, future, timeout=TIMEOUT_S):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise TimeoutError("no answer")
    return future.result()


def main(argv: list[str]) -> int:
    rclpy.init()
    node = rclpy.create_node("graph_probe")
    try:
        cmd = argv[0]
        if cmd == "topics":
            wanted = set(argv[1:])
            deadline = time.monotonic() + TIMEOUT_S
            seen = {}
            while time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
                seen = dict(node.get_topic_names_and_types())
                if wanted <= set(seen):
                    break
            print(json.dumps({t: list(v) for t, v in seen.items()}))
        elif cmd == "nodes":
            n = int(argv[1])
            deadline = time.monotonic() + TIMEOUT_S
            names = []
            while time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
                names = [nm for nm in node.get_node_names() if nm != "graph_probe"]
                if len(names) >= n:
                    break
            print(json.dumps(sorted(names)))
        elif cmd in ("set-param", "get-param"):
            client = AsyncParameterClient(node, argv[1])
            if not client.wait_for_services(timeout_sec=TIMEOUT_S):
                raise TimeoutError(f"parameter services of {argv[1]} not found")
            if cmd == "set-param":
                value = json.loads(argv[3])
                if isinstance(value, list):
                    value = [float(v) for v in value]
                result = _spin_until(node, client.set_parameters([Parameter(argv[2], value=value)]))
                r = result.results[0]
                print(json.dumps({"successful": r.successful, "reason": r.reason}))
            else:
                result = _spin_until(node, client.get_parameters([argv[2]]))
                print(json.dumps(Parameter.from_parameter_msg(
                    _named(argv[2], result.values[0])).value, default=list))  # fmt: skip
        else:
            raise SystemExit(f"unknown probe command {cmd}")
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return 0


def _named(name, value_msg):
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value_msg)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
