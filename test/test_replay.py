"""``sim --commands``: a sequence of commanded areas drives the plant through the normal engine.

A law's own commanded areas (the row's ``cmd_area_l``, ``cmd_area_r``), replayed, give that law's
run back: with the ideal valve and with a 20 ms valve, whose applied areas lag the commands.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from susp_ros.apps import sim
from susp_ros.control.replay import ReplayController, check_commands, read_commands
from susp_ros.engine.experiment import run
from susp_ros.errors import InputError
from susp_ros.model.layout import ROW_COLUMNS
from susp_ros.model.params import load_params, with_overrides

DURATION = 0.8  # the left wheel's bump at 0.5 s


def _params(tau: float):
    return with_overrides(load_params(), {"valve.time_constant": tau})


@pytest.mark.parametrize("tau", [0.0, 0.02])
@pytest.mark.parametrize("law", ["bounded_hybrid", "skyhook"])
def test_replaying_a_laws_commands_gives_its_run(tau, law):
    params = _params(tau)
    law_run, law_metrics = run(params, "different_time", law, duration_s=DURATION)
    cmd = np.column_stack([law_run["cmd_area_l"], law_run["cmd_area_r"]])
    applied = np.column_stack([law_run["area_l"], law_run["area_r"]])
    assert np.ptp(cmd[:, 0]) > 0.1 * params.valve.nominal_orifice_area  # the law did command something
    if tau > 0.0:  # the valve lags: applied and commanded differ, and the lag law links them
        assert np.max(np.abs(applied - cmd)) > 1e-6
        decay = np.exp(-params.control_period_s / tau)
        np.testing.assert_allclose(applied[1:], cmd[:-1] + (applied[:-1] - cmd[:-1]) * decay, rtol=1e-12)
    else:
        np.testing.assert_array_equal(applied, cmd)
    replay, replay_metrics = run(params, "different_time", ReplayController(params, areas=cmd), duration_s=DURATION)
    assert replay.controller == "replay"
    for name in ROW_COLUMNS:
        scale = max(float(np.max(np.abs(law_run[name]))), 1.0)
        np.testing.assert_allclose(replay[name], law_run[name], rtol=0, atol=1e-9 * scale, err_msg=name)
    assert replay_metrics["wk_rms_body_acceleration"] == pytest.approx(law_metrics["wk_rms_body_acceleration"],
                                                                       rel=1e-9)


def test_sim_commands_file_round_trip(tmp_path):
    """sim's own CSV carries the commanded areas; a commands file cut from it, as CSV and as
    Parquet, replays the run (a 20 ms valve)."""
    tau = 0.02
    csv = tmp_path / "law.csv"
    base = ["susp_ros.sim", "--scenario", "different_time", "--duration", str(DURATION),
            "--set", f"valve.time_constant={tau}"]
    done = run_cli(*base, "--controller", "bounded_hybrid", "--csv", str(csv))
    assert done.returncode == 0, done.stderr
    header = csv.read_text().splitlines()[0].split(",")
    assert header == list(sim.SIM_CSV_COLUMNS)
    assert header.index("cmd_area_l") == header.index("area_r") + 1
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    col = {n: data[:, i] for i, n in enumerate(header)}
    commands = tmp_path / "cmd.csv"
    np.savetxt(commands, np.column_stack([col["t"], col["cmd_area_l"], col["cmd_area_r"]]), delimiter=",",
               header="t,area_l,area_r", comments="", fmt="%.17g")
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"t": col["t"][:-1], "area_l": col["cmd_area_l"][:-1],
                             "area_r": col["cmd_area_r"][:-1]}), tmp_path / "cmd.parquet")
    for source in (commands, tmp_path / "cmd.parquet"):
        out, metrics = tmp_path / f"{source.suffix}.csv", tmp_path / f"{source.suffix}.json"
        done = run_cli(*base, "--commands", str(source), "--csv", str(out), "--metrics-json", str(metrics))
        assert done.returncode == 0, done.stderr
        again = np.loadtxt(out, delimiter=",", skiprows=1)
        assert again.shape == data.shape
        scale = np.maximum(np.max(np.abs(data), axis=0), 1.0)
        assert np.all(np.abs(again - data) <= 1e-9 * scale)
        doc = json.loads(metrics.read_text())
        assert doc["run"]["controller"] == "replay" and doc["run"]["commands"] == str(source)


def _write(path, rows, header="t,area_l,area_r"):
    path.write_text(header + "\n" + "\n".join(",".join(repr(v) for v in r) for r in rows) + "\n")
    return path


def test_bad_commands_are_refused_in_one_line(tmp_path):
    params = load_params()
    a = params.valve.nominal_orifice_area
    n = 10  # 0.01 s at 1 kHz
    good = [(k * 1e-3, a, a) for k in range(n + 1)]
    base = ["susp_ros.sim", "--scenario", "same_time", "--duration", "0.01"]
    out = tmp_path / "never.csv"
    cases = {
        "short": (good[:5], "5 rows for a run of 10"),
        "box": ([*good[:3], (3e-3, 10 * params.valve.orifice_area_max, a), *good[4:]], "row 4 has areas"),
        "time": ([*good[:2], (5e-3, a, a), *good[3:]], "row 3 has t"),
        "nan": ([*good[:2], (2e-3, float("nan"), a), *good[3:]], "row 3 is not finite"),
    }
    for name, (rows, needle) in cases.items():
        done = run_cli(*base, "--commands", str(_write(tmp_path / f"{name}.csv", rows)), "--csv", str(out))
        assert_one_line_error(done, "--commands", needle)
        assert done.returncode == 2 and not out.exists()
    done = run_cli(*base, "--commands", str(_write(tmp_path / "cols.csv", good, "t,area_l,x")), "--csv", str(out))
    assert_one_line_error(done, "lacks the column(s) area_r")
    done = run_cli(*base, "--commands", str(tmp_path / "missing.csv"))
    assert_one_line_error(done, "no such file")
    done = run_cli(*base, "--commands", str(_write(tmp_path / "ok.csv", good)), "--controller", "skyhook")
    assert_one_line_error(done, "without --controller")
    # n or n + 1 rows are both a run of n periods
    for rows in (good, good[:-1]):
        areas = check_commands(read_commands(_write(tmp_path / "n.csv", rows)), params, n)
        assert areas.shape == (n + 1, 2)
    with pytest.raises(InputError, match="asked for period 2"):
        controller = ReplayController(params, areas=np.full((2, 2), a))
        for _ in range(3):
            controller.command(np.zeros(8))


def test_a_commands_csv_reads_back_exactly(tmp_path):
    """commands_csv writes what read_commands reads, bit for bit (repr of every float)."""
    from susp_ros.control.replay import commands_csv

    rng = np.random.default_rng(7)
    times = np.arange(5) * 1e-3
    areas = rng.uniform(1e-6, 1e-4, size=(5, 2))
    path = tmp_path / "c.csv"
    path.write_text(commands_csv(times, areas))
    cols = read_commands(path)
    assert path.read_text().splitlines()[0] == "t,area_l,area_r"
    np.testing.assert_array_equal(cols["t"], times)
    np.testing.assert_array_equal(np.column_stack([cols["area_l"], cols["area_r"]]), areas)
