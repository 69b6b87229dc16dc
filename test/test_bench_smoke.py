"""bench/run.py --quick (what CI runs): exits 0, runs the quick sizes, and reports figures that
agree with what this test measures or reads itself.

No wall-clock budget here (a shared machine makes any one fail now and then; the benchmark
reports the times). What is checked instead: every section and key is there with its type;
the runs had the quick sizes (durations, repeats, run counts); each time lies within the time of
the section that measured it, and a best-of-N time within 1/N of it; the engine's wall time is at
least the CPU time this process needs for the same run; the graph sections' figures agree with
their bags (kept with ``--keep-bags``), read here: the plant's final diagnostic, the message
counts, the span of the recorder's receive times, and the lock-step bag equal to the offline
engine. Physical bounds stay: a lock-step graph does the engine's work plus message round trips,
so it cannot beat the engine; fractions lie in [0, 1]; counts cannot exceed the plant's ticks;
the sweep cannot beat its worker count; a node is a Python interpreter with rclpy (tens of MB,
more than 50 ms to appear).
"""

from __future__ import annotations

import copy
import datetime as dt
import functools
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

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns, run_info
from susp_ros.control import make_controller
from susp_ros.engine.experiment import run
from susp_ros.engine.simulate import simulate
from susp_ros.errors import SuspRosError
from susp_ros.model.params import load_params, with_overrides
from susp_ros.model.plant import Plant
from susp_ros.model.scenarios import make_road
from susp_ros.wire import topics as tp

pytestmark = [pytest.mark.ros, pytest.mark.slow]

# Headline figures --quick must produce (top-level keys of the JSON).
FIGURES = (
    "engine_rtf", "engine_vs_best_scipy", "engine_vs_python_control", "ros_lockstep_rtf",
    "realtime_in_time_fraction", "realtime_latency_p50_ms", "realtime_latency_p99_ms",
    "realtime_latency_max_ms", "realtime_missed_steps", "recorder_drops_1khz", "recorder_max_msgs_per_s",
    "realtime_max_rate_hz_998", "node_discovery_max_s", "node_rss_max_mb_road_recorder_player",
    "sweep_speedup_2_workers", "composed_lockstep_rtf", "composed_lockstep_speedup", "composed_rss_mb",
    "separate_rss_mb", "composed_realtime_in_time_fraction", "composed_realtime_latency_p99_ms",
    "composed_realtime_missed_steps", "composed_max_rate_hz_995", "rclpy_floor_two_process_per_s",
    "rclpy_floor_one_process_per_s", "separate_lockstep_periods_per_s", "composed_lockstep_periods_per_s",
    "separate_lockstep_floor_fraction", "composed_lockstep_floor_fraction",
    "foxglove_without_in_time_fraction", "foxglove_with_in_time_fraction", "foxglove_without_latency_p99_ms",
    "foxglove_with_latency_p99_ms",
)
SECTIONS = ("engine", "scipy", "python_control", "scaling", "sweep", "ros_floor", "ros_lockstep", "ros_realtime",
            "ros_foxglove", "ros_composed", "recorder", "rate_sweep", "node_startup")
META = ("machine", "date", "quick", "skipped", "unmeasured", "total_wall_s")
# What --quick leaves out on purpose (a cold numba compile alone takes ~10 s), and nothing else
# but the sweep rates the parameter rules refuse (checked below to be refused for real).
QUICK_SKIPPED = ["engine.first_call_cold_compile", "ros_composed.rate_2000hz", "ros_composed.rate_4000hz"]
SWEEP_RATES_HZ = [250.0, 500.0, 1000.0]
NODES = ("plant", "controller", "road", "recorder", "player")
# What --quick runs (bench/sections/*: the sizes of a full run are larger), so that a full-size
# run in CI fails here and not on the clock.
QUICK = {
    ("engine", "duration_s"): 10.0, ("engine", "repeats"): 3, ("engine", "road_scalar_calls"): 10_000,
    ("ros_lockstep", "duration_s"): 2.0, ("ros_lockstep", "repeats"): 1, ("ros_realtime", "duration_s"): 3.0,
    ("sweep", "runs"): 20, ("sweep", "duration_s"): 5.0, ("rate_sweep", "duration_s"): 3.0,
    ("node_startup", "repeats"): 1, ("node_startup", "domain_leases"): 20, ("ros_composed", "duration_s"): 2.0,
    ("ros_composed", "repeats"): 1, ("ros_floor", "floor_seconds"): 2.0, ("ros_foxglove", "duration_s"): 3.0,
    ("ros_foxglove", "order"): ["without", "with"],
}
FLOOD_S = 2.0  # the recorder flood's publishing time in --quick


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "latest.json"
    started = dt.datetime.now(dt.UTC)
    t0 = time.monotonic()
    bags = out.parent / "bags"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "run.py"), "--quick", "--out", str(out), "--keep-bags", str(bags)],
        cwd=ROOT,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=900,  # a smoke run, not a timing: a slow or loaded host must not fail it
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


def _mem_total_gb() -> float | None:
    for line in open("/proc/meminfo"):
        if line.startswith("MemTotal"):
            return round(int(line.split()[1]) / 1024**2, 2)
    return None


def check_report(data: dict, started: dt.datetime, wall: float) -> None:
    """Every assertion on the JSON of one --quick run (also run on doctored copies below)."""
    # exactly the expected keys: no placeholder, nothing skipped or failed that should not be
    expected = set(FIGURES) | set(SECTIONS) | set(META)
    assert set(data) == expected, sorted(set(data) ^ expected)
    assert data["quick"] is True
    for (sec, key), value in QUICK.items():  # the quick sizes, not a full run
        assert data[sec][key] == value, (sec, key, data[sec][key])
    refused = [r["rate_hz"] for r in data["rate_sweep"]["runs"] if "refused" in r]
    assert data["skipped"] == QUICK_SKIPPED + [f"rate_sweep.rate_{r:g}hz" for r in refused]
    assert "first_call_cold_compile" not in data["engine"]
    assert data["unmeasured"] == {}
    for sec in SECTIONS:
        assert "error" not in data[sec], (sec, data[sec]["error"])
        assert 0 < _number(data[sec], "section_wall_s") < wall, sec
    assert sum(data[sec]["section_wall_s"] for sec in SECTIONS) < _number(data, "total_wall_s") <= wall

    # machine and date
    m = data["machine"]
    assert isinstance(m["cpu_model"], str) and m["cpu_model"].strip()
    assert m["cores"] == os.cpu_count()
    assert _number(m, "ram_gb") == _mem_total_gb()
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

    # engine: the best of `repeats` warm runs takes at most 1/repeats of its section (which ran
    # them and more); the CPU time the same run needs is checked against it in its own test
    engine = data["engine"]
    rtf = _number(data, "engine_rtf")
    assert rtf == engine["rtf"] > 0  # the headline is the section's figure
    assert 0 < _number(engine, "wall_s") * engine["repeats"] < engine["section_wall_s"], engine["wall_s"]
    assert engine["speedup_vs_python_loop"] > 1, engine["speedup_vs_python_loop"]
    assert 0 < engine["first_call_cached"]["first_call_s"] < engine["section_wall_s"], engine["first_call_cached"]
    road_s = 1e-6 * _number(engine, "road_scalar_us") * engine["road_scalar_calls"]
    assert 0 < road_s < engine["section_wall_s"], engine["road_scalar_us"]
    assert 1 < _number(data, "engine_vs_best_scipy") < 1e6
    assert data["scipy"]["engine_max_zb_error_m"]["fl_lqr_held"] < data["scipy"]["accuracy_m"]
    assert 1 < _number(data, "engine_vs_python_control") < 1e6

    # sweep: the same rows serially and on 2 Dask workers. No upper bound on the speed-up: on a
    # shared machine a load spike during the serial half alone gives more than the worker count.
    sw = data["sweep"]
    speedup = _number(data, "sweep_speedup_2_workers")
    assert sw["same_results"] is True and sw["batch"] >= 1
    assert 0 < speedup and speedup == sw["speedup"]
    assert 0 < sw["serial_s"] + sw["sweep_s"] + sw["cluster_start_s"] < sw["section_wall_s"]

    # ROS lock-step: the engine's work plus message round trips on the same machine
    lockstep = data["ros_lockstep"]
    ros_rtf = _number(data, "ros_lockstep_rtf")
    assert 0 < ros_rtf < rtf, (ros_rtf, rtf)
    each = sorted(float(r["diagnostic"]["wall_s"]) for r in lockstep["runs"])
    assert len(each) == lockstep["repeats"] and lockstep["wall_s"] == each[len(each) // 2]  # the median run
    assert 0 < lockstep["wall_s"] * lockstep["repeats"] < lockstep["section_wall_s"]
    for r in lockstep["runs"]:
        assert int(r["diagnostic"]["steps"]) == round(lockstep["duration_s"] * load_params().sim.control_rate) + 1
    assert _count(lockstep["drops"], "lockstep drops") == 0

    # the rclpy floor and the lock-step graph as a fraction of it, and the per-period budget
    fl = data["ros_floor"]
    for mode, floor_key in (("separate", "two"), ("composed", "one")):
        per_s = _number(data, f"{mode}_lockstep_periods_per_s")
        assert per_s == fl["graph"][mode]["steps"] / fl["graph"][mode]["wall_s"]
        assert _number(data, f"{mode}_lockstep_floor_fraction") == per_s / fl["floor"][floor_key]
        assert fl["floor"][floor_key] == _number(data, f"rclpy_floor_{floor_key}_process_per_s") > 0
        budget = fl["budget"][mode]
        assert budget["periods"] == round(1.0 * load_params().sim.control_rate) + 1
        procs = budget["processes"]
        assert set(procs) == ({"composed"} if mode == "composed" else {"plant", "controller", "road", "recorder"})
        plant = procs["composed" if mode == "composed" else "plant"]
        assert plant["parts_us"]["plant step"] > 0 and plant["parts_us"]["publish /suspension/joint_states"] > 0
        for entry in procs.values():  # the timed parts run on the process's CPU time
            assert 0 < sum(entry["parts_us"].values()) <= entry["cpu_us"] * 1.05 + 1, entry

    # ROS realtime at the configured control rate
    realtime = data["ros_realtime"]
    rate_hz = load_params().sim.control_rate
    run_s = float(realtime["diagnostic"]["wall_s"])
    assert 0 < run_s < realtime["section_wall_s"]
    assert int(realtime["diagnostic"]["steps"]) == round(realtime["duration_s"] * rate_hz) + 1  # ran to the end
    assert 0.0 <= _number(data, "realtime_in_time_fraction") <= 1.0
    p50, p99, pmax = (_number(data, f"realtime_latency_{q}_ms") for q in ("p50", "p99", "max"))
    assert 0 <= p50 <= p99 <= pmax <= 1e3 * run_s, (p50, p99, pmax, run_s)
    # a missed tick is a wall-clock period the plant did not step in: at most the run's wall time
    assert _count(data["realtime_missed_steps"], "realtime_missed_steps") <= run_s * rate_hz + 1
    assert _count(data["recorder_drops_1khz"], "recorder_drops_1khz") == 0
    assert _count(realtime["drops"], "realtime drops") == 0
    for law in ("preview_lqr", "preview_mpc"):
        _check_preview_figure(realtime[law], rate_hz)

    # the composed graph beside the separate one: the same work, fewer processes; RSS of all of them
    composed = data["ros_composed"]
    c_rtf = _number(data, "composed_lockstep_rtf")
    assert 0 < c_rtf < rtf, (c_rtf, rtf)  # it too does the engine's work plus the hand-offs
    assert c_rtf == composed["rtf"]["composed"]
    assert _number(data, "composed_lockstep_speedup") == pytest.approx(c_rtf / composed["rtf"]["separate"])
    steps = round(composed["duration_s"] * load_params().sim.control_rate) + 1
    for mode, processes in (("separate", 4), ("composed", 1)):
        assert len(composed["runs"][mode]) == composed["repeats"], mode
        for r in composed["runs"][mode]:
            assert int(r["diagnostic"]["steps"]) == steps and r["rtf"] == pytest.approx(composed["duration_s"]
                                                                                         / r["wall_s"]), (mode, r)
            assert r["processes"] == processes and r["drops"] == 0, (mode, r)
            assert 10 * processes < r["rss_mb"] <= _number(data, f"{mode}_rss_mb") < 4000 * processes, (mode, r)
    # one interpreter with rclpy instead of four
    assert _number(data, "composed_rss_mb") < _number(data, "separate_rss_mb")
    (c_rt,) = composed["realtime"]  # --quick: 1 kHz only
    assert c_rt["clock"] == "spin" and composed["realtime_timer"]["clock"] == "timer"
    assert composed["realtime_timer"]["steps"] == round(composed["realtime_timer"]["duration_s"] * rate_hz) + 1
    assert c_rt["rate_hz"] == rate_hz and c_rt["steps"] == round(c_rt["duration_s"] * rate_hz) + 1, c_rt
    assert _number(data, "composed_realtime_in_time_fraction") == c_rt["in_time_fraction"]
    assert 0.0 <= c_rt["in_time_fraction"] <= 1.0
    assert 0 <= c_rt["latency_p50_ms"] <= _number(data, "composed_realtime_latency_p99_ms") \
        <= c_rt["latency_max_ms"] <= 1e3 * c_rt["wall_s"], c_rt
    assert _count(data["composed_realtime_missed_steps"], "missed") <= c_rt["wall_s"] * rate_hz + 1
    assert _count(composed["drops"], "composed drops") == 0
    on_time = 1 - c_rt["missed_ticks"] / c_rt["steps"]
    assert _number(data, "composed_max_rate_hz_995") == (rate_hz if min(c_rt["in_time_fraction"], on_time) >= 0.995
                                                         else 0.0)

    # recorder flood: every message sent is recorded (reliable keep-all)
    rec = data["recorder"]
    rate = _number(data, "recorder_max_msgs_per_s")
    assert rate == rec["msgs_per_s"] > 0  # and against the bag in its own test
    assert _count(rec["sent"], "sent") > 0
    assert _count(rec["recorded"], "recorded") == rec["sent"] - _count(rec["dropped"], "dropped")
    assert FLOOD_S <= rec["seconds"] < rec["section_wall_s"]  # the flood published that long
    assert rec["mb"] > 0

    # realtime rate sweep: per rate the realtime checks above, and the headline figure from them
    sweep = data["rate_sweep"]
    assert [r["rate_hz"] for r in sweep["runs"]] == SWEEP_RATES_HZ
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
            <= 1e3 * r["wall_s"], r
        assert _count(r["missed_ticks"], "missed_ticks") <= r["wall_s"] * rate + 1, r
        assert _count(r["drops"], "sweep drops") == 0, r
        if r["in_time_fraction"] >= 0.998:
            passing.append(rate)
    assert len(refused) < len(SWEEP_RATES_HZ)
    assert _number(data, "realtime_max_rate_hz_998") == max(passing, default=0.0)
    assert sweep["max_rate_hz_998"] == data["realtime_max_rate_hz_998"]

    # the Foxglove pair: the same realtime graph without and with the bridge; the client saw every topic
    fox, rate_hz = data["ros_foxglove"], load_params().sim.control_rate
    assert [r["bridge"] for r in fox["runs"]] == [False, True]
    for r in fox["runs"]:
        assert 0 <= _number(r, "in_time_fraction") <= 1 and r["steps"] == round(r["duration_s"] * rate_hz) + 1, r
        assert 0 <= _number(r, "latency_p99_ms") <= _number(r, "latency_max_ms") <= 1e3 * r["wall_s"], r
        assert _count(r["missed_ticks"], "missed_ticks") <= r["wall_s"] * rate_hz + 1, r
    with_bridge = fox["runs"][1]
    assert with_bridge["client_channels"] == sorted(t.name for t in tp.ALL_TOPICS)
    assert 0 < _count(with_bridge["client_messages"], "client_messages")
    for arm, (r,) in (("without", fox["runs"][:1]), ("with", fox["runs"][1:])):
        assert fox[arm]["in_time_fraction_mean"] == r["in_time_fraction"]
        assert fox[arm]["missed_ticks_sum"] == r["missed_ticks"]
        assert data[f"foxglove_{arm}_in_time_fraction"] == r["in_time_fraction"]
        assert data[f"foxglove_{arm}_latency_p99_ms"] == r["latency_p99_ms"]

    # node start-up: each node alone, seen by an observer started before it; RSS once idle
    nodes = data["node_startup"]
    for key in ("node_discovery_s", "node_rss_mb", "node_hwm_mb", "samples"):
        assert set(nodes[key]) == set(NODES), (key, nodes[key])
    assert 0 < _number(nodes, "observer_ready_s") < nodes["section_wall_s"]
    assert 0 < 1e-3 * _number(nodes, "domain_lease_ms") * nodes["domain_leases"] < nodes["section_wall_s"]
    for n in NODES:
        assert 0.05 < _number(nodes["node_discovery_s"], n) < nodes["section_wall_s"], (n, nodes["node_discovery_s"])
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


def _final_diag(bag) -> dict:
    """The plant's ``run complete`` status in a bag, read here (key/values as published)."""
    for m in reversed(bag[tp.DIAGNOSTICS.name]):
        for st in m.msg.status:
            if st.name == "susp_ros: plant" and st.message == "run complete":
                return {kv.key: kv.value for kv in st.values}
    raise AssertionError(f"{bag.path}: no run complete")


def _receive_span_s(bag, topic: str) -> float:
    """Wall time between the recorder's first and last message of ``topic`` (its receive stamps) [s]."""
    stamps = [m.log_time_ns for m in bag[topic]]
    return (max(stamps) - min(stamps)) / 1e9


def _check_graph_bag(section: dict, bag_dir: str, mode: str) -> None:
    """A graph section's figures against its bag: the plant's diagnostic, the counts, the clocks."""
    bag = read_bag(bag_dir)
    diag = _final_diag(bag)
    assert section["diagnostic"] == diag  # the JSON's figures are the bag's
    info = run_info(bag)
    assert (info["scenario"], info["controller"], info["mode"]) == ("different_time", "fl_lqr", mode)
    steps = int(diag["steps"])
    for topic in tp.PLANT_TOPICS:  # every message the plant sent is in the bag: 0 drops, counted here
        assert len(bag[topic.name]) == bag.counts[topic.name] == int(diag[f"published {topic.name}"]), topic.name
    assert bag.counts[tp.JOINT_STATES.name] == steps  # a state per period, first to last
    # /clock from 0 to the last period, evenly (every period in lock-step, coarser in realtime)
    clock = np.array([m.msg.clock.sec * 10**9 + m.msg.clock.nanosec for m in bag[tp.CLOCK.name]])
    step = clock[1] - clock[0]
    assert clock[0] == 0 and clock[-1] == (steps - 1) * 1_000_000 and np.all(np.diff(clock) == step), clock
    # the plant's wall time (run start to finish) and the recorder's receive times span one interval
    wall = float(diag["wall_s"])
    span = _receive_span_s(bag, tp.JOINT_STATES.name)
    assert 0.8 * wall - 0.1 <= span <= wall + 2.0, (span, wall)


def test_lockstep_figures_agree_with_its_bag_and_the_engine(quick_run):
    data, _, _ = quick_run
    lockstep = data["ros_lockstep"]
    (only,) = lockstep["runs"]
    _check_graph_bag(only, only["bag"], "lockstep")
    assert data["ros_lockstep_rtf"] == pytest.approx(lockstep["duration_s"] / float(_final_diag(
        read_bag(only["bag"]))["wall_s"]))
    # lock-step: the bag equals the offline engine
    cols = bag_columns(only["bag"])
    result, _ = run(load_params(), "different_time", "fl_lqr", duration_s=lockstep["duration_s"])
    np.testing.assert_allclose(cols["z_b"], result["z_b"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cols["area_l"], result["area_l"], rtol=0, atol=1e-12)


def _check_preview_figure(preview: dict, rate_hz: float) -> None:
    """ros_realtime's run of a preview law: one command per state answered, the law's command inside the
    node's answer (each call's time), the target's verdict from its own p99."""
    steps = int(preview["steps"])
    assert steps == round(preview["duration_s"] * rate_hz) + 1
    command, answer = preview["command"], preview["answer"]
    for timing in (command["cpu"], command["wall"], answer["cpu"], answer["wall"]):
        assert 0 < timing["p50_ms"] <= timing["p99_ms"] <= timing["max_ms"], timing
    # the controller answers each state at least once (x_0 may be offered more than once)
    assert steps <= command["cpu"]["n"] == answer["cpu"]["n"] <= steps + 100
    assert answer["cpu"]["p50_ms"] > command["cpu"]["p50_ms"]  # the answer calls the command
    assert preview["command_p99_met"] == (command["cpu"]["p99_ms"] <= preview["command_p99_target_ms"])


def test_realtime_figures_agree_with_its_bag(quick_run):
    data, _, _ = quick_run
    realtime = data["ros_realtime"]
    _check_graph_bag(realtime, realtime["bag"], "realtime")
    diag = realtime["diagnostic"]
    assert data["realtime_in_time_fraction"] == float(diag["in_time_fraction"])
    assert data["realtime_missed_steps"] == int(diag["missed_ticks"])
    # realtime: the plant steps on the wall clock, so its run takes the simulated time
    assert float(diag["wall_s"]) >= realtime["duration_s"] * (1 - 1e-3)


def test_composed_figures_agree_with_their_bags(quick_run):
    data, _, _ = quick_run
    composed = data["ros_composed"]
    (lockstep,) = composed["runs"]["composed"]
    _check_graph_bag(lockstep, lockstep["bag"], "lockstep")
    cols = bag_columns(lockstep["bag"])
    result, _ = run(load_params(), "different_time", "fl_lqr", duration_s=composed["duration_s"])
    np.testing.assert_allclose(cols["z_b"], result["z_b"], rtol=0, atol=1e-9)
    (realtime,) = composed["realtime"]
    _check_graph_bag(realtime, realtime["bag"], "realtime")
    assert read_bag(realtime["bag"]).metadata["custom_data"]["clock"] == "spin"  # the headline ran on the spin clock
    assert data["composed_realtime_in_time_fraction"] == float(_final_diag(read_bag(realtime["bag"]))[
        "in_time_fraction"])


def test_recorder_figure_agrees_with_its_bag(quick_run):
    data, _, _ = quick_run
    rec = data["recorder"]
    bag = read_bag(rec["bag"])
    recorded = len(bag[tp.JOINT_STATES.name])
    assert recorded == bag.counts[tp.JOINT_STATES.name] == rec["recorded"]
    assert data["recorder_max_msgs_per_s"] == pytest.approx(recorded / rec["seconds"])
    # The recorder cannot have received the flood over longer than it was sent (plus the drain).
    # No lower bound: on a loaded machine the recorder may get the CPU for only part of the flood.
    span = _receive_span_s(bag, tp.JOINT_STATES.name)
    assert 0.0 < span <= rec["seconds"] + 2.0, (span, rec["seconds"])


@functools.cache
def _engine_cpu_s(duration_s: float) -> float:
    """CPU time this thread needs for the engine section's run (best of 3, warm) [s]: the thread's
    own clock, not the process's, which also counts whatever other threads of the test process
    (executors, Dask clients of earlier tests) run meanwhile."""
    p = load_params()
    plant = Plant(p)
    ctl = make_controller("fl_lqr", p, plant)
    road = make_road(p, "different_time")
    simulate(plant, ctl, road, 0.01)
    best = math.inf
    for _ in range(3):
        t0 = time.thread_time()
        simulate(plant, ctl, road, duration_s)
        best = min(best, time.thread_time() - t0)
    return best


def test_engine_wall_time_is_at_least_the_cpu_time_of_its_run(quick_run):
    """A single-threaded run cannot take less wall time than the CPU time it needs (measured here,
    in CPU time, which a busy machine does not inflate); half of it, for the clocks' resolution."""
    engine = quick_run[0]["engine"]
    cpu = _engine_cpu_s(engine["duration_s"])
    assert engine["wall_s"] >= 0.5 * cpu, (engine["wall_s"], cpu)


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
        lambda d: d.update(sweep_speedup_2_workers=-1.0),
        lambda d: d["sweep"].update(same_results=False),
        lambda d: d["engine"].update(repeats=10),
        lambda d: d["ros_lockstep"].update(duration_s=10.0),
        lambda d: d["engine"].update(wall_s=d["engine"]["section_wall_s"]),
        lambda d: d["machine"].update(ram_gb=d["machine"]["ram_gb"] * 2),
        lambda d: d["node_startup"].update(domain_lease_ms=1e9),
        lambda d: d["engine"].update(road_scalar_us=-1.0),
        lambda d: d["recorder"].update(seconds=1.0),
        lambda d: d["node_startup"]["node_discovery_s"].update(road=1e4),
        lambda d: d.update(composed_rss_mb=d["separate_rss_mb"] + 1.0),
        lambda d: d.update(composed_lockstep_speedup=d["composed_lockstep_speedup"] * 2),
        lambda d: d["ros_composed"]["runs"]["composed"][0].update(processes=4),
        lambda d: d.update(composed_max_rate_hz_995=2000.0),
    ],
    ids=["none", "slow-engine", "nan", "missing", "fraction", "negative-count", "float-count", "drops",
         "extra-skip", "unmeasured", "section-error", "no-cpu", "old-date", "sweep-max-not-a-rate",
         "sweep-max-missing", "sweep-fraction", "sweep-rate-missing", "sweep-refused-for-nothing",
         "discovery-negative", "rss-max-wrong", "rss-node-missing", "discovery-zero", "sweep-too-fast",
         "sweep-rows-differ", "full-size-engine", "full-size-lockstep", "best-of-n-too-slow", "ram",
         "lease-too-slow", "road-negative", "flood-short", "discovery-after-the-section", "composed-rss-above-separate",
         "composed-speedup-wrong", "composed-in-four-processes", "composed-max-rate-not-measured"],
)
def test_checks_catch_a_broken_value(quick_run, break_it):
    """The assertions are not vacuous: each doctored copy of the real report fails them."""
    data, started, wall = quick_run
    broken = copy.deepcopy(data)
    break_it(broken)
    with pytest.raises((AssertionError, KeyError)):
        check_report(broken, started, wall)
