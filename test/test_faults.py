"""Faults: the graph keeps running, fails safe to passive, and loses no recorded data."""

from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers import (
    PLANT,
    PROBE,
    ROOT,
    Graph,
    assert_one_line_error,
    cli_env,
    next_domain,
    run_cli,
    udp_only_env,
    wait_for,
)
from mcap.records import Channel, Message

from susp_ros.bag.reader import iter_complete_records, read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.model.params import load_params
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp
from susp_ros.wire.decode import stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]
NOMINAL = load_params().valve.nominal_orifice_area


def _diagnostics(bag) -> list[dict]:
    out = []
    for m in read_bag(bag)[tp.DIAGNOSTICS.name]:
        for st in m.msg.status:
            out.append({"name": st.name, "message": st.message, **{kv.key: kv.value for kv in st.values}})
    return out


def _graph(bag, controller="fl_lqr", scenario="different_time", plant=None, road=None):
    nodes = {spec.name: spec.parameters for spec in graph_spec(scenario, controller, "lockstep", 600.0, bag)}
    nodes["plant"].update(plant or {})
    nodes["road"].update(road or {})
    return nodes


# Wall time without a command before the plant declares its controller lost: long enough that a
# loaded 2-core runner never trips it by accident (the tests wait for the event, not for a time).
LOST_AFTER_S = 2.0
# Periods the plant reports on its own fallback before a test goes on: a second of sim time.
SIM_SECOND = round(load_params().sim.control_rate)


def _event(message):
    return lambda e: e["name"] == PLANT and e["message"] == message


def _flushed_plant_messages(mcap) -> int:
    """Messages of the plant's topics in the complete chunks on disk of a bag being written."""
    topics = {t.name for t in tp.PLANT_TOPICS}
    plant_channels: set[int] = set()
    n = 0
    for _, inner in iter_complete_records(mcap):
        for rec in inner:
            if isinstance(rec, Channel) and rec.topic in topics:
                plant_channels.add(rec.id)
            elif isinstance(rec, Message) and rec.channel_id in plant_channels:
                n += 1
    return n


def test_controller_killed_falls_back_to_passive_and_resumes(tmp_path):
    bag = tmp_path / "ctl_lost"
    # a random road keeps the struts moving, so semiactive areas differ from nominal whenever it resumes
    with Graph(_graph(bag, scenario="iso8608:C:1", plant={"lockstep_wait": LOST_AFTER_S}), next_domain()) as g:
        g.wait_sim_time(1.0)  # the plant's progress report: a second of closed loop
        g.kill_idle("controller")  # SIGKILL
        lost_at = float(g.wait_event(_event("controller lost: fail-safe"), 30)["t"])
        # the run goes on, passive: the plant reports a second of periods on its fallback
        g.plant_report(lambda e: int(e["fallback_periods"]) >= SIM_SECOND)
        # restarted over UDP: a process that opens the shared-memory ports of a graph where one was
        # SIGKILLed can stay unheard (Fast DDS 2.14; docs/ros.md, "What happens when...")
        g.start("controller", {"controller_type": "fl_lqr", "min_subscribers": 2}, env=udp_only_env(g.env, tmp_path))
        try:
            back = g.wait_event(_event("controller is back"), 60)
        except AssertionError as exc:  # what the restarted controller said, and the plant
            raise AssertionError(f"{exc}\ncontroller: {g.log('controller')[-3000:]}\nplant: "
                                 f"{g.log('plant')[-1500:]}") from None
        back_at = float(back["t"])
        # a second of closed loop again: a report a second later with no fallback period since
        later = g.plant_report(lambda e: float(e["t"]) >= back_at + 1.0)
        assert later["fallback_periods"] == back["fallback_periods"], (back, later)
        g.procs["plant"].send_signal(signal.SIGINT)
        g.procs["plant"].wait(timeout=20)
        g.procs["recorder"].send_signal(signal.SIGINT)
        assert g.procs["recorder"].wait(timeout=20) == 0
        lost_events = [e for e in g.events if _event("controller lost: fail-safe")(e)]
    assert len(lost_events) == 1  # one report, not one per period
    assert g.log("plant").count("controller lost") == 1  # one warning in the log too
    cols = bag_columns(bag)
    assert np.all(np.isfinite(cols["z_b"]))
    t, area = cols["t"], cols["area_l"]
    during = (t > lost_at + 0.1) & (t < lost_at + 0.9)
    after = t > back_at + 0.5
    assert np.any(during) and np.all(area[during] == NOMINAL)  # passive while the controller is gone
    assert np.any(area[after] != NOMINAL)  # semiactive again after the restart
    diags = _diagnostics(bag)
    assert any(d["message"] == "controller lost: fail-safe" for d in diags)
    assert any(int(d.get("fallback_periods", 0)) > 0 for d in diags)


def test_a_restarted_controller_never_heard_is_reported(tmp_path):
    """A node named like the lost controller comes back and offers the command topic but sends
    nothing (what a plant whose shared-memory port a killed writer left locked sees of a restarted
    controller): the plant stays on its fallback and says so, once."""
    bag = tmp_path / "unheard"
    with Graph(_graph(bag, scenario="iso8608:C:1", plant={"lockstep_wait": LOST_AFTER_S}), next_domain()) as g:
        g.wait_sim_time(1.0)
        g.kill_idle("controller")
        g.wait_event(_event("controller lost: fail-safe"), 30)
        silent = subprocess.Popen(
            [sys.executable, str(PROBE), "silent-controller", "60", "--ros-args", "-r", "__node:=controller"],
            env=g.env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            said = g.wait_event(_event("controller restarted but not heard"), 60)
        finally:
            silent.kill()
            silent.communicate()
        assert said["controller"] == "/controller" and said["controller_lost"] == "True"
        assert not any(_event("controller is back")(e) for e in g.events)
        g.procs["plant"].send_signal(signal.SIGINT)
        g.procs["plant"].wait(timeout=20)
    assert g.log("plant").count("is on the graph again") == 1


def test_bad_commands_are_clamped_or_ignored_and_counted(tmp_path):
    bag = tmp_path / "bad_cmds"
    nodes = _graph(bag, plant={"duration": 0.5})
    del nodes["controller"]
    nodes["plant"]["controller_node"] = "/graph_probe"  # the probe stands in for the package's controller
    with Graph(nodes, next_domain()) as g:
        bad = subprocess.Popen(
            [sys.executable, str(PROBE), "bad-controller", "60"], env=g.env, cwd=ROOT,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )
        try:
            assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")
            assert g.procs["recorder"].wait(timeout=30) == 0
        finally:
            bad.kill()
            bad.wait()
    final = [d for d in _diagnostics(bag) if d["message"] == "run complete"][-1]
    for kind in ("nan_commands", "clamped_commands", "future_commands", "stale_commands", "bad_length_commands"):
        assert int(final[kind]) > 0, (kind, final)
    cols = bag_columns(bag)
    assert len(cols["t"]) == 501
    for name in ("z_b", "theta", "area_l", "area_r"):
        assert np.all(np.isfinite(cols[name])), name
    p = load_params()
    assert np.all((cols["area_l"] >= p.valve.orifice_area_min) & (cols["area_l"] <= p.valve.orifice_area_max))


def test_road_killed_holds_last_height_and_reports(tmp_path):
    bag = tmp_path / "road_lost"
    with Graph(_graph(bag, controller="passive", plant={"lockstep_wait": LOST_AFTER_S}), next_domain()) as g:
        g.wait_sim_time(1.0)  # the plant's progress report: a second with the road
        g.kill_idle("road")  # SIGKILL
        lost_at = float(g.wait_event(lambda e: e["name"] == PLANT and e["message"].startswith("road lost"), 30)["t"])
        g.plant_report(lambda e: int(e["road_held_periods"]) >= SIM_SECOND)  # a second on the held height
        g.procs["plant"].send_signal(signal.SIGINT)
        g.procs["plant"].wait(timeout=20)
        g.procs["recorder"].send_signal(signal.SIGINT)
        g.procs["recorder"].wait(timeout=20)
    assert any(d["message"].startswith("road lost") for d in _diagnostics(bag))
    cols = bag_columns(bag)
    assert np.all(np.isfinite(cols["z_b"]))
    assert cols["t"][-1] >= lost_at + 1.0  # the plant went on without the road
    assert np.all(np.isnan(cols["z_lr"][cols["t"] > lost_at + 0.1]))  # and no road sample came any more


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_signal_leaves_complete_bag(tmp_path, sig):
    bag = tmp_path / "signalled"
    with Graph(_graph(bag, controller="passive"), next_domain()) as g:
        g.wait_sim_time(1.0)
        g.procs["recorder"].send_signal(sig)
        assert g.procs["recorder"].wait(timeout=20) == 0
    meta = read_bag(bag)
    assert (bag / "metadata.yaml").is_file() and meta.message_count > 0
    assert meta.metadata["custom_data"]["controller"] == "passive"
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == meta.message_count


def test_recorder_sigkill_is_recoverable_up_to_last_chunk(tmp_path):
    """SIGKILL the recorder: --recover gives a bag rosbags opens, with a continuous /clock from 0 and
    every message of the complete chunks the recorder had on disk when it was killed."""
    bag = tmp_path / "killed"
    chunk = 64 * 1024
    nodes = _graph(bag, controller="passive")
    nodes["recorder"]["chunk_size"] = chunk
    with Graph(nodes, next_domain()) as g:
        sent = int(g.plant_report(lambda e: e["t"] == "1.000" and "published" in e)["published"])
        mcap = bag / f"{bag.name}_0.mcap"
        # the event itself: the recorder has written what the plant sent by t = 1 s to disk, in
        # complete chunks (read as --recover reads them, while the recorder writes on)
        assert wait_for(lambda: _flushed_plant_messages(mcap) >= sent, 60, interval=0.2), (
            _flushed_plant_messages(mcap), sent)
        g.kill_idle("recorder")  # SIGKILL
    flushed = _flushed_plant_messages(mcap)  # what the killed recorder left on disk
    assert flushed >= sent
    damaged = mcap.read_bytes()
    assert not (bag / "metadata.yaml").exists()
    proc = run_cli("susp_ros.report", "--recover", str(bag))
    assert proc.returncode == 0, proc.stderr
    assert (bag / (mcap.name + ".orig")).read_bytes() == damaged  # the original is kept as it was
    from rosbags.highlevel import AnyReader

    meta = read_bag(bag)
    sizes: dict[str, list[int]] = {}
    clock: list[int] = []
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            sizes.setdefault(conn.topic, []).append(len(raw))
            if conn.topic == tp.CLOCK.name:
                clock.append(msg.clock.sec * 10**9 + msg.clock.nanosec)
    assert sum(map(len, sizes.values())) == meta.message_count == sum(meta.counts.values())
    assert clock[0] == 0 and np.all(np.diff(clock) == 1_000_000)  # continuous /clock
    plant_recorded = sum(len(sizes.get(t.name, [])) for t in tp.PLANT_TOPICS)
    assert plant_recorded == flushed, (plant_recorded, flushed)  # every complete chunk, nothing made up
    assert meta.metadata["custom_data"]["scenario"] == "different_time"  # labelled from the nodes' reports


def test_unwritable_or_bad_bag_targets_fail_at_start(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a dir")
    domain = str(next_domain())
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--bag", str(blocker / "bag"), "--domain-id", domain)
    assert proc.returncode != 0 and str(blocker) in proc.stderr
    assert blocker.read_text() == "not a dir"


def test_bad_bag_files_one_line_error(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "metadata.yaml").write_text("something: else\n")
    (foreign / "foreign_0.mcap").write_bytes(b"not mcap at all")
    before = (foreign / "metadata.yaml").read_text()
    assert_one_line_error(run_cli("susp_ros.report", str(foreign), "--out", str(tmp_path / "r")), "metadata.yaml")
    assert (foreign / "metadata.yaml").read_text() == before and not (tmp_path / "r").exists()
    truncated = tmp_path / "trunc"
    truncated.mkdir()
    (truncated / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 9\n  storage_")
    assert_one_line_error(run_cli("susp_ros.report", str(truncated)), "trunc")
    # a non-MCAP file given to the player
    env = cli_env()
    player = subprocess.run(
        [sys.executable, "-m", "susp_ros.ros.nodes.player", "--ros-args", "-p", f"bag:={foreign}"],
        env=env, capture_output=True, text=True, timeout=60,
    )
    assert player.returncode == 2 and str(foreign) in player.stderr


def test_two_graphs_on_two_domains_do_not_hear_each_other(tmp_path):
    """Both run at once in lock-step; crosstalk would mix commands and break the equality with offline."""
    d1, d2 = next_domain(), next_domain()
    runs = [("different_time", "fl_lqr", d1), ("same_time", "skyhook", d2)]
    procs = []
    for scenario, controller, dom in runs:
        args = ["--scenario", scenario, "--controller", controller, "--bag", str(tmp_path / scenario),
                "--duration", "0.5", "--domain-id", str(dom)]
        procs.append(
            subprocess.Popen([sys.executable, "-m", "susp_ros.run", *args], cwd=ROOT, env=cli_env(),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        )
    for p in procs:
        out, _ = p.communicate(timeout=300)
        assert p.returncode == 0, out
    params = load_params()
    for scenario, controller, _ in runs:
        cols = bag_columns(tmp_path / scenario)
        result, _ = run(params, scenario, controller, duration_s=0.5)
        np.testing.assert_allclose(cols["z_b"], result["z_b"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(cols["area_l"], result["area_l"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("scenario", ["step:0.2", "iso8608:H:3"])
def test_extreme_road_on_graph_reports_lift_off_without_nan(tmp_path, scenario):
    bag = tmp_path / "extreme"
    nodes = _graph(bag, controller="fl_lqr", scenario=scenario, plant={"duration": 1.5})
    with Graph(nodes, next_domain()) as g:
        assert g.procs["plant"].wait(timeout=120) == 0, g.log("plant")
        assert g.procs["recorder"].wait(timeout=30) == 0
    final = [d for d in _diagnostics(bag) if d["message"] == "run complete"][-1]
    assert int(final["wheel_lift_offs"]) > 0
    assert int(final["nonfinite_states"]) == 0
    cols = bag_columns(bag)
    for name, col in cols.items():
        assert np.all(np.isfinite(col)), name
    assert any(d["message"].endswith("wheel lift-off") for d in _diagnostics(bag))  # reported as it happened


def test_full_disk_is_refused_at_start(tmp_path, monkeypatch):
    """Less than 50 MB free where the bag would go: refused before any process starts."""
    import os as _os

    from susp_ros.apps.cli import UserError
    from susp_ros.apps.run import check_bag_target

    class Full:
        f_bavail, f_frsize = 10, 4096

    monkeypatch.setattr(_os, "statvfs", lambda path: Full())
    with pytest.raises(UserError, match="free"):
        check_bag_target(tmp_path / "bag")
    assert not (tmp_path / "bag").exists()


def test_nodes_notice_a_killed_plant_and_end(tmp_path):
    """SIGKILL the plant: once DDS counts it gone (its lease), the road and the controller each
    say so in one line and exit 0, and the recorder closes its bag, labelled interrupted at the
    last state it recorded, with one error line and exit status 2."""
    bag = tmp_path / "plant_killed"
    with Graph(_graph(bag, controller="passive"), next_domain()) as g:
        g.wait_sim_time(1.0)
        g.kill_idle("plant", hold="controller")  # SIGKILL, while it waits for a command
        codes = {name: g.procs[name].wait(timeout=90) for name in ("road", "controller", "recorder")}
    assert codes == {"road": 0, "controller": 0, "recorder": 2}, {n: g.log(n)[-1500:] for n in codes}
    for name in ("road", "controller"):
        assert g.log(name).count("the plant has left the graph") == 1, g.log(name)[-1500:]
    errors = [line for line in g.log("recorder").splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "the plant left the graph before its run was complete" in errors[0], errors
    meta = read_bag(bag)
    status = meta.metadata["custom_data"]["status"]
    last_s = max(stamp_ns(m.msg) for m in meta[tp.JOINT_STATES.name]) / 1e9  # the last state recorded
    assert status.startswith("interrupted at t="), status
    assert float(status.removeprefix("interrupted at t=").split()[0].rstrip("s")) == pytest.approx(last_s, abs=1e-9)
    assert last_s >= 0.5  # it ran; the states the probe saw last may not have reached the recorder before the kill


def test_run_stops_on_sigint_also_when_started_with_it_ignored(tmp_path):
    """A background job of a non-interactive shell starts with SIGINT ignored; `kill -INT` still stops
    the run as Ctrl-C does: exit 130, "interrupted", the nodes stopped and the bag closed."""
    bag = tmp_path / "ignored"
    proc = subprocess.Popen(
        [sys.executable, "-m", "susp_ros.run", "--scenario", "same_time", "--controller", "passive", "--bag",
         str(bag), "--duration", "300", "--domain-id", str(next_domain())],
        cwd=ROOT, env=cli_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    try:
        mcap = bag / f"{bag.name}_0.mcap"  # the event: the recorder has written its first chunk
        assert wait_for(lambda: proc.poll() is not None or (mcap.is_file() and mcap.stat().st_size > 64 * 1024),
                        120, interval=0.2)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and "interrupted" in err, err
    assert "exited with" not in err, err
    meta = read_bag(bag)
    assert (bag / "metadata.yaml").is_file() and meta.message_count > 0
