"""bench/run.py --quick (what CI runs): exits 0 and reports plausible VALUES for every figure.

The bounds below come from the setup, not from earlier runs: a compiled 1 kHz loop must beat
real time and Python-level solvers; a lock-step ROS graph does the engine's work plus message
round trips, so it cannot beat the engine; fractions lie in [0, 1]; counts are integers that
cannot exceed the number of plant ticks; the recorder keeps every message (reliable keep-all);
a node is a Python interpreter with rclpy loaded (tens of MB, not 50 ms to start) that some
observer must see within the discovery timeout.
"""

from __future__ import annotations

import copy
import datetime as dt
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import ROOT, cli_env

from susp_ros.core.params import load_params, with_overrides
from susp_ros.errors import SuspRosError

# Headline figures --quick must produce (top-level keys of the JSON).
FIGURES = (
    "engine_rtf", "engine_vs_best_scipy", "engine_vs_python_control", "ros_lockstep_rtf",
    "realtime_in_time_fraction", "realtime_latency_p50_ms", "realtime_latency_p99_ms",
    "realtime_latency_max_ms", "realtime_missed_steps", "recorder_drops_1khz", "recorder_max_msgs_per_s",
    "realtime_max_rate_hz_998", "node_discovery_max_s", "node_rss_max_mb_road_recorder_player",
    "sweep_speedup_2_workers",
)  # fmt: skip
SECTIONS = ("engine", "scipy", "python_control", "scaling", "sweep", "ros_lockstep", "ros_realtime", "recorder",
            "rate_sweep", "node_startup")  # fmt: skip
META = ("machine", "date", "quick", "skipped", "unmeasured", "total_wall_s")
# What --quick leaves out on purpose (a cold numba compile alone takes ~10 s), and nothing else
# but the sweep rates the parameter rules refuse (checked below to be refused for real).
QUICK_SKIPPED = ["engine.first_call_cold_compile"]
SWEEP_RATES_HZ = [250.0, 500.0, 1000.0]
NODES = ("plant", "controller", "road", "recorder", "player")
QUICK_BUDGET_S = 180.0  # ~75 s measured on 2 loaded cores; guards against full-size runs (~9 min) in CI


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "latest.json"
    started = dt.datetime.now(dt.UTC)
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "run.py"), "--quick", "--out", str(out)],
        cwd=ROOT,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    wall = time.monotonic() - t0
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(out.read_text()), started, wall


def _number(data: dict, key: str) -> float:
    value = data[key]
    assert isinstance(value, int | float) and not isinstance(value, bool), (key, value)
    assert math.isfinite(value), (key, value)
    return float(value)


def _count(value, name: str) -> int:
    assert isinstance(value, int) and not isinstance(value, bool) and value >= 0, (name, value)
    return value


def check_report(data: dict, started: dt.datetime, wall: float) -> None:
    """Every assertion on the JSON of one --quick run (also run on doctored copies below)."""
    # exactly the expected keys: no placeholder, nothing skipped or failed that should not be
    expected = set(FIGURES) | set(SECTIONS) | set(META)
    assert set(data) == expected, sorted(set(data) ^ expected)
    assert data["quick"] is True
    refused = [r["rate_hz"] for r in data["rate_sweep"]["runs"] if "refused" in r]
    assert data["skipped"] == QUICK_SKIPPED + [f"rate_sweep.rate_{r:g}hz" for r in refused]
    assert "first_call_cold_compile" not in data["engine"]
    assert data["unmeasured"] == {}
    for sec in SECTIONS:
        assert "error" not in data[sec], (sec, data[sec]["error"])
        assert 0 < _number(data[sec], "section_wall_s") < wall, sec
    assert 0 < _number(data, "total_wall_s") <= wall
    assert wall < QUICK_BUDGET_S, wall

    # machine and date
    m = data["machine"]
    assert isinstance(m["cpu_model"], str) and m["cpu_model"].strip()
    assert m["cores"] == os.cpu_count()
    assert 0 < _number(m, "ram_gb") < 1e5
    assert m["python"] == platform.python_version() and m["platform"]
    import control
    import numba
    import scipy

    assert (m["numpy"], m["numba"], m["scipy"], m["control"]) == (
        np.__version__, numba.__version__, scipy.__version__, control.__version__)
    for when in ("start", "end"):  # cores' worth of CPU the host gave: between none and all of them
        assert 0 < _number(m, f"cpu_capacity_at_{when}") <= 1.3 * m["cores"]
    load = m["load_average_at_start"]
    assert len(load) == 3 and all(isinstance(x, float) and x >= 0 for x in load), load
    date = dt.datetime.fromisoformat(data["date"])
    assert date.utcoffset() == dt.timedelta(0)
    assert started - dt.timedelta(seconds=1) <= date <= dt.datetime.now(dt.UTC), (started, date)

    # engine: 10 s of a compiled 1 kHz loop; >= 16 derivative evaluations of >= 1 ns per period
    # bound the real-time factor from above (10 s / 160 us ~ 6e4)
    engine = data["engine"]
    rtf = _number(data, "engine_rtf")
    assert 1 < rtf < 1e5, rtf
    assert rtf == pytest.approx(engine["duration_s"] / engine["wall_s"])
    assert rtf == pytest.approx(engine["rtf"])
    assert engine["speedup_vs_python_loop"] > 1, engine["speedup_vs_python_loop"]
    assert 0 < engine["first_call_cached"]["first_call_s"] < 60, engine["first_call_cached"]
    assert 1 < _number(data, "engine_vs_best_scipy") < 1e6
    assert data["scipy"]["engine_max_zb_error_m"]["fl_lqr_held"] < data["scipy"]["accuracy_m"]
    assert 1 < _number(data, "engine_vs_python_control") < 1e6

    # sweep: the same rows serially and on 2 Dask workers; the speed-up cannot beat the worker count
    sw = data["sweep"]
    speedup = _number(data, "sweep_speedup_2_workers")
    assert sw["same_results"] is True and sw["runs"] >= 2 and sw["batch"] >= 1
    assert 0 < speedup <= 2.2 and speedup == pytest.approx(sw["serial_s"] / sw["sweep_s"])

    # ROS lock-step: the engine's work plus message round trips on the same machine
    lockstep = data["ros_lockstep"]
    ros_rtf = _number(data, "ros_lockstep_rtf")
    assert 0 < ros_rtf < rtf, (ros_rtf, rtf)
    assert ros_rtf == pytest.approx(lockstep["duration_s"] / lockstep["wall_s"])
    each = sorted(float(r["diagnostic"]["wall_s"]) for r in lockstep["runs"])
    assert len(each) == lockstep["repeats"] and lockstep["wall_s"] == each[len(each) // 2]  # the median run
    assert _count(lockstep["drops"], "lockstep drops") == 0

    # ROS realtime at the configured control rate
    realtime = data["ros_realtime"]
    rate_hz = load_params().sim.control_rate
    run_s = float(realtime["diagnostic"]["wall_s"])
    assert 0 < realtime["duration_s"] <= 10
    assert int(realtime["diagnostic"]["steps"]) == round(realtime["duration_s"] * rate_hz) + 1  # ran to the end
    assert 0.0 <= _number(data, "realtime_in_time_fraction") <= 1.0
    p50, p99, pmax = (_number(data, f"realtime_latency_{q}_ms") for q in ("p50", "p99", "max"))
    assert 0 <= p50 <= p99 <= pmax <= 1e3 * run_s, (p50, p99, pmax, run_s)
    # a missed tick is a wall-clock period the plant did not step in: at most the run's wall time
    assert _count(data["realtime_missed_steps"], "realtime_missed_steps") <= run_s * rate_hz + 1
    assert _count(data["recorder_drops_1khz"], "recorder_drops_1khz") == 0
    assert _count(realtime["drops"], "realtime drops") == 0

    # recorder flood: a Python publisher cannot reach 1e6 msg/s; every message sent is recorded
    rec = data["recorder"]
    rate = _number(data, "recorder_max_msgs_per_s")
    assert 0 < rate < 1e6, rate
    assert _count(rec["sent"], "sent") > 0
    assert _count(rec["recorded"], "recorded") == rec["sent"] - _count(rec["dropped"], "dropped")
    assert rate == pytest.approx(rec["recorded"] / rec["seconds"])
    assert rec["mb"] > 0

    # realtime rate sweep: per rate the realtime checks above, and the headline figure from them
    sweep = data["rate_sweep"]
    assert [r["rate_hz"] for r in sweep["runs"]] == SWEEP_RATES_HZ
    assert 0 < sweep["duration_s"] <= 10
    passing = []
    for r in sweep["runs"]:
        rate = r["rate_hz"]
        if "refused" in r:  # only a rate the parameter rules really refuse may be left out
            assert "sim.control_rate" in r["refused"], r
            with pytest.raises(SuspRosError):
                with_overrides(load_params(), {"sim.control_rate": rate})
            assert set(r) == {"rate_hz", "refused"}, r
            continue
        assert r["steps"] == round(sweep["duration_s"] * rate) + 1, r  # ran to the end
        assert 0.0 <= _number(r, "in_time_fraction") <= 1.0, r
        assert 0 <= _number(r, "latency_p50_ms") <= _number(r, "latency_p99_ms") <= _number(r, "latency_max_ms") \
            <= 1e3 * r["wall_s"], r  # fmt: skip
        assert _count(r["missed_ticks"], "missed_ticks") <= r["wall_s"] * rate + 1, r
        assert _count(r["drops"], "sweep drops") == 0, r
        if r["in_time_fraction"] >= 0.998:
            passing.append(rate)
    assert len(refused) < len(SWEEP_RATES_HZ)
    assert _number(data, "realtime_max_rate_hz_998") == max(passing, default=0.0)
    assert sweep["max_rate_hz_998"] == data["realtime_max_rate_hz_998"]

    # node start-up: each node alone, seen by an observer started before it; RSS once idle
    nodes = data["node_startup"]
    for key in ("node_discovery_s", "node_rss_mb", "node_hwm_mb", "samples"):
        assert set(nodes[key]) == set(NODES), (key, nodes[key])
    assert 0 < _number(nodes, "observer_ready_s") < 60
    for n in NODES:
        assert 0.05 < _number(nodes["node_discovery_s"], n) < 30, (n, nodes["node_discovery_s"])
        assert 10 < _number(nodes["node_rss_mb"], n) <= _number(nodes["node_hwm_mb"], n) < 4000, n
        assert len(nodes["samples"][n]) == nodes["repeats"] == 1, n
        for sample in nodes["samples"][n]:
            assert sample["children"] == 0 and sample["exit_code"] in (0, -2), (n, sample)
            assert sample["discovery_s"] <= nodes["node_discovery_s"][n], (n, sample)
            assert sample["rss_mb"] <= nodes["node_rss_mb"][n], (n, sample)
    assert _number(data, "node_discovery_max_s") == max(nodes["node_discovery_s"].values())
    assert _number(data, "node_rss_max_mb_road_recorder_player") == max(
        nodes["node_rss_mb"][n] for n in ("road", "recorder", "player"))


def test_quick_bench_reports_plausible_values(quick_run):
    check_report(*quick_run)


@pytest.mark.parametrize(
    "break_it",
    [
        lambda d: d.update(engine_rtf=None),
        lambda d: d.update(engine_rtf=0.5),
        lambda d: d.update(engine_vs_best_scipy=float("nan")),
        lambda d: d.pop("ros_lockstep_rtf"),
        lambda d: d.update(realtime_in_time_fraction=1.2),
        lambda d: d.update(realtime_missed_steps=-1),
        lambda d: d.update(realtime_missed_steps=2.5),
        lambda d: d.update(recorder_drops_1khz=1),
        lambda d: d["skipped"].append("ros_realtime"),
        lambda d: d.update(unmeasured={"engine_rtf": "section engine failed"}),
        lambda d: d["recorder"].update(error="RuntimeError: boom"),
        lambda d: d["machine"].update(cpu_model=""),
        lambda d: d.update(date="2020-01-01T00:00:00+00:00"),
        lambda d: d.update(realtime_max_rate_hz_998=300.0),
        lambda d: d.pop("realtime_max_rate_hz_998"),
        lambda d: d["rate_sweep"]["runs"][-1].update(in_time_fraction=1.5),
        lambda d: d["rate_sweep"]["runs"].pop(),
        lambda d: d["rate_sweep"]["runs"][-1].update(refused="sim.control_rate: no"),
        lambda d: d.update(node_discovery_max_s=-1.0),
        lambda d: d.update(node_rss_max_mb_road_recorder_player=1e6),
        lambda d: d["node_startup"]["node_rss_mb"].pop("player"),
        lambda d: d["node_startup"]["node_discovery_s"].update(road=0.0),
        lambda d: d.update(sweep_speedup_2_workers=3.5),
        lambda d: d["sweep"].update(same_results=False),
    ],
    ids=["none", "slow-engine", "nan", "missing", "fraction", "negative-count", "float-count", "drops",
         "extra-skip", "unmeasured", "section-error", "no-cpu", "old-date", "sweep-max-not-a-rate",
         "sweep-max-missing", "sweep-fraction", "sweep-rate-missing", "sweep-refused-for-nothing",
         "discovery-negative", "rss-max-wrong", "rss-node-missing", "discovery-zero", "sweep-too-fast",
         "sweep-rows-differ"],
)
def test_checks_catch_a_broken_value(quick_run, break_it):
    """The assertions are not vacuous: each doctored copy of the real report fails them."""
    data, started, wall = quick_run
    broken = copy.deepcopy(data)
    break_it(broken)
    with pytest.raises((AssertionError, KeyError)):
        check_report(broken, started, wall)
