"""Realtime graphs: the plant's clock starts once the controller answers, and its faults are reported.

Separate processes on a leased domain (test/helpers.py Graph), as ``python -m susp_ros.run``
starts them.
"""

from __future__ import annotations

import pytest
from helpers import Graph, next_domain

from susp_ros.ros.spec import graph_spec

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_realtime_run_starts_with_the_controllers_commands_not_the_fallback():
    """fl_lqr in realtime, 0.2 s: the plant starts its clock once the controller has answered
    x_0 (and the road has sent the first period), so the run is complete with the controller's
    commands taken in. How many periods a loaded machine then runs on the fallback, late or on a
    held road is a realtime bound: the benchmark's (``bench/sections/ros_realtime.py``)."""
    nodes = {spec.name: spec.parameters for spec in graph_spec("different_time", "fl_lqr", "realtime", 0.2)}
    with Graph(nodes, next_domain()) as g:
        assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")
        final = g.plant_report(lambda e: e["message"] == "run complete", timeout=30)
    assert int(final["steps"]) == 201
    assert int(final["received /suspension/orifice/command"]) >= 1, final
    assert int(final["fallback_periods"]) < 201, (final, g.log("plant"))  # not a passive run
