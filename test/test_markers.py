"""The picture of the vehicle on /suspension/markers, read back from a lock-step bag with rosbags.

The expected poses are computed here from the bag's own state messages (joint_states, body
odom, applied orifice, road preview) and the drawing offsets the topic table states, never by
calling :func:`susp_ros.wire.markers.vehicle_shapes`: the body's heave and roll to 1e-9,
the wheels at their heights, the struts' colour from the applied area, the road line at the
road heights under the tires.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, cli_env, next_domain
from rosbags.highlevel import AnyReader

from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.params import load_params
from susp_ros.wire import markers as mk
from susp_ros.wire import topics as tp

pytestmark = pytest.mark.ros

DURATION_S = 1.0  # different_time: the left wheel meets the bump at 0.5 s, so the body heaves and rolls
DISPLAY_EVERY = 20  # 1 kHz control rate, display_rate 50 Hz (the default)
MARKER_TYPE = {"cube": 1, "cylinder": 3, "line_strip": 4}  # visualization_msgs/Marker constants


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("markers") / "bag"
    args = [sys.executable, "-m", "susp_ros.run", "--scenario", "different_time", "--controller", "skyhook",
            "--bag", str(bag), "--duration", str(DURATION_S), "--domain-id", str(next_domain())]
    proc = subprocess.run(args, cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return bag


@pytest.fixture(scope="module")
def recorded(bag):
    """Per topic: {stamp [ns]: decoded message} (rosbags), for the topics the checks use."""
    topics = (tp.MARKERS.name, tp.JOINT_STATES.name, tp.BODY_ODOM.name, tp.ORIFICE_APPLIED.name, tp.ROAD.name)
    out: dict[str, dict] = {t: {} for t in topics}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == tp.MARKERS.name:
                out[conn.topic][_ns(msg.markers[0].header.stamp)] = msg
            elif conn.topic == tp.ROAD.name:
                for pose in msg.poses:  # each preview pose is stamped with its own time
                    out[conn.topic].setdefault(_ns(pose.header.stamp), []).append(pose.pose.position)
            else:
                out[conn.topic][_ns(msg.header.stamp)] = msg
    return out


def test_markers_at_the_display_rate_in_frame_road(bag, recorded):
    markers = recorded[tp.MARKERS.name]
    periods = round(DURATION_S * 1000) + 1
    assert sorted(markers) == [k * 1_000_000 for k in range(0, periods, DISPLAY_EVERY)]
    assert read_bag(bag).counts[tp.MARKERS.name] == len(markers) == 51
    label = recorded_label(read_bag(bag))
    assert label["status"] == "complete", label
    for stamp, msg in markers.items():
        assert [m.id for m in msg.markers] == list(range(6))
        kinds = ["cube", "cylinder", "cylinder", "line_strip", "line_strip", "line_strip"]
        assert [m.type for m in msg.markers] == [MARKER_TYPE[k] for k in kinds]
        for m in msg.markers:
            assert m.header.frame_id == tp.FRAME_ROAD and _ns(m.header.stamp) == stamp and m.ns == "susp_ros"
            assert m.action == 0 and m.color.a == 1.0  # ADD, opaque


def test_body_and_wheel_markers_follow_the_recorded_state(recorded):
    markers, states, odom = (recorded[t] for t in (tp.MARKERS.name, tp.JOINT_STATES.name, tp.BODY_ODOM.name))
    a = load_params().vehicle.half_track
    rolled = 0.0
    for stamp, msg in markers.items():
        js = states[stamp]
        pos = dict(zip(js.name, js.position, strict=True))
        body, left, right = msg.markers[0], msg.markers[1], msg.markers[2]
        # heave: from joint_states and from odometry, each to 1e-9
        assert abs(body.pose.position.z - mk.BODY_HEIGHT - pos["body_heave"]) < 1e-9
        assert abs(body.pose.position.z - mk.BODY_HEIGHT - odom[stamp].pose.pose.position.z) < 1e-9
        assert body.pose.position.x == body.pose.position.y == 0.0
        # roll: the quaternion of a rotation about x by theta, and theta read back from it
        q = body.pose.orientation
        assert q.y == q.z == 0.0
        theta = 2.0 * math.atan2(q.x, q.w)
        assert abs(theta - pos["body_roll"]) < 1e-9
        o = odom[stamp].pose.pose.orientation
        assert max(abs(q.x - o.x), abs(q.w - o.w)) < 1e-9
        rolled = max(rolled, abs(theta))
        for wheel, y, joint in ((left, a, "left_wheel"), (right, -a, "right_wheel")):
            assert (wheel.pose.position.x, wheel.pose.position.y) == (0.0, y)
            assert abs(wheel.pose.position.z - mk.WHEEL_HEIGHT - pos[joint]) < 1e-9
    assert rolled > 1e-3  # the run rolls the body: a roll sign or axis error would show


def test_strut_colours_and_road_line_follow_the_recorded_areas_and_road(recorded):
    markers, applied, road = (recorded[t] for t in (tp.MARKERS.name, tp.ORIFICE_APPLIED.name, tp.ROAD.name))
    p = load_params()
    lo, hi, a = p.valve.orifice_area_min, p.valve.orifice_area_max, p.vehicle.half_track
    openings = []
    for stamp, msg in markers.items():
        left, right = msg.markers[1], msg.markers[2]
        for strut, wheel, area in zip(msg.markers[3:5], (left, right), applied[stamp].position, strict=True):
            f = min(1.0, max(0.0, (area - lo) / (hi - lo)))
            openings.append(f)
            assert abs(strut.color.b - f) < 1e-6 and abs(strut.color.r - (1.0 - f)) < 1e-6  # float32 colours
            bottom = strut.points[-1]
            assert (bottom.y, bottom.z) == (wheel.pose.position.y, wheel.pose.position.z)  # ends at the wheel
        under = road[stamp]  # the preview's [left, right] contact points for t_k
        line = msg.markers[5].points
        assert [pt.z for pt in line] == [under[0].z, under[0].z, under[1].z, under[1].z]
        assert line[0].y > a > line[1].y and line[2].y > -a > line[3].y
    assert min(openings) < 0.1 and max(openings) > 0.9  # the skyhook's areas sweep the colour scale


def test_the_bag_with_markers_still_equals_the_offline_engine(bag):
    cols = bag_columns(bag)
    offline, _ = run(load_params(), "different_time", "skyhook", duration_s=DURATION_S)
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], offline[name], rtol=0, atol=1e-9, err_msg=name)


def test_a_motion_scale_out_of_its_range_is_refused():
    frame = mk.VehicleFrame(z_b=0.01, theta=0.001, z_lw=0.0, z_rw=0.0, z_lr=0.0, z_rr=0.0, area_l=1e-5, area_r=1e-5)
    for bad in (0.5, 0.0, -2.0, math.nan, math.inf, 2 * mk.MAX_MOTION_SCALE):
        with pytest.raises(ValueError, match=r"^motion_scale must be a number in \[1, 10000\]"):
            mk.vehicle_shapes(frame, 1.0, 2.82e-6, 4.23e-5, motion_scale=bad)
    assert mk.vehicle_shapes(frame, 1.0, 2.82e-6, 4.23e-5) == mk.vehicle_shapes(frame, 1.0, 2.82e-6, 4.23e-5, 1.0)
