"""The realtime plant's ``clock:=spin``: :class:`~susp_ros.ros.runtime.node_main.SpinClock` keeps the rcl
timer's schedule (missed periods skipped, the grid kept), and a composed realtime run on it answers
every state within its period."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import ROOT, cli_env, next_domain

from susp_ros.bag.reader import read_bag
from susp_ros.ros.runtime import node_main
from susp_ros.ros.runtime.node_main import SpinClock
from susp_ros.wire import topics as tp


@pytest.fixture
def clock():
    fired: list[float] = []
    c = SpinClock(0.001, lambda: fired.append(c.due))
    c.due = 10.0  # the first period's time, on a grid of 1 ms from 10 s
    yield c, fired
    c.cancel()


def test_spin_clock_fires_when_due_and_keeps_its_grid_after_missed_periods(clock):
    c, fired = clock
    assert c in node_main._CLOCKS
    c.fire_if_due(9.9995)
    assert fired == []  # not yet due
    c.fire_if_due(10.0)
    assert fired == [pytest.approx(10.001)]  # fired once, the next period is due 1 ms later
    c.fire_if_due(10.0043)  # 3 periods late: fired once, the missed ones skipped
    assert len(fired) == 2 and c.due == pytest.approx(10.005)  # the next point of the grid ahead
    c.fire_if_due(10.0049)
    assert len(fired) == 2


def test_a_cancelled_spin_clock_leaves_the_loop(clock):
    c, fired = clock
    c.cancel()
    assert c not in node_main._CLOCKS
    c.cancel()  # twice: nothing


def _final(bag) -> dict[str, str]:
    for m in reversed(read_bag(bag)[tp.DIAGNOSTICS.name]):
        for st in m.msg.status:
            if st.name == "susp_ros: plant" and st.message == "run complete":
                return {kv.key: kv.value for kv in st.values}
    raise AssertionError(f"{bag}: no run complete")


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.parametrize("composed", [True, False], ids=["composed", "separate"])
def test_realtime_run_on_the_spin_clock_is_complete(tmp_path, composed):
    """A 1 s realtime run with ``--clock spin``: it ends cleanly with every period in the bag, and the
    bag's label says which clock ran."""
    bag = tmp_path / "bag"
    args = [sys.executable, "-m", "susp_ros.run", "--scenario", "different_time", "--mode", "realtime",
            "--duration", "1.0", "--clock", "spin", "--bag", str(bag), "--domain-id", str(next_domain()),
            *(["--composed"] if composed else [])]
    out = subprocess.run(args, cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    meta = read_bag(bag)
    final = _final(bag)
    assert int(final["steps"]) == 1001 == meta.counts[tp.JOINT_STATES.name]
    assert meta.metadata["custom_data"]["clock"] == "spin"  # the label says which clock ran
    # (fallback periods and late commands are realtime bounds: the benchmark's, bench/sections/ros_realtime.py)
