"""A law that reads the road ahead (preview_lqr) on the ROS graph: the controller node takes the road
from /suspension/road. Lock-step equals the offline engine, the road past the end included; a road
that sends less than the horizon is refused at start; in realtime a road ahead that stops is a lost
sensor (the no-preview form, WARN) until it is back (OK); a runtime change of the horizon and the
weights is used from the next period, checked against the offline law fed the recorded states and
road."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, Graph, cli_env, next_domain, run_cli

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.control import make_controller
from susp_ros.control.preview import PreviewLqrController
from susp_ros.control.preview_hybrid import PreviewHybridController
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.params import default_config_path, load_params, with_overrides
from susp_ros.model.road import road_on_grid
from susp_ros.model.scenarios import make_road
from susp_ros.ros.runtime.env import ros_env
from susp_ros.ros.spec import graph_spec, node_command
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import joint_state_to_state, orifice_from_msg, road_from_msg, stamp_ns

pytestmark = pytest.mark.ros
CONFIG = str(default_config_path())
LAW = "preview_lqr"
CONTROLLER = "susp_ros: controller"
PAUSABLE_ROAD = Path(__file__).with_name("pausable_road_node.py")


def _recorded(bag: Path):
    """(states {stamp: x}, commands [(stamp, areas)], road {period: (z_lr, z_rr)}) of a bag."""
    recorded = read_bag(bag)
    states = {stamp_ns(m.msg): joint_state_to_state(m.msg) for m in recorded[tp.JOINT_STATES.name]}
    commands = [(stamp_ns(m.msg), orifice_from_msg(m.msg)[0]) for m in recorded[tp.ORIFICE_COMMAND.name]]
    period_ns = int(round(1e9 / load_params().sim.control_rate))
    road = {}
    for m in recorded[tp.ROAD.name]:
        for ns, heights in road_from_msg(m.msg):
            assert ns % period_ns == 0
            road[ns // period_ns] = heights
    return states, commands, road, period_ns


def _road_ahead(road: dict, k: int, n: int):
    """The road at periods k..k+n from the bag's samples, as the law takes it (None: not all there)."""
    if any(j not in road for j in range(k, k + n + 1)):
        return None
    pairs = np.array([road[j] for j in range(k, k + n + 1)])
    return np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])


def _stop(g: Graph) -> None:
    g.procs["plant"].send_signal(signal.SIGINT)
    assert g.procs["plant"].wait(timeout=30) == 0
    g.procs["recorder"].send_signal(signal.SIGINT)
    assert g.procs["recorder"].wait(timeout=30) == 0


def test_lockstep_bag_of_preview_lqr_equals_offline_the_road_past_the_end_included(tmp_path):
    """``run --controller preview_lqr``, lock-step: every column of the bag equals the offline run to
    1e-9. The run ends 0.1 s before the right wheel's bump, so the last commands read the scenario's
    road past the end (the bump), as offline."""
    p = load_params()
    duration = round(p.road.second_bump_time - 0.1, 3)
    h = p.control.preview_horizon
    past_end = road_on_grid(make_road(p, "different_time"), np.arange(duration, duration + h, 1e-3))[1]
    assert np.max(np.abs(past_end)) > 0.1 * p.road.bump_height  # the road ahead of the end has the bump
    bag = tmp_path / "preview_lockstep"
    proc = run_cli("susp_ros.run", "--scenario", "different_time", "--controller", LAW, "--bag", str(bag),
                   "--duration", str(duration), "--domain-id", str(next_domain()), timeout=300)
    assert proc.returncode == 0, proc.stderr
    cols = bag_columns(bag)
    result, _ = run(p, "different_time", LAW, duration_s=duration)
    assert len(cols["t"]) == len(result["t"]) == int(round(duration * 1000)) + 1
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], result[name], rtol=0, atol=1e-9, err_msg=name)
    # which the equality above tells apart from a road that ends with the run: the same law seeing a
    # flat road past the end commands otherwise in the last periods
    flat_end, _ = run(p, "different_time", _FlatPastTheEnd(p, len(result["t"]) - 1), duration_s=duration)
    end = result["t"] > duration - h
    assert np.array_equal(flat_end["area_r"][~end], result["area_r"][~end])
    assert np.max(np.abs(cols["area_r"][end] - flat_end["area_r"][end])) > 1e-6


class _FlatPastTheEnd(PreviewLqrController):
    """preview_lqr handed a road ahead that is flat (0) past period ``last``, the run's end."""

    def __init__(self, params, last: int) -> None:
        super().__init__(params)
        self.k, self.last = 0, last

    def command(self, x, road_ahead=None):
        zl, zr = (np.array(a, dtype=float) for a in road_ahead)
        cut = max(0, self.last - self.k + 1)
        zl[cut:] = zr[cut:] = 0.0
        self.k += 1
        return super().command(x, road_ahead=(zl, zr))


def _node(name: str, domain: int, *params: str, module: list[str] | None = None) -> subprocess.CompletedProcess:
    cmd = module or [sys.executable, "-m", f"susp_ros.ros.nodes.{name}"]
    return subprocess.run([*cmd, "--ros-args", "--params-file", CONFIG, *sum((["-p", x] for x in params), [])],
                          env=cli_env(ros_env(domain)), capture_output=True, text=True, timeout=120)


def _one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return err[0]


def test_a_road_that_sends_less_than_the_horizon_is_refused_in_one_line():
    """A road node sending 5 periods ahead, a preview_lqr controller reading 250: the controller
    refuses to start (one error line naming both and the parameter, exit 2)."""
    domain = next_domain()
    env = cli_env(ros_env(domain))
    road = subprocess.Popen(node_command("road", Path(CONFIG), {"ahead_periods": 5, "startup_timeout": 0.0}), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        n = int(round(load_params().control.preview_horizon * load_params().sim.control_rate))
        line = _one_error_line(_node("controller", domain, f"controller_type:={LAW}", "startup_timeout:=60.0"))
        assert f"reads the road {n} periods" in line and "sends 5 periods ahead" in line, line
        assert f"ahead_periods >= {n}" in line, line
    finally:
        road.send_signal(signal.SIGINT)
        road.wait(timeout=30)


@pytest.mark.parametrize(("old", "new"), [("lookahead", "ahead_periods"), ("preview", "samples_per_message")])
def test_the_road_nodes_old_parameter_names_are_refused_naming_the_new_one(old, new):
    line = _one_error_line(_node("road", next_domain(), f"{old}:=5"))
    assert f"parameter {old} is now {new}" in line, line


@pytest.mark.slow
def test_realtime_road_ahead_that_stops_is_a_lost_sensor_and_comes_back(tmp_path):
    """Realtime, recorded; the road node is stopped (SIGUSR1) mid-run and started again (SIGUSR2): the
    controller says "road ahead lost" (WARN) and "road ahead back" (OK) on /diagnostics, once each;
    every command between the two is the law's no-preview form at the recorded state, every other
    one its preview form with the recorded road."""
    bag = tmp_path / "preview_realtime"
    nodes = {s.name: s.parameters for s in graph_spec("iso8608:C:1", LAW, "realtime", 600.0, bag)}
    road_params = nodes.pop("road")
    with Graph(nodes, next_domain()) as g:
        log = open(g.logs / "road.log", "a")  # noqa: SIM115 - closed with the process
        cmd = node_command("road", default_config_path(), road_params)
        g.procs["road"] = subprocess.Popen([sys.executable, str(PAUSABLE_ROAD), *cmd[cmd.index("--ros-args"):]],
                                           env=g.env, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                           start_new_session=True)
        t_pause = g.wait_sim_time(1.0, timeout=120)
        g.procs["road"].send_signal(signal.SIGUSR1)
        lost = g.wait_event(lambda e: e["name"] == CONTROLLER and e["message"].startswith("road ahead lost")
                            and e["stamp_ns"] > t_pause * 1e9 - 1e6)
        assert lost["why"] == "the road ahead of this state has not arrived", lost
        g.procs["road"].send_signal(signal.SIGUSR2)
        back = g.wait_event(lambda e: e["name"] == CONTROLLER and e["message"].startswith("road ahead back")
                            and e["stamp_ns"] > lost["stamp_ns"])
        assert int(back["no_preview_answers"]) > 0
        g.wait_sim_time(g.sim_time() + 1.0)
        _stop(g)
        events = [e for e in g.events if e["name"] == CONTROLLER and e["message"].startswith("road ahead")]
    # the lost and back intervals, as the controller said them (a second pair would be a lag it also said)
    kinds = [e["message"].startswith("road ahead lost") for e in events]
    assert kinds == [True, False] * (len(kinds) // 2), kinds
    spans = [(events[i]["stamp_ns"], events[i + 1]["stamp_ns"]) for i in range(0, len(events), 2)]
    assert any(a == lost["stamp_ns"] and b == back["stamp_ns"] for a, b in spans)
    states, commands, road, period_ns = _recorded(bag)
    law = make_controller(LAW, load_params())
    n = law.road_ahead_periods
    counts = {"preview": 0, "no-preview": 0}
    for ns, areas in commands:
        x = states[ns]
        if any(a <= ns < b for a, b in spans):
            assert areas == law.command(x).areas_m2, ns
            counts["no-preview"] += 1
        else:
            ahead = _road_ahead(road, ns // period_ns, n)
            assert ahead is not None, ns
            assert areas == law.command(x, road_ahead=ahead).areas_m2, ns
            counts["preview"] += 1
    assert counts["no-preview"] == sum(int(e["no_preview_answers"]) - int(s["no_preview_answers"])
                                       for s, e in zip(events[::2], events[1::2], strict=True)) + len(spans)
    assert counts["preview"] > 1000 and counts["no-preview"] > 0, counts


@pytest.mark.slow
def test_runtime_param_set_of_horizon_and_weights_is_used_from_the_next_period(tmp_path):
    """Lock-step, recorded: ``ros2 param set /controller control.preview_horizon 0.15``, then
    ``control.preview_q``: the commands are the law as started, then with the new horizon, then with
    the new weights too, each switch at one period (recomputed offline from the recorded states and
    road); a horizon longer than the road sends is refused naming the road's ahead_periods."""
    bag = tmp_path / "preview_param_set"
    base = load_params()
    nodes = {s.name: s.parameters for s in graph_spec("iso8608:C:1", LAW, "lockstep", 600.0, bag, params=base)}
    sends = nodes["road"]["ahead_periods"]
    new_q = [2.0 * v for v in base.control.preview_q]
    new_q[1] = 5.0 * base.control.preview_q[1]
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(0.5)
        far = g.probe("set-param", "/controller", "control.preview_horizon", json.dumps((sends + 10) / 1000.0))
        assert not far["successful"] and f"sends {sends} periods ahead" in far["reason"], far
        assert "ahead_periods" in far["reason"], far
        ok = g.probe("set-param", "/controller", "control.preview_horizon", json.dumps(0.15))
        assert ok["successful"], ok
        g.wait_event(lambda e: e["name"] == "susp_ros: controller configuration"
                     and float(e.get("preview_horizon", "nan")) == 0.15 and e["road_ahead_periods"] == "150")
        g.wait_sim_time(g.sim_time() + 0.5)
        ok = g.probe("set-param", "/controller", "control.preview_q", json.dumps(new_q))
        assert ok["successful"], ok
        g.wait_event(lambda e: e["name"] == "susp_ros: controller configuration"
                     and json.loads(e.get("preview_q", "[]")) == new_q)
        g.wait_sim_time(g.sim_time() + 0.5)
        _stop(g)
    states, commands, road, period_ns = _recorded(bag)
    short = with_overrides(base, {"control.preview_horizon": 0.15})
    laws = [make_controller(LAW, base), make_controller(LAW, short),
            make_controller(LAW, with_overrides(short, {"control.preview_q": new_q}))]
    seen = []
    for ns, areas in commands:
        x, k = states[ns], ns // period_ns
        answers = [law.command(x, road_ahead=_road_ahead(road, k, law.road_ahead_periods)).areas_m2 for law in laws]
        matches = [i for i, a in enumerate(answers) if a == areas]
        assert matches, ns  # one of the three laws, exactly
        if len(matches) == 1:
            seen.append(matches[0])
    assert seen == sorted(seen), "commands mix the laws"
    assert all(seen.count(i) > 100 for i in range(3)), [seen.count(i) for i in range(3)]
    assert os.path.isdir(bag)


def _replayed_switches(laws, states, commands, road, period_ns, back: int = 64, confirm: int = 100):
    """The periods at which the recorded commands move from ``laws[i]`` to ``laws[i + 1]``, the rebuilt law
    taking over the running one's memory as the controller node does: every command is one of the laws
    fed the recorded states and road from period 0, exactly. Where the new law's first commands are the
    old one's too (both at a bound) the switch is found by going back: up to ``back`` periods before the
    first command the running law does not give, the new law taking the memory of that period and
    answering every command from there on as recorded, for ``confirm`` periods past that command (a
    wrong start gives the recorded areas while both laws sit at a bound, and parts from them soon)."""
    def answer(law, j):
        ns = commands[j][0]
        k = ns // period_ns
        return law.command(states[ns], road_ahead=_road_ahead(road, k, law.road_ahead_periods)).areas_m2

    law, i, switches, memories, j = make_controller(*laws[0]), 0, [], {}, 0
    while j < len(commands):
        memories[j] = {name: getattr(law, name).copy() for name in law.carried}
        memories.pop(j - back, None)
        if answer(law, j) == commands[j][1]:
            j += 1
            continue
        assert i + 1 < len(laws), f"period {commands[j][0] // period_ns}: not the last law's command"
        found = None
        for start in sorted(memories, reverse=True):
            for name, value in memories[start].items():
                getattr(law, name)[...] = value
            new = make_controller(*laws[i + 1])
            new.carry_memory(law)
            ahead = range(start, min(j + confirm, len(commands)))
            if all(answer(new, m) == commands[m][1] for m in ahead):  # (then go on from the end of ahead)
                found, j = new, ahead[-1]
                break
        assert found is not None, \
            f"period {commands[j][0] // period_ns}: neither the running law nor the next one gives the command"
        new = found
        law, i, j = new, i + 1, j + 1
        switches.append(start)
        memories = {}
    assert i == len(laws) - 1, f"the commands end with law {i} of {len(laws) - 1}"
    return [commands[m][0] // period_ns for m in switches]


@pytest.mark.slow
def test_runtime_param_set_of_the_mpc_horizon_and_weights_is_used_from_the_next_period(tmp_path):
    """Lock-step, recorded, preview_mpc: ``ros2 param set /controller control.mpc_q_tire 12``, then
    ``control.mpc_horizon 0.06``: the commands are the law as started, then with the new weight, then
    with the shorter horizon too, each switch at one period and the rebuilt law going on from the
    running one's memory (recomputed offline from the recorded states and road); a horizon longer than
    the road sends is refused naming the road's ahead_periods."""
    bag = tmp_path / "mpc_param_set"
    base = load_params()
    nodes = {s.name: s.parameters for s in graph_spec("iso8608:D:1", "preview_mpc", "lockstep", 600.0, bag,
                                                      params=base)}
    sends = nodes["road"]["ahead_periods"]
    period = base.control_period_s
    starts = []  # each switch is at or after the period the clock showed when its parameter was set
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(0.3)
        far = g.probe("set-param", "/controller", "control.mpc_horizon", json.dumps((sends + 10) / 1000.0))
        assert not far["successful"] and f"sends {sends} periods ahead" in far["reason"], far
        assert "ahead_periods" in far["reason"], far
        for key, value, rule in (("mpc_q_tire", 12.0, lambda e: True),
                                 ("mpc_horizon", 0.06, lambda e: e["road_ahead_periods"] == "60")):
            before = g.sim_time()
            ok = g.probe("set-param", "/controller", f"control.{key}", json.dumps(value))
            assert ok["successful"], ok
            g.wait_event(lambda e, key=key, value=value, rule=rule: e["name"] == "susp_ros: controller configuration"
                         and float(e.get(key, "nan")) == value and rule(e))
            starts.append(int(before / period) - 5)  # (the probe's clock lags the plant's: never ahead)
            g.wait_sim_time(g.sim_time() + 0.3)
        _stop(g)
    states, commands, road, period_ns = _recorded(bag)
    tire = with_overrides(base, {"control.mpc_q_tire": 12.0})
    laws = [("preview_mpc", base), ("preview_mpc", tire),
            ("preview_mpc", with_overrides(tire, {"control.mpc_horizon": 0.06}))]
    first, second = _replayed_switches(laws, states, commands, road, period_ns)
    assert starts[0] <= first and starts[1] <= second and second > first + 100, (first, second, starts)
    assert second < len(commands) - 100, (second, len(commands))


@pytest.mark.slow
def test_a_road_lowered_below_the_horizon_mid_run_is_a_lost_road_ahead_until_raised():
    """Lock-step: ``ros2 param set /road ahead_periods 5`` mid-run makes the road ahead lost (WARN, the
    road sends less than the law reads: the controller answers in the no-preview form instead of
    waiting for samples that will not come), and raising it again brings it back (OK)."""
    nodes = {s.name: s.parameters for s in graph_spec("iso8608:C:1", LAW, "lockstep", 600.0, None)}
    sends = nodes["road"]["ahead_periods"]
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(0.3)
        ok = g.probe("set-param", "/road", "ahead_periods", json.dumps(5))
        assert ok["successful"], ok
        lost = g.wait_event(lambda e: e["name"] == CONTROLLER and e["message"].startswith("road ahead lost"))
        assert lost["why"] == "the road sends less than the law reads ahead" and lost["road_sends"] == "5", lost
        ok = g.probe("set-param", "/road", "ahead_periods", json.dumps(sends))
        assert ok["successful"], ok
        back = g.wait_event(lambda e: e["name"] == CONTROLLER and e["message"].startswith("road ahead back"))
        assert back["stamp_ns"] > lost["stamp_ns"] and int(back["no_preview_answers"]) > 0, back
        g.wait_sim_time(float(back["t"]) + 0.2)  # and the run goes on


class _BlendSeen(PreviewHybridController):
    """preview_hybrid that keeps the largest blend of its commands."""

    def __init__(self, params) -> None:
        super().__init__(params)
        self.most = 0.0

    def command(self, x, road_ahead=None):
        cmd = super().command(x, road_ahead=road_ahead)
        self.most = max(self.most, self.blend)
        return cmd


@pytest.mark.slow
def test_lockstep_bag_of_preview_hybrid_equals_offline_through_the_bump(tmp_path):
    """``run --controller preview_hybrid``, lock-step, same_time through the bump: the law's memory
    (blend, hold, valve model) is carried command to command in the node as offline, so every column of
    the bag equals the offline run to 1e-9; the blend reaches 1 on the bump, so its scheduled part ran."""
    p = load_params()
    duration = round(p.road.first_bump_time + 0.3, 3)
    bag = tmp_path / "preview_hybrid_lockstep"
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--controller", "preview_hybrid", "--bag", str(bag),
                   "--duration", str(duration), "--domain-id", str(next_domain()), timeout=300)
    assert proc.returncode == 0, proc.stderr
    cols = bag_columns(bag)
    law = _BlendSeen(p)
    result, _ = run(p, "same_time", law, duration_s=duration)
    assert law.most == 1.0
    assert len(cols["t"]) == len(result["t"]) == int(round(duration * 1000)) + 1
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], result[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_lockstep_bag_of_preview_mpc_equals_offline_on_a_rough_road(tmp_path):
    """``run --controller preview_mpc``, lock-step, on a class D road: the law's memory (the Wk filter's
    state, the last plan and its active set, the valve model) is carried command to command in the node
    as offline, so every column of the bag equals the offline run to 1e-9 (relative 1e-12 on the columns
    in Pa and N: the bag's t is the clock's nanoseconds in seconds, k T to round-off, and the ISO road's
    heights at it differ from the offline ones in the last bits), the QP's bounds active on the way."""
    text = default_config_path().read_text()
    assert "      time_constant: 0.0 " in text
    cfg = tmp_path / "params.yaml"
    cfg.write_text(text.replace("      time_constant: 0.0 ", "      time_constant: 0.02 "))
    p = load_params(cfg)
    assert p.valve.time_constant == 0.02
    duration = 0.4
    bag = tmp_path / "preview_mpc_lockstep"
    proc = run_cli("susp_ros.run", "--scenario", "iso8608:D:1", "--controller", "preview_mpc", "--bag", str(bag),
                   "--duration", str(duration), "--config", str(cfg), "--domain-id", str(next_domain()), timeout=300)
    assert proc.returncode == 0, proc.stderr
    cols = bag_columns(bag)
    result, _ = run(p, "iso8608:D:1", "preview_mpc", duration_s=duration)
    assert len(cols["t"]) == len(result["t"]) == int(round(duration * 1000)) + 1
    box = (p.valve.orifice_area_min, p.valve.orifice_area_max)
    assert np.any(np.isin(result["cmd_area_l"], box))  # the plan reached the box: the QP's bounds were active
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], result[name], rtol=1e-12, atol=1e-9, err_msg=name)
