"""A run accepts orifice commands from its own controller only (docs/controller.md): a stray node
on the run's domain that answers every state with an out-of-range but finite command, stamped with
the plant's current time (the state's header copied), changes nothing in the run; the plant names
it on /diagnostics, the bag's label names it, ``run``'s status line says it, and ``report``
refuses the bag unless ``--allow-foreign`` is given (then its metrics are marked). A stray already
on the graph at start-up neither stands in for the controller nor delays the run: period 0 runs on
the controller's answer to x_0.

The bag is compared with the offline engine's run of the same law (as test_ros_graph does), to 1e-9.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, assert_one_line_error, cli_env, next_domain, run_cli

from susp_ros.bag import read_frame
from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import BagError, read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.params import load_params
from susp_ros.ros.runtime.env import ros_env
from susp_ros.wire import topics as tp

pytestmark = pytest.mark.ros

STRAY = ROOT / "test" / "stray_command_node.py"
NAME = "/stray_garbage"
FOREIGN = f"foreign publisher {NAME} on {tp.ORIFICE_COMMAND.name}"


def _restore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run_with_stray(tmp_path, duration: float, stray_from: float, *extra: str):
    """``run`` (fl_lqr, lock-step, recorded) with the stray on its domain; (bag, run's stderr, stray's output).
    ``stray_from`` 0: the stray is on the command topic (and speaking) before the run starts."""
    domain = next_domain()
    bag = tmp_path / "run"
    stray = subprocess.Popen([sys.executable, str(STRAY), NAME[1:], str(stray_from)], cwd=ROOT, env=ros_env(domain),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=_restore_sigint)
    try:
        if stray_from == 0:
            assert stray.stdout.readline().strip() == "joined"  # on the topic before any node of the run
        graph = subprocess.run(
            [sys.executable, "-m", "susp_ros.run", "--scenario", "different_time", "--controller", "fl_lqr",
             "--bag", str(bag), "--duration", str(duration), "--domain-id", str(domain), *extra],
            cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=400)
        out, _ = stray.communicate(timeout=30)  # it leaves once the plant has left
    finally:
        if stray.poll() is None:
            stray.kill()
            stray.wait()
    assert graph.returncode == 0, graph.stderr
    assert "the plant has left" in out, out
    sent = int(out.split("the plant has left: ")[1].split()[0])
    return bag, graph.stderr, sent


def _plant_statuses(bag):
    return [s for m in read_bag(bag).messages([tp.DIAGNOSTICS.name]) for s in m.msg.status
            if s.name == "susp_ros: plant"]


def _assert_offline(bag, duration: float) -> dict:
    cols = bag_columns(bag)
    offline, _ = run(load_params(), "different_time", "fl_lqr", duration_s=duration)
    assert len(cols["t"]) == len(offline["t"]) == round(duration * 1000) + 1
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(cols[name], offline[name], rtol=0, atol=1e-9, err_msg=name)
    assert not np.any(cols["fallback"])
    return cols


@pytest.mark.parametrize("composed", [False, True], ids=["separate", "composed"])
def test_a_stray_joining_a_lockstep_run_changes_nothing_and_is_named(tmp_path, composed):
    """The stray subscribes the state from the start (a subscriber the plant's start must not take
    for the recorder's) and joins the command topic at t = 0.2 s."""
    duration, stray_from = 0.6, 0.2
    bag, err, sent = _run_with_stray(tmp_path, duration, stray_from, *(["--composed"] if composed else []))
    # the stray answered the states after it joined, each before or beside the controller
    assert sent > 0.5 * (duration - stray_from) * 1000, sent
    _assert_offline(bag, duration)
    label = recorded_label(read_bag(bag))
    assert label["status"] == "complete" and label["controller"] == "fl_lqr", label
    assert label["foreign_publishers"] == NAME, label
    assert "controller_node" not in label, label  # the package's controller reports itself; the stray is none
    statuses = _plant_statuses(bag)
    named = [s for s in statuses if s.message.startswith(FOREIGN)]
    assert named and named[0].level == 1, [s.message for s in statuses]
    final = {kv.key: kv.value for kv in statuses[-1].values}
    assert statuses[-1].message == "run complete" and final["foreign_publishers"] == NAME, final
    assert 0 < int(final["foreign_commands"]) <= sent, (final, sent)  # they reached the plant: not applied
    assert final["controller_node"] == "/controller", final
    assert f"foreign publisher seen on {tp.ORIFICE_COMMAND.name}: {NAME}" in err.splitlines()[-1], err

    refused = run_cli("susp_ros.report", str(bag), "--out", str(tmp_path / "refused"))
    assert refused.returncode == 2
    assert_one_line_error(refused, str(bag), f"foreign publisher(s) {NAME}", "--allow-foreign")
    assert not (tmp_path / "refused").exists()
    allowed = run_cli("susp_ros.report", str(bag), "--out", str(tmp_path / "report"), "--allow-foreign")
    assert allowed.returncode == 0, allowed.stderr
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    marked = [m for m in metrics.values() if isinstance(m, dict) and m.get("foreign_publishers") == [NAME]]
    assert len(marked) == 1, metrics
    assert "Warning: foreign publishers" in (tmp_path / "report" / "report.md").read_text()
    _assert_export(tmp_path, bag, duration, stray_from)


def _assert_export(tmp_path, bag, duration: float, stray_from: float) -> None:
    """``bags export`` refuses the bag in one line; with ``--allow-foreign`` the state is the offline run's
    and each commanded area the controller's (offline), or NaN where the stray answered the same state."""
    refused = run_cli("susp_ros.bags", "export", str(bag), "--csv", str(tmp_path / "never.csv"))
    assert refused.returncode == 2 and not (tmp_path / "never.csv").exists()
    assert_one_line_error(refused, str(bag), f"foreign publisher(s) {NAME}", "--allow-foreign")
    with pytest.raises(BagError, match="foreign publisher"):
        read_frame(bag)
    frame = read_frame(bag, allow_foreign=True)
    offline, _ = run(load_params(), "different_time", "fl_lqr", duration_s=duration)
    for name in CSV_COLUMNS:
        np.testing.assert_allclose(frame[name].to_numpy(), offline[name], rtol=0, atol=1e-9, err_msg=name)
    for cmd, area in (("cmd_area_l", "area_l"), ("cmd_area_r", "area_r")):
        got, want = frame[cmd].to_numpy(), offline[area]
        mixed = np.isnan(got)
        assert not np.any(mixed[frame["t"].to_numpy() < stray_from - 1e-9]), cmd  # before the stray joined
        assert 0 < mixed.sum(), cmd  # the stray answered states the controller answered
        np.testing.assert_allclose(got[~mixed], want[~mixed], rtol=1e-9, atol=0, err_msg=cmd)


def test_a_stray_on_the_graph_at_start_up_does_not_stall_the_run_or_command_period_0(tmp_path):
    duration = 0.3
    bag, err, sent = _run_with_stray(tmp_path, duration, 0.0)
    assert sent > 0, sent
    cols = _assert_offline(bag, duration)  # period 0 included: the controller's answer to x_0, not passive
    valve = load_params().valve  # the stray's command, clamped, would be the maximum; the fallback is flagged
    assert not cols["fallback"][0] and cols["area_l"][0] < valve.orifice_area_max, cols["area_l"][0]
    label = recorded_label(read_bag(bag))
    assert label["foreign_publishers"] == NAME and label["status"] == "complete", label
    assert f"foreign publisher seen on {tp.ORIFICE_COMMAND.name}: {NAME}" in err.splitlines()[-1], err
    messages = [s.message for s in _plant_statuses(bag)]
    assert "controller lost: fail-safe" not in messages, messages
