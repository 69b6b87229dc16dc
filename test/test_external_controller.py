"""A controller of the user's own against the plant (docs/controller.md): the plain-rclpy example
examples/skyhook_node.py beside ``python -m susp_ros.run --controller external``.

The example's skyhook is written from docs/model.md without the package, so its lock-step bag
equalling the offline engine's built-in skyhook (which equals the built-in controller's bag,
test_ros_graph) checks both implementations. A controller that stops answering gets the plant's
documented fail-safe: lost after ``lockstep_wait``, its last command held for ``command_timeout``,
then the nominal (passive) area, flagged ``passive_fallback`` and counted on /diagnostics.
"""

from __future__ import annotations

import ast
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, Graph, cli_env, next_domain

from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.errors import InputError
from susp_ros.model.params import load_params
from susp_ros.ros.runtime.env import ros_env
from susp_ros.wire import topics as tp

EXAMPLE = ROOT / "examples" / "skyhook_node.py"
STOPPING = ROOT / "test" / "stopping_controller_node.py"
PERIOD_S = 1e-3  # sim.control_rate of config/params.yaml: 1 kHz
COMMAND_TIMEOUT_PERIODS = 20  # the plant's command_timeout (0.02 s) in periods


def _run_external(tmp_path, duration: float, controller: list[str]):
    """``run --controller external`` and a controller process on one domain; (bag, run, controller)."""
    domain = next_domain()
    bag = tmp_path / "external"
    args = [sys.executable, "-m", "susp_ros.run", "--scenario", "different_time", "--controller", "external",
            "--bag", str(bag), "--duration", str(duration), "--domain-id", str(domain)]
    graph = subprocess.Popen(args, cwd=ROOT, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = subprocess.Popen([sys.executable, *controller], cwd=ROOT, env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        out, err = graph.communicate(timeout=300)
        node_out, _ = node.communicate(timeout=30)  # it leaves by itself once the plant has left
    finally:
        for proc in (graph, node):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert graph.returncode == 0, err
    assert node.returncode == 0, node_out
    assert "plant has left" in node_out, node_out
    return bag, err


def test_example_imports_no_susp_ros():
    tree = ast.parse(EXAMPLE.read_text())
    modules = {alias.name for n in ast.walk(tree) if isinstance(n, ast.Import) for alias in n.names}
    modules |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not {m for m in modules if m and m.split(".")[0] == "susp_ros"}, modules
    assert "rclpy" in modules


@pytest.mark.ros
def test_external_skyhook_example_equals_builtin_skyhook(tmp_path):
    bag, _ = _run_external(tmp_path, 1.0, [str(EXAMPLE), "config/params.yaml"])
    label = recorded_label(read_bag(bag))
    assert label["controller"] == "external" and label["controller_node"] == "/skyhook_example", label
    assert label["status"] == "complete" and label["periods"] == "1001", label
    cols = bag_columns(bag)
    builtin, _ = run(load_params(), "different_time", "skyhook", duration_s=1.0)
    assert len(cols["t"]) == len(builtin["t"]) == 1001
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], builtin[name], rtol=0, atol=1e-9, err_msg=name)
    assert not np.any(cols["fallback"])
    # the comparison tells laws apart: the areas move over the run, and groundhook's differ
    p = load_params()
    assert np.ptp(cols["area_l"]) > 0.5 * (p.valve.orifice_area_max - p.valve.orifice_area_min)
    other, _ = run(p, "different_time", "groundhook", duration_s=1.0)
    assert np.max(np.abs(cols["area_l"] - other["area_l"])) > 1e-6


@pytest.mark.ros
def test_external_controller_that_stops_answering_gets_the_passive_fallback(tmp_path):
    stop_s, duration = 0.2, 0.4
    bag, _ = _run_external(tmp_path, duration, [str(STOPPING), str(stop_s), "config/params.yaml"])
    cols = bag_columns(bag)
    p = load_params()
    builtin, _ = run(p, "different_time", "skyhook", duration_s=duration)
    k_stop = round(stop_s / PERIOD_S)
    k_passive = k_stop + COMMAND_TIMEOUT_PERIODS  # held while t_k - t_last <= command_timeout
    n = round(duration / PERIOD_S) + 1
    assert len(cols["t"]) == n
    for name in CSV_COLUMNS:  # answered periods: the skyhook's
        np.testing.assert_allclose(cols[name][:k_stop], builtin[name][:k_stop], rtol=0, atol=1e-9, err_msg=name)
    for side in ("area_l", "area_r"):
        assert np.all(cols[side][k_stop:k_passive] == cols[side][k_stop - 1]), side  # the last command, held
        assert np.all(cols[side][k_passive:] == p.valve.nominal_orifice_area), side  # then passive
    assert not np.any(cols["fallback"][:k_passive]) and np.all(cols["fallback"][k_passive:])
    plant = [s for m in read_bag(bag).messages([tp.DIAGNOSTICS.name]) for s in m.msg.status
             if s.name == "susp_ros: plant"]
    messages = [s.message for s in plant]
    assert "controller lost: fail-safe" in messages, messages
    final = {kv.key: kv.value for kv in plant[-1].values}
    assert int(final["fallback_periods"]) == n - k_passive, final
    assert final["controller_lost"] == "True", final


@pytest.mark.ros
def test_recorder_joins_the_state_only_once_it_hears_a_commander(tmp_path):
    """The plant's t_0 waits for the recorder's joint_states subscription: the recorder makes it
    only once it has matched a command publisher, so an external controller's first command
    (sent once the plant matched it) is in the bag even if the recorder discovered it last."""
    with Graph({"recorder": {"bag": str(tmp_path / "bag")}}, next_domain(), monitor=False) as g:
        seen = g.probe("recorder-gate")
    assert seen == {"before": 0, "after": 1}, seen


def test_graph_of_an_external_controller_has_no_controller_node(tmp_path):
    from susp_ros.ros.spec import check_request, graph_spec

    nodes = graph_spec("different_time", "external", "lockstep", 1.0, tmp_path / "bag")
    assert [n.name for n in nodes] == ["recorder", "road", "plant"]
    builtin = graph_spec("different_time", "skyhook", "lockstep", 1.0, tmp_path / "bag")
    assert [n.name for n in builtin] == ["recorder", "road", "controller", "plant"]
    # the plant's and road's wiring does not depend on who commands, but for whose commands the plant applies
    own = ("run_id", "controller_node")
    assert {n.name: {k: v for k, v in n.parameters.items() if k not in own} for n in nodes} == {
        n.name: {k: v for k, v in n.parameters.items() if k not in own} for n in builtin if n.name != "controller"}
    assert nodes[-1].parameters["controller_node"] == "" and builtin[-1].parameters["controller_node"] == "/controller"
    named = graph_spec("different_time", "external", "lockstep", 1.0, None, controller_node="mine")
    assert named[-1].parameters["controller_node"] == "/mine"
    with pytest.raises(InputError, match="controller_node: only with controller external"):
        graph_spec("different_time", "skyhook", "lockstep", 1.0, None, controller_node="/mine")
    with pytest.raises(InputError, match="controller_node: must be a ROS node name"):
        graph_spec("different_time", "external", "lockstep", 1.0, None, controller_node="my node")
    assert check_request(load_params(), "different_time", "external", "lockstep", 1.0, None) == (1.0, None)


def test_label_of_an_external_controller_names_the_commanding_node():
    from susp_ros.bag.labels import with_external_controller

    plant = {"plant": {"mode": "lockstep"}}
    reports, extra = with_external_controller(plant, ["/mine", "/ns/other", "/mine"])
    assert reports["controller"] == {"controller_type": "external"} and extra == {"controller_node": "/mine, /ns/other"}
    assert plant == {"plant": {"mode": "lockstep"}}  # the recorder's reports are not changed
    own = {**plant, "controller": {"controller_type": "skyhook"}}
    assert with_external_controller(own, ["/controller"]) == (own, {})  # the package's controller reports itself
    assert with_external_controller(plant, []) == (plant, {})  # nobody commanded: nothing to name
