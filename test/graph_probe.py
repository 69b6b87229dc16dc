"""A separate ROS process the node tests use to look at a running graph as `ros2` CLI tools would.

    python graph_probe.py topics <expected_topic>...        -> JSON {topic: [types]} once all are seen
    python graph_probe.py set-param <node> <name> <json>    -> JSON {"successful": bool, "reason": str}
    python graph_probe.py get-param <node> <name>           -> JSON value
    python graph_probe.py nodes <n>                         -> JSON [node names] once n are seen
    python graph_probe.py describe-param <node> <name>      -> JSON {"type": int, "read_only": bool, ...}
    python graph_probe.py monitor                           -> one JSON line per /diagnostics and
                                                               /suspension/config status, as they arrive
                                                               (first line: {"ready": true} once subscribed)
    python graph_probe.py surface <node>...                 -> JSON of what `ros2 node list`, `ros2 param dump`,
                                                               `ros2 topic list -t`, `ros2 service list -t` and
                                                               `ros2 node info` show of those nodes, once all of
                                                               them are seen with their services and the graph
                                                               has stayed the same for a second
    python graph_probe.py bad-controller <seconds>          -> answers every state with one bad command
    python graph_probe.py deaf-controller <seconds>         -> passive, but drops the first state it gets
                                                               (cycling through the kinds) and then the
                                                               nominal passive one; exits after <seconds>
    python graph_probe.py silent-controller <seconds>       -> publishes nothing on the command topic it
                                                               offers; exits after <seconds> (name it
                                                               with --ros-args -r __node:=controller)
    python graph_probe.py recorder-gate                     -> JSON {"before": n, "after": n}: subscriptions of
                                                               /suspension/joint_states once a recorder's others
                                                               are seen (no command publisher yet), and once this
                                                               probe's command publisher has been matched

The environment (domain, loopback profile) comes from the test via susp_ros.ros.runtime.env.ros_env.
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


def _spin_while(node, busy, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while busy():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        rclpy.spin_once(node, timeout_sec=0.02)


def recorder_gate(node) -> dict:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    state, command = "/suspension/joint_states", "/suspension/orifice/command"
    others = (command, "/suspension/road", "/diagnostics")
    _spin_while(node, lambda: min(node.count_subscribers(t) for t in others) < 1, "the recorder's subscriptions")
    end = time.monotonic() + 0.5  # the recorder's endpoints are discovered together; give it more time anyway
    _spin_while(node, lambda: time.monotonic() < end, "")
    before = node.count_subscribers(state)
    pub = node.create_publisher(JointState, command, QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    _spin_while(node, lambda: pub.get_subscription_count() < 1, "the recorder matching the command publisher")
    _spin_while(node, lambda: node.count_subscribers(state) < 1, "the recorder's joint_states subscription")
    return {"before": before, "after": node.count_subscribers(state)}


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
                    _named(argv[2], result.values[0])).value, default=list))
        elif cmd == "describe-param":
            client = AsyncParameterClient(node, argv[1])
            if not client.wait_for_services(timeout_sec=TIMEOUT_S):
                raise TimeoutError(f"parameter services of {argv[1]} not found")
            d = _spin_until(node, client.describe_parameters([argv[2]])).descriptors[0]
            print(json.dumps({"name": d.name, "type": d.type, "read_only": d.read_only,
                              "description": d.description, "constraints": d.additional_constraints}))
        elif cmd == "surface":
            print(json.dumps(surface(node, argv[1:]), default=list))
        elif cmd == "monitor":
            monitor(node)
        elif cmd == "bad-controller":
            bad_controller(node, float(argv[1]))
        elif cmd == "deaf-controller":
            deaf_controller(node, float(argv[1]))
        elif cmd == "silent-controller":
            silent_controller(node, float(argv[1]))
        elif cmd == "recorder-gate":
            print(json.dumps(recorder_gate(node)))
        else:
            raise SystemExit(f"unknown probe command {cmd}")
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return 0


def silent_controller(node, seconds: float) -> None:
    """Offer the orifice command topic, publish nothing, for ``seconds``."""
    from sensor_msgs.msg import JointState

    from susp_ros.ros.runtime.topics import data_qos
    from susp_ros.wire import topics as tp

    node.create_publisher(JointState, tp.ORIFICE_COMMAND.name, data_qos())
    end = time.monotonic() + seconds
    while rclpy.ok() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)


def bad_controller(node, seconds: float) -> None:
    """Publish, per state, a bad orifice command (NaN, inf, negative, too large, future, stale,
    wrong length, wrong names in turn) followed by a valid nominal one."""
    import math

    from sensor_msgs.msg import JointState

    from susp_ros.model.params import load_params
    from susp_ros.ros.runtime import convert as cv
    from susp_ros.ros.runtime.topics import data_qos
    from susp_ros.wire import topics as tp
    from susp_ros.wire.decode import stamp_ns

    nominal = load_params().valve.nominal_orifice_area
    qos = data_qos()
    pub = node.create_publisher(JointState, tp.ORIFICE_COMMAND.name, qos)
    count = [0]

    def on_state(msg):
        ns = stamp_ns(msg)
        kind = count[0] % 8
        count[0] += 1
        bad = {
            0: cv.orifice_msg(ns, (math.nan, nominal), (0.0, 0.0), (0.0, 0.0)),
            1: cv.orifice_msg(ns, (nominal, math.inf), (0.0, 0.0), (0.0, 0.0)),
            2: cv.orifice_msg(ns, (-1e-5, nominal), (0.0, 0.0), (0.0, 0.0)),
            3: cv.orifice_msg(ns, (nominal, 1.0), (0.0, 0.0), (0.0, 0.0)),
            4: cv.orifice_msg(ns + 10_000_000, (nominal, nominal), (0.0, 0.0), (0.0, 0.0)),
            5: cv.orifice_msg(ns - 100_000_000, (nominal, nominal), (0.0, 0.0), (0.0, 0.0)),
        }.get(kind)
        if kind == 6:
            bad = cv.orifice_msg(ns, (nominal, nominal), (0.0, 0.0), (0.0, 0.0))
            bad.position = [nominal] * 3
        if kind == 7:
            bad = cv.orifice_msg(ns, (nominal, nominal), (0.0, 0.0), (0.0, 0.0))
            bad.name = ["a", "b"]
        if kind not in (2, 3):  # clamped ones are accepted, so they answer the state themselves
            pub.publish(bad)
            pub.publish(cv.orifice_msg(ns, (nominal, nominal), (0.0, 0.0), (0.0, 0.0)))
        else:
            pub.publish(bad)

    # Like the real controller's ReadyGate: answer only once plant and recorder both take the
    # commands, or the recorder misses the first ones and never sees the plant's count.
    ready_by = time.monotonic() + 30.0
    while pub.get_subscription_count() < 2 and time.monotonic() < ready_by:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.create_subscription(JointState, tp.JOINT_STATES.name, on_state, qos)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)


def deaf_controller(node, seconds: float) -> None:
    """A passive controller (nominal area) that drops the first state it receives, as a
    subscriber does that matched a moment before x_0 went out; it answers every later state."""
    from sensor_msgs.msg import JointState

    from susp_ros.model.params import load_params
    from susp_ros.ros.runtime import convert as cv
    from susp_ros.ros.runtime.topics import data_qos
    from susp_ros.wire import topics as tp
    from susp_ros.wire.decode import stamp_ns

    nominal = load_params().valve.nominal_orifice_area
    qos = data_qos()
    pub = node.create_publisher(JointState, tp.ORIFICE_COMMAND.name, qos)
    dropped = []

    def on_state(msg):
        if not dropped:
            dropped.append(stamp_ns(msg))
            return
        pub.publish(cv.orifice_msg(stamp_ns(msg), (nominal, nominal), (0.0, 0.0), (0.0, 0.0)))

    ready_by = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1 and time.monotonic() < ready_by:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.create_subscription(JointState, tp.JOINT_STATES.name, on_state, qos)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)


def _graph_view(node, names: list[str]) -> dict:
    """Nodes, topics and services of the graph, and per node its publishers, subscriptions and services."""
    own = node.get_name()
    view = {
        "nodes": sorted(n for n in node.get_node_names() if n != own),
        "topics": {t: sorted(v) for t, v in node.get_topic_names_and_types()},
        "services": {s: sorted(v) for s, v in node.get_service_names_and_types() if f"/{own}/" not in s},
    }
    for name in names:
        view[name] = {
            "publishers": {t: sorted(v) for t, v in node.get_publisher_names_and_types_by_node(name, "/")},
            "subscriptions": {t: sorted(v) for t, v in node.get_subscriber_names_and_types_by_node(name, "/")},
            "services": {t: sorted(v) for t, v in node.get_service_names_and_types_by_node(name, "/")},
        }
    return view


def surface(node, names: list[str]) -> dict:
    """What a user sees of the nodes ``names``: the graph (:func:`_graph_view`, once it holds every
    node with its services and has not changed for a second) and every parameter with its value."""
    deadline = time.monotonic() + TIMEOUT_S
    last, stable_since = None, time.monotonic()
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
        try:
            view = _graph_view(node, names)
        except Exception:  # noqa: BLE001 - a node not discovered yet
            continue
        complete = set(names) <= set(view["nodes"]) and all(view[n]["services"] for n in names)
        if view != last:
            last, stable_since = view, time.monotonic()
        elif complete and time.monotonic() - stable_since >= 1.0:
            break
    else:
        raise TimeoutError(f"the graph of {names} did not settle: {last and last['nodes']}")
    params = {}
    for name in names:
        client = AsyncParameterClient(node, name)
        if not client.wait_for_services(timeout_sec=TIMEOUT_S):
            raise TimeoutError(f"parameter services of {name} not found")
        listed = _spin_until(node, client.list_parameters([], 0)).result.names
        values = _spin_until(node, client.get_parameters(list(listed))).values
        params[name] = {n: Parameter.from_parameter_msg(_named(n, v)).value
                        for n, v in zip(listed, values, strict=True)}
    return {**last, "parameters": params}


def monitor(node) -> None:
    """Print every status of /diagnostics and /suspension/config as a JSON line until killed."""
    from diagnostic_msgs.msg import DiagnosticArray

    from susp_ros.ros.runtime.topics import data_qos
    from susp_ros.wire import topics as tp

    def printer(topic):
        def callback(msg):
            for st in msg.status:
                row = {"topic": topic, "stamp_ns": msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                       "name": st.name, "message": st.message, **{kv.key: kv.value for kv in st.values}}
                print(json.dumps(row), flush=True)
        return callback

    node.create_subscription(DiagnosticArray, tp.DIAGNOSTICS.name, printer(tp.DIAGNOSTICS.name), data_qos(True))
    node.create_subscription(DiagnosticArray, tp.CONFIG.name, printer(tp.CONFIG.name), data_qos(True, True))
    print(json.dumps({"ready": True}), flush=True)
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)


def _named(name, value_msg):
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value_msg)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
