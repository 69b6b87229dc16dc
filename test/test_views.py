"""The plant's per-period messages (ros/runtime/views.py), without processes: which go out when, and what they hold."""

from __future__ import annotations

import numpy as np
import pytest

from susp_ros.engine.period import COLUMN, N_COLUMNS, period_outputs
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant, strut_forces
from susp_ros.ros.runtime import cdr
from susp_ros.ros.runtime.views import PlantViews
from susp_ros.wire import topics as tp

STATE_VIEWS = (tp.CLOCK, tp.BODY_ODOM, tp.ACCUMULATOR_LEFT, tp.ACCUMULATOR_RIGHT)
APPLIED_VIEWS = (tp.BODY_ACCEL, tp.STRUTS, tp.ORIFICE_APPLIED)


def _views(every: int, n_steps: int = 100):
    p = load_params()
    plant = Plant(p)
    views = PlantViews(plant.c, 1_000_000, n_steps, p.vehicle.half_track, p.valve.nominal_orifice_area, every)
    return p, plant, views


def _state(plant):
    x = plant.initial_state()
    x[4], x[5], x[6], x[7] = 0.01, -0.2, 0.003, 0.05  # heave, its rate, roll, its rate
    return x


def test_every_period_everything_in_order():
    p, plant, views = _views(1)
    x = _state(plant)
    assert [t for t, _ in views.state_group(3, x)] == [tp.JOINT_STATES, *STATE_VIEWS]
    row = np.zeros(N_COLUMNS)
    assert [t for t, _ in views.applied_group(3, row)] == list(APPLIED_VIEWS)


def test_telemetry_rate_one_view_per_period_and_all_at_the_end():
    _, plant, views = _views(10, n_steps=35)
    x, row = _state(plant), np.zeros(N_COLUMNS)
    seen = []
    for k in range(10, 20):
        topics = [t for t, _ in views.state_group(k, x)] + [t for t, _ in views.applied_group(k, row)]
        assert topics[0] == tp.JOINT_STATES  # every period, first
        assert len(topics) <= 2  # joint_states and at most one view
        seen += topics[1:]
    assert sorted(t.name for t in seen) == sorted(t.name for t in (*STATE_VIEWS, *APPLIED_VIEWS))
    last = [t for t, _ in views.state_group(35, x)] + [t for t, _ in views.applied_group(35, row)]
    assert last == [tp.JOINT_STATES, *STATE_VIEWS, *APPLIED_VIEWS]
    with pytest.raises(ValueError, match="every"):
        PlantViews(plant.c, 1_000_000, 10, 1.0, 1e-5, 0)


def test_the_messages_hold_the_state_and_the_row():
    serialization = pytest.importorskip("rclpy.serialization")
    from geometry_msgs.msg import AccelStamped
    from sensor_msgs.msg import FluidPressure

    p, plant, views = _views(1)
    x = _state(plant)
    k, a = 7, p.valve.nominal_orifice_area
    state = dict(views.state_group(k, x))
    js = cdr.read_joint_state(state[tp.JOINT_STATES])
    assert js.stamp_ns == 7_000_000 and js.position == tuple(x[0::2]) and js.velocity == tuple(x[1::2])
    assert cdr.read_clock(state[tp.CLOCK]) == 7_000_000
    p_l, p_r = strut_forces(x, a, a, plant.c)[:2]
    got = serialization.deserialize_message(state[tp.ACCUMULATOR_RIGHT], FluidPressure)
    assert got.fluid_pressure == p_r and p_l != p_r  # roll: the two sides differ
    row = np.zeros(N_COLUMNS)
    period_outputs(x, 2e-5, 3e-5, 100.0, 200.0, False, 0.0, 0.0, k * 1e-3, plant.c, row)
    applied = dict(views.applied_group(k, row))
    acc = serialization.deserialize_message(applied[tp.BODY_ACCEL], AccelStamped)
    assert (acc.accel.linear.z, acc.accel.angular.x) == (row[COLUMN["ddz_b"]], row[COLUMN["ddtheta"]])
    orifice = cdr.read_joint_state(applied[tp.ORIFICE_APPLIED])
    assert orifice.position == (2e-5, 3e-5) and orifice.effort == (100.0, 200.0)
