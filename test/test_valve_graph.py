"""The valve's first-order lag in the plant node: a lock-step graph with ``-p valve.time_constant``
on the plant records the offline run of the same lagged plant, and its applied areas follow the
recorded commands as the lag's equation says."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import Graph, next_domain

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.params import load_params, with_overrides
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import orifice_from_msg, stamp_ns

pytestmark = pytest.mark.ros
TAU = 0.01  # [s]
DURATION = 0.8  # [s]: the first bump of different_time and its rebound


def test_lockstep_bag_with_a_valve_lag_equals_the_offline_engine(tmp_path):
    bag = tmp_path / "lagged"
    nodes = {spec.name: spec.parameters for spec in graph_spec("different_time", "fl_lqr", "lockstep", DURATION, bag)}
    nodes["plant"]["valve.time_constant"] = TAU  # the plant's valve only: the controller does not model it
    with Graph(nodes, next_domain(), monitor=False) as g:
        assert g.procs["plant"].wait(timeout=180) == 0, g.log("plant")
        assert g.procs["recorder"].wait(timeout=60) == 0, g.log("recorder")
    cols = bag_columns(bag)
    params = with_overrides(load_params(), {"valve.time_constant": TAU})
    result, _ = run(params, "different_time", "fl_lqr", duration_s=DURATION)
    assert len(cols["t"]) == len(result["t"]) == int(round(DURATION * params.sim.control_rate)) + 1
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], result[name], rtol=0, atol=1e-9, err_msg=name)

    # the areas on /suspension/orifice/applied are the valve's, not the command's: from the
    # commands on /suspension/orifice/command, A_k+1 = A_c,k + (A_k - A_c,k) exp(-T/tau)
    commands = {stamp_ns(m.msg): orifice_from_msg(m.msg)[0] for m in read_bag(bag)[tp.ORIFICE_COMMAND.name]}
    period_ns = int(round(1e9 / params.sim.control_rate))
    cmd = np.array([commands[k * period_ns] for k in range(len(cols["t"]))])
    decay = math.exp(-params.control_period_s / TAU)
    span = params.valve.orifice_area_max - params.valve.orifice_area_min
    for i, name in enumerate(("area_l", "area_r")):
        applied = cols[name]
        assert applied[0] == params.valve.nominal_orifice_area
        expect = cmd[:-1, i] + (applied[:-1] - cmd[:-1, i]) * decay
        np.testing.assert_allclose(applied[1:], expect, rtol=1e-12, atol=0, err_msg=name)
        assert np.max(np.abs(applied - cmd[:, i])) > 0.1 * span  # the lag shows
