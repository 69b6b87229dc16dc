"""``python -m susp_ros.report`` on bags written here from offline runs: the control period is the
rate the bag recorded, not the rate of ``--config``; a bag that does not say its rate is refused."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from susp_ros.analysis.runs import bag_run, read_run
from susp_ros.apps.report import main
from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import BagError, read_bag
from susp_ros.bag.recover import recover_bag
from susp_ros.bag.writer import BagWriter
from susp_ros.engine.experiment import run
from susp_ros.model.params import load_params, with_overrides
from susp_ros.ros.runtime import cdr
from susp_ros.wire import topics as tp

RATE_HZ = 500.0  # the runs' rate; config/params.yaml says 1000 Hz
DURATION_S = 1.0
TABLE = ("body_displacement", "body_acceleration", "roll_angle", "roll_acceleration", "suspension_deflection")


@pytest.fixture(scope="module")
def params_500():
    return with_overrides(load_params(), {"sim.control_rate": RATE_HZ})


def write_run_bag(bag_dir, params, scenario: str, controller: str, label: dict[str, str] | None) -> dict:
    """A bag of the plant's per-period topics for an offline run, as the plant node publishes them
    (stamps k * period_ns, sim time); ``label`` becomes custom_data. Returns the offline metrics."""
    return write_bag(bag_dir, params, scenario, controller, label)[1]


# the view number of each per-quantity topic (susp_ros.ros.runtime.views.PlantViews): in realtime it goes out
# in the periods k with k % every == view % every, and in the last period
VIEW = {tp.ACCUMULATOR_LEFT.name: 2, tp.ACCUMULATOR_RIGHT.name: 3, tp.BODY_ACCEL.name: 4, tp.STRUTS.name: 5,
        tp.ORIFICE_APPLIED.name: 6}


def write_bag(bag_dir, params, scenario: str, controller: str, label: dict[str, str] | None, *,
              duration_s: float = DURATION_S, every: int = 1, periods=None, second_plant: bool = False,
              **writer_options):
    """:func:`write_run_bag` with the faults a recording can have; returns (offline result, metrics).

    ``every``: the views at every n-th period as a realtime plant at a telemetry rate sends them;
    ``periods``: the periods k written (default all); ``second_plant``: each state written twice,
    the second from another plant (the state scaled by 2); ``writer_options``: BagWriter's."""
    result, metrics = run(params, scenario, controller, duration_s=duration_s)
    c = result.columns
    period_ns = int(round(1e9 / params.sim.control_rate))
    states = np.column_stack([c[n] for n in ("z_lw", "dz_lw", "z_rw", "dz_rw", "z_b", "dz_b", "theta", "dtheta")])
    writer = BagWriter(bag_dir, **writer_options)
    for topic in (tp.JOINT_STATES, tp.BODY_ACCEL, tp.STRUTS, tp.ORIFICE_APPLIED, tp.ACCUMULATOR_LEFT,
                  tp.ACCUMULATOR_RIGHT, tp.ROAD):
        writer.add_topic(topic.name, topic.type)
    last = len(c["t"]) - 1
    for k in range(len(c["t"])) if periods is None else periods:
        ns = k * period_ns

        def pair(a: str, b: str, k: int = k) -> tuple[float, float]:
            return float(c[a][k]), float(c[b][k])

        messages = {
            tp.JOINT_STATES.name: cdr.joint_states(ns, states[k], (0.0, 0.0, 0.0, 0.0)),
            tp.BODY_ACCEL.name: cdr.accel(ns, c["ddz_b"][k], c["ddtheta"][k]),
            tp.STRUTS.name: cdr.struts(ns, pair("s_l", "s_r"), pair("ds_l", "ds_r"), pair("f_l", "f_r")),
            tp.ORIFICE_APPLIED.name: cdr.orifice(ns, pair("area_l", "area_r"), pair("ds_l", "ds_r"), pair("u1", "u2")),
            tp.ACCUMULATOR_LEFT.name: cdr.pressure(ns, c["p_l"][k], "left"),
            tp.ACCUMULATOR_RIGHT.name: cdr.pressure(ns, c["p_r"][k], "right"),
            tp.ROAD.name: cdr.road([ns], [pair("z_lr", "z_rr")], [0.0], params.vehicle.half_track),
        }
        for topic, data in messages.items():
            if topic in VIEW and every > 1 and k != last and k % every != VIEW[topic] % every:
                continue
            writer.write(topic, data, ns)
        if second_plant:
            writer.write(tp.JOINT_STATES.name, cdr.joint_states(ns, 2.0 * states[k], (0.0, 0.0, 0.0, 0.0)), ns)
    if label is not None:
        writer.custom_data = dict(label)
    writer.close()
    return result, metrics


def _label(scenario: str, controller: str) -> dict[str, str]:
    return {"scenario": scenario, "controller": controller, "mode": "lockstep", "duration": f"{DURATION_S:g}",
            "control_rate": f"{RATE_HZ:g}", "topology": "connected"}


def test_bag_metrics_are_taken_at_the_recorded_rate(tmp_path, params_500):
    default = load_params()
    assert default.sim.control_rate != RATE_HZ  # the premise: --config says another rate
    offline = {}
    bags = []
    for controller in ("passive", "fl_lqr"):
        bag = tmp_path / f"different_time_{controller}"
        offline[controller] = write_run_bag(bag, params_500, "different_time", controller,
                                            _label("different_time", controller))
        bags.append(bag)
    recorded = read_run(bags[0])
    assert recorded.period_s == 1.0 / RATE_HZ and len(recorded.columns["t"]) == int(DURATION_S * RATE_HZ) + 1
    (key, (_, metrics)) = bag_run(bags[1], default)
    assert key == ("different_time", "fl_lqr")
    for name in TABLE:
        for kind in ("rms", "max", "max_mean_of_impacts"):
            assert metrics[name][kind] == pytest.approx(offline["fl_lqr"][name][kind], rel=1e-12), (name, kind)
    assert metrics["wk_rms_body_acceleration"] == pytest.approx(offline["fl_lqr"]["wk_rms_body_acceleration"],
                                                                rel=1e-12)
    # the command, with the default config: metrics.json holds the offline metrics of the 500 Hz runs
    out = tmp_path / "report"
    assert main([*map(str, bags), "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    for controller in ("passive", "fl_lqr"):
        for name in TABLE:
            got, want = doc[f"different_time/{controller}"][name], offline[controller][name]
            assert got["rms"] == pytest.approx(want["rms"], rel=1e-12) and got["max"] == pytest.approx(want["max"])


def test_a_bag_that_does_not_say_its_rate_is_refused_in_one_line(tmp_path, params_500, capsys):
    label = _label("same_time", "passive")
    del label["control_rate"]
    bag = tmp_path / "no_rate"
    write_run_bag(bag, params_500, "same_time", "passive", label)
    with pytest.raises(BagError, match="does not say its control rate"):
        read_run(bag)
    with pytest.raises(SystemExit) as done:
        main([str(bag), "--out", str(tmp_path / "r")])
    assert done.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and str(bag) in err[0] and "control_rate" in err[0]
    assert not (tmp_path / "r").exists()
    bad = tmp_path / "bad_rate"
    write_run_bag(bad, params_500, "same_time", "passive", {**label, "control_rate": "fast"})
    with pytest.raises(BagError, match="control_rate 'fast'"):
        read_run(bad)


def test_the_label_falls_back_to_the_nodes_configuration_reports(tmp_path, params_500):
    """A bag without custom_data (recorded by another tool) is labelled from the latched reports."""
    serialization = pytest.importorskip("rclpy.serialization")
    from susp_ros.ros.runtime import convert as cv

    bag = tmp_path / "unlabelled"
    write_run_bag(bag, params_500, "same_time", "passive", None)
    reports = {"plant": {"mode": "lockstep", "duration": "1", "control_rate": "500", "topology": "connected"},
               "road": {"scenario": "same_time", "speed": "10"},
               "controller": {"controller_type": "passive"}}
    # append the three reports to a copy of the bag, as a recorder of another tool would hold them
    relabelled = tmp_path / "relabelled"
    source = read_bag(bag)
    writer = BagWriter(relabelled)
    for name, type_name in source.topics.items():
        writer.add_topic(name, type_name)
    writer.add_topic(tp.CONFIG.name, tp.CONFIG.type)
    for i, (node, values) in enumerate(reports.items()):
        msg = cv.diagnostic_msg(0, f"susp_ros: {node} configuration", 0, "configuration", values)
        writer.write(tp.CONFIG.name, serialization.serialize_message(msg), i)
    for m in source.messages():
        writer.write(m.topic, m.data, m.log_time_ns)
    writer.close()
    assert read_bag(relabelled).metadata.get("custom_data") in (None, {})
    assert recorded_label(read_bag(relabelled)) == {"scenario": "same_time", "controller": "passive",
                                                    "mode": "lockstep", "duration_requested": "1",
                                                    "control_rate": "500", "topology": "connected"}
    assert read_run(relabelled).period_s == 1.0 / RATE_HZ
    # a label a bag does carry is kept as it is: the reports only fill what it lacks
    assert recorded_label(read_bag(bag)) == {}


# ---------------------------------------------------------------------------------------------
# What report checks before it reports, and what it reports of any set of bags
# ---------------------------------------------------------------------------------------------

RESOURCES = Path(__file__).with_name("resources")


def _complete(scenario: str, controller: str, duration_s: float = DURATION_S) -> dict[str, str]:
    """The label the recorder writes for a whole run of ``duration_s`` at RATE_HZ."""
    periods = int(round(duration_s * RATE_HZ)) + 1
    return {**_label(scenario, controller), "duration": f"{duration_s:g}", "status": "complete",
            "periods": str(periods), "first_stamp": "0", "last_stamp": f"{duration_s:g}",
            "recorded_s": f"{duration_s:g}"}


def _refused(capsys, argv, *needles) -> str:
    """``report argv``: exit 2, one ``error:`` line holding every needle; returns the line."""
    with pytest.raises(SystemExit) as done:
        main(argv)
    assert done.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("error: "), err
    for needle in needles:
        assert needle in err[0], err[0]
    return err[0]


def test_a_truncated_mcap_with_its_metadata_kept_is_refused_or_reported_with_a_warning(tmp_path, capsys):
    """The frozen bag cut inside its middle chunk, its metadata.yaml beside it: the file holds 214 of the
    468 messages metadata.yaml counts (frozen_bag.json), 24 of the 51 states."""
    expected = json.loads((RESOURCES / "frozen_bag.json").read_text())
    bag = tmp_path / "cut"
    shutil.copytree(RESOURCES / "frozen_bag_truncated", bag)
    shutil.copy(RESOURCES / "frozen_bag" / "metadata.yaml", bag / "metadata.yaml")
    held = sum(expected["truncated"]["counts"].values())
    listed = read_bag(bag).message_count
    assert held < listed
    out = tmp_path / "r"
    line = _refused(capsys, [str(bag), "--out", str(out)], str(bag), f"holds {held} messages",
                    f"metadata.yaml counts {listed}", "--allow-incomplete")
    assert "state ends at t=" in line
    assert not out.exists()
    assert main([str(bag), "--out", str(out), "--allow-incomplete"]) == 0
    err = capsys.readouterr().err
    assert f"warning: reporting an incomplete bag: {bag}: the .mcap holds {held} messages" in err
    assert "**Warning: incomplete bag**" in (out / "report.md").read_text()


def test_a_bag_with_two_plants_is_refused_naming_the_duplicate_stamps(tmp_path, params_500, capsys):
    bag = tmp_path / "two_plants"
    write_bag(bag, params_500, "same_time", "passive", _complete("same_time", "passive"), second_plant=True)
    periods = int(DURATION_S * RATE_HZ) + 1
    _refused(capsys, [str(bag), "--out", str(tmp_path / "r")], str(bag), f"{periods} duplicate state stamps",
             "two plants")
    assert not (tmp_path / "r").exists()


def test_gaps_an_interrupted_status_and_a_short_run_are_refused(tmp_path, params_500, capsys):
    gap = tmp_path / "gap"
    kept = [k for k in range(int(DURATION_S * RATE_HZ) + 1) if not 100 <= k < 110]  # 10 periods lost after 0.198 s
    write_bag(gap, params_500, "same_time", "passive", _complete("same_time", "passive"), periods=kept)
    _refused(capsys, [str(gap), "--out", str(tmp_path / "r")], "10 periods missing from the state in 1 gap,",
             "after t=0.198 s", "the label says periods=501, the bag holds 491")
    stopped = tmp_path / "stopped"
    write_bag(stopped, params_500, "same_time", "passive",
              {**_complete("same_time", "passive"), "status": "interrupted at t=0.5"}, periods=range(251))
    _refused(capsys, [str(stopped), "--out", str(tmp_path / "r")], "status 'interrupted at t=0.5'",
             "the state ends at t=0.5 s of the 1 s requested")
    assert not (tmp_path / "r").exists()


def test_a_realtime_bag_is_reported_from_each_topic_at_its_rate(tmp_path, params_500):
    """Views at every 5th period (100 Hz of a 500 Hz plant), the state every period: each metric from the
    samples its topic holds; the Wk filter (>= 400 Hz) is unavailable, not computed from 100 Hz."""
    every = 5
    bags = {}
    offline = {}
    for controller in ("passive", "fl_lqr"):
        bags[controller] = tmp_path / f"rt_{controller}"
        result, offline[controller] = write_bag(bags[controller], params_500, "different_time", controller,
                                                {**_complete("different_time", controller), "mode": "realtime"},
                                                every=every)
    c = result.columns  # fl_lqr's
    k = np.arange(len(c["t"]))
    accel_k = (k % every == 4 % every) | (k == k[-1])
    struts_k = (k % every == 5 % every) | (k == k[-1])
    recorded = read_run(bags["fl_lqr"])
    assert recorded.at_their_rates
    _, (_, metrics) = bag_run(bags["fl_lqr"], load_params())
    acc = c["ddz_b"][accel_k]
    assert metrics["body_acceleration"]["rms"] == pytest.approx(np.sqrt(np.mean(acc**2)), rel=1e-12)
    assert metrics["body_acceleration"]["max"] == pytest.approx(np.max(np.abs(acc)), rel=1e-12)
    assert metrics["body_acceleration"]["rms"] < 0.5 * metrics["body_acceleration"]["max"]
    deflection = 0.5 * (c["s_l"] + c["s_r"])[struts_k]
    assert metrics["suspension_deflection"]["rms"] == pytest.approx(np.sqrt(np.mean(deflection**2)), rel=1e-12)
    for name in ("body_displacement", "roll_angle"):  # the state: every period, as offline
        for kind in ("rms", "max", "max_mean_of_impacts"):
            assert metrics[name][kind] == pytest.approx(offline["fl_lqr"][name][kind], rel=1e-12), (name, kind)
    assert metrics["rates_hz"]["body_displacement"] == pytest.approx(RATE_HZ)
    assert metrics["rates_hz"]["body_acceleration"] == pytest.approx(RATE_HZ / every)
    assert metrics["wk_rms_body_acceleration"] is None
    assert "100 Hz" in metrics["unavailable"]["wk_rms_body_acceleration"]
    out = tmp_path / "r"
    assert main([str(bags["passive"]), str(bags["fl_lqr"]), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "the state and the road at 500 Hz, the body acceleration at 100 Hz, the struts at 100 Hz" in text
    assert "| different_time | fl_lqr | unavailable |" in text
    assert json.loads((out / "metrics.json").read_text())["different_time/fl_lqr"]["wk_rms_body_acceleration"] is None


def test_any_set_of_bags_is_reported_and_different_runs_are_never_compared(tmp_path, params_500, capsys):
    """No passive bag: absolute values. A passive bag of one scenario and a semiactive one of the other, and
    runs of another duration: one report per kind of run, each naming its runs, no KeyError."""
    lone = tmp_path / "same_time_fl_lqr"
    write_bag(lone, params_500, "same_time", "fl_lqr", _complete("same_time", "fl_lqr"))
    out = tmp_path / "alone"
    assert main([str(lone), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "No passive run among these bags" in text and "vs passive" not in text
    assert "| Variable | kind | fl_lqr |" in text
    mixed = [lone]
    for scenario, controller, duration in (("different_time", "passive", DURATION_S),
                                           ("same_time", "passive", 0.5)):
        bag = tmp_path / f"{scenario}_{controller}_{duration:g}"
        write_bag(bag, params_500, scenario, controller, _complete(scenario, controller, duration),
                  duration_s=duration)
        mixed.append(bag)
    out = tmp_path / "mixed"
    assert main([*map(str, mixed), "--out", str(out)]) == 0
    top = (out / "report.md").read_text()
    assert "runs of different kinds are not compared" in top
    assert "[lockstep, 1 s at 500 Hz](lockstep_1s_500hz/report.md): same_time/fl_lqr, different_time/passive" in top
    assert "[lockstep, 0.5 s at 500 Hz](lockstep_0.5s_500hz/report.md): same_time/passive" in top
    one_s = (out / "lockstep_1s_500hz" / "report.md").read_text()
    assert "same_time: passive vs" not in one_s and "vs passive" not in one_s.split("## Situation 2")[0]
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc) == {"lockstep_1s_500hz", "lockstep_0.5s_500hz"}
    assert set(doc["lockstep_1s_500hz"]) == {"same_time/fl_lqr", "different_time/passive"}
    # the same run twice in one kind is a question, not a choice to make silently
    twin = tmp_path / "twin"
    shutil.copytree(lone, twin)
    capsys.readouterr()
    _refused(capsys, [str(lone), str(twin), "--out", str(tmp_path / "r")], str(twin), "same_time/fl_lqr",
             str(lone))


@pytest.mark.parametrize("where", ["/proc/x", "file"])
def test_a_bad_out_is_one_line_before_any_work(tmp_path, capsys, where):
    out = tmp_path / "report.md" if where == "file" else Path(where)
    if where == "file":
        out.write_text("kept\n")
    # a bag that does not exist: the --out line comes first, before any bag is read
    _refused(capsys, [str(tmp_path / "no_such_bag"), "--out", str(out)], f"--out {out}")
    if where == "file":
        assert out.read_text() == "kept\n"


@pytest.mark.slow
def test_report_runs_from_any_directory_with_the_venvs_python(tmp_path):
    """The venv's python imports the package from any directory (scripts/setup_venv.sh names the venv's
    repository in a .pth file), and a PYTHONPATH checkout still comes first."""
    import os
    import subprocess
    import sys

    repository = Path(sys.prefix).resolve().parent  # the checkout the venv belongs to
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def python(*args: str, extra: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, *args], cwd=tmp_path, env={**env, **(extra or {})},
                              capture_output=True, text=True, timeout=300)

    where = python("-c", "import susp_ros; print(susp_ros.__file__)")
    assert where.returncode == 0, f"{where.stderr.strip()[-300:]} (source scripts/setup_venv.sh once)"
    assert Path(where.stdout.strip()) == repository / "susp_ros" / "__init__.py"
    checkout = Path(__file__).resolve().parents[1]
    first = python("-c", "import susp_ros; print(susp_ros.__file__)", extra={"PYTHONPATH": str(checkout)})
    assert Path(first.stdout.strip()) == checkout / "susp_ros" / "__init__.py"
    bag = tmp_path / "frozen_bag"
    shutil.copytree(RESOURCES / "frozen_bag", bag)
    proc = python("-m", "susp_ros.report", "frozen_bag", "--out", "out")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "report.md").is_file() and (tmp_path / "out" / "metrics.json").is_file()


# ---------------------------------------------------------------------------------------------
# A damaged bag: refused by every reader, recovered from the chunks whose CRCs hold
# ---------------------------------------------------------------------------------------------

FLIPPED_K = 250  # the period whose state gets a flipped bit (t = 0.5 s at 500 Hz)


def _flip_z_b(bag: Path, params, *, byte: int, mask: int) -> tuple[int, int, int]:
    """XOR ``mask`` into byte ``byte`` of z_b in the joint_states message of period FLIPPED_K of an
    uncompressed bag; returns the number, the file offset and the log-time range of the chunk that
    holds it, as mcap's own reader lists the chunks."""
    from mcap.reader import make_reader

    result, _ = run(params, "same_time", "passive", duration_s=DURATION_S)
    c = result.columns
    state = [float(c[n][FLIPPED_K]) for n in ("z_lw", "dz_lw", "z_rw", "dz_rw", "z_b", "dz_b", "theta", "dtheta")]
    message = cdr.joint_states(FLIPPED_K * 2_000_000, state, (0.0, 0.0, 0.0, 0.0))
    path = next(bag.glob("*.mcap"))
    data = bytearray(path.read_bytes())
    at = data.find(message)
    assert at > 0 and data.find(message, at + 1) < 0
    z_b = message.find(np.float64(state[4]).tobytes())
    assert z_b > 0
    data[at + z_b + byte] ^= mask
    with path.open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    path.write_bytes(bytes(data))
    (n, chunk), = [(i + 1, ch) for i, ch in enumerate(chunks)
                   if ch.chunk_start_offset <= at < ch.chunk_start_offset + ch.chunk_length]
    return n, chunk.chunk_start_offset, (chunk.message_start_time, chunk.message_end_time)


@pytest.mark.parametrize(("byte", "mask"), [(2, 0x08), (7, 0x20)], ids=["mantissa", "exponent"])
def test_a_flipped_bit_is_refused_by_every_reader_and_recovered_without_its_chunk(tmp_path, params_500, capsys, byte,
                                                                                   mask):
    from rosbags.highlevel import AnyReader

    from susp_ros.bag.series import bag_columns

    bag = tmp_path / "flipped"
    write_bag(bag, params_500, "same_time", "passive", _complete("same_time", "passive"), compression="none",
              chunk_size=16 * 1024)
    number, offset, (first_ns, last_ns) = _flip_z_b(bag, params_500, byte=byte, mask=mask)
    assert first_ns <= FLIPPED_K * 2_000_000 <= last_ns
    mcap = next(bag.glob("*.mcap"))
    where = f"chunk {number} (byte {offset}, log time "
    span = f"{first_ns / 1e9:.3f}-{last_ns / 1e9:.3f} s into the recording"  # the bag's log times start at 0
    line = _refused(capsys, [str(bag), "--out", str(tmp_path / "r")], str(mcap), where, span, "CRC", "--recover")
    assert "--allow-incomplete" not in line  # damaged is not incomplete: no flag reports it
    _refused(capsys, [str(bag), "--out", str(tmp_path / "r"), "--allow-incomplete"], where)
    assert not (tmp_path / "r").exists()
    for reader in (read_bag, bag_columns, read_run):
        with pytest.raises(BagError, match=f"damaged: chunk {number} "):
            reader(bag)
    with pytest.raises(Exception, match="(?i)checksum"), AnyReader([bag]) as other:  # rosbags agrees
        sum(1 for _ in other.messages())

    assert main(["--recover", str(bag)]) == 0
    said = capsys.readouterr().err
    assert f"dropped chunk {number} (byte {offset}" in said and "CRC stored 0x" in said, said
    assert (mcap.parent / (mcap.name + ".orig")).exists()
    recovered = read_bag(bag)
    label = recorded_label(recovered)
    assert label["status"] == "recovered, 1 chunk lost"
    assert label["lost_chunks"].startswith(f"chunk {number} (byte {offset}")
    # the state periods the chunk held are the ones now missing, and the only ones
    stamps = sorted({m.log_time_ns for m in recovered.messages([tp.JOINT_STATES.name])})
    held = set(range(0, int(DURATION_S * RATE_HZ) + 1)) - {ns // 2_000_000 for ns in stamps}
    assert FLIPPED_K in held and max(held) - min(held) == len(held) - 1  # one gap, around the flipped period
    assert label["lost_sim_time"] == f"{min(held) * 0.002:g}-{max(held) * 0.002:g} s"
    line = _refused(capsys, [str(bag), "--out", str(tmp_path / "r")], "status 'recovered, 1 chunk lost'",
                    f"{len(held)} periods missing")
    assert main([str(bag), "--out", str(tmp_path / "r"), "--allow-incomplete"]) == 0
    capsys.readouterr()
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())["same_time/passive"]
    assert metrics["status"] == "recovered, 1 chunk lost"
    assert metrics["coverage"]["missing_s"] == [[min(held) * 0.002, max(held) * 0.002]]


def test_damage_outside_the_chunks_and_in_the_summary_is_refused(tmp_path, params_500):
    """A flipped byte in a message index (the data section's CRC) or in the summary (the footer's)."""
    from mcap.reader import make_reader

    for part in ("message index", "summary"):
        bag = tmp_path / part.replace(" ", "_")
        write_bag(bag, params_500, "same_time", "passive", _complete("same_time", "passive"), chunk_size=16 * 1024)
        path = next(bag.glob("*.mcap"))
        with path.open("rb") as fh:
            summary = make_reader(fh).get_summary()
        data = bytearray(path.read_bytes())
        summary_start = int.from_bytes(data[-8 - 20:-8 - 12], "little")  # the footer's first field
        assert data[summary_start] == 0x03  # a schema record
        # a message index entry's log time, or a byte of the name of the summary's first schema
        at = (min(summary.chunk_indexes[1].message_index_offsets.values()) + 9 + 2 + 4 + 3
              if part == "message index" else summary_start + 9 + 2 + 4 + 1)
        data[at] ^= 0x01
        path.write_bytes(bytes(data))
        want = "the data section fails its CRC" if part == "message index" else "the summary fails its CRC"
        with pytest.raises(BagError, match=want):
            read_bag(bag)
        recover_bag(bag)
        assert read_bag(bag).message_count == sum(summary.statistics.channel_message_counts.values())
        assert recorded_label(read_bag(bag))["status"] == "recovered"


def test_a_damaged_zstd_chunk_is_refused(tmp_path, params_500, capsys):
    from mcap.reader import make_reader

    bag = tmp_path / "zstd"
    write_bag(bag, params_500, "same_time", "passive", _complete("same_time", "passive"), chunk_size=16 * 1024)
    path = next(bag.glob("*.mcap"))
    with path.open("rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[2]
    data = bytearray(path.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x10
    path.write_bytes(bytes(data))
    _refused(capsys, [str(bag), "--out", str(tmp_path / "r")], str(path), f"chunk 3 (byte {chunk.chunk_start_offset}")


def test_metrics_carry_status_and_coverage_and_never_the_mean_of_half_the_impacts(tmp_path, params_500, capsys):
    """different_time (impacts at 0.5 and 1.5 s) over 2 s: the whole run, and the run cut at t=1.048 s
    (before the second impact), reported together with --allow-incomplete."""
    from susp_ros.model.metrics import rms

    whole, cut = tmp_path / "whole", tmp_path / "cut"
    n = int(2.0 * RATE_HZ) + 1
    result, offline = write_bag(whole, params_500, "different_time", "passive",
                                _complete("different_time", "passive", 2.0), duration_s=2.0)
    kept = 525  # t = 0 .. 1.048 s
    write_bag(cut, params_500, "different_time", "fl_lqr",
              {**_complete("different_time", "fl_lqr", 2.0), "status": "interrupted at t=1.048"}, duration_s=2.0,
              periods=range(kept))
    out = tmp_path / "r"
    assert main([str(whole), str(cut), "--out", str(out), "--allow-incomplete"]) == 0
    capsys.readouterr()
    doc = json.loads((out / "metrics.json").read_text())
    full, half = doc["different_time/passive"], doc["different_time/fl_lqr"]
    assert full["status"] == "complete"
    assert full["coverage"] == {"first_s": 0.0, "last_s": 2.0, "periods": n, "requested_s": 2.0, "missing_s": []}
    for name in TABLE:
        assert full[name]["max_mean_of_impacts"] == pytest.approx(offline[name]["max_mean_of_impacts"], rel=1e-12)
    assert "unavailable" not in full
    assert half["status"] == "interrupted at t=1.048"
    assert half["coverage"] == {"first_s": 0.0, "last_s": 1.048, "periods": kept, "requested_s": 2.0,
                                "missing_s": [[1.05, 2.0]]}
    cut_result, _ = run(params_500, "different_time", "fl_lqr", duration_s=2.0)
    for name in TABLE:
        assert half[name]["max_mean_of_impacts"] is None
        assert half["unavailable"][f"{name}.max_mean_of_impacts"] == (
            "the windows of impacts 1 (from t=0.5 s), 2 (from t=1.5 s) of 2 are not recorded whole")
    # what is given is the metric of the periods held, not of the run asked
    assert half["body_displacement"]["rms"] == pytest.approx(rms(cut_result.columns["z_b"][:kept]), rel=1e-12)
    md = (out / "report.md").read_text()
    assert f"`{cut}` (different_time/fl_lqr): status interrupted at t=1.048: sim time 0-1.048 s ({kept} periods) " \
           "of the 2 s requested; missing 1.05-2 s" in md
    assert f"`{whole}` (different_time/passive): status complete: sim time 0-2 s ({n} periods) of the 2 s " \
           "requested." in md
    table = md[md.index("## Situation 2"):md.index("## Beyond")]
    row = next(line for line in table.splitlines() if line.startswith("| Body displacement (m) | Maximum"))
    assert row.split(" | ")[3:5] == ["unavailable", "unavailable"], row  # fl_lqr's entry and its change


def test_a_complete_label_over_a_state_that_ends_early_is_incomplete():
    """A file cut after the recorder closed it keeps the label's ``complete``; what it holds says
    otherwise, and the status follows what it holds. Gaps inside a run keep the label's status."""
    from susp_ros.analysis.runs import coverage_of

    period = 1_000_000  # 1 ms
    label = {"status": "complete", "duration_requested": "1.0"}
    whole = coverage_of(label, [k * period for k in range(1001)], period)
    assert (whole.status, whole.missing_s) == ("complete", [])
    cut = coverage_of(label, [k * period for k in range(497)], period)
    assert cut.status == "incomplete" and cut.missing_s == [(0.497, 1.0)]
    holed = coverage_of(label, [k * period for k in range(1001) if k != 300], period)
    assert holed.status == "complete" and holed.missing_s == [(0.3, 0.3)]
    assert coverage_of({"status": "complete", "duration_requested": "1.0"}, [], period).status == "incomplete"
    assert coverage_of({"status": "interrupted at t=0.4", "duration_requested": "1.0"},
                       [k * period for k in range(401)], period).status == "interrupted at t=0.4"
