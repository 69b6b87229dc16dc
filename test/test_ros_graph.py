"""Node tests: real processes on an isolated domain, the loopback DDS profile, bags checked by others' tools."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import Graph, cli_env, next_domain, probe, run_cli, wait_for

from susp_ros.apps.run import node_command
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.control import make_controller
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.params import default_config_path, load_params, with_overrides
from susp_ros.ros.runtime.env import ros_env
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import joint_state_to_state, orifice_from_msg, stamp_ns

pytestmark = pytest.mark.ros
LONG_RUN = {"duration": 600.0}
CONFIG = str(default_config_path())


def test_p_overrides_win_over_the_shipped_params_file_and_read_only_is_refused():
    """`ros2 run susp_ros plant --ros-args --params-file config/params.yaml -p mode:=realtime -p duration:=1.5`."""
    env = cli_env(ros_env(next_domain()))
    cmd = [sys.executable, "-m", "susp_ros.ros.nodes.plant", "--ros-args", "--params-file", CONFIG,
           "-p", "mode:=realtime", "-p", "duration:=1.5", "-p", "startup_timeout:=0.0"]
    plant = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        assert probe(env, "get-param", "/plant", "mode") == "realtime"
        assert probe(env, "get-param", "/plant", "duration") == 1.5
        assert probe(env, "get-param", "/plant", "vehicle.body_mass") == load_params().vehicle.body_mass
        desc = probe(env, "describe-param", "/plant", "mode")
        assert desc["read_only"] and "lockstep" in desc["constraints"]
        refused = probe(env, "set-param", "/plant", "mode", json.dumps("lockstep"))
        assert not refused["successful"] and "read-only" in refused["reason"]
        assert probe(env, "get-param", "/plant", "mode") == "realtime"
        # a parameter the plant applies at runtime; an integer for a float keeps the float type
        ok = probe(env, "set-param", "/plant", "command_timeout", "1")
        assert ok["successful"], ok
        assert probe(env, "get-param", "/plant", "command_timeout") == 1.0
        assert probe(env, "describe-param", "/plant", "command_timeout")["type"] == 3  # PARAMETER_DOUBLE
        wrong = probe(env, "set-param", "/plant", "command_timeout", json.dumps("soon"))
        assert not wrong["successful"] and "type" in wrong["reason"]
        assert plant.poll() is None
    finally:
        plant.send_signal(signal.SIGINT)
        plant.wait(timeout=20)


def test_cpu_affinity_pins_every_thread_of_the_node():
    """`ros2 run susp_ros road --ros-args -p cpu:=<n>`: all its threads (DDS's too) on that CPU."""
    cpu = max(os.sched_getaffinity(0))
    env = cli_env(ros_env(next_domain()))
    cmd = [sys.executable, "-m", "susp_ros.ros.nodes.road", "--ros-args", "--params-file", CONFIG,
           "-p", f"cpu:={cpu}", "-p", "startup_timeout:=0.0"]
    road = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        # the parameter service answers once the node spins, and it pins itself before that
        assert probe(env, "get-param", "/road", "cpu") == cpu
        tasks = Path(f"/proc/{road.pid}/task")
        allowed = {t.name: os.sched_getaffinity(int(t.name)) for t in tasks.iterdir()}
        assert len(allowed) >= 3 and all(cpus == {cpu} for cpus in allowed.values()), allowed
        assert probe(env, "describe-param", "/road", "cpu")["read_only"]
    finally:
        road.send_signal(signal.SIGINT)
        road.wait(timeout=20)


def test_bad_override_at_start_is_one_line_naming_the_parameter():
    env = cli_env(ros_env(next_domain()))
    for arg, needle in (("mode:=fast", "mode"), ("duration:=soon", "duration"), ("vehicle.body_mass:=-3.0",
                        "vehicle.body_mass"), ("min_subscribers:=1000", "min_subscribers"),
                        ("cpu:=4095", "cpu"), ("cpu:=first", "cpu")):
        proc = subprocess.run(
            [sys.executable, "-m", "susp_ros.ros.nodes.plant", "--ros-args", "--params-file", CONFIG, "-p", arg],
            env=env, capture_output=True, text=True, timeout=60,
        )
        assert proc.returncode == 2, (arg, proc.stdout, proc.stderr)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr, (arg, proc.stderr)


def test_topics_types_and_runtime_parameters():
    """What `ros2 topic list -t` and `ros2 param set` would see, through the rclpy graph API."""
    nodes = {
        "road": {"scenario": "different_time"},
        "controller": {"controller_type": "fl_lqr"},
        "plant": LONG_RUN,
    }
    with Graph(nodes, next_domain()) as g:
        seen = g.probe("topics", *(t.name for t in tp.ALL_TOPICS))
        for topic in tp.ALL_TOPICS:
            assert topic.name in seen, (topic.name, g.log("plant"))
            assert seen[topic.name] == [topic.type]
        # weights: a valid change rebuilds the law (reported on /suspension/config); invalid ones are refused
        ok = g.probe("set-param", "/controller", "control.q", json.dumps([2e6, 1e6, 1e5, 1.0, 1.0]))
        assert ok["successful"], ok
        g.wait_event(lambda e: e["name"] == "susp_ros: controller configuration" and "2000000.0" in e["q"])
        neg = g.probe("set-param", "/controller", "control.q", json.dumps([-1.0, 1.0, 1.0, 1.0, 1.0]))
        assert not neg["successful"] and "control.q" in neg["reason"]
        short = g.probe("set-param", "/controller", "control.r", json.dumps([1.0]))
        assert not short["successful"] and "control.r" in short["reason"]
        zero = g.probe("set-param", "/controller", "control.q", json.dumps([0.0] * 5))
        assert not zero["successful"] and "q" in zero["reason"]
        wrong_type = g.probe("set-param", "/controller", "vehicle.body_mass", json.dumps("heavy"))
        assert not wrong_type["successful"] and "type" in wrong_type["reason"]
        out_of_range = g.probe("set-param", "/controller", "control.hybrid_alpha", json.dumps(1.5))
        assert not out_of_range["successful"]
        fixed = g.probe("set-param", "/controller", "controller_type", json.dumps("passive"))
        assert not fixed["successful"] and "read-only" in fixed["reason"]
        assert g.probe("get-param", "/controller", "control.q") == [2e6, 1e6, 1e5, 1.0, 1.0]
        assert g.probe("describe-param", "/controller", "control.q")["type"] == 8  # PARAMETER_DOUBLE_ARRAY
        plant_change = g.probe("set-param", "/plant", "vehicle.body_mass", json.dumps(9000.0))
        assert not plant_change["successful"] and "read-only" in plant_change["reason"]
        for proc in g.procs.values():
            assert proc.poll() is None  # nothing crashed


def _stamps(msgs) -> list[int]:
    return [stamp_ns(m.msg) for m in msgs]


def test_runtime_gain_change_is_used_from_the_next_state(tmp_path):
    """`ros2 param set /controller control.skyhook_gain` mid-run: every command after it is the
    law with the new gain, every command before it the old one (recomputed offline from the
    recorded states)."""
    bag = tmp_path / "gain_change"
    nodes = {spec.name: spec.parameters for spec in graph_spec("iso8608:C:1", "skyhook", "lockstep", 600.0, bag)}
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(0.5)
        ok = g.probe("set-param", "/controller", "control.skyhook_gain", "300000")
        assert ok["successful"], ok
        g.wait_event(lambda e: e["name"] == "susp_ros: controller configuration" and "skyhook_gain" in e
                     and float(e["skyhook_gain"]) == 3e5)
        # the weights stay a valid LQR design whichever law runs
        zero = g.probe("set-param", "/controller", "control.q", json.dumps([0.0] * 5))
        assert not zero["successful"] and "q" in zero["reason"]
        g.wait_sim_time(g.sim_time() + 0.5)
        g.procs["plant"].send_signal(signal.SIGINT)
        assert g.procs["plant"].wait(timeout=20) == 0
        g.procs["recorder"].send_signal(signal.SIGINT)
        assert g.procs["recorder"].wait(timeout=20) == 0
    recorded = read_bag(bag)
    states = {stamp_ns(m.msg): joint_state_to_state(m.msg) for m in recorded[tp.JOINT_STATES.name]}
    commands = [(stamp_ns(m.msg), orifice_from_msg(m.msg)[0]) for m in recorded[tp.ORIFICE_COMMAND.name]]
    old = make_controller("skyhook", load_params())
    new = make_controller("skyhook", with_overrides(load_params(), {"control.skyhook_gain": 3e5}))
    kinds = []
    for ns, areas in commands:
        x = states[ns]
        a_old, a_new = old.command(x).areas_m2, new.command(x).areas_m2
        if a_old == a_new:
            continue  # both laws agree here (e.g. both at a limit): says nothing
        assert areas in (a_old, a_new), ns
        kinds.append(areas == a_new)
    switch = kinds.index(True)
    assert switch > 100 and all(kinds[switch:]) and not any(kinds[:switch]), "commands mix old and new gain"
    assert len(kinds) - switch > 100


def _run_graph_cli(tmp_path, scenario, controller, duration, **extra):
    bag = tmp_path / f"{scenario}_{controller}"
    args = ["susp_ros.run", "--scenario", scenario, "--controller", controller, "--bag", str(bag),
            "--duration", str(duration), "--domain-id", str(next_domain())]
    for k, v in extra.items():
        args += [f"--{k}", str(v)]
    proc = run_cli(*args, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return bag


@pytest.mark.smoke
def test_lockstep_run_equals_offline_engine_and_bag_is_readable_by_others(tmp_path):
    bag = _run_graph_cli(tmp_path, "different_time", "fl_lqr", 0.8)
    cols = bag_columns(bag)
    result, _ = run(load_params(), "different_time", "fl_lqr", duration_s=0.8)
    assert len(cols["t"]) == len(result["t"]) == 801
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], result[name], rtol=0, atol=1e-9, err_msg=name)
    assert np.max(np.abs(result["theta"])) > 1e-3  # the run did something

    # rosbags: every message decodes, counts equal metadata.yaml
    from rosbags.highlevel import AnyReader

    meta = read_bag(bag)
    counts: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts == {t: n for t, n in meta.counts.items() if n}
    assert sum(counts.values()) == meta.message_count
    assert counts[tp.JOINT_STATES.name] == 801
    assert counts[tp.CONFIG.name] == 3  # plant, controller, road: one report each

    # mcap's own ROS 2 decoder
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(next(bag.glob("*.mcap")), "rb") as fh:
        n = sum(1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert n == meta.message_count


def _check_passive_different_time(bag, duration_s: float) -> None:
    """The data of a passive different_time run: nominal areas, right track flat until its bump."""
    p = load_params()
    cols = bag_columns(bag)
    assert len(cols["t"]) == int(round(duration_s * 1000)) + 1
    assert np.all(cols["area_l"] == p.valve.nominal_orifice_area)
    assert np.all(cols["area_r"] == p.valve.nominal_orifice_area)
    t, zl, zr = cols["t"], cols["z_lr"], cols["z_rr"]
    assert np.max(zl[(t > 0.5) & (t < 0.6)]) > 0.5 * p.road.bump_height  # the left wheel's bump
    assert np.all(zr[t < p.road.second_bump_time] == 0.0)  # right track flat until the second bump
    assert np.max(zr) > 0.5 * p.road.bump_height
    assert np.max(np.abs(cols["theta"])) > 1e-3  # a one-sided bump rolls the body


def test_run_cli_bag_names_what_ran_and_data_agree(tmp_path):
    bag = _run_graph_cli(tmp_path, "different_time", "passive", 1.7)
    info = read_bag(bag).metadata["custom_data"]
    assert (info["scenario"], info["controller"], info["mode"], info["duration_requested"]) == (
        "different_time", "passive", "lockstep", "1.7")
    _check_passive_different_time(bag, 1.7)


def test_bag_labels_come_from_the_nodes_not_from_the_label(tmp_path):
    """A recorder told the wrong story: the bag says what the nodes ran."""
    bag = tmp_path / "mislabelled"
    nodes = {spec.name: spec.parameters for spec in graph_spec("different_time", "passive", "lockstep", 1.7, bag)}
    nodes["recorder"]["custom_data"] = "scenario=same_time;controller=fl_lqr;mode=realtime;operator=me"
    with Graph(nodes, next_domain(), monitor=False) as g:
        assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")
        assert g.procs["recorder"].wait(timeout=60) == 0, g.log("recorder")
    info = read_bag(bag).metadata["custom_data"]
    assert info["scenario"] == "different_time" and info["controller"] == "passive" and info["mode"] == "lockstep"
    assert info["operator"] == "me"  # a key the nodes do not report is kept
    assert "disagrees" in g.log("recorder")
    _check_passive_different_time(bag, 1.7)


def test_sigint_to_recorder_leaves_complete_bag(tmp_path):
    bag = tmp_path / "interrupted"
    nodes = {spec.name: spec.parameters for spec in graph_spec("same_time", "passive", "lockstep", 600.0, bag)}
    with Graph(nodes, next_domain()) as g:
        g.wait_sim_time(1.0)
        g.procs["recorder"].send_signal(signal.SIGINT)
        assert g.procs["recorder"].wait(timeout=20) == 0
    meta = read_bag(bag)
    assert meta.message_count > 1000
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        total = sum(1 for _ in reader.messages())
    assert total == meta.message_count == sum(meta.counts.values())


def test_run_refuses_existing_bag_and_bad_scenario(tmp_path):
    bag = tmp_path / "exists"
    bag.mkdir()
    (bag / "keep.txt").write_text("mine")
    domain = str(next_domain())
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--bag", str(bag), "--domain-id", domain)
    assert proc.returncode != 0 and "not empty" in proc.stderr
    assert (bag / "keep.txt").read_text() == "mine"
    proc = run_cli("susp_ros.run", "--scenario", "nowhere", "--bag", str(tmp_path / "a" / "b"), "--domain-id", domain)
    assert proc.returncode != 0 and "nowhere" in proc.stderr
    assert not (tmp_path / "a").exists()  # nothing created before every check passed
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--bag", str(tmp_path / "a" / "b"), "--duration", "1e9",
                   "--domain-id", domain)
    assert proc.returncode == 2 and "GiB" in proc.stderr and "--duration" in proc.stderr, proc.stderr
    assert not (tmp_path / "a").exists()


def _messages_by_topic(bag) -> dict[str, list[bytes]]:
    from mcap.reader import make_reader

    out: dict[str, list[bytes]] = {}
    for path in read_bag(bag).files:
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                out.setdefault(channel.topic, []).append(bytes(message.data))
    return out


def _record_replay(source, replay, player: dict, before_play=None) -> None:
    """Play ``source`` with ``player`` parameters to a recorder writing ``replay``, on a domain of
    their own. The replayed /diagnostics carry the plant's "run complete" with its counts: the
    recorder closes the bag by itself once it holds all of them. ``before_play(env)`` runs once
    the recorder is started."""
    env = cli_env(ros_env(next_domain()))
    rec = subprocess.Popen(
        node_command("recorder", default_config_path(), {"bag": str(replay)}),
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )
    try:
        if before_play is not None:
            before_play(env)
        play = subprocess.run(
            node_command("player", default_config_path(), {"bag": str(source), **player}),
            env=env, capture_output=True, text=True, timeout=120,
        )
        assert play.returncode == 0, play.stdout + play.stderr
        assert rec.wait(timeout=60) == 0
    finally:
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=20)


def test_three_recorded_replays_each_hold_every_message(tmp_path):
    source = _run_graph_cli(tmp_path, "same_time", "passive", 0.3)
    original = _messages_by_topic(source)
    assert set(original) >= {t.name for t in tp.ALL_TOPICS}
    for i in range(3):
        replay = tmp_path / f"replayed_{i}"
        _record_replay(source, replay, {"rate": 0.0, "min_subscribers": 1})
        again = _messages_by_topic(replay)
        for topic, messages in original.items():
            assert again.get(topic) == messages, (i, topic, len(again.get(topic, [])), len(messages))
    np.testing.assert_array_equal(bag_columns(replay)["z_b"], bag_columns(source)["z_b"])


def test_player_waits_for_a_subscriber_that_was_there_first(tmp_path):
    """min_subscribers 0 and an `echo` started first: it still gets the first message."""
    source = _run_graph_cli(tmp_path, "same_time", "passive", 0.2)
    replay = tmp_path / "replayed"

    def recorder_is_up(env) -> None:
        assert wait_for(lambda: probe(env, "nodes", "1") == ["recorder"], 60)

    _record_replay(source, replay, {"rate": 0.0}, before_play=recorder_is_up)
    assert _messages_by_topic(replay)[tp.CLOCK.name] == _messages_by_topic(source)[tp.CLOCK.name]


def test_player_without_subscribers_gives_up_with_a_clear_error(tmp_path):
    source = _run_graph_cli(tmp_path, "same_time", "passive", 0.1)
    env = cli_env(ros_env(next_domain()))
    play = subprocess.run(
        node_command("player", default_config_path(),
                     {"bag": str(source), "min_subscribers": 1, "startup_timeout": 3.0}),
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert play.returncode == 2, play.stdout + play.stderr
    errors = [ln for ln in play.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "gave up" in errors[0] and tp.CLOCK.name in errors[0], play.stderr
    assert "Traceback" not in play.stderr
    assert any("[player]: waiting" in ln for ln in play.stderr.splitlines())  # it said so while it waited


def test_plant_without_a_graph_says_what_it_waits_for_and_gives_up():
    env = cli_env(ros_env(next_domain()))
    proc = subprocess.run(
        [sys.executable, "-m", "susp_ros.ros.nodes.plant", "--ros-args", "--params-file", CONFIG,
         "-p", "startup_timeout:=3.0"],
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "gave up" in err[0] and "controller" in err[0] and "road" in err[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert any("[plant]: waiting" in ln for ln in proc.stderr.splitlines())  # it said so while it waited
