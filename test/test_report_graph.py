"""What a recorded graph's bag says it holds, and what report makes of it: a realtime run (the views at
the telemetry rate, the state every period) and a recording stopped before the run was complete."""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest
from helpers import Graph, next_domain, run_cli

from susp_ros.bag.labels import seconds_text
from susp_ros.bag.reader import read_bag
from susp_ros.model.metrics import WK_MIN_FS_HZ
from susp_ros.model.params import load_params
from susp_ros.ros.spec import TELEMETRY_RATE_HZ, graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RATE_HZ = load_params().sim.control_rate
PERIOD_NS = int(round(1e9 / RATE_HZ))


def _nodes(bag, mode: str, duration_s: float, controller: str = "passive") -> dict[str, dict]:
    return {spec.name: spec.parameters for spec in graph_spec("same_time", controller, mode, duration_s, bag)}


def _stamps(bag, topic: str) -> list[int]:
    return [stamp_ns(m.msg) for m in read_bag(bag)[topic]]


@pytest.mark.parametrize("attempt", range(3))
def test_a_realtime_bag_is_reported_at_the_rates_it_holds(tmp_path, attempt):
    duration = 1.5
    bag = tmp_path / "realtime"
    with Graph(_nodes(bag, "realtime", duration), next_domain(), monitor=False) as g:
        assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")[-3000:]
        assert g.procs["recorder"].wait(timeout=60) == 0, g.log("recorder")[-3000:]
    periods = int(round(duration * RATE_HZ)) + 1
    states = _stamps(bag, tp.JOINT_STATES.name)
    accel = _stamps(bag, tp.BODY_ACCEL.name)
    assert states == [k * PERIOD_NS for k in range(periods)]  # the state every period
    assert len(accel) < periods / 5  # the views at the telemetry rate
    label = read_bag(bag).metadata["custom_data"]
    assert (label["mode"], label["status"], label["periods"], label["first_stamp"], label["last_stamp"],
            label["recorded_s"], label["duration_requested"]) == (
        "realtime", "complete", str(periods), "0", f"{duration:g}", f"{duration:g}", f"{duration:g}")
    out = tmp_path / "report"
    proc = run_cli("susp_ros.report", str(bag), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())["same_time/passive"]
    # the body acceleration from every sample the bag holds of it, at the rate it holds them
    acc = np.array([m.msg.accel.linear.z for m in read_bag(bag)[tp.BODY_ACCEL.name]])
    assert metrics["body_acceleration"]["rms"] == pytest.approx(np.sqrt(np.mean(acc**2)), rel=1e-12)
    assert metrics["body_acceleration"]["rms"] < metrics["body_acceleration"]["max"]
    view_hz = 1e9 / np.median(np.diff(accel))
    assert metrics["rates_hz"]["body_acceleration"] == pytest.approx(view_hz) == pytest.approx(TELEMETRY_RATE_HZ)
    assert metrics["rates_hz"]["body_displacement"] == pytest.approx(RATE_HZ)
    z_b = np.array([m.msg.position[list(m.msg.name).index("body_heave")] for m in read_bag(bag)[tp.JOINT_STATES.name]])
    assert metrics["body_displacement"]["rms"] == pytest.approx(np.sqrt(np.mean(z_b**2)), rel=1e-12)
    assert TELEMETRY_RATE_HZ < WK_MIN_FS_HZ and metrics["wk_rms_body_acceleration"] is None
    assert "unavailable" in (out / "report.md").read_text()


@pytest.mark.parametrize("attempt", range(3))
@pytest.mark.parametrize("stopped", ["recorder", "plant"])
def test_an_interrupted_recording_says_so_and_report_refuses_it(tmp_path, stopped, attempt):
    """The recorder stopped by SIGINT mid-run, or the plant SIGKILLed mid-run and the recorder stopped
    after it: either way the run was never complete, and the bag says where it ends."""
    bag = tmp_path / "interrupted"
    with Graph(_nodes(bag, "lockstep", 600.0), next_domain()) as g:
        g.wait_sim_time(1.0)
        if stopped == "plant":
            g.kill_idle("plant", hold="controller")  # SIGKILL, while it waits for a command
        g.procs["recorder"].send_signal(signal.SIGINT)
        assert g.procs["recorder"].wait(timeout=20) == 0, g.log("recorder")[-3000:]
    states = _stamps(bag, tp.JOINT_STATES.name)
    last = max(states)
    label = read_bag(bag).metadata["custom_data"]
    assert label["status"] == f"interrupted at t={seconds_text(last)}"
    assert (label["periods"], label["first_stamp"], label["last_stamp"], label["recorded_s"]) == (
        str(len(set(states))), "0", seconds_text(last), seconds_text(last))
    assert label["duration_requested"] == "600" and "duration" not in label
    assert 1.0 <= last / 1e9 < 600.0
    out = tmp_path / "report"
    proc = run_cli("susp_ros.report", str(bag), "--out", str(out))
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"error: {bag}: status 'interrupted at t={seconds_text(last)}', not 'complete'")
    assert f"the state ends at t={seconds_text(last)} s of the 600 s requested" in lines[0]
    assert not out.exists()
    proc = run_cli("susp_ros.report", str(bag), "--out", str(out), "--allow-incomplete")
    assert proc.returncode == 0, proc.stderr
    assert "warning: reporting an incomplete bag" in proc.stderr
