"""``python -m susp_ros.bound`` on a short case: the bound is no worse than passive and than every law
that keeps its constraints; the replayed sequence is finite, inside the area box, and is what sim
replays; a case IPOPT cannot solve is one line and exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import assert_one_line_error, run_cli

from susp_ros.control.replay import check_commands, read_commands
from susp_ros.model.params import load_params, with_overrides

#: the bump 20 ms after the start, 0.2 s of run: 200 periods
CASE = ["--scenario", "same_time", "--set", "road.first_bump_time=0.02", "--duration", "0.2"]


@pytest.fixture(scope="module")
def bound_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("bound")
    out = {"csv": d / "b.csv", "json": d / "b.json", "cmd": d / "b_cmd.csv"}
    done = run_cli("susp_ros.bound", *CASE, "--csv", str(out["csv"]), "--metrics-json", str(out["json"]),
                   "--commands-out", str(out["cmd"]), timeout=900)
    assert done.returncode == 0, done.stderr
    return out, done


@pytest.mark.slow  # IPOPT and CasADi's compiled model: tens of seconds
def test_bound_is_below_passive_and_every_law_that_keeps_the_constraints(bound_run):
    out, done = bound_run
    doc = json.loads(out["json"].read_text())
    b = doc["bound"]
    assert doc["run"]["controller"] == "bound"
    assert b["j_bound"] == doc["wk_rms_body_acceleration"]  # the reported metrics are the replay's
    assert b["j_bound"] < b["j_passive"] * 0.99  # the bump leaves room: the optimiser must find some
    for name, law in b["laws"].items():
        if law["keeps_constraints"]:
            assert b["j_bound"] <= law["j"] * (1 + 1e-9), name
            assert law["gap_closure"] <= 1.0 + 1e-9, name
    assert b["laws"]["passive"]["gap_closure"] == 0.0
    # the replay keeps passive's limits
    assert doc["dynamic_tire_load_rms_ratio"]["max"] <= b["limits"]["tire_rms_ratio"] * (1 + 1e-9)
    assert doc["peak_strut_travel_ratio"] <= b["limits"]["travel_ratio"] * (1 + 1e-9)
    ok = [s for s in b["starts"] if s["status"] == "Solve_Succeeded"]
    assert ok, b["starts"]
    for s in ok:  # the optimiser's prediction is the engine's replay, to the smoothing's effect
        assert abs(s["prediction_error"]) < 1e-4 * s["replayed_j"], s
    assert "J predicted" in done.stderr and "prediction - replay" in done.stderr


@pytest.mark.slow  # IPOPT and CasADi's compiled model: tens of seconds
def test_the_sequence_is_finite_in_the_box_and_sim_replays_it(bound_run, tmp_path):
    out, _ = bound_run
    params = load_params()
    cols = read_commands(out["cmd"])
    areas = check_commands(cols, params, 200)  # in the box, one per period (InputError otherwise)
    assert np.all(np.isfinite(areas))
    assert np.all(areas >= params.valve.orifice_area_min) and np.all(areas <= params.valve.orifice_area_max)
    data = np.loadtxt(out["csv"], delimiter=",", skiprows=1)
    assert data.shape[0] == 201 and np.all(np.isfinite(data))
    header = out["csv"].read_text().splitlines()[0].split(",")
    np.testing.assert_array_equal(data[:, header.index("cmd_area_l")], cols["area_l"])
    replay = tmp_path / "r.json"
    done = run_cli("susp_ros.sim", *CASE, "--commands", str(out["cmd"]), "--metrics-json", str(replay))
    assert done.returncode == 0, done.stderr
    doc = json.loads(out["json"].read_text())
    assert json.loads(replay.read_text())["wk_rms_body_acceleration"] == pytest.approx(
        doc["bound"]["j_bound"], rel=1e-12)


@pytest.mark.slow  # IPOPT and CasADi's compiled model: tens of seconds
def test_a_case_ipopt_cannot_solve_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "never.json"
    done = run_cli("susp_ros.bound", *CASE, "--starts", "passive", "--max-iter", "1", "--metrics-json", str(out),
                   timeout=600)
    assert_one_line_error(done, "IPOPT found no solution", "Maximum_Iterations_Exceeded")
    assert done.returncode == 2 and not out.exists()


@pytest.mark.slow  # IPOPT twice on 100 periods with a valve lag: about half a minute
def test_held_starts_are_refined_with_a_command_per_period(tmp_path):
    out = tmp_path / "held.json"
    done = run_cli("susp_ros.bound", "--scenario", "same_time", "--set", "road.first_bump_time=0.02", "--duration",
                   "0.1", "--set", "valve.time_constant=0.02", "--starts", "passive", "--hold", "4", "--refine",
                   "--metrics-json", str(out), timeout=600)
    assert done.returncode == 0, done.stderr
    b = json.loads(out.read_text())["bound"]
    assert b["hold_periods"] == 4
    held, refined = b["starts"]
    assert (held["start"], held["hold_periods"], "refines" not in held) == ("passive", 4, True)
    assert (refined["start"], refined["hold_periods"], refined["refines"]) == ("passive, refined", 1, "passive")
    assert held["status"] == "Solve_Succeeded" and held["keeps_constraints"]
    assert b["j_bound"] < b["j_passive"] * 0.95
    assert b["j_bound"] <= min(s["replayed_j"] for s in b["starts"] if s["keeps_constraints"])
    assert b["starts_spread_j"] == 0.0  # one start: the refinement is not a start
    assert "start passive, refined:" in done.stderr


def test_bad_requests_are_refused(tmp_path):
    for extra, needle in ((["--hold", "0"], "--hold 0: must be >= 1"), (["--refine"], "--refine: needs --hold"),
                          (["--set", "sim.control_rate=200"], "needs >= 400 Hz"),
                          (["--set", "valve.friction_model=reynolds"], "valve.friction_model"),
                          (["--scenario", "nowhere"], "nowhere"),
                          (["--csv", str(tmp_path / "x.csv"), "--commands-out", str(tmp_path / "x.csv")], "same file")):
        done = run_cli("susp_ros.bound", *CASE, *extra)
        assert_one_line_error(done, needle)
        assert done.returncode == 2
    assert not list(tmp_path.iterdir())
    assert with_overrides(load_params(), {"sim.control_rate": 500.0}).sim.control_rate == 500.0


_CACHE_PROBE = """
import json, sys
import casadi as ca
import numpy as np
from susp_ros.studies.bound import compiled_period
x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
f = ca.Function("period", [x, u], [ca.vertcat(ca.sin(x[0]) * u[0], x[1] * x[2] * u[1]), ca.exp(-x[2]) + u[0] * u[1]],
                ["x", "u"], ["y", "z"])
fc = compiled_period(f, True)
xm, um = ca.MX.sym("x", 3), ca.MX.sym("u", 2)
def cost(g):
    y, z = g(xm, um)
    return ca.sumsqr(y) + z ** 2
hess = ca.Function("h", [xm, um], [ca.hessian(cost(fc), ca.vertcat(xm, um))[0]])
ref = ca.Function("r", [xm, um], [ca.hessian(cost(f), ca.vertcat(xm, um))[0]])
a, b = [0.3, -1.2, 0.7], [0.5, 2.0]
print(json.dumps([np.array(hess(a, b)).tolist(), np.array(ref(a, b)).tolist()]))
"""


def test_the_compiled_objects_are_reused_across_processes_and_give_the_same_numbers(tmp_path, monkeypatch):
    """compiled_period with the cache (SUSP_ROS_JIT_CACHE): a first process compiles and stores each
    object file, a second one compiles nothing new (the same files, not rewritten), and both give the
    Hessian CasADi's own (uncompiled) evaluation gives; "off" compiles with gcc itself, the same numbers."""
    import subprocess
    import sys

    from helpers import cli_env

    def probe(cache: str) -> list:
        env = dict(cli_env(), SUSP_ROS_JIT_CACHE=cache)
        done = subprocess.run([sys.executable, "-c", _CACHE_PROBE], capture_output=True, text=True, env=env,
                              timeout=300, check=False)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    cache = tmp_path / "cache"
    got, ref = probe(str(cache))
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-12)
    objects = {p.name: (p.stat().st_ino, p.read_bytes()) for p in (cache / "objects").iterdir()}
    assert objects and all(name.endswith(".o") for name in objects)
    got2, _ = probe(str(cache))
    assert got2 == got
    # the same files, not written again (a compile stores a new file under the name: another inode)
    assert {p.name: (p.stat().st_ino, p.read_bytes()) for p in (cache / "objects").iterdir()} == objects
    assert probe("off")[0] == got
    from susp_ros.studies.bound import jit_compiler

    for value, compiler in (("off", "gcc"), (str(cache), str(cache / "cc"))):
        monkeypatch.setenv("SUSP_ROS_JIT_CACHE", value)
        assert jit_compiler() == compiler
    # an object not used for JIT_CACHE_DAYS is removed, the others stay
    import os

    from susp_ros.studies.bound import JIT_CACHE_DAYS

    stale, *fresh = sorted((cache / "objects").iterdir())
    t_old = stale.stat().st_mtime - (JIT_CACHE_DAYS + 1) * 86400.0
    os.utime(stale, (t_old, t_old))
    jit_compiler()
    assert not stale.exists() and all(p.exists() for p in fresh)
