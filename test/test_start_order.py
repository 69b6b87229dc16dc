"""Starts that cannot race: the four nodes of a run started at once, plant first or plant last,
lock-step and realtime, and every run completes (the plant offers x_0 again until it is answered).

Separate processes on a leased domain (test/helpers.py Graph), as ``ros2 run`` starts them. A few
starts run in the default suite; ``scripts/load.sh`` repeats them (``START_RACE_RUNS``, 24 by default).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from helpers import PROBE, ROOT, Graph, next_domain

from susp_ros.bag.reader import read_bag
from susp_ros.model.params import load_params
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]
DURATION_S = 0.3
STEPS = round(DURATION_S * load_params().sim.control_rate) + 1  # the rows of a run: t_0 .. t_n
# A plant that never hears its first answer gives up after this (exit 2): a failed start shows in a
# test's time, not after the default 60 s.
STARTUP_TIMEOUT_S = 30.0
ORDERS = {
    "plant_first": ("plant", "controller", "road", "recorder"),
    "plant_last": ("recorder", "road", "controller", "plant"),
}


def _start_and_check(tmp_path, mode: str, order: str) -> None:
    bag = tmp_path / f"{mode}_{order}"
    specs = {s.name: s.parameters for s in graph_spec("different_time", "fl_lqr", mode, DURATION_S, bag)}
    specs["plant"]["startup_timeout"] = STARTUP_TIMEOUT_S
    nodes = {name: specs[name] for name in ORDERS[order]}  # Graph starts them in this order, at once
    with Graph(nodes, next_domain()) as g:
        assert g.procs["plant"].wait(timeout=STARTUP_TIMEOUT_S + 90) == 0, g.log("plant")[-3000:]
        assert g.procs["recorder"].wait(timeout=60) == 0, g.log("recorder")[-3000:]
        final = g.plant_report(lambda e: e["message"] == "run complete", timeout=30)
    assert int(final["steps"]) == STEPS, final
    if mode == "lockstep":  # every period on the controller's answer, as the offline engine
        assert int(final["fallback_periods"]) == 0, (final, g.log("plant")[-3000:])
        assert int(final["received /suspension/orifice/command"]) >= STEPS, final
    else:  # the clock started on the controller's answer: not a passive run
        assert int(final["fallback_periods"]) < STEPS, (final, g.log("plant")[-3000:])
    meta = read_bag(bag)
    assert meta.metadata["custom_data"]["status"] == "complete", meta.metadata["custom_data"]
    stamps = [stamp_ns(m.msg) for m in meta[tp.JOINT_STATES.name]]
    assert stamps[0] == 0 and len(stamps) == len(set(stamps)), stamps[:5]  # x_0 recorded once


@pytest.mark.parametrize("order", sorted(ORDERS))
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_four_nodes_started_at_once_in_either_order_complete(tmp_path, mode, order):
    _start_and_check(tmp_path, mode, order)


@pytest.mark.load
def test_many_starts_at_once_all_complete(tmp_path):
    """START_RACE_RUNS starts (24 by default), cycling over mode x order; every one completes."""
    runs = int(os.environ.get("START_RACE_RUNS", "24"))
    combos = [(m, o) for m in ("lockstep", "realtime") for o in sorted(ORDERS)]
    for i in range(runs):
        mode, order = combos[i % len(combos)]
        _start_and_check(tmp_path / str(i), mode, order)
        print(f"start {i + 1}/{runs}: {mode} {order} complete", flush=True)


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_controller_that_misses_x0_gets_it_again(tmp_path, mode):
    """A controller that drops the first state it receives (as a subscriber that matched a moment
    before x_0 went out): the plant offers x_0 again, says so, and the run starts on its answer.
    Without the re-offer the plant would wait STARTUP_TIMEOUT_S and then run passive (lock-step)
    or give up (realtime)."""
    specs = {s.name: s.parameters for s in graph_spec("different_time", "passive", mode, DURATION_S)}
    specs["plant"]["startup_timeout"] = STARTUP_TIMEOUT_S
    specs["plant"]["controller_node"] = "/graph_probe"  # the probe stands in for the package's controller
    with Graph({"plant": specs["plant"], "road": specs["road"]}, next_domain()) as g:
        deaf = subprocess.Popen([sys.executable, str(PROBE), "deaf-controller", "120"], env=g.env, cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            assert g.procs["plant"].wait(timeout=STARTUP_TIMEOUT_S + 60) == 0, g.log("plant")[-3000:]
            final = g.plant_report(lambda e: e["message"] == "run complete", timeout=30)
        finally:
            deaf.kill()
            deaf.wait()
    assert "re-offering x_0 (t=0, offer 2): still waiting for the controller's command for t=0" in g.log("plant")
    assert int(final["steps"]) == STEPS, final
    if mode == "lockstep":
        assert int(final["fallback_periods"]) == 0, (final, g.log("plant")[-3000:])
