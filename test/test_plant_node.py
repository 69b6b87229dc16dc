"""The plant node runs each period by the period stepper's rules, as the offline engine does,
and its recorded runs say which periods ran on its passive fallback.

In-process and without a graph: a lock-step run's road samples and commands are handed to the
node's own callbacks, one period after the other, and what it publishes is taken from its views
(the exact numbers that go out). The fault is injected between the supervisor and the stepper,
so that what the door lets in does not matter here. The fallback flag is checked on a graph
whose controller is killed mid-run.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from helpers import Graph, next_domain

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.control import make_controller
from susp_ros.engine.simulate import simulate
from susp_ros.engine.stepper import DivergedError
from susp_ros.model.layout import N_STATE, ROW_COLUMNS
from susp_ros.model.params import default_config_path, load_params
from susp_ros.model.plant import Plant
from susp_ros.model.scenarios import make_road
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import stamp_ns

rclpy = pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from susp_ros.ros.nodes.plant import PlantNode  # noqa: E402
from susp_ros.ros.runtime import cdr  # noqa: E402  (needs rclpy)
from susp_ros.ros.runtime.env import ros_env  # noqa: E402

pytestmark = pytest.mark.ros
DURATION_S = 1.0
SPIKE_AT_S = 0.6
ERROR = b"\x02"
WARN, OK = b"\x01", b"\x00"


class _NanAt:
    """A road that gives NaN under the left tire at one time: the same fault offline."""

    def __init__(self, road, at_s):
        self.road, self.at_s, self.impact_starts_s = road, at_s, road.impact_starts_s

    def heights(self, t):
        zl, zr = self.road.heights(t)
        return np.where(np.abs(np.asarray(t) - self.at_s) < 1e-9, math.nan, zl), zr


def _make_plant_node(monkeypatch, *overrides: str):
    """A plant node of this process on a domain of its own (loopback), torn down after the test."""
    env = ros_env(next_domain())
    for key, value in env.items():
        if os.environ.get(key) != value:
            monkeypatch.setenv(key, value)
    for key in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        monkeypatch.delenv(key, raising=False)
    args = ["--ros-args", "--params-file", str(default_config_path()), "-p", f"duration:={DURATION_S}"]
    for item in overrides:
        args += ["-p", item]
    rclpy.init(args=args)
    try:
        node = PlantNode()
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


@pytest.fixture
def plant_node(monkeypatch):
    yield from _make_plant_node(monkeypatch)


@pytest.fixture
def realtime_plant_node(monkeypatch):
    yield from _make_plant_node(monkeypatch, "mode:=realtime")


def _lockstep(node, road, controller) -> dict:
    """Feed ``node`` a lock-step run (per period: the road samples of t_k and t_k+1, then the
    command ``controller`` gives for the state it published at t_k); what it sent."""
    sent = {"states": [], "rows": [], "applied": [], "diagnostics": []}
    state_group, applied_group = node.views.state_group, node.views.applied_group

    def record_state(k, x):
        sent["states"].append(np.array(x))
        return state_group(k, x)

    def record_row(k, row):
        sent["rows"].append(row.copy())
        views = applied_group(k, row)
        sent["applied"] += [data for topic, data in views if topic.name == tp.ORIFICE_APPLIED.name]
        return views

    node.views.state_group, node.views.applied_group = record_state, record_row
    node.diag_pub.publish = sent["diagnostics"].append
    p = node.params
    period_ns, n = node.period_ns, node.n_steps
    times = np.arange(n + 1) * node.plant.period_s
    zl, zr = road.heights(times)
    distance = times * p.road.speed
    node.started, node.run_started = True, time.monotonic()
    node._publish_state()
    while not node.done:
        k = node.k
        ks = [k, k + 1] if k < n else [k]
        node._on_road(cdr.road([i * period_ns for i in ks], [(zl[i], zr[i]) for i in ks], distance[ks],
                               p.vehicle.half_track))
        cmd = controller.command(sent["states"][-1])
        node._on_command(cdr.orifice(k * period_ns, cmd.areas_m2, (0.0, 0.0), cmd.u))
        assert node.k == k + 1 or node.done, f"period {k} did not run"
    return sent


def _status(msg) -> dict:
    (st,) = msg.status
    return {"level": st.level, "message": st.message, **{kv.key: kv.value for kv in st.values}}


def test_a_state_the_plant_must_hold_is_an_error_and_the_run_equals_offline(plant_node):
    """The road of t_600 reaches the stepper as NaN: period 599 is redone passive, period 600
    holds its state; the plant publishes no NaN, reports an ERROR at once and in "run
    complete", and ends its run with an error (exit status 2 from node_main.run_nodes). Every row
    it sent equals the offline run's with the same fault."""
    node = plant_node
    road_for = node.sup.road_for
    spike_k = int(round(SPIKE_AT_S * 1e9 / node.period_ns))

    def faulty_road_for(k):
        start, end = road_for(k)
        if k == spike_k - 1:
            end = (math.nan, end[1])
        if k == spike_k:
            start = (math.nan, start[1])
        return start, end

    node.sup.road_for = faulty_road_for
    params = load_params()
    plant = Plant(params)
    sent = _lockstep(node, make_road(params, "different_time"), make_controller("skyhook", params, plant))

    offline = simulate(plant, make_controller("skyhook", params, plant), _NanAt(make_road(params, "different_time"),
                       SPIKE_AT_S), DURATION_S)
    rows = np.array(sent["rows"])
    assert rows.shape == (len(offline["t"]), len(ROW_COLUMNS))
    for i, name in enumerate(ROW_COLUMNS):
        if name == "t":  # (the node counts time in ns)
            np.testing.assert_allclose(rows[:, i], offline[name], rtol=1e-15, atol=0)
        else:
            np.testing.assert_array_equal(rows[:, i], offline[name], err_msg=name)
    assert offline.held_periods == node.stepper.held_periods == 1
    states = np.array(sent["states"])
    assert states.shape == (len(offline["t"]), N_STATE) and np.all(np.isfinite(states))
    np.testing.assert_array_equal(states[spike_k + 1], states[spike_k])  # held
    frames = [deserialize_message(data, JointState).header.frame_id for data in sent["applied"]]
    assert len(frames) == len(rows)
    assert [k for k, f in enumerate(frames) if f == tp.FRAME_PASSIVE_FALLBACK] == [spike_k - 1, spike_k]
    assert {f for k, f in enumerate(frames) if k not in (spike_k - 1, spike_k)} == {""}

    statuses = [_status(m) for m in sent["diagnostics"]]
    held = [s for s in statuses if s["message"] == "non-finite state: held at the last finite state"]
    assert len(held) == 1 and held[0]["level"] == ERROR and held[0]["t"] == f"{SPIKE_AT_S:.3f}"
    (final,) = [s for s in statuses if s["message"] == "run complete"]
    assert final["level"] == ERROR and final["held_periods"] == "1" and final["nonfinite_states"] == "2"
    assert final["error"].startswith("plant: state z_lw is not finite from t = 0.6 s")
    running = [s for s in statuses if s["message"] == "running"]
    assert running and all(s["level"] == ERROR for s in running if float(s["t"]) > SPIKE_AT_S)
    error = node.outcome.error
    assert node.done and isinstance(error, DivergedError) and str(error).startswith("plant: state z_lw")


@pytest.mark.smoke
def test_a_clean_run_ends_without_an_error(plant_node):
    params = load_params()
    plant = Plant(params)
    sent = _lockstep(plant_node, make_road(params, "different_time"), make_controller("skyhook", params, plant))
    offline = simulate(plant, make_controller("skyhook", params, plant), make_road(params, "different_time"),
                       DURATION_S)
    np.testing.assert_array_equal(np.array(sent["rows"])[:, 1:], np.column_stack(
        [offline[name] for name in ROW_COLUMNS[1:]]))
    (final,) = [_status(m) for m in sent["diagnostics"] if _status(m)["message"] == "run complete"]
    assert final["level"] == b"\x00" and "error" not in final
    assert plant_node.outcome.done and plant_node.outcome.error is None


def test_the_bag_says_which_periods_ran_on_the_passive_fallback(tmp_path):
    """The controller is killed mid-run: the plant holds its last command for command_timeout,
    then runs passive to the end. The bag's fallback column is 0 up to there and 1 from there
    on, in as many periods as the plant counted, all at the nominal area."""
    bag = tmp_path / "fallback"
    duration_s, command_timeout_s = 3.0, 0.02
    nodes = {spec.name: spec.parameters for spec in graph_spec("iso8608:C:1", "fl_lqr", "lockstep", duration_s, bag)}
    nodes["plant"].update(lockstep_wait=2.0, command_timeout=command_timeout_s)
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(1.0)  # the plant's progress report: a second of closed loop
        g.kill_idle("controller")  # SIGKILL
        final = g.plant_report(lambda e: e["message"] == "run complete", timeout=120)
        assert g.procs["plant"].wait(timeout=60) == 0
        assert g.procs["recorder"].wait(timeout=60) == 0
    cols = bag_columns(bag)
    t, fallback = cols["t"], cols["fallback"]
    assert len(t) == int(round(duration_s * 1000)) + 1
    (first,) = np.flatnonzero(np.diff(np.concatenate([[0.0], fallback])))  # one switch, 0 -> 1
    assert np.all(fallback[first:] == 1.0) and 1.0 < t[first] < duration_s
    assert fallback.sum() == int(final["fallback_periods"]) > 0
    assert np.all(cols["area_l"][first:] == load_params().valve.nominal_orifice_area)
    # from the last command the plant can have applied (the newest one recorded, or the one before)
    last_command_s = max(stamp_ns(m.msg) for m in read_bag(bag)[tp.ORIFICE_COMMAND.name]) / 1e9
    assert last_command_s + command_timeout_s - 1e-9 < t[first] <= last_command_s + command_timeout_s + 0.001 + 1e-9


class _Log:
    """Stands in for the node's logger: the lines it would write, by severity."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def __getattr__(self, severity):
        return lambda text, **kw: self.lines.append((severity, text))


def _realtime(node, commands_at, road_at) -> tuple[list[dict], _Log]:
    """Tick a realtime plant node through its run by hand: before tick k the road sample of
    t_k+1 arrives when ``road_at(k)``, and the command answering x_k when ``commands_at(k)``
    (in time). What it reported on /diagnostics, and its log."""
    sent: list = []
    node.diag_pub.publish = sent.append
    log = _Log()
    node.get_logger = lambda: log
    p, n, period_ns = node.params, node.n_steps, node.period_ns
    road = make_road(p, "different_time")
    times = np.arange(n + 1) * node.plant.period_s
    zl, zr = road.heights(times)

    def send_road(ks):
        node._on_road(cdr.road([i * period_ns for i in ks], [(zl[i], zr[i]) for i in ks], times[ks] * p.road.speed,
                               p.vehicle.half_track))

    send_road([0])
    node.started = True
    node._start_run()
    nominal = p.valve.nominal_orifice_area
    while not node.done:
        k = node.k
        if k < n and road_at(k):
            send_road([k + 1])
        if commands_at(k):
            node._on_command(cdr.orifice(k * period_ns, (2.0 * nominal, 0.5 * nominal), (0.0, 0.0), (0.0, 0.0)))
        node._tick()
    return [_status(m) for m in sent], log


def test_realtime_lost_controller_is_a_warning_and_back_when_it_answers(realtime_plant_node):
    """Realtime, the controller silent from t = 0.3 s to 0.5 s: its last command is held for
    command_timeout (20 ms), then the plant runs passive and reports the controller lost (WARN,
    one log line) from t = 0.321 s, with the "running" status at WARN while it is lost, and
    "controller is back" with its next answer."""
    node = realtime_plant_node
    statuses, log = _realtime(node, lambda k: not 300 <= k < 500, lambda k: True)
    events = [(s["message"], s["level"], s["t"]) for s in statuses if s["message"] != "running"][:-1]
    assert events == [("controller lost: fail-safe", WARN, "0.320"), ("controller is back", OK, "0.500")]
    warnings = [text for severity, text in log.lines if severity == "warning"]
    assert len(warnings) == 1 and "controller lost" in warnings[0] and "t=0.320" in warnings[0]
    assert [text for _, text in log.lines if "controller is back" in text] == ["controller is back"]
    final = statuses[-1]
    assert final["message"] == "run complete" and final["level"] == WARN
    assert final["fallback_periods"] == str(500 - 320) and final["controller_lost"] == "False"


def test_realtime_lost_road_is_a_warning_and_back_with_its_next_sample(realtime_plant_node):
    """Realtime, no road sample from t = 0.6 s to 0.8 s: the plant holds the last height, and once
    it has held it for longer than the supervisor's road_timeout (50 ms) reports the road lost
    (WARN, one log line), then "road is back" with the next sample."""
    node = realtime_plant_node
    timeout_periods = round(node.sup.limits.road_timeout_s * 1e9 / node.period_ns)
    statuses, log = _realtime(node, lambda k: True, lambda k: not 600 <= k < 800)
    events = [(s["message"], s["level"], s["t"]) for s in statuses if s["message"] != "running"][:-1]
    lost_t = f"{(600 + timeout_periods) / 1000:.3f}"  # the first period held longer than the bound
    assert events == [("road lost: holding the last road height", WARN, lost_t), ("road is back", OK, "0.800")]
    warnings = [text for severity, text in log.lines if severity == "warning"]
    assert len(warnings) == 1 and "road lost" in warnings[0]
    running = {s["t"]: s["level"] for s in statuses if s["message"] == "running"}
    assert running == {"1.000": OK}  # (a second of sim time: after the road came back)
    final = statuses[-1]
    assert final["level"] == WARN and final["road_held_periods"] == "200" and final["road_lost"] == "False"


@pytest.fixture
def scaled_plant_node(monkeypatch):
    yield from _make_plant_node(monkeypatch, "marker_motion_scale:=20.0")


def test_the_markers_draw_the_motion_at_the_plants_marker_motion_scale(scaled_plant_node):
    """``marker_motion_scale`` N: the markers show N times each displacement of the row they draw
    (body heave and roll, wheels, road), the state itself unscaled; a parameter with its range, that
    may change while the plant runs (used from the next picture), default 1."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from visualization_msgs.msg import MarkerArray

    from susp_ros.model import layout as L
    from susp_ros.ros.nodes.plant import NODE_PARAMS
    from susp_ros.wire import markers as mk

    node = scaled_plant_node
    (spec,) = [p for p in NODE_PARAMS if p.name == "marker_motion_scale"]
    assert spec.default == 1.0
    d = node.describe_parameter("marker_motion_scale")
    assert d.type == ParameterType.PARAMETER_DOUBLE and not d.read_only and d.description
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (1.0, mk.MAX_MOTION_SCALE)
    assert not node.set_parameters([Parameter("marker_motion_scale", value=0.5)])[0].successful
    assert node.get_parameter("marker_motion_scale").value == 20.0
    pictures, publish = {}, node._publish

    def record(topic, data):
        if topic.name == tp.MARKERS.name:
            msg = deserialize_message(data, MarkerArray)
            pictures[stamp_ns(msg.markers[0])] = msg
        publish(topic, data)

    node._publish = record
    params = load_params()
    plant = Plant(params)
    switch_k = 800  # from here on true scale (the change is used from the next picture); the bump is at 0.5 s
    row_of = node.views.applied_group

    def applied(k, row):
        if k == switch_k:
            assert node.set_parameters([Parameter("marker_motion_scale", value=1.0)])[0].successful
        return row_of(k, row)

    node.views.applied_group = applied
    sent = _lockstep(node, make_road(params, "different_time"), make_controller("skyhook", params, plant))
    rows = {int(round(r[L.ROW_T] * 1e9)): r for r in sent["rows"]}
    assert len(pictures) == 51 and set(pictures) <= set(rows)
    a = params.vehicle.half_track
    moved = 0.0
    for ns, msg in pictures.items():
        n = 20.0 if ns < switch_k * node.period_ns else 1.0
        r, x = rows[ns], rows[ns][L.ROW_STATE:L.ROW_STATE + L.N_STATE]
        body, left, right, road = msg.markers[0], msg.markers[1], msg.markers[2], msg.markers[5]
        assert abs(body.pose.position.z - mk.BODY_HEIGHT - n * x[L.Z_B]) < 1e-12
        q = body.pose.orientation
        assert abs(2.0 * math.atan2(q.x, q.w) - n * x[L.THETA]) < 1e-12
        assert abs(left.pose.position.z - mk.WHEEL_HEIGHT - n * x[L.Z_LW]) < 1e-12
        assert abs(right.pose.position.z - mk.WHEEL_HEIGHT - n * x[L.Z_RW]) < 1e-12
        assert [p.z for p in road.points] == [n * r[L.ROW_Z_LR]] * 2 + [n * r[L.ROW_Z_RR]] * 2
        assert (left.pose.position.y, right.pose.position.y) == (a, -a)  # only displacements are scaled
        if n != 1.0:
            moved = max(moved, abs(x[L.Z_B]), abs(x[L.THETA]), abs(x[L.Z_LW]), abs(r[L.ROW_Z_LR]))
    assert moved > 1e-3  # the scaled pictures show the body moving: a missing factor would show
    assert {20.0 if ns < switch_k * node.period_ns else 1.0 for ns in pictures} == {20.0, 1.0}
