"""Sweeps: the grid and its rows, an in-process cluster, a real scheduler and workers on
127.0.0.1 through ``--scheduler``, a killed worker's tasks retried, and the CLI's refusals."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from susp_ros.engine import study  # noqa: E402
from susp_ros.errors import InputError  # noqa: E402
from susp_ros.model.params import load_params  # noqa: E402
from susp_ros.studies.cluster import local_cluster, map_runs  # noqa: E402
from susp_ros.studies.store import read_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")
GRID = ["--scenarios", "same_time,different_time", "--controllers", "passive,fl_lqr",
        "--set", "road.speed=10,15", "--duration", "1.5"]


@pytest.fixture(scope="module")
def params():
    return load_params()


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["DASK_DISTRIBUTED__WORKER__DAEMON"] = "False"
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _same(a: list[dict], b: list[dict], rel: float = 1e-12) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        keys = set(ra) - {"wall_s"}
        assert keys == set(rb) - {"wall_s"}
        for k in keys:
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and isinstance(vb, float):
                assert va == pytest.approx(vb, rel=rel, abs=1e-300), k
            else:
                assert va == vb, k


# -- the grid, without a cluster ----------------------------------------------------------------


def test_parse_sets_checks_every_value_like_the_config(params):
    sets = study.parse_sets(["road.speed=10,12.5", "gas.topology=connected,independent", "control.r=[1, 2],[1, 3]"],
                            params)
    assert sets == {"road.speed": [10, 12.5], "gas.topology": ["connected", "independent"],
                    "control.r": [[1, 2], [1, 3]]}
    for bad, match in (("road.sped=1", "road.sped: unknown parameter"), ("road.speed=99", "road.speed: must be"),
                       ("road.speed", "KEY=VALUE"), ("road.speed=", "KEY=VALUE"), ("road.speed=1,,2", "empty"),
                       ("gas.topology=star", "gas.topology")):
        with pytest.raises(InputError, match=match):
            study.parse_sets([bad], params)
    with pytest.raises(InputError, match="given twice"):
        study.parse_sets(["road.speed=1", "road.speed=2"], params)
    assert study.parse_sets(["control.q=[1,2,3,4,5]"], params, single=True) == {"control.q": [[1, 2, 3, 4, 5]]}


def test_grid_is_the_product_in_order_and_rows_flatten_the_metrics(params):
    specs = study.grid(["same_time", "different_time"], ["passive"], {"road.speed": [10, 15], "vehicle.roll_inertia":
                       [5000.0, 9000.0, 12000.0]})
    assert len(specs) == 12 and specs[0] == {"scenario": "same_time", "controller": "passive", "road.speed": 10,
                                             "vehicle.roll_inertia": 5000.0}
    assert specs[-1]["scenario"] == "different_time" and specs[-1]["vehicle.roll_inertia"] == 12000.0
    assert study.flatten({"a": {"rms": 1.0, "max": 2}, "b": 3, "c": [4, 5]}) == {"a.rms": 1.0, "a.max": 2, "b": 3,
                                                                                 "c.0": 4, "c.1": 5}
    row = study.run_one(params, {"scenario": "step:0.7", "controller": "passive"}, 0.5)
    assert row["error"] and "0.5 m" in row["error"] and row["wall_s"] >= 0  # a refused run is a row with its error
    assert study.batches(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]


# -- clusters ------------------------------------------------------------------------------------


@pytest.mark.slow
def test_in_process_cluster_gives_the_serial_rows(params):
    specs = study.grid(["same_time", "different_time"], ["passive", "fl_lqr"], {"road.speed": [10.0, 14.0]})
    serial = [study.run_one(params, s, 1.0) for s in specs]
    # in-process: workers are threads of this process and talk over inproc://, no socket at all
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        seen = []
        rows = map_runs(client, params, specs, 1.0, 3, progress=lambda d, t, f: seen.append((d, t, f)))
    _same(rows, serial, rel=0.0)  # bit for bit, in the grid's order
    assert seen[-1] == (len(specs), len(specs), 0) and len(seen) == 3


@pytest.mark.slow
def test_local_process_cluster_binds_loopback_only():
    with local_cluster(1) as cluster:
        addresses = [cluster.scheduler_address, *(w.address for w in cluster.workers.values())]
    assert addresses and all(a.startswith("tcp://127.0.0.1:") for a in addresses), addresses


def _dask(env: dict) -> list[str]:
    """The ``dask`` command for a process with ``env``: without site processing (``-S``) for the
    environment of :func:`_env_without_package`, so that no ``.pth`` file puts susp_ros on its path."""
    if env.get(_BARE_KEY):
        return [sys.executable, "-S", "-m", "dask"]
    return [str(DASK)]


@contextlib.contextmanager
def _dask_processes(log_path: Path, n_workers: int, scheduler_env: dict, worker_env: dict, cwd: Path = ROOT):
    """A real ``dask scheduler`` and ``n_workers`` ``dask worker`` processes on 127.0.0.1 (killed afterwards):
    (address, processes)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = log_path.open("w")
    procs = [subprocess.Popen([*_dask(scheduler_env), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=scheduler_env, cwd=cwd, stdout=log, stderr=log)]
    try:
        for _ in range(n_workers):
            procs.append(subprocess.Popen(
                [*_dask(worker_env), "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard",
                 "--no-nanny", "--death-timeout", "60"], env=worker_env, cwd=cwd, stdout=log, stderr=log))
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(n_workers, timeout=60)
        yield address, procs
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


@pytest.fixture
def dask_cluster(tmp_path):
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (killed afterwards)."""
    with _dask_processes(tmp_path / "dask.log", 2, _env(), _env()) as cluster:
        yield cluster


@pytest.mark.slow
def test_scheduler_option_gives_the_local_rows_and_sim(dask_cluster, tmp_path, params):
    address, _ = dask_cluster
    remote, local = tmp_path / "remote.parquet", tmp_path / "local.parquet"
    for out, where in ((remote, ["--scheduler", address]), (local, ["--workers", "2"])):
        done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", *GRID, "--out", str(out), *where],
                              cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
    rows, meta = read_sweep(remote)
    local_rows, _ = read_sweep(local)
    assert meta["inputs"] == ["scenario", "controller", "road.speed"] and len(rows) == 8
    assert all(r["error"] is None for r in rows)
    _same(rows, local_rows, rel=1e-12)
    # one row against `sim --set`, the same inputs on the command line
    r = next(r for r in rows if r["scenario"] == "different_time" and r["controller"] == "fl_lqr"
             and r["road.speed"] == 15)
    metrics = tmp_path / "sim.json"
    done = subprocess.run([sys.executable, "-m", "susp_ros.sim", "--scenario", "different_time", "--controller",
                           "fl_lqr", "--duration", "1.5", "--set", "road.speed=15", "--metrics-json", str(metrics)],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    flat = study.flatten(json.loads(metrics.read_text()))
    compared = 0
    for k, v in flat.items():
        if k in r and isinstance(v, (int, float)) and not isinstance(v, bool) and r[k] is not None:
            assert r[k] == pytest.approx(float(v), rel=1e-12, abs=1e-300), k
            compared += 1
    assert compared >= 20


@pytest.mark.slow
def test_a_killed_workers_tasks_are_retried(dask_cluster, params):
    address, procs = dask_cluster
    specs = study.grid([f"iso8608:C:{seed}" for seed in range(8)], ["passive", "fl_lqr"], {})
    serial = [study.run_one(params, s, 6.0) for s in specs]
    with distributed.Client(address, timeout="60s") as client:
        pids = client.run(os.getpid)  # worker address -> pid
        killed = {}

        def kill_one(done, total, failed):
            if killed:
                return
            processing = client.processing()
            for worker, keys in processing.items():
                if keys and worker in pids:
                    killed[worker] = list(keys)
                    os.kill(pids[worker], signal.SIGKILL)
                    return

        rows = map_runs(client, params, specs, 6.0, 1, progress=kill_one)
    assert killed, "no worker had a task in flight to kill"
    assert any(p.poll() is not None for p in procs[1:])  # one worker process is gone
    _same(rows, serial, rel=0.0)  # every row, computed again where it was lost


_BARE_KEY = "SUSP_ROS_TEST_BARE"  # marks the environment below (read by _dask, not by the package)


def _env_without_package() -> dict[str, str]:
    """The environment of a process that cannot import susp_ros: the venv's site-packages alone on
    PYTHONPATH, for a Python started with ``-S`` (the venv's ``.pth`` file names the repository)."""
    import sysconfig

    env = _env()
    env["PYTHONPATH"] = sysconfig.get_paths()["purelib"]
    env[_BARE_KEY] = "1"
    return env


@pytest.mark.slow
@pytest.mark.parametrize("lacking", ["scheduler", "worker"])
def test_a_cluster_without_the_package_is_refused_in_one_line(tmp_path, lacking):
    bare = _env_without_package()
    # the premise: from tmp_path with that environment, the venv's Python cannot find the package
    probe = subprocess.run([sys.executable, "-S", "-c", "import importlib.util, sys; import distributed; "
                            "sys.exit(importlib.util.find_spec('susp_ros') is not None)"],
                           cwd=tmp_path, env=bare, capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0, "susp_ros is importable without PYTHONPATH: this test cannot hide it"
    scheduler_env, worker_env = (bare, _env()) if lacking == "scheduler" else (_env(), bare)
    out = tmp_path / "s.parquet"
    with _dask_processes(tmp_path / "dask.log", 1, scheduler_env, worker_env, cwd=tmp_path) as (address, _):
        done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "--scenarios", "same_time", "--controllers",
                               "passive", "--duration", "0.5", "--out", str(out), "--scheduler", address],
                              cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --scheduler {address}: "), done.stderr[-2000:]
    line = lines[0]
    assert "No module named 'susp_ros'" in line
    if lacking == "scheduler":
        assert "the scheduler cannot import susp_ros.engine.study" in line and "workers cannot" not in line
    else:
        assert "1 of 1 workers cannot import susp_ros.engine.study" in line and "the scheduler cannot" not in line
    assert not out.exists()


# -- the command line --------------------------------------------------------------------------


@pytest.mark.parametrize("extra, match", [
    (["--controllers", "nope"], "--controllers 'nope'"),
    (["--set", "road.speed=10,99"], "road.speed: must be at most 50"),
    (["--set", "nope.x=1"], "nope.x: unknown parameter"),
    (["--scenarios", "moon"], "moon"),
    (["--workers", "0"], "--workers 0"),
    (["--scheduler", "localhost:1"], "--scheduler"),
])
@pytest.mark.slow
def test_cli_refuses_before_any_work(tmp_path, extra, match):
    out = tmp_path / "x.parquet"
    args = ["--scenarios", "same_time", "--controllers", "passive", "--duration", "0.5", "--out", str(out), *extra]
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", *args], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and match in lines[0], done.stderr
    assert not out.exists()


@pytest.mark.slow
def test_existing_output_is_not_overwritten_and_report_reads_a_sweep(tmp_path):
    out = tmp_path / "s.parquet"
    args = ["--scenarios", "same_time", "--controllers", "passive,bounded_hybrid", "--set", "road.speed=9,12",
            "--duration", "1.0", "--out", str(out), "--workers", "1"]
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", *args], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    before = out.read_bytes()
    again = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "--scenarios", "same_time", "--controllers",
                            "passive", "--out", str(out)], cwd=ROOT, env=_env(), capture_output=True, text=True,
                           timeout=60)
    assert again.returncode == 2 and "exists" in again.stderr and out.read_bytes() == before
    rep = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "report", str(out), "--out", str(tmp_path / "rep")],
                         cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr
    md = (tmp_path / "rep" / "sweep.md").read_text()
    assert "## Against `road.speed`" in md and "| bounded_hybrid | 12 |" in md
    assert (tmp_path / "rep" / "sweep_road_speed.png").stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "report", str(tmp_path / "rep" / "sweep.md")],
                         cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.startswith("error:") and len(bad.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_ctrl_c_cancels_and_writes_nothing(dask_cluster, tmp_path):
    address, _ = dask_cluster
    out = tmp_path / "c.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "susp_ros.sweep", "--scenarios",
                             ",".join(f"iso8608:C:{s}" for s in range(40)), "--controllers", "passive,fl_lqr",
                             "--duration", "20", "--out", str(out), "--scheduler", address, "--batch", "1"],
                            cwd=ROOT, env=_env(), stderr=subprocess.PIPE,
                            # a shell's background job inherits SIGINT ignored: Ctrl-C must reach the sweep
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def states(dask_scheduler) -> list[str]:  # runs on the scheduler: the state of every task it holds
        return [ts.state for ts in dask_scheduler.tasks.values()]

    with distributed.Client(address, timeout="60s") as client:
        # the event itself: the scheduler holds the result of a first task of the sweep, and more to run
        deadline, held = time.monotonic() + 120, []
        while time.monotonic() < deadline and proc.poll() is None:
            held = client.run_on_scheduler(states)
            if "memory" in held and any(s != "memory" for s in held):
                break
            time.sleep(0.05)
        assert "memory" in held and proc.poll() is None, (held, proc.poll())
        proc.send_signal(signal.SIGINT)
        _, raw = proc.communicate(timeout=60)
        err = raw.decode(errors="replace")
        assert proc.returncode == 130, err[-1500:]
        # cancelled for real: the scheduler lets go of every task of the sweep
        deadline = time.monotonic() + 30
        while client.run_on_scheduler(states) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert client.run_on_scheduler(states) == []
    assert "interrupted" in err and not out.exists()
    assert not list(tmp_path.glob(".c.parquet*"))


# -- study files ---------------------------------------------------------------------------------


def test_the_robustness_study_expands_to_its_grid(params):
    specs, inputs = study.load_study(ROOT / "config" / "studies" / "robustness.yaml", params)
    controllers = ["passive", "skyhook", "groundhook", "hybrid", "shadd", "clipped_lqr", "bounded_hybrid", "fl_lqr",
                   "knee_hybrid", "preview_lqr", "preview_hybrid", "preview_mpc"]
    roads = [f"iso8608:{c}:{s}" for c in "BCD" for s in (1, 2, 3)]
    speeds, masses, taus = [5.0, 10.0, 15.0, 20.0, 25.0], [9000.0, 12000.0, 15000.0], [0.0, 0.01, 0.02]
    expect = [{"scenario": r, "controller": c, "road.duration": 20.0, "vehicle.tire_contact": "unilateral",
               "road.speed": v, "vehicle.body_mass": m, "valve.time_constant": t}
              for r in roads for c in controllers for v in speeds for m in masses for t in taus]
    expect += [{"scenario": b, "controller": c, "valve.time_constant": t}
               for b in ("same_time", "different_time") for c in controllers for t in taus]
    assert len(specs) == 9 * 12 * 5 * 3 * 3 + 2 * 12 * 3 == 4932
    assert specs == expect
    assert inputs == ["scenario", "controller", "road.duration", "vehicle.tire_contact", "road.speed",
                      "vehicle.body_mass", "valve.time_constant"]


@pytest.mark.slow
def test_a_study_run_equals_sim_set_for_its_case(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text("controllers: [shadd]\ngrids:\n  one:\n    roads: {classes: [C], seeds: [2]}\n    set:\n"
                    "      road.duration: 1.5\n      road.speed: [15.0]\n      valve.time_constant: 0.01\n")
    out = tmp_path / "s.parquet"
    args = ["--study", str(path), "--out", str(out), "--workers", "1"]
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", *args], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    rows, meta = read_sweep(out)
    assert len(rows) == 1 and rows[0]["error"] is None and meta["study"] == str(path)
    assert meta["inputs"] == ["scenario", "controller", "road.duration", "road.speed", "valve.time_constant"]
    r = rows[0]
    assert (r["scenario"], r["controller"], r["road.speed"], r["valve.time_constant"]) == (
        "iso8608:C:2", "shadd", 15.0, 0.01)
    metrics = tmp_path / "sim.json"
    done = subprocess.run([sys.executable, "-m", "susp_ros.sim", "--scenario", "iso8608:C:2", "--controller", "shadd",
                           "--set", "road.duration=1.5", "--set", "road.speed=15", "--set", "valve.time_constant=0.01",
                           "--metrics-json", str(metrics)], cwd=ROOT, env=_env(), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    compared = 0
    for k, v in study.flatten(json.loads(metrics.read_text())).items():
        if k in r and isinstance(v, (int, float)) and not isinstance(v, bool) and r[k] is not None:
            assert r[k] == pytest.approx(float(v), rel=1e-12, abs=1e-300), k
            compared += 1
    assert compared >= 20


@pytest.mark.parametrize("text, match", [
    ("controllers: [passive]\n", "grids: missing"),
    ("controllers: [passive]\ngrids: {a: {scenarios: [same_time]}}\nextra: 1\n", "extra: unknown key"),
    ("controllers: [nope]\ngrids: {a: {scenarios: [same_time]}}\n", "grids.a: --controllers 'nope'"),
    ("controllers: [passive]\ngrids: {a: {roads: {classes: [C]}}}\n", "grids.a.roads.seeds: missing"),
    ("controllers: [passive]\ngrids: {a: {scenarios: [same_time], set: {road.speed: [10, 99]}}}\n",
     "grids.a.set.road.speed: must be at most 50"),
    ("controllers: [passive]\ngrids: {a: {scenarios: [same_time], set: {nope.x: 1}}}\n", "nope.x: unknown parameter"),
    ("controllers: [passive\n", "not YAML"),
])
@pytest.mark.slow
def test_a_bad_study_file_is_one_line_naming_the_file_and_key(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "x.parquet"
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "--study", str(path), "--out", str(out)],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --study {path}: ") and match in lines[0], done.stderr
    assert not out.exists()


@pytest.mark.slow
def test_study_and_grid_options_do_not_mix(tmp_path):
    out = tmp_path / "x.parquet"
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "--study", str(ROOT / "config" / "studies" /
                           "robustness.yaml"), "--controllers", "passive", "--out", str(out)], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--controllers goes with it" in done.stderr and not out.exists()
    done = subprocess.run([sys.executable, "-m", "susp_ros.sweep", "--controllers", "passive", "--out", str(out)],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--scenarios: required (or --study FILE)" in done.stderr
