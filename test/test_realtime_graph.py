"""Realtime graphs: the plant's clock starts once the controller answers, and its faults are reported.

Separate processes on a leased domain (test/helpers.py Graph), as ``python -m susp_ros.run``
starts them.
"""

from __future__ import annotations

import pytest
from helpers import PLANT, Graph, next_domain

from susp_ros.ros.spec import graph_spec

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_realtime_run_starts_with_the_controllers_commands_not_the_fallback():
    """fl_lqr in realtime, 0.2 s: the plant starts its clock once the controller has answered
    x_0 (and the road has sent the first period), so the run's first periods apply commands, not
    the passive fallback (a controller that is matched but still starting would cost the first
    100-200 periods): no fallback period at all in a run this short, and the first tick in time."""
    nodes = {spec.name: spec.parameters for spec in graph_spec("different_time", "fl_lqr", "realtime", 0.2)}
    with Graph(nodes, next_domain()) as g:
        assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")
        final = g.plant_report(lambda e: e["message"] == "run complete", timeout=30)
    assert int(final["steps"]) == 201
    assert final["fallback_periods"] == "0", (final, g.log("plant"))
    assert final["controller_lost"] == "False" and final["road_held_periods"] == "0", final
    assert not [e for e in g.events if e["name"] == PLANT and e["message"].startswith(("controller lost", "road lost"))]
