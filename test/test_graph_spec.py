"""The one source of graph wiring: graph_spec, its -p arguments, and the launch file built on it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import yaml
from helpers import ROOT

from susp_ros.errors import InputError
from susp_ros.ros.runtime.cpus import allowed_cpus, check_cpu, graph_cpus
from susp_ros.ros.spec import LOOKAHEAD, NODE_ORDER, graph_spec, ros_args


def test_graph_spec_wires_the_request_into_the_nodes_that_use_it():
    nodes = {n.name: n.parameters for n in graph_spec("different_time", "passive", "realtime", 2.0, "/tmp/b")}
    assert list(nodes) == list(NODE_ORDER)
    assert nodes["road"]["scenario"] == "different_time"
    assert nodes["controller"]["controller_type"] == "passive"
    assert nodes["plant"]["mode"] == "realtime" and nodes["plant"]["duration"] == 2.0
    assert nodes["recorder"]["bag"] == "/tmp/b"
    # the recorder is one more subscriber of everything; realtime sends road ahead
    assert nodes["plant"]["min_subscribers"] == 1 and nodes["controller"]["min_subscribers"] == 2
    assert nodes["road"]["min_subscribers"] == 2 and nodes["road"]["ahead_periods"] > 1
    # the label is never handed to the recorder: it takes it from the nodes
    assert "custom_data" not in nodes["recorder"]


def test_graph_spec_without_bag_has_no_recorder_and_no_extra_subscribers():
    nodes = {n.name: n.parameters for n in graph_spec("same_time", "fl_lqr", "lockstep", "0", None)}
    assert list(nodes) == ["road", "controller", "plant"]
    assert nodes["plant"]["min_subscribers"] == 0 and nodes["controller"]["min_subscribers"] == 1
    assert nodes["road"]["ahead_periods"] == LOOKAHEAD["lockstep"] and nodes["plant"]["duration"] == 0.0


def test_cpus_auto_gives_the_control_loop_and_the_recording_a_cpu_each():
    assert graph_cpus("auto", frozenset({0, 1})) == {"plant": 0, "controller": 0, "recorder": 1, "road": 1,
                                                     "player": 1}
    assert graph_cpus("auto", frozenset({7, 2, 5}))["plant"] == 2 and graph_cpus("auto", frozenset({7, 2, 5}))[
        "road"] == 5
    assert graph_cpus("auto", frozenset({3})) == {} and graph_cpus("off", frozenset({0, 1})) == {}
    nodes = {n.name: n.parameters for n in graph_spec("same_time", "fl_lqr", "lockstep", 1.0, "/tmp/b", cpus="off")}
    assert all("cpu" not in p for p in nodes.values())
    with pytest.raises(InputError, match="cpus"):
        graph_spec("same_time", "fl_lqr", "lockstep", 1.0, None, cpus="all")


@pytest.mark.skipif(len(allowed_cpus()) < 2, reason="this process may use one CPU: the default pins nothing")
def test_default_pins_on_this_machine():
    nodes = {n.name: n.parameters for n in graph_spec("same_time", "fl_lqr", "lockstep", 1.0, "/tmp/b")}
    first, second = sorted(allowed_cpus())[:2]
    assert nodes["plant"]["cpu"] == nodes["controller"]["cpu"] == first
    assert nodes["recorder"]["cpu"] == nodes["road"]["cpu"] == second


def test_cpu_rule():
    assert check_cpu(-1) is None  # the OS decides
    assert check_cpu(min(allowed_cpus())) is None
    assert "not one this process may use" in check_cpu(4095)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("same_time", "fl_lqr", "fast", 1.0), "mode"),
        (("same_time", "fl_lqr", "lockstep", "soon"), "duration"),
        (("same_time", "fl_lqr", "lockstep", -1.0), "duration"),
        (("same_time", "fl_lqr", "lockstep", float("nan")), "duration"),
        (("", "fl_lqr", "lockstep", 1.0), "scenario"),
        (("same_time", "", "lockstep", 1.0), "controller"),
    ],
)
def test_graph_spec_refuses_bad_requests_naming_them(args, needle):
    with pytest.raises(InputError, match=needle):
        graph_spec(*args)


def test_ros_args_round_trip_through_yaml_like_rcl():
    """rcl parses each -p value as YAML: what we write must come back as the same value and type."""
    import yaml

    params = {"scenario": "iso8608:C:1", "mode": "lockstep", "duration": 2.0, "whole": 2.0 ** 40, "n": 3,
              "flag": True, "bag": "/tmp/a b/c", "word": "yes", "number_text": "1.5", "empty": "",
              "label": "scenario=x;controller=y", "q": [1.0, 2.5e9]}
    args = ros_args(params)
    assert args[0::2] == ["-p"] * len(params)
    for item in args[1::2]:
        name, _, text = item.partition(":=")
        value = yaml.safe_load(text) if text != "''" else ""
        assert value == params[name] and type(value) is type(params[name]), (item, value)


def _params_files(node, context) -> list[str]:
    """The ``--params-file`` arguments launch_ros puts on a node's command line, in order.

    Read from the public ``ExecuteProcess.cmd`` once launch_ros has expanded the node's parameters
    (``_perform_substitutions``, the first step of ``Node.execute``, which launch_ros offers no
    public way to run alone; the rest of ``execute`` would start the process).
    """
    from launch.substitutions import TextSubstitution

    node._perform_substitutions(context)
    words = ["".join(sub.perform(context) if isinstance(sub, TextSubstitution) else "\0" for sub in item)
             for item in node.cmd]
    return [words[i + 1] for i, word in enumerate(words[:-1]) if word == "--params-file"]


def _launch_module():
    spec = importlib.util.spec_from_file_location("suspension_launch", ROOT / "launch" / "suspension.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(
    importlib.util.find_spec("launch_ros") is None,
    reason="launch_ros is not importable (ROS 2 launch is not on PyPI; with a system ROS 2 or a source "
    "install of launch/launch_ros this test runs)",
)
def test_launch_file_starts_graph_spec_nodes_with_names_and_the_arguments():
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    from launch import LaunchContext

    description = _launch_module().generate_launch_description()
    declared = {a.name: a for a in description.entities if isinstance(a, DeclareLaunchArgument)}
    assert {"scenario", "controller", "mode", "duration", "bag"} <= set(declared)
    assert all(a.description for a in declared.values())  # for --show-args
    context = LaunchContext()
    args = {"scenario": "different_time", "controller": "passive", "mode": "realtime", "duration": "2.0",
            "bag": "/tmp/launch_bag", "custom_data": "", "params_file": str(ROOT / "config" / "params.yaml"),
            "cpus": "auto"}
    context.launch_configurations.update(args)
    opaque = next(a for a in description.entities if isinstance(a, OpaqueFunction))
    nodes = [a for a in opaque.execute(context) if isinstance(a, Node)]
    want = {n.name: n.parameters for n in graph_spec("different_time", "passive", "realtime", "2.0", "/tmp/launch_bag")}
    assert len(nodes) == len(want)
    run_ids = set()
    for node in nodes:
        files = _params_files(node, context)
        try:
            sections = [yaml.safe_load(Path(p).read_text()) for p in files]
        finally:
            for p in files[1:]:  # the temporary files launch_ros writes for the dicts
                Path(p).unlink(missing_ok=True)
        assert files[0] == args["params_file"]  # the shared model file first ...
        name = node.node_name.removeprefix("/")
        # ... then the node's own parameters under its name (not /**), so they outrank the file
        given = dict(sections[1][f"/{name}"]["ros__parameters"])
        run_ids.add(given.pop("run_id"))
        assert {f"/{name}": {"ros__parameters": given}} == {
            f"/{name}": {"ros__parameters": {k: v for k, v in want[name].items() if k != "run_id"}}}, (name, given)
    assert sorted(n.node_name.removeprefix("/") for n in nodes) == sorted(want)
    assert len(run_ids) == 1  # one run id for every node of the launch


# -- every argument checked before any node starts; "no recorder"; one run id --------------------


def test_graph_spec_gives_every_node_the_runs_id_and_none_means_no_recorder():
    nodes = graph_spec("same_time", "passive", "lockstep", 1.0, "/tmp/b")
    run_ids = {n.parameters["run_id"] for n in nodes}
    assert len(run_ids) == 1 and next(iter(run_ids)).isalnum()
    assert graph_spec("same_time", "passive", "lockstep", 1.0, "/tmp/b")[0].parameters["run_id"] not in run_ids
    assert {n.parameters["run_id"] for n in graph_spec("same_time", "passive", run_id="abc123")} == {"abc123"}
    assert [n.name for n in graph_spec("same_time", "passive", "lockstep", 1.0, "none")] == ["road", "controller",
                                                                                              "plant"]
    with pytest.raises(InputError, match="run_id"):
        graph_spec("same_time", "passive", run_id="a b")


def test_check_request_refuses_every_bad_argument_before_anything_is_made(tmp_path):
    from susp_ros.errors import UserError
    from susp_ros.model.params import load_params
    from susp_ros.ros.spec import check_request

    params = load_params()
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("mine")
    assert check_request(params, "same_time", "passive", "lockstep", 0.0, "none") == (params.road.duration, None)
    assert check_request(params, "same_time", "passive", "realtime", "2.5", tmp_path / "a" / "b") == (
        2.5, tmp_path / "a" / "b")
    for args, needle in (
        (("same_time", "nonsense"), "controller: must be one of"),
        (("bogus", "passive"), "bogus"),
        (("same_time", "passive", "fast"), "mode: must be one of"),
        (("same_time", "passive", "lockstep", "soon"), "duration"),
        (("same_time", "passive", "lockstep", -1.0), "duration"),
        (("same_time", "passive", "lockstep", 1.0, ""), "none"),
        (("same_time", "passive", "lockstep", 1.0, full), "not empty"),
        (("same_time", "passive", "lockstep", 1e9, tmp_path / "big"), "GiB"),
    ):
        with pytest.raises((InputError, UserError)) as err:
            check_request(params, *args)
        assert needle in str(err.value) and "\n" not in str(err.value), (args, str(err.value))
    with pytest.raises(InputError, match="--controller"):
        check_request(params, "same_time", "nonsense", prefix="--")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]  # nothing created


@pytest.mark.ros
def test_run_without_recorder_and_with_a_bad_request(tmp_path):
    from helpers import assert_one_line_error, next_domain, run_cli

    domain = str(next_domain())
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--controller", "passive", "--bag", "none",
                   "--duration", "0.05", "--domain-id", domain, "--cpus", "off", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "status ok" in proc.stderr and list(tmp_path.iterdir()) == []
    for args, needle in ((("--scenario", "bogus"), "bogus"), (("--scenario", "same_time", "--bag", ""), "none")):
        bag = ["--bag", str(tmp_path / "b")] if "--bag" not in args else []
        proc = run_cli("susp_ros.run", *args, *bag, "--domain-id", domain, cwd=tmp_path)
        assert proc.returncode == 2
        assert_one_line_error(proc, needle)
    assert list(tmp_path.iterdir()) == []


def _children(pid: int) -> dict[str, int]:
    """{node: pid} of the node processes ``pid`` started (``-m susp_ros.ros.nodes.<node>``)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"-m" in cmd:
            module = cmd[cmd.index(b"-m") + 1].decode()
            out[module.removeprefix("susp_ros.ros.nodes.")] = int(entry.name)
    return out


@pytest.mark.ros
def test_run_names_the_node_that_died_first(tmp_path):
    """A road SIGKILLed mid-run: run blames the road, and gives the plant the time its shutdown waits
    for the dead road's acknowledgements (node_main.SHUTDOWN_ACK_WAIT_S), so the plant ends cleanly."""
    import contextlib
    import os
    import signal
    import subprocess
    import sys

    from helpers import cli_env, next_domain, wait_for

    from susp_ros.apps.run import STOP_GRACE_S
    from susp_ros.ros.runtime.node_main import SHUTDOWN_ACK_WAIT_S

    assert STOP_GRACE_S > SHUTDOWN_ACK_WAIT_S
    bag = tmp_path / "bag"
    run = subprocess.Popen([sys.executable, "-m", "susp_ros.run", "--scenario", "same_time", "--controller", "passive",
                            "--bag", str(bag), "--duration", "600", "--domain-id", str(next_domain())],
                           env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: len(_children(run.pid)) == 4 or run.poll() is not None, 60), _children(run.pid)
        # the run is under way once the bag's file holds data
        assert wait_for(lambda: any(p.stat().st_size > 100_000 for p in bag.glob("*.mcap")), 120)
        os.kill(_children(run.pid)["road"], signal.SIGKILL)
        _, err = run.communicate(timeout=STOP_GRACE_S * 3 + 60)
    finally:
        if run.poll() is None:
            left = _children(run.pid)  # the nodes run in sessions of their own: a kill of run leaves them
            run.kill()
            run.wait()
            for pid in left.values():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
    assert run.returncode == 1, err
    assert "[run] node road failed first (exit -9 (SIGKILL))" in err, err
    assert "node plant exited" not in err, err


@pytest.mark.skipif(importlib.util.find_spec("launch_ros") is None, reason="launch_ros is not importable")
def test_launch_file_checks_every_argument_before_any_node_and_ends_on_a_node_failure(tmp_path):
    """Bad arguments: the launch description raises its one line before any node is made (launch
    prints it and exits 1); a node that fails while the run goes on raises too, naming it."""
    from launch.actions import OpaqueFunction, RegisterEventHandler
    from launch_ros.actions import Node

    from launch import LaunchContext

    module = _launch_module()
    description = module.generate_launch_description()
    opaque = next(a for a in description.entities if isinstance(a, OpaqueFunction))
    good = {"scenario": "same_time", "controller": "passive", "mode": "lockstep", "duration": "1.0",
            "bag": str(tmp_path / "bag"), "custom_data": "", "params_file": str(ROOT / "config" / "params.yaml"),
            "cpus": "off"}
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("mine")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("/**:\n  ros__parameters: {vehicle: [1,\n")
    for change, needle in (({"controller": "nonsense"}, "controller"), ({"scenario": "bogus"}, "bogus"),
                           ({"mode": "fast"}, "mode"), ({"duration": "soon"}, "duration"),
                           ({"params_file": "/no/such.yaml"}, "/no/such.yaml"),
                           ({"params_file": str(bad_yaml)}, "malformed YAML"), ({"bag": str(full)}, "not empty"),
                           ({"bag": ""}, "none")):
        context = LaunchContext()
        context.launch_configurations.update({**good, **change})
        with pytest.raises(Exception) as err:  # noqa: PT011 - launch prints any exception as its error line
            opaque.execute(context)
        assert needle in str(err.value) and "\n" not in str(err.value), (change, str(err.value))
    context = LaunchContext()
    context.launch_configurations.update({**good, "bag": "none"})
    actions = opaque.execute(context)
    nodes = [a for a in actions if isinstance(a, Node)]
    for node in nodes:
        for path in _params_files(node, context)[1:]:  # (expands the node; the files launch_ros wrote)
            Path(path).unlink(missing_ok=True)
    assert sorted(n.node_name.removeprefix("/") for n in nodes) == ["controller", "plant", "road"]  # no recorder
    handlers = [a for a in actions if isinstance(a, RegisterEventHandler)]
    assert len(handlers) == len(nodes) + 1  # one per node, and the end of the run

    class Exited:
        returncode = 2

    with pytest.raises(module.NodeFailed, match="node controller exited with code 2"):
        module._ended("controller", Exited(), LaunchContext())
    Exited.returncode = 0
    assert module._ended("road", Exited(), LaunchContext()) is None


def test_a_law_the_graph_cannot_run_as_itself_is_refused_not_run_in_another_form(monkeypatch):
    """A law in OFFLINE_ONLY is refused by the graph (run, launch) in one line instead of running in
    another form under its name; none is today: every law runs on the graph, the laws that read the
    road ahead included (their road node sends far enough ahead for them)."""
    import susp_ros.control as control
    from susp_ros.control import CONTROLLERS, OFFLINE_ONLY, ROS_CONTROLLERS, reads_road_ahead
    from susp_ros.model.params import load_params
    from susp_ros.ros.nodes.controller import NODE_PARAMS
    from susp_ros.ros.spec import LOOKAHEAD, check_request, road_ahead_of

    assert OFFLINE_ONLY == () and set(ROS_CONTROLLERS) == set(CONTROLLERS)
    readers = [name for name, cls in CONTROLLERS.items() if reads_road_ahead(cls)]
    assert "preview_lqr" in readers and "fl_lqr" not in readers
    rule = next(p for p in NODE_PARAMS if p.name == "controller_type").rule
    params = load_params()
    horizon_key = {"preview_lqr": "preview_horizon", "preview_hybrid": "ph_horizon", "preview_mpc": "mpc_horizon"}
    assert set(readers) == set(horizon_key)
    for name in readers:
        rule.check("controller_type", name)
        check_request(params, "same_time", name, prefix="--")
        n = road_ahead_of(name, params)
        assert n == int(round(getattr(params.control, horizon_key[name]) * params.sim.control_rate)) > 0
        for mode in ("lockstep", "realtime"):
            specs = graph_spec("same_time", name, mode, bag="/tmp/b", params=params)
            road = {s.name: s.parameters for s in specs}["road"]
            assert road["ahead_periods"] == LOOKAHEAD[mode] + n
            assert road["min_subscribers"] == 3  # plant, recorder and the controller, which reads it
    # the mechanism: a law put in OFFLINE_ONLY is refused by run and launch in one line naming the argument
    monkeypatch.setattr(control, "OFFLINE_ONLY", ("preview_lqr",))
    with pytest.raises(InputError, match="--controller: 'preview_lqr' cannot run on the ROS graph") as err:
        check_request(params, "same_time", "preview_lqr", prefix="--")
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="controller: "):
        graph_spec("same_time", "preview_lqr")
    check_request(params, "same_time", "fl_lqr", prefix="--")
    for name in ROS_CONTROLLERS:
        rule.check("controller_type", name)
