"""The composed graph (``run --composed``, ``ros2 run susp_ros graph``, ``composed:=true``): the same
nodes in one process and one executor, indistinguishable from the separate processes on the graph
and in the bag; its parameter rules; Ctrl-C; an external controller driving a composed plant."""

from __future__ import annotations

import importlib.util
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import ROOT, assert_one_line_error, cli_env, next_domain, probe, wait_for

from susp_ros.apps.run import process_command
from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.params import default_config_path, load_params
from susp_ros.ros.runtime.env import ros_env
from susp_ros.ros.spec import GRAPH, graph_processes, graph_spec
from susp_ros.wire import topics as tp

pytestmark = pytest.mark.ros
NODES = ("recorder", "road", "controller", "plant")
CONFIG = str(default_config_path())
# Topics whose messages carry wall-clock values (latencies, wall_s) or the run's own id: equal in
# count between two runs, not in content.
WALL_TOPICS = (tp.DIAGNOSTICS.name, tp.CONFIG.name)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a background job inherits SIGINT ignored


def _run(bag: Path, duration: float, *extra: str, controller: str = "fl_lqr") -> subprocess.Popen:
    """``python -m susp_ros.run`` on a domain of its own (SIGINT at its default, as in a terminal)."""
    args = [sys.executable, "-m", "susp_ros.run", "--scenario", "different_time", "--controller", controller,
            "--bag", str(bag), "--duration", str(duration), "--domain-id", str(next_domain()), *extra]
    return subprocess.Popen(args, cwd=ROOT, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)


def _finish(proc: subprocess.Popen, timeout: float = 300) -> str:
    try:
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return err


def _messages(bag: Path) -> dict[str, list[bytes]]:
    from mcap.reader import make_reader

    out: dict[str, list[bytes]] = {}
    for path in read_bag(bag).files:
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                out.setdefault(channel.topic, []).append(bytes(message.data))
    return out


@pytest.mark.smoke
def test_composed_lockstep_bag_equals_the_separate_processes_and_the_offline_engine(tmp_path):
    duration = 0.8
    runs = {"separate": _run(tmp_path / "separate", duration), "composed": _run(tmp_path / "composed", duration,
                                                                                "--composed")}
    for name, proc in runs.items():
        err = _finish(proc)
        assert proc.returncode == 0, (name, err)
    assert "composed" in err  # the run says which it was
    offline, _ = run(load_params(), "different_time", "fl_lqr", duration_s=duration)
    cols = bag_columns(tmp_path / "composed")
    assert len(cols["t"]) == len(offline["t"]) == 801
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], offline[name], rtol=0, atol=1e-9, err_msg=name)
    assert np.max(np.abs(offline["theta"])) > 1e-3  # the run did something
    separate, composed = _messages(tmp_path / "separate"), _messages(tmp_path / "composed")
    assert set(separate) == set(composed) >= {t.name for t in tp.ALL_TOPICS}
    for topic in separate:
        assert len(separate[topic]) == len(composed[topic]), topic
        if topic not in WALL_TOPICS:  # every data message the same, byte for byte
            assert separate[topic] == composed[topic], topic
    label = {k: v for k, v in recorded_label(read_bag(tmp_path / "composed")).items() if k != "run_id"}
    assert label == {k: v for k, v in recorded_label(read_bag(tmp_path / "separate")).items() if k != "run_id"}
    assert label["status"] == "complete" and label["controller"] == "fl_lqr", label


def _without_run_id(surface: dict) -> dict:
    params = {node: {k: v for k, v in values.items() if k not in ("run_id", "bag")}
              for node, values in surface["parameters"].items()}
    return {**surface, "parameters": params}


def test_composed_graph_shows_the_same_surface_and_ctrl_c_leaves_a_complete_bag(tmp_path):
    """Node names, every parameter with its value, topics with types, services, and each node's
    publishers, subscriptions and services: the same in both modes. Then Ctrl-C (SIGINT to run): the
    composed run's bag is closed, every message readable, labelled interrupted at its last state."""
    procs = {"separate": _run(tmp_path / "separate", 600.0), "composed": _run(tmp_path / "composed", 600.0,
                                                                              "--composed")}
    try:
        surfaces = {}
        for name, proc in procs.items():
            # under way (every node made, every topic matched) once its bag holds data
            assert wait_for(lambda name=name: any(p.stat().st_size > 100_000 for p in (tmp_path / name).glob("*.mcap"))
                            or procs[name].poll() is not None, 120)
            domain = proc.args[proc.args.index("--domain-id") + 1]
            surfaces[name] = probe(cli_env(ros_env(int(domain))), "surface", *NODES, timeout=120)
            params = surfaces[name]["parameters"]
            assert params["recorder"]["bag"] == str((tmp_path / name).resolve())
            assert len({params[n]["run_id"] for n in NODES}) == 1
        separate, composed = (_without_run_id(surfaces[n]) for n in ("separate", "composed"))
        assert sorted(composed["nodes"]) == sorted(NODES)
        assert {t.name: [t.type] for t in tp.ALL_TOPICS}.items() <= composed["topics"].items()
        assert composed["parameters"]["plant"]["vehicle.body_mass"] == load_params().vehicle.body_mass
        assert composed["parameters"]["controller"]["controller_type"] == "fl_lqr"
        assert composed == separate
        # Ctrl-C: the run stops its graph, the recorder last
        bag = tmp_path / "composed"
        procs["composed"].send_signal(signal.SIGINT)
        err = _finish(procs["composed"], timeout=120)
        assert procs["composed"].returncode == 130 and "interrupted" in err, err
        assert "exited with" not in err, err  # the graph process ended cleanly
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                _finish(proc, timeout=120)
    from rosbags.highlevel import AnyReader

    meta = read_bag(bag)
    with AnyReader([bag]) as reader:
        total = sum(1 for _ in reader.messages())
    assert total == meta.message_count == sum(meta.counts.values()) > 1000
    label = recorded_label(meta)
    periods = meta.counts[tp.JOINT_STATES.name]
    assert label["status"] == f"interrupted at t={label['last_stamp']}" and int(label["periods"]) == periods, label
    assert label["controller"] == "fl_lqr" and label["scenario"] == "different_time", label


def test_external_controller_drives_a_composed_plant_and_road(tmp_path):
    """``run --composed --controller external``: plant, road and recorder in one process, the
    example's skyhook in another; the bag equals the offline built-in skyhook."""
    bag = tmp_path / "external"
    graph = _run(bag, 1.0, "--composed", controller="external")
    domain = int(graph.args[graph.args.index("--domain-id") + 1])
    node = subprocess.Popen([sys.executable, str(ROOT / "examples" / "skyhook_node.py"), "config/params.yaml"],
                            cwd=ROOT, env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        err = _finish(graph)
        node_out, _ = node.communicate(timeout=30)  # it leaves by itself once the plant has left
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()
    assert graph.returncode == 0, err
    assert node.returncode == 0 and "plant has left" in node_out, node_out
    label = recorded_label(read_bag(bag))
    assert label["controller"] == "external" and label["controller_node"] == "/skyhook_example", label
    assert label["status"] == "complete" and label["periods"] == "1001", label
    cols = bag_columns(bag)
    builtin, _ = run(load_params(), "different_time", "skyhook", duration_s=1.0)
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], builtin[name], rtol=0, atol=1e-9, err_msg=name)
    assert not np.any(cols["fallback"])


def _graph(*args: str) -> list[str]:
    return [sys.executable, "-m", "susp_ros.ros.nodes.composed", *args]


def test_graph_executable_parameter_rules(tmp_path):
    """Per node: a params file's node section and ``-p node:name:=value``; ``-p name:=value`` goes to
    every node that has it. Refused in one line, exit 2, nothing written: a -p no node takes, a node
    prefix or section naming no node of the process, a section key its node lacks, a value its node
    refuses, a wrong --nodes."""
    sections = tmp_path / "nodes.yaml"
    road_section = {"scenario": "iso8608:C:2", "samples_per_message": 7}
    sections.write_text(yaml.safe_dump({"road": {"ros__parameters": road_section},
                                        "controller": {"ros__parameters": {"controller_type": "skyhook"}}}))
    env = cli_env(ros_env(next_domain()))
    cmd = _graph("--nodes", "road,controller", "--ros-args", "--params-file", CONFIG, "--params-file", str(sections),
                 "-p", "controller:min_subscribers:=3", "-p", "startup_timeout:=0.0")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        params = probe(env, "surface", "road", "controller")["parameters"]
        road, controller = params["road"], params["controller"]
        assert (road["scenario"], road["samples_per_message"]) == ("iso8608:C:2", 7)
        assert controller["controller_type"] == "skyhook"
        assert controller["min_subscribers"] == 3 and road["min_subscribers"] == 1  # the -p was the controller's
        assert road["startup_timeout"] == controller["startup_timeout"] == 0.0  # the -p without prefix: both
        assert road["vehicle.body_mass"] == controller["vehicle.body_mass"] == load_params().vehicle.body_mass
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    typo = tmp_path / "typo.yaml"
    typo.write_text(yaml.safe_dump({"raod": {"ros__parameters": {"scenario": "same_time"}}}))
    wrong_key = tmp_path / "wrong_key.yaml"
    wrong_key.write_text(yaml.safe_dump({"road": {"ros__parameters": {"scenaro": "same_time"}}}))
    bag = tmp_path / "new" / "bag"
    for args, needles in (
        (("--nodes", "road,nonsense"), ("--nodes", "nonsense")),
        (("--nodes", "recorder,road", "--ros-args", "--params-file", CONFIG, "-p", f"recorder:bag:={bag}",
          "-p", "nosuch:=1"), ("nosuch", "recorder, road")),
        (("--nodes", "road", "--ros-args", "--params-file", CONFIG, "-p", "plant:mode:=realtime"),
         ("plant:mode", "no node plant")),
        (("--nodes", "road", "--ros-args", "--params-file", CONFIG, "-p", "road:scenario:=nowhere"), ("nowhere",)),
        (("--nodes", "road", "--ros-args", "--params-file", CONFIG, "--params-file", str(typo)), ("raod", "no node")),
        (("--nodes", "road", "--ros-args", "--params-file", CONFIG, "--params-file", str(wrong_key)),
         ("scenaro", "road has no parameter")),
    ):
        out = subprocess.run(_graph(*args), env=env, capture_output=True, text=True, timeout=120)
        assert out.returncode == 2, (args, out.stderr)
        assert_one_line_error(out, *needles)
    assert not (tmp_path / "new").exists()  # the recorder made before the refusal left nothing


def test_composed_process_and_its_command_line():
    """One ``graph`` process for every node of the run, each node's parameters prefixed with its name."""
    nodes = graph_spec("different_time", "fl_lqr", "lockstep", 2.0, "/tmp/b", run_id="abc123")
    (process,) = graph_processes(nodes, composed=True)
    assert process.name == GRAPH and process.node_names == NODES
    cmd = process_command(process, Path(CONFIG))
    assert cmd[cmd.index("--nodes") + 1] == ",".join(NODES) and cmd.index("--nodes") < cmd.index("--ros-args")
    given = [cmd[i + 1] for i, word in enumerate(cmd) if word == "-p"]
    assert len(given) == sum(len(n.parameters) for n in nodes)
    for item in ("plant:mode:=lockstep", "plant:duration:=2.0", "road:scenario:=different_time",
                 "controller:controller_type:=fl_lqr", "recorder:bag:=/tmp/b", "plant:run_id:=abc123"):
        assert item in given, (item, given)
    assert [p.name for p in graph_processes(nodes)] == list(NODES)  # separate: one process per node


@pytest.mark.skipif(
    importlib.util.find_spec("launch_ros") is None,
    reason="launch_ros is not importable (ROS 2 launch is not on PyPI; with a system ROS 2 or a source "
    "install of launch/launch_ros this test runs)",
)
def test_launch_composed_starts_one_graph_process_with_every_nodes_parameters():
    from launch.actions import OpaqueFunction
    from launch_ros.actions import Node

    from launch import LaunchContext

    spec = importlib.util.spec_from_file_location("suspension_launch", ROOT / "launch" / "suspension.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    context = LaunchContext()
    context.launch_configurations.update({"scenario": "different_time", "controller": "passive", "mode": "lockstep",
                                          "duration": "2.0", "bag": "/tmp/launch_bag", "params_file": CONFIG,
                                          "cpus": "off", "composed": "true"})
    opaque = next(a for a in module.generate_launch_description().entities if isinstance(a, OpaqueFunction))
    (node,) = [a for a in opaque.execute(context) if isinstance(a, Node)]
    assert node.node_executable == GRAPH
    node._perform_substitutions(context)  # (as test_graph_spec reads a node's command line)
    words = ["".join(s.perform(context) for s in item) for item in node.cmd[1:]]  # (cmd[0]: the installed path)
    assert words[words.index("--nodes") + 1] == ",".join(NODES)
    given = {words[i + 1].split(":=")[0] for i, w in enumerate(words) if w == "-p"}
    assert {"plant:mode", "road:scenario", "controller:controller_type", "recorder:bag"} <= given
    context.launch_configurations["composed"] = "yes"
    with pytest.raises(Exception, match="composed"):  # noqa: PT011 - launch prints any exception as its error line
        opaque.execute(context)


def test_composed_flag_refuses_anything_but_true_or_false():
    from susp_ros.errors import InputError
    from susp_ros.ros.spec import composed_flag

    assert composed_flag("true") and composed_flag("True") and not composed_flag("false") and composed_flag(True)
    with pytest.raises(InputError, match="composed: must be true or false"):
        composed_flag("yes")


def test_run_refuses_composed_with_a_bad_request_before_anything_starts(tmp_path):
    from helpers import run_cli

    proc = run_cli("susp_ros.run", "--scenario", "bogus", "--bag", str(tmp_path / "b"), "--composed",
                   "--domain-id", str(next_domain()))
    assert proc.returncode == 2
    assert_one_line_error(proc, "bogus")
    assert not (tmp_path / "b").exists()
