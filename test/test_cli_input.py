"""Bad input, all of it: every CLI answers with a clean result or one ``error:`` line and exit 2.

Property-based (hypothesis): random and near-valid argument values are thrown at the
``main(argv)`` of ``python -m susp_ros.sim``, ``python -m susp_ros.compare``,
``python -m susp_ros.calibrate`` and ``python -m susp_ros.tune`` in-process, and random values, types and
keys at the params loader. The only accepted outcomes are a clean run (exit 0, outputs
written) or a refusal (exit 2, one stderr line starting with ``error:``, nothing written);
any other exception fails the test with its traceback. A few real subprocess runs check the
three cases found by hand (a 1e12 s duration, ``--csv /proc/x.csv``, ``step:5``).

Durations are kept short (<= 0.05 s) or so large that the memory check refuses them, so a
valid example runs in milliseconds. ``SUSP_ROS_FUZZ_FACTOR=N`` multiplies the example counts.
"""

from __future__ import annotations

import copy
import importlib
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import assert_one_line_error, run_cli
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from susp_ros import files
from susp_ros.apps import calibrate, cli, compare, sim, tune
from susp_ros.control import CONTROLLERS, make_controller
from susp_ros.engine.simulate import simulate
from susp_ros.errors import InputError
from susp_ros.model.params import ConfigError, Params, default_config_path, load_params, params_from_dict
from susp_ros.model.scenarios import make_road, road_warnings

#: Multiplies every example count: ``SUSP_ROS_FUZZ_FACTOR=20 pytest test/test_cli_input.py`` for a long hunt.
FACTOR = max(1, int(os.environ.get("SUSP_ROS_FUZZ_FACTOR", "1")))
# No example database (nothing written into the checkout); a failure prints its falsifying example.
FAST = settings(
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _call(main, argv: list[str], capsys) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``main(argv)``; any exception but SystemExit propagates."""
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return (0 if code is None else code), out, err


def _assert_clean_or_one_line(code: int, err: str) -> bool:
    """True for a clean result, False for a refusal; fails for anything else."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    event("clean result" if code == 0 else "refused")  # --hypothesis-show-statistics shows the mix
    if code == 0:
        assert not any(ln.startswith("error:") for ln in lines), err
        return True
    assert code == 2, (code, err)
    errors = [ln for ln in lines if not ln.startswith("warning:")]
    assert len(errors) == 1 and errors[0].startswith("error: "), err
    assert lines[-1] == errors[0], err  # a warning may precede the error, nothing follows it
    return False


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.fixture(scope="module")
def work():
    d = Path(tempfile.mkdtemp(prefix="susp_ros_cli_input_"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _example_dir(work: Path) -> Path:
    d = Path(tempfile.mkdtemp(dir=work))
    (d / "a_file").write_text("not a directory")
    (d / "a_dir").mkdir()
    return d


# -- strategies -------------------------------------------------------------------------------

NEAR_VALID_SCENARIOS = [
    "same_time", "different_time", "SAME_TIME", " same_time ", "same_time:", "same_time:1", "sametime",
    "step:", "step:nan", "step:inf", "step:-inf", "step:5", "step:-5", "step:0.5", "step:0.5000001", "step:0.3",
    "step:0.01", "step:-0.02:left", "step:0.01:right", "step:0.01:left:x", "step:1e400", "step:1_0", "step:0x1",
    "iso8608", "iso8608:", "iso8608:C", "iso8608:Z:1", "iso8608:C:-1", "iso8608:C:1.5", "iso8608:C:1:2.0",
    "iso8608:C:1:-0.1", "iso8608:C:1:nan", "iso8608:C:1:0.5", "iso8608:h:0:identical", "iso8608:C:1:maybe",
    "iso8608:C:²", "iso8608:C:" + "9" * 30, "iso8608:C:" + "0" * 5000 + "1", "iso8608:C:9223372036854775808",
    "iso8608:A:9223372036854775807", "iso8608:CC:1", "iso8608:C:1:0.5:x", "", ":", "::", "\n", "step:0.01\n",
]


VALID_SCENARIOS = ["same_time", "different_time", "step:0.01", "step:-0.3:left", "iso8608:C:1",
                   "iso8608:h:0:identical", "iso8608:A:9223372036854775807:0.5"]


@st.composite
def scenarios(draw):
    kind = draw(st.integers(0, 2))
    if kind == 0:
        return draw(st.sampled_from(NEAR_VALID_SCENARIOS))
    if kind == 1:
        head = draw(st.sampled_from(["step", "iso8608", "same_time", "different_time", "STEP", "x"]))
        parts = draw(
            st.lists(
                st.one_of(
                    st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-(10**25), 10**25).map(str),
                    st.sampled_from(list("ABCDEFGHIZabch") + ["left", "identical", "independent", ""]),
                    st.text(max_size=6),
                ),
                max_size=4,
            )
        )
        return ":".join([head, *parts])
    return draw(st.text(max_size=30))


def _slow(text: str) -> bool:
    """A duration argument that parses and would run longer than 0.05 s but fits in memory."""
    try:
        value = float(text)
    except ValueError:
        return False
    return 0.05 < value < 1e9


durations = st.one_of(
    st.sampled_from(["0", "-0", "-1", "nan", "-nan", "inf", "-inf", "1e300", "1e12", "1e-320", "0.05", "0.001",
                     "0.0004", "5e-324", str(10**30), str(-(10**30)), "1" * 400, "", " ", "0x10", "1e", "abc"]),
    st.floats(min_value=1e-6, max_value=0.05).map(repr),
    st.floats(max_value=0.0, allow_infinity=True).map(repr),
    st.floats(min_value=1e9, allow_infinity=True).map(repr),
    st.integers(max_value=0).map(str),
    st.integers(min_value=10**9).map(str),
    st.text(max_size=8).filter(lambda s: not _slow(s)),
)

short_durations = st.one_of(
    st.sampled_from(["0.05", "0.001", "0.0004", "1e-320", "5e-324", "0.02"]),
    st.floats(min_value=1e-6, max_value=0.05).map(repr),
)
controller_names = st.one_of(
    st.sampled_from(sorted(CONTROLLERS)),
    st.sampled_from(["", "FL_LQR", "lqr", "passive ", "none", "--csv"]),
    st.text(max_size=10),
)
OUTPUT_KINDS = ["none", "ok", "nested_missing", "parent_is_file", "is_dir", "proc", "sys", "empty", "nul", "newline"]
GOOD_OUTPUTS = {"ok", "newline"}  # a line break is a valid character of a Linux file name


def _output_path(kind: str, d: Path, name: str) -> str | None:
    return {
        "none": None,
        "ok": str(d / name),
        "nested_missing": str(d / "missing" / "deeper" / name),
        "parent_is_file": str(d / "a_file" / name),
        "is_dir": str(d / "a_dir"),
        "proc": f"/proc/{name}",
        "sys": f"/sys/{name}",
        "empty": "",
        "nul": str(d / f"bad\0{name}"),
        "newline": str(d / f"line\nbreak_{name}"),
    }[kind]


@st.composite
def arguments(draw, valid: dict, wild: dict, max_wild: int = 2) -> dict:
    """One value per argument: all valid, then 0..``max_wild`` of them drawn from ``wild`` instead.

    Clean runs (no wild argument), single refusals and mixes all come up, each wild value
    being random or near-valid (and sometimes valid after all).
    """
    names = list(valid)
    n_wild = draw(st.integers(0, max_wild))
    chosen = set(draw(st.lists(st.sampled_from(names), min_size=n_wild, max_size=n_wild, unique=True)))
    return {name: draw(wild[name] if name in chosen else valid[name]) for name in names}


# -- python -m susp_ros.sim -------------------------------------------------------------------


@settings(FAST, max_examples=70 * FACTOR)
@given(
    a=arguments(
        valid={
            "scenario": st.sampled_from(VALID_SCENARIOS),
            "duration": short_durations,
            "controller": st.sampled_from(sorted(CONTROLLERS)),
            "csv_kind": st.sampled_from(["none", *GOOD_OUTPUTS]),
            "json_kind": st.sampled_from(["none", *GOOD_OUTPUTS]),
        },
        wild={
            "scenario": scenarios(),
            "duration": durations,
            "controller": controller_names,
            "csv_kind": st.sampled_from(OUTPUT_KINDS),
            "json_kind": st.sampled_from(OUTPUT_KINDS),
        },
        max_wild=3,
    )
)
def test_sim_random_arguments_clean_or_one_line(work, capsys, a):
    scenario, duration, controller, csv_kind, json_kind = (
        a["scenario"], a["duration"], a["controller"], a["csv_kind"], a["json_kind"]
    )
    d = _example_dir(work)
    before = _files(d)
    csv = _output_path(csv_kind, d, "run.csv")
    js = _output_path(json_kind, d, "run.json")
    argv = [f"--scenario={scenario}", f"--duration={duration}", f"--controller={controller}"]
    argv += [f"--csv={csv}"] if csv is not None else []
    argv += [f"--metrics-json={js}"] if js is not None else []
    code, out, err = _call(sim.main, argv, capsys)
    if _assert_clean_or_one_line(code, err):
        assert 0 < float(duration) <= 0.05 and controller in CONTROLLERS
        if csv is None and js is None:
            assert '"body_acceleration"' in out
        for path in (csv, js):
            if path is not None:
                assert Path(path).is_file()
    else:
        assert _files(d) == before, "a refused run wrote a file"
        assert out == ""


@settings(FAST, max_examples=15 * FACTOR)
@given(csv_kind=st.sampled_from(OUTPUT_KINDS[1:]), json_kind=st.sampled_from(OUTPUT_KINDS[1:]))
def test_sim_bad_output_paths_refused_before_the_run(work, capsys, csv_kind, json_kind):
    d = _example_dir(work)
    before = _files(d)
    csv, js = _output_path(csv_kind, d, "run.csv"), _output_path(json_kind, d, "run.json")
    argv = ["--scenario", "step:0.01", "--duration", "0.01", f"--csv={csv}", f"--metrics-json={js}"]
    code, _, err = _call(sim.main, argv, capsys)
    ok = _assert_clean_or_one_line(code, err)
    assert ok == ({csv_kind, json_kind} <= GOOD_OUTPUTS)
    if not ok:
        assert _files(d) == before


# -- python -m susp_ros.compare ---------------------------------------------------------------


@pytest.fixture(scope="module")
def short_config(work) -> str:
    """The shipped params with the bumps at 0.01 / 0.03 s and road.duration 0.05 s: a quick valid compare."""
    data = yaml.safe_load(default_config_path().read_text())
    data["/**"]["ros__parameters"]["road"].update(duration=0.05, first_bump_time=0.01, second_bump_time=0.03)
    path = work / "short.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


_PARAMS = load_params()


def _builds_a_road(spec: str) -> bool:
    try:
        make_road(_PARAMS, spec)
    except InputError:
        return False
    return True


# Valid scenarios other than the paper's two are left out here: a road on which a passive table
# entry is exactly 0 (a symmetric step: no roll) makes reporting.relative_change divide by zero,
# see test_compare_symmetric_step_report below.
compare_scenarios = st.one_of(
    st.sampled_from(["same_time", "different_time"]),
    scenarios().filter(lambda s: not _builds_a_road(s)),
)


OUT_KINDS = ["new", "nested_new", "existing_dir", "is_file", "under_file", "proc", "empty", "nul"]
GOOD_OUT_KINDS = ["new", "nested_new", "existing_dir"]


def _out_dir(kind: str, d: Path) -> str:
    return {
        "new": str(d / "report"),
        "nested_new": str(d / "x" / "y" / "report"),
        "existing_dir": str(d / "a_dir"),
        "is_file": str(d / "a_file"),
        "under_file": str(d / "a_file" / "report"),
        "proc": "/proc/susp_ros_report",
        "empty": "",
        "nul": str(d / "re\0port"),
    }[kind]


@settings(FAST, max_examples=12 * FACTOR)
@given(
    a=arguments(
        valid={
            "out_kind": st.sampled_from(GOOD_OUT_KINDS),
            "scenario_list": st.lists(st.sampled_from(["same_time", "different_time"]), min_size=1, max_size=2),
            "controller_list": st.lists(st.sampled_from(sorted(CONTROLLERS)), min_size=1, max_size=2),
        },
        wild={
            "out_kind": st.sampled_from(OUT_KINDS),
            "scenario_list": st.lists(compare_scenarios, min_size=1, max_size=2),
            "controller_list": st.lists(controller_names, min_size=1, max_size=2),
        },
    )
)
@pytest.mark.slow
def test_compare_random_arguments_clean_or_one_line(work, short_config, capsys, a):
    out_kind, scenario_list, controller_list = a["out_kind"], a["scenario_list"], a["controller_list"]
    d = _example_dir(work)
    before = _files(d)
    argv = ["--config", short_config, f"--out={_out_dir(out_kind, d)}"]
    # (values that start with "-" would read as options: argparse's own, one-line, refusal)
    argv += ["--scenarios", *([s for s in scenario_list if not s.startswith("-")] or ["same_time"])]
    argv += ["--controllers", *([c for c in controller_list if not c.startswith("-")] or ["passive"])]
    code, _, err = _call(compare.main, argv, capsys)
    if _assert_clean_or_one_line(code, err):
        assert (Path(_out_dir(out_kind, d)) / "report.md").is_file()
    else:
        assert _files(d) == before, "a refused compare wrote a file"


def test_compare_symmetric_step_report(work, short_config, capsys):
    d = _example_dir(work)
    argv = ["--config", short_config, "--out", str(d / "r"), "--scenarios", "step:0.05", "--controllers", "fl_lqr"]
    code, _, err = _call(compare.main, argv, capsys)
    assert code == 0, err


def test_compare_refuses_bad_out_before_any_run(work, capsys):
    d = _example_dir(work)
    code, _, err = _call(compare.main, ["--out", str(d / "a_file" / "r")], capsys)
    assert code == 2 and err.count("\n") == 1 and "--out" in err and "not a directory" in err
    assert "[compare] 1/" not in err  # refused before the first run


# -- python -m susp_ros.calibrate and python -m susp_ros.tune ---------------------------------


class _WorkStarted(Exception):
    """Raised in place of the first expensive step: every check has passed."""


def _start_work(*args, **kwargs):
    raise _WorkStarted


@pytest.fixture(scope="module")
def config_copy(work) -> str:
    path = work / "params_copy.yaml"
    path.write_text(default_config_path().read_text())
    return str(path)


CONFIG_KINDS = ["copy", "missing", "dir", "nul", "proc"]


def _config(kind: str, d: Path, copy_path: str) -> str:
    return {
        "copy": copy_path,
        "missing": str(d / "nope.yaml"),
        "dir": str(d / "a_dir"),
        "nul": str(d / "p\0.yaml"),
        "proc": "/proc/self/status",
    }[kind]


int_args = st.one_of(st.integers(-5, 5), st.integers(), st.sampled_from(["x", "1.5", "", "1" * 4400]))


@settings(FAST, max_examples=25 * FACTOR)
@given(
    a=arguments(
        valid={
            "seed": st.integers(0, 2**64),
            "samples": st.integers(0, 1000),
            "refine": st.integers(0, 1000),
            "starts": st.integers(1, 5),
            "budget": st.floats(1e-3, 1e6).map(repr),
            "controller": st.sampled_from(["fl_lqr", "bounded_hybrid"]),
            "out_kind": st.sampled_from(GOOD_OUT_KINDS),
            "config_kind": st.just("copy"),
            "write": st.sampled_from([[], ["--write"], ["--no-write"]]),
        },
        wild={
            "seed": int_args,
            "samples": int_args,
            "refine": int_args,
            "starts": int_args,
            "budget": st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.sampled_from(["x", ""])),
            "controller": st.one_of(st.sampled_from(["passive", "skyhook"]), controller_names),
            "out_kind": st.sampled_from(OUT_KINDS),
            "config_kind": st.sampled_from(CONFIG_KINDS),
            "write": st.sampled_from([[], ["--write"], ["--no-write"]]),
        },
        max_wild=3,
    )
)
def test_tune_random_arguments_refused_or_start(work, config_copy, capsys, monkeypatch, a):
    seed, samples, refine, starts, budget = a["seed"], a["samples"], a["refine"], a["starts"], a["budget"]
    controller, out_kind, config_kind, write = a["controller"], a["out_kind"], a["config_kind"], a["write"]
    monkeypatch.setattr(tune, "_init", _start_work)
    d = _example_dir(work)
    before = _files(d)
    argv = [f"--seed={seed}", f"--samples={samples}", f"--refine={refine}", f"--starts={starts}",
            f"--budget-s={budget}", f"--controller={controller}", f"--out={_out_dir(out_kind, d)}",
            f"--config={_config(config_kind, d, config_copy)}", *write]
    try:
        code, _, err = _call(tune.main, argv, capsys)
    except _WorkStarted:
        capsys.readouterr()
        event("checks passed, work started")
        assert int(seed) >= 0 and 0 <= int(samples) <= tune.MAX_SAMPLES and int(starts) >= 1
        assert math.isfinite(float(budget)) and float(budget) > 0 and config_kind == "copy"
        assert out_kind in GOOD_OUT_KINDS and 0 <= int(refine) <= tune.MAX_REFINE
        return
    assert not _assert_clean_or_one_line(code, err)
    assert _files(d) == before


@settings(FAST, max_examples=12 * FACTOR)
@given(
    a=arguments(
        valid={"out_kind": st.sampled_from(GOOD_OUT_KINDS), "config_kind": st.just("copy")},
        wild={"out_kind": st.sampled_from(OUT_KINDS), "config_kind": st.sampled_from(CONFIG_KINDS)},
    ),
    write=st.sampled_from([[], ["--no-write"]]),
)
def test_calibrate_random_arguments_refused_or_start(work, config_copy, capsys, monkeypatch, a, write):
    out_kind, config_kind = a["out_kind"], a["config_kind"]
    monkeypatch.setattr(calibrate, "calibrate", _start_work)
    d = _example_dir(work)
    before = _files(d)
    argv = [f"--out={_out_dir(out_kind, d)}", f"--config={_config(config_kind, d, config_copy)}", *write]
    try:
        code, _, err = _call(calibrate.main, argv, capsys)
    except _WorkStarted:
        event("checks passed, work started")
        assert config_kind == "copy" and out_kind in GOOD_OUT_KINDS
        return
    assert not _assert_clean_or_one_line(code, err)
    assert _files(d) == before


# -- params loader ----------------------------------------------------------------------------

SHIPPED = yaml.safe_load(default_config_path().read_text())["/**"]["ros__parameters"]
GROUP_KEYS = [(g, k) for g, kv in SHIPPED.items() for k in kv]

values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(),
        st.integers(min_value=10**300, max_value=10**400),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=10),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=8,
)


@st.composite
def mutated_params(draw) -> dict:
    data = copy.deepcopy(SHIPPED)
    for _ in range(draw(st.integers(1, 4))):
        action = draw(st.sampled_from(["set", "set", "set", "delete", "add_key", "add_group", "replace_group"]))
        group, key = draw(st.sampled_from(GROUP_KEYS))
        if action == "set" and isinstance(data.get(group), dict):
            # often a plausible number, so that some mutated files still load
            data[group][key] = draw(st.one_of(values, st.floats(1e-6, 1e6), st.integers(1, 1000)))
        elif action == "delete" and isinstance(data.get(group), dict):
            data[group].pop(key, None)
        elif action == "add_key" and isinstance(data.get(group), dict):
            data[group][draw(st.text(max_size=8))] = draw(values)
        elif action == "add_group":
            data[draw(st.text(max_size=8))] = draw(values)
        elif action == "replace_group":
            data[group] = draw(values)
    return data


def _assert_params_or_config_error(build) -> None:
    try:
        result = build()
    except ConfigError as exc:
        event("refused")
        message = str(exc)
        assert message and "\n" not in message and len(message) < 2000, message
        return
    event("loaded")
    assert isinstance(result, Params)


@settings(FAST, max_examples=150 * FACTOR)
@given(data=mutated_params())
def test_params_from_dict_random_values_types_keys(data):
    _assert_params_or_config_error(lambda: params_from_dict(data))


@settings(FAST, max_examples=40 * FACTOR)
@given(data=values)
def test_params_from_dict_random_top_level(data):
    _assert_params_or_config_error(lambda: params_from_dict(data))


@settings(FAST, max_examples=60 * FACTOR)
@given(
    data=mutated_params(),
    layout=st.sampled_from(["ros", "plain", "ros_no_wildcard"]),
    raw=st.one_of(st.none(), st.binary(max_size=40), st.text(max_size=40)),
)
def test_load_params_random_yaml_files(work, data, layout, raw):
    path = Path(tempfile.mkdtemp(dir=work)) / "params.yaml"
    if raw is not None:
        path.write_bytes(raw if isinstance(raw, bytes) else raw.encode("utf-8", "surrogatepass"))
    else:
        doc = {"/**": {"ros__parameters": data}} if layout == "ros" else data
        if layout == "ros_no_wildcard":
            doc = {"plant": {"ros__parameters": data}}
        path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    _assert_params_or_config_error(lambda: load_params(path))


def test_load_params_odd_files(tmp_path):
    for name, content in (("latin1.yaml", "vehicle: {body_mass: 1\xe9}".encode("latin-1")),
                          ("bigint.yaml", b"vehicle: {body_mass: " + b"1" * 5000 + b"}"),
                          ("month.yaml", b"vehicle: {body_mass: 2001-13-45}")):
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(ConfigError) as err:
            load_params(path)
        assert name in str(err.value) and "\n" not in str(err.value)
    for path in (tmp_path, tmp_path / "missing.yaml", str(tmp_path / "nul\0.yaml")):
        with pytest.raises(ConfigError):
            load_params(path)


# -- the shared checks ------------------------------------------------------------------------


def test_run_columns_are_what_a_run_holds(params, plant):
    """The memory estimate's row: the float64 columns a run's one array really has."""
    result = simulate(plant, make_controller("passive", params, plant), make_road(params, "same_time"), 0.01)
    data = result.columns["t"].base  # every column is a view of the run's one array
    assert data.dtype == np.float64 and data.shape == (11, cli.RUN_COLUMNS)
    assert all(col.base is data for col in result.columns.values()) and len(result.columns) == cli.RUN_COLUMNS


def test_check_run_size_rules():
    assert cli.check_run_size(5.0, 1000.0, available_bytes=10**9) == pytest.approx(5001 * 8 * 38)  # 32 + 6 scratch
    with pytest.raises(InputError, match=r"--duration 1e\+12 s: .*PiB.*at most about"):
        cli.check_run_size(1e12, 1000.0, available_bytes=16 * 2**30)
    with pytest.raises(InputError, match="road.duration"):
        cli.check_run_size(100.0, 1000.0, "road.duration", runs=14, available_bytes=10**8)
    for bad in (0, -1.0, math.nan, math.inf, "x", None, 10**400):
        with pytest.raises(InputError, match="--duration: must be a finite number"):
            cli.check_run_size(bad, 1000.0)
    assert cli.available_memory_bytes() is None or cli.available_memory_bytes() > 0


def test_check_output_dir_and_writable(tmp_path):
    (tmp_path / "f").write_text("x")
    assert files.check_output_dir(tmp_path / "a" / "b", "--out") == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()  # nothing created
    for bad, rule in ((tmp_path / "f", "not a directory"), (tmp_path / "f" / "x", "not a directory"),
                      ("/proc/susp_ros_x", "cannot create a file")):
        with pytest.raises(cli.SuspRosError, match=rule):
            files.check_output_dir(bad, "--out")
    assert files.check_writable(tmp_path / "out.csv", "--csv") == tmp_path / "out.csv"
    for bad, rule in ((tmp_path, "is a directory"), (tmp_path / "nope" / "x.csv", "does not exist"),
                      (tmp_path / "f" / "x.csv", "not a directory"), ("/proc/x.csv", "cannot create a file"),
                      ("/dev/null", "not a regular file")):
        with pytest.raises(cli.SuspRosError, match=rule):
            files.check_writable(bad, "--csv")
    assert sorted(os.listdir(tmp_path)) == ["f"]  # the probes left nothing behind


def test_user_errors_catch_only_project_errors(capsys):
    with pytest.raises(SystemExit) as exc, cli.user_errors():
        raise InputError("--x: must be\nsomething")
    assert exc.value.code == 2
    assert capsys.readouterr().err == "error: --x: must be\\nsomething\n"
    with pytest.raises(ValueError, match="a bug"), cli.user_errors():
        raise ValueError("a bug")  # not the user's fault: keeps its traceback
    with pytest.raises(OSError), cli.user_errors():
        raise FileNotFoundError("a bug")
    with pytest.raises(SystemExit) as exc, cli.user_errors():
        raise KeyboardInterrupt
    assert exc.value.code == 130


def test_road_warnings_rule():
    # warned above stroke limit + static tire deflection (0.1 + 0.0213 m with the shipped params)
    assert road_warnings(_PARAMS, make_road(_PARAMS, "step:0.12")) == []
    (message,) = road_warnings(_PARAMS, make_road(_PARAMS, "step:-0.13:left"))
    assert message.startswith("step height 0.13 m exceeds") and "0.121 m" in message
    assert road_warnings(_PARAMS, make_road(_PARAMS, "same_time")) == []  # the paper's 4 cm bump
    assert road_warnings(_PARAMS, make_road(_PARAMS, "iso8608:H:1")) == []  # no height rule for random roads


def test_sim_diverging_config_is_one_line(tmp_path, capsys):
    data = yaml.safe_load(default_config_path().read_text())
    data["/**"]["ros__parameters"]["vehicle"]["body_mass"] = 2.2e8
    config = tmp_path / "heavy.yaml"
    config.write_text(yaml.safe_dump(data))
    csv = tmp_path / "run.csv"
    code, _, err = _call(sim.main, ["--scenario", "same_time", "--duration", "0.05", "--config", str(config),
                                    "--csv", str(csv)], capsys)
    assert code == 2 and err.startswith("error: run same_time/passive diverged") and err.count("\n") == 1
    assert not csv.exists()


# -- the three cases found by hand, as a user runs them ---------------------------------------


@pytest.mark.slow
def test_reported_huge_duration(tmp_path):
    csv = tmp_path / "run.csv"
    proc = run_cli("susp_ros.sim", "--scenario", "same_time", "--duration", "1e12", "--csv", str(csv))
    assert proc.returncode == 2
    assert_one_line_error(proc, "--duration", "memory")
    assert list(tmp_path.iterdir()) == []


def test_reported_csv_in_proc(tmp_path):
    js = tmp_path / "m.json"
    proc = run_cli("susp_ros.sim", "--scenario", "same_time", "--csv", "/proc/x.csv", "--metrics-json", str(js))
    assert proc.returncode == 2
    assert_one_line_error(proc, "--csv", "/proc")
    assert not Path("/proc/x.csv").exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_reported_five_metre_step(tmp_path):
    csv = tmp_path / "run.csv"
    proc = run_cli("susp_ros.sim", "--scenario", "step:5", "--csv", str(csv))
    assert proc.returncode == 2
    assert_one_line_error(proc, "step:5", "0.5 m")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_step_above_the_stroke_warns_and_runs(tmp_path):
    js = tmp_path / "m.json"
    proc = run_cli("susp_ros.sim", "--scenario", "step:0.3", "--duration", "0.6", "--metrics-json", str(js))
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: step height 0.3 m") and "end stop" in lines[0]
    assert js.is_file()


# -- one argument convention for every program ------------------------------------------------

#: Every program and the arguments it requires (so that the bad option is what is refused).
PROGRAMS = {
    "sim": ["--scenario", "same_time"],
    "compare": [],
    "run": ["--scenario", "same_time", "--bag", "never_created"],
    "job": [],
    "report": ["never_read"],
    "sweep": ["--scenarios", "same_time", "--controllers", "passive", "--out", "never_written.parquet"],
    "calibrate": [],
    "tune": [],
    "reference": ["never_read"],
    "params_table": [],
}


@pytest.mark.parametrize("program", PROGRAMS)
def test_a_bad_option_is_one_line_and_exit_2_on_every_program(program, capsys):
    main = importlib.import_module(f"susp_ros.apps.{program}").main
    code, out, err = _call(main, [*PROGRAMS[program], "--no-such-option"], capsys)
    assert code == 2 and out == "", (program, out)
    assert err.startswith("error: ") and err.count("\n") == 1 and "--no-such-option" in err, (program, err)
    assert "usage:" not in err and f"python -m susp_ros.{program}" in err  # the one line names the program


def test_job_compares_every_figure_of_the_five_table_metrics():
    from susp_ros.apps.job import largest_difference

    _, offline = run_offline("different_time", "passive")
    names = ("body_displacement", "body_acceleration", "roll_angle", "roll_acceleration", "suspension_deflection")
    assert largest_difference(copy.deepcopy(offline), offline) == 0.0
    for name in names:
        for kind in ("rms", "max", "max_mean_of_impacts"):
            recorded = copy.deepcopy(offline)
            recorded[name][kind] += 3e-9
            assert largest_difference(recorded, offline) == pytest.approx(3e-9, rel=1e-3), (name, kind)
            recorded[name][kind] = math.nan
            assert math.isnan(largest_difference(recorded, offline)), (name, kind)


def run_offline(scenario: str, controller: str):
    from susp_ros.engine.experiment import run

    return run(_PARAMS, scenario, controller, duration_s=0.05)
