"""Node tests: real processes on an isolated domain, the loopback DDS profile, bags checked by others' tools."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, cli_env, next_domain, run_cli, wait_for

from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.core.experiment import run
from susp_ros.core.params import default_config_path, load_params
from susp_ros.core.simulate import CSV_COLUMNS
from susp_ros.ros import topics as tp
from susp_ros.ros.env import ros_env
from susp_ros.run import node_command

pytestmark = pytest.mark.ros
PROBE = Path(__file__).with_name("graph_probe.py")


class Graph:
    """Nodes started as separate processes on one domain; everything is killed on exit."""

    def __init__(self, nodes: dict[str, dict], domain: int) -> None:
        self.domain = domain
        self.env = cli_env(ros_env(domain))
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs = Path(tempfile.mkdtemp(prefix="susp_graph_"))
        for name, overrides in nodes.items():
            self.start(name, overrides)

    def start(self, name: str, overrides: dict) -> subprocess.Popen:
        log = open(self.logs / f"{name}.log", "a")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen(
            node_command(name, default_config_path(), overrides), env=self.env, cwd=ROOT,
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text()

    def probe(self, *args: str, timeout: float = 60.0) -> object:
        out = subprocess.run(
            [sys.executable, str(PROBE), *args], env=self.env, capture_output=True, text=True, timeout=timeout
        )
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


LONG_RUN = {"duration": 600.0}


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
        # weights: a valid change recomputes the gain; invalid ones are refused with a reason
        ok = g.probe("set-param", "/controller", "control.q", json.dumps([2e6, 1e6, 1e5, 1.0, 1.0]))
        assert ok["successful"], ok
        assert "LQR gain recomputed" in g.log("controller") or wait_for(
            lambda: "LQR gain recomputed" in g.log("controller"), 5
        )
        neg = g.probe("set-param", "/controller", "control.q", json.dumps([-1.0, 1.0, 1.0, 1.0, 1.0]))
        assert not neg["successful"] and "control.q" in neg["reason"]
        short = g.probe("set-param", "/controller", "control.r", json.dumps([1.0]))
        assert not short["successful"] and "control.r" in short["reason"]
        wrong_type = g.probe("set-param", "/controller", "vehicle.body_mass", json.dumps("heavy"))
        assert not wrong_type["successful"] and "vehicle.body_mass" in wrong_type["reason"]
        out_of_range = g.probe("set-param", "/controller", "control.hybrid_alpha", json.dumps(1.5))
        assert not out_of_range["successful"]
        assert g.probe("get-param", "/controller", "control.q") == [2e6, 1e6, 1e5, 1.0, 1.0]
        plant_change = g.probe("set-param", "/plant", "vehicle.body_mass", json.dumps(9000.0))
        assert not plant_change["successful"] and plant_change["reason"]
        for proc in g.procs.values():
            assert proc.poll() is None  # nothing crashed


def _run_graph_cli(tmp_path, scenario, controller, duration, **extra):
    bag = tmp_path / f"{scenario}_{controller}"
    args = ["susp_ros.run", "--scenario", scenario, "--controller", controller, "--bag", str(bag),
            "--duration", str(duration), "--domain-id", str(next_domain())]  # fmt: skip
    for k, v in extra.items():
        args += [f"--{k}", str(v)]
    proc = run_cli(*args, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return bag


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

    # mcap's own ROS 2 decoder
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(next(bag.glob("*.mcap")), "rb") as fh:
        n = sum(1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert n == meta.message_count


def test_sigint_to_recorder_leaves_complete_bag(tmp_path):
    bag = tmp_path / "interrupted"
    nodes = {
        "recorder": {"bag": str(bag)},
        "road": {"scenario": "same_time", "min_subscribers": 2},
        "controller": {"controller_type": "passive", "min_subscribers": 2},
        "plant": {**LONG_RUN, "min_subscribers": 1},
    }
    with Graph(nodes, next_domain()) as g:
        assert wait_for(lambda: "progress t=1.000" in g.log("plant"), 60), g.log("plant")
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
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--bag", str(bag), "--domain-id", "231")
    assert proc.returncode != 0 and "not empty" in proc.stderr
    assert (bag / "keep.txt").read_text() == "mine"
    proc = run_cli("susp_ros.run", "--scenario", "nowhere", "--bag", str(tmp_path / "b"), "--domain-id", "231")
    assert proc.returncode != 0 and "nowhere" in proc.stderr
    assert not (tmp_path / "b").exists()


def test_player_replays_bag_on_original_topics(tmp_path):
    bag = _run_graph_cli(tmp_path, "same_time", "passive", 0.3)
    domain = next_domain()
    env = cli_env(ros_env(domain))
    replay = tmp_path / "replayed"
    # The replayed /diagnostics carry the plant's "run complete" with its counts: the recorder
    # closes the bag by itself once it holds all of them.
    rec = subprocess.Popen(
        node_command("recorder", default_config_path(), {"bag": str(replay)}),
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        play = subprocess.run(
            node_command("player", default_config_path(), {"bag": str(bag), "rate": 0.0, "min_subscribers": 1}),
            env=env, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert play.returncode == 0, play.stdout + play.stderr
        assert rec.wait(timeout=60) == 0
    finally:
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=20)
    original, again = read_bag(bag), read_bag(replay)
    for topic in (tp.CLOCK.name, tp.JOINT_STATES.name, tp.ROAD.name):
        assert again.counts[topic] == original.counts[topic], topic
    np.testing.assert_array_equal(bag_columns(replay)["z_b"], bag_columns(bag)["z_b"])
