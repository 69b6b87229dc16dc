"""Parameters: the shipped file is complete, and every kind of bad input stops with one line."""

from __future__ import annotations

import json
import math
import re

import pytest
import yaml
from helpers import assert_one_line_error, run_cli

from susp_ros.apps.config_edit import update_params_file
from susp_ros.errors import InputError
from susp_ros.model.params import (
    HYBRID_LAWS,
    HYBRID_TERMS,
    KNEES_OFF,
    ConfigError,
    default_config_path,
    group_fields,
    hybrid_law_terms,
    hybrid_law_values,
    load_params,
    params_to_dict,
    with_overrides,
)

MODEL_DOC_KEYS = [  # docs/model.md section 7, first column, as grouped in config/params.yaml
    "vehicle.half_track",
    "vehicle.body_mass",
    "vehicle.roll_inertia",
    "vehicle.wheel_mass",
    "vehicle.tire_stiffness",
    "strut.bore",
    "strut.rod",
    "strut.stroke_limit",
    "strut.end_stop_stiffness",
    "gas.precharge_pressure",
    "gas.gas_volume",
    "gas.polytropic_exponent",
    "valve.oil_density",
    "valve.orifice_cd",
    "valve.check_valve_cd",
    "valve.nominal_orifice_area",
    "valve.pipe_diameter",
    "valve.pipe_length_1",
    "valve.pipe_length_2",
    "valve.friction_factor",
    "valve.check_valve_area",
    "valve.orifice_area_min",
    "valve.orifice_area_max",
    "road.speed",
    "sim.control_rate",
]


def _raw():
    return yaml.safe_load(default_config_path().read_text())


def _write(tmp_path, mutate) -> str:
    data = _raw()
    mutate(data["/**"]["ros__parameters"])
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_shipped_file_holds_every_model_md_parameter_with_a_comment():
    params = load_params()
    flat = {f"{g}.{k}": v for g, kv in params_to_dict(params).items() for k, v in kv.items()}
    for key in MODEL_DOC_KEYS:
        assert key in flat
    text = default_config_path().read_text()
    for key in MODEL_DOC_KEYS:  # every value carries a unit/source comment on its line
        name = key.split(".")[1]
        line = next(ln for ln in text.splitlines() if re.match(rf"\s+{name}:", ln))
        assert "#" in line, line
    assert params.vehicle.body_mass == 12000.0 and params.gas.precharge_pressure == 9.25e6


def test_table1_values():
    p = load_params()
    assert (p.vehicle.half_track, p.vehicle.wheel_mass) == (1.0, 500.0)
    # J: fitted in the shipped config inside the physical range of a crane body; the
    # paper's printed value is the paper_j variant, which differs in nothing but the fitted values
    assert 4000.0 < p.vehicle.roll_inertia < 12000.0 * (1.25**2 + 1.0**2)
    paper = load_params(default_config_path().with_name("params_paper_j.yaml"))
    assert paper.vehicle.roll_inertia == 4000.0
    fitted = {"vehicle.roll_inertia", "road.speed", "valve.check_valve_area"}
    assert paper == with_overrides(p, {k: getattr(getattr(paper, k.split(".")[0]), k.split(".")[1]) for k in fitted})
    assert (p.vehicle.tire_stiffness, p.strut.bore, p.strut.rod, p.gas.gas_volume) == (3.0e6, 0.11, 0.09, 1.3e-3)
    assert p.valve.orifice_area_min == pytest.approx(0.2 * p.valve.nominal_orifice_area)
    assert p.valve.orifice_area_max == pytest.approx(3.0 * p.valve.nominal_orifice_area)


BAD_CASES = [
    ("unknown key", lambda d: d["vehicle"].__setitem__("body_mas", 1.0), "vehicle.body_mas", "unknown key"),
    ("missing key", lambda d: d["vehicle"].pop("body_mass"), "vehicle.body_mass", "missing key"),
    ("missing group", lambda d: d.pop("valve"), "valve", "missing"),
    ("negative mass", lambda d: d["vehicle"].__setitem__("body_mass", -12000.0), "vehicle.body_mass", "> 0"),
    ("zero stiffness", lambda d: d["vehicle"].__setitem__("tire_stiffness", 0), "vehicle.tire_stiffness", "> 0"),
    ("zero area", lambda d: d["valve"].__setitem__("nominal_orifice_area", 0.0), "valve.nominal_orifice_area", "> 0"),
    ("negative volume", lambda d: d["gas"].__setitem__("gas_volume", -1e-3), "gas.gas_volume", "> 0"),
    ("non-numeric", lambda d: d["strut"].__setitem__("bore", "wide"), "strut.bore", "number"),
    ("boolean", lambda d: d["vehicle"].__setitem__("wheel_mass", True), "vehicle.wheel_mass", "number"),
    ("bad choice", lambda d: d["gas"].__setitem__("topology", "crossed"), "gas.topology", "one of"),
    ("short q", lambda d: d["control"].__setitem__("q", [1.0, 2.0]), "control.q", "list of 5"),
    ("huge int", lambda d: d["vehicle"].__setitem__("body_mass", 10**400), "vehicle.body_mass", "number"),
    ("too fast", lambda d: d["road"].__setitem__("speed", 60.0), "road.speed", "at most 50 m/s"),
    ("bump too high", lambda d: d["road"].__setitem__("bump_height", 0.6), "road.bump_height", "at most 0.5 m"),
    ("rate below Wk", lambda d: d["sim"].__setitem__("control_rate", 150.0), "sim.control_rate", "[200.0"),
    ("substeps", lambda d: d["sim"].__setitem__("substeps", 10**6), "sim.substeps", "1..10000"),
    ("key with newline", lambda d: d["vehicle"].__setitem__("a\nb", 1.0), "vehicle.'a\\nb'", "unknown key"),
]


@pytest.mark.parametrize("label,mutate,key,rule", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_config_is_refused_naming_key_and_rule(tmp_path, label, mutate, key, rule):
    path = _write(tmp_path, mutate)
    with pytest.raises(ConfigError) as err:
        load_params(path)
    assert key in str(err.value) and rule in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("label,mutate,key,rule", BAD_CASES[:8:2], ids=[c[0] for c in BAD_CASES[:8:2]])
def test_cli_bad_config_one_line_nonzero_nothing_written(tmp_path, label, mutate, key, rule):
    path = _write(tmp_path, mutate)
    csv = tmp_path / "out.csv"
    csv.write_text("precious")
    proc = run_cli("susp_ros.sim", "--scenario", "same_time", "--config", path, "--csv", str(csv))
    assert_one_line_error(proc, key, rule)
    assert csv.read_text() == "precious"


@pytest.mark.slow
def test_cli_malformed_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    vehicle: [1, 2\n")
    assert_one_line_error(run_cli("susp_ros.sim", "--scenario", "same_time", "--config", str(bad)), "broken.yaml")
    missing = tmp_path / "nope.yaml"
    assert_one_line_error(run_cli("susp_ros.sim", "--scenario", "same_time", "--config", str(missing)), "nope.yaml")


@pytest.mark.slow
def test_cli_bad_scenario_and_output_dir(tmp_path):
    assert_one_line_error(run_cli("susp_ros.sim", "--scenario", "sometime"), "sometime")
    out = tmp_path / "no_such_dir" / "x.csv"
    assert_one_line_error(run_cli("susp_ros.sim", "--scenario", "same_time", "--csv", str(out)), "does not exist")


@pytest.mark.slow
def test_cli_writes_csv_and_metrics(tmp_path):
    csv, js = tmp_path / "run.csv", tmp_path / "run.json"
    proc = run_cli(
        "susp_ros.sim", "--scenario", "different_time", "--controller", "passive", "--duration", "2",
        "--csv", str(csv), "--metrics-json", str(js),
    )
    assert proc.returncode == 0, proc.stderr
    header = csv.read_text().splitlines()[0]
    assert header == (
        "t,z_lw,dz_lw,z_rw,dz_rw,z_b,dz_b,theta,dtheta,ddz_b,ddtheta,s_l,s_r,z_lr,z_rr,area_l,area_r,cmd_area_l,cmd_area_r,"
        "p_l,p_r,f_l,f_r"
    )
    assert len(csv.read_text().splitlines()) == 1 + 2001
    doc = json.loads(js.read_text())
    for name in ("body_displacement", "body_acceleration", "roll_angle", "roll_acceleration", "suspension_deflection"):
        assert set(doc[name]) == {"rms", "max", "max_mean_of_impacts"}
        assert doc[name]["rms"] > 0
    assert doc["wk_rms_body_acceleration"] > 0 and "dynamic_tire_load_rms_ratio" in doc


def test_update_params_file_keeps_comments_and_validates(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(default_config_path().read_text())
    update_params_file(path, {"road.speed": 10.5, "control.q": [1.0, 2.0, 3.0, 4.0, 5.0]})
    p = load_params(path)
    assert p.road.speed == 10.5 and p.control.q == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert "# d [m]; paper Table 1" in path.read_text()
    before = path.read_text()
    with pytest.raises(ConfigError):
        update_params_file(path, {"vehicle.body_mass": -1.0})
    assert path.read_text() == before


# -- one rule type: checks, descriptors and tables from the same Rule ---------------------------


def test_rule_says_the_same_rule_as_message_descriptor_and_table():
    from susp_ros.model.rules import Rule

    cases = [  # rule, accepted, refused, message text, descriptor constraint, table cell
        (Rule.positive(), [1e-9, 3], [0, 0.0, -1.0, True, "1", math.inf, 10**400],
         "must be a number > 0", "value > 0", "> 0"),
        (Rule.nonnegative(), [0, 0.0, 2.5], [-1e-12, math.nan, None], "must be a number >= 0", "value >= 0", ">= 0"),
        (Rule.between(1.0, 1.67), [1.0, 1.3, 1.67], [0.99, 1.671, "1.2"],
         "must be a number in [1.0, 1.67]", "1.0 <= value <= 1.67", "range [1, 1.67]"),
        (Rule.integer(1), [1, 10**6], [0, 1.0, True, "2"], "must be an integer >= 1", "integer >= 1", ">= 1"),
        (Rule.integer(-1, 4095), [-1, 0, 4095], [-2, 4096, 3.0],
         "must be an integer in [-1, 4095]", "-1 <= value <= 4095", "range [-1, 4095]"),
        (Rule.one_of(("none", "zstd")), ["none", "zstd"], ["None", "", 0],
         "must be one of none, zstd", "one of: none, zstd", "one of `none`, `zstd`"),
        (Rule.list_of(2, Rule.positive()), [[1.0, 2.0], (3, 4)], [[1.0], [1.0, 0.0], "ab", [1.0, "2"]],
         "must be a list of 2 numbers, each a number > 0", "2 numbers, each > 0", "2 numbers, each > 0"),
    ]
    for rule, good, bad, text, constraint, cell in cases:
        assert (rule.text, rule.constraint, rule.markdown) == (text, constraint, cell)
        for value in good:
            assert rule.reason(value) is None, (rule, value)
            rule.check("group.key", value)
        for value in bad:
            assert rule.reason(value).startswith(text + " (got "), (rule, value)
            with pytest.raises(ConfigError, match=r"^group\.key: " + re.escape(text)):
                rule.check("group.key", value)
    # what a ROS descriptor can state as a range: inclusive bounds on both sides, nothing else
    assert Rule.between(0.0, 1e7).float_range == (0.0, 1e7) and Rule.positive().float_range is None
    assert Rule.integer(0, 64).int_range == (0, 64) and Rule.integer(1).int_range is None
    assert Rule.between(0.0, 1.0).int_range is None and Rule.integer(0, 64).float_range is None
    extra = Rule.integer(-1, 10, extra=lambda v: "not this one" if v == 3 else None)
    assert extra.reason(3) == "not this one" and extra.reason(4) is None and "[-1, 10]" in extra.reason(11)


def test_ros_descriptor_is_built_from_the_rule():
    from susp_ros.model.rules import Rule
    from susp_ros.ros.runtime.parameters import descriptor

    d = descriptor("run length [s]", Rule.between(0.0, 1e7), read_only=True)
    assert d.description == "run length [s]" and d.read_only
    assert [(r.from_value, r.to_value, r.step) for r in d.floating_point_range] == [(0.0, 1e7, 0.0)]
    assert not d.integer_range
    assert d.additional_constraints == (
        "0.0 <= value <= 10000000.0; fixed while the node runs (restart the node to change it)"
    )
    d = descriptor("preview", Rule.integer(1, 1000), read_only=False)
    assert [(r.from_value, r.to_value, r.step) for r in d.integer_range] == [(1, 1000, 1)] and not d.read_only
    assert d.additional_constraints == "1 <= value <= 1000"
    d = descriptor("body mass [kg]", Rule.positive(), read_only=False)
    assert not d.floating_point_range and d.additional_constraints == "value > 0"
    assert descriptor("bag directory", None, read_only=True).additional_constraints.startswith("fixed while")


def test_every_model_parameter_has_a_rule_that_takes_the_shipped_value():
    from susp_ros.model.params import GROUP_NAMES, group_fields, markdown_table

    flat = {f"{g}.{k}": v for g, kv in params_to_dict(load_params()).items() for k, v in kv.items()}
    table = markdown_table()
    rows = [ln for ln in table.splitlines()[2:]]
    assert len(rows) == len(flat)
    for group in GROUP_NAMES:
        for f in group_fields(group):
            key = f"{group}.{f.name}"
            assert f.metadata["rule"].reason(flat[key]) is None, key
            row = next(r for r in rows if r.startswith(f"| `{key}` |"))
            assert f.metadata["rule"].markdown.replace("|", "\\|") in row and f"`{flat[key]}`" in row
    # a cell never breaks the table: descriptions with '|' are escaped
    assert all(len(re.split(r"(?<!\\)\|", ln)) == 5 + 2 for ln in rows)


def test_node_parameter_table_lists_every_node_parameter_with_its_rule():
    from susp_ros.ros.nodes import plant as plant_node
    from susp_ros.ros.nodes import road as road_node
    from susp_ros.ros.runtime.parameters import node_markdown_table

    table = node_markdown_table()
    assert "| plant | `mode` | `'lockstep'` | read-only |" in table and "(one of `lockstep`, `realtime`)" in table
    assert "| plant | `command_timeout` | `0.02` | yes |" in table and "(range [0, 10])" in table
    assert len(table.splitlines()) == 2 + sum(len(m.NODE_PARAMS) for m in _node_modules())
    scenario = next(p for p in road_node.NODE_PARAMS if p.name == "scenario")
    assert "|" in scenario.description and scenario.description.replace("|", "\\|") in table
    assert all(p.name in table for p in plant_node.NODE_PARAMS)


def _node_modules():
    import importlib

    return [importlib.import_module(f"susp_ros.ros.nodes.{n}") for n in ("plant", "controller", "road", "recorder",
                                                                          "player", "foxglove")]


def test_duration_rule():
    from susp_ros.model.rules import check_duration

    assert check_duration(2, "--duration") == 2.0 and check_duration("0.5") == 0.5
    for bad in (0, 0.0, -1.0, math.nan, math.inf, "soon", None, 10**400, [1.0]):
        with pytest.raises(InputError, match=r"^--duration: must be a finite number of seconds > 0 \(got "):
            check_duration(bad, "--duration")
    assert check_duration("0", "duration", zero_means="road.duration") == 0.0
    with pytest.raises(InputError, match=r"^duration: must be a finite number of seconds >= 0 \(0 = road.duration\)"):
        check_duration(-1.0, "duration", zero_means="road.duration")


def test_messages_show_plain_numbers():
    import numpy as np

    from susp_ros.model.rules import plain, short_repr

    assert short_repr([np.float64(0.0), np.float64(1.5)]) == "[0.0, 1.5]"
    assert short_repr(np.array([1.0, 2.0])) == "[1.0, 2.0]" and short_repr((np.int64(3),)) == "(3,)"
    assert plain({"q": np.zeros(2)}) == {"q": [0.0, 0.0]} and type(plain(np.float64(2.0))) is float
    # the refusals a user sees for LQR weights (ros2 param set control.q, --set control.q=...)
    from susp_ros.control.lqr import WeightError, check_weights

    for q, r, shown in (([0.0] * 5, [1.0, 1.0], "q=[0.0, 0.0, 0.0, 0.0, 0.0]"),
                        (np.ones(4), np.ones(2), "q=[1.0, 1.0, 1.0, 1.0], r=[1.0, 1.0]"),
                        (np.array([-1.0, 1, 1, 1, 1]), [1, 1], "q=[-1.0, 1.0, 1.0, 1.0, 1.0], r=[1.0, 1.0]"),
                        ([np.float64(1.0)] * 5, [np.float64(1.0), np.nan], "r=[1.0, nan]")):
        with pytest.raises(WeightError) as err:
            check_weights(q, r)
        assert shown in str(err.value) and "np." not in str(err.value), str(err.value)


# In a process of its own (the graph on a leased domain, no traffic needed): for each list of -p
# overrides, a node with a context of its own declares the model and the plant's parameters from the
# shipped params file and the overrides; what it declared, or the one-line refusal.
_DECLARE = r"""
import json, sys
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from susp_ros.model.params import ConfigError
from susp_ros.ros.runtime.parameters import declare_model_parameters, declare_node_parameters
from susp_ros.ros.nodes.plant import NODE_PARAMS

results = []
for overrides in json.loads(sys.argv[2]):
    context = rclpy.Context()
    rclpy.init(args=["probe", "--ros-args", "--params-file", sys.argv[1], *overrides], context=context)
    node = Node("plant", context=context)
    try:
        model = declare_model_parameters(node)
        values = declare_node_parameters(node, NODE_PARAMS)
    except ConfigError as exc:
        results.append({"error": str(exc)})
    else:
        out = {}
        for name in ("duration", "mode", "control.q", "vehicle.body_mass", "sim.substeps"):
            d = node.describe_parameter(name)
            value = node.get_parameter(name).value
            out[name] = [list(value) if name == "control.q" else value, Parameter.Type(d.type).name,
                         d.dynamic_typing, d.read_only]
        out["model_q"] = list(model.control.q)
        out["values_duration"] = values["duration"]
        results.append(out)
    node.destroy_node()
    rclpy.shutdown(context=context)
print(json.dumps(results))
"""


def _declared(*cases: list[str]) -> list[dict]:
    import subprocess
    import sys

    from helpers import cli_env, next_domain

    from susp_ros.ros.runtime.env import ros_env

    proc = subprocess.run([sys.executable, "-c", _DECLARE, str(default_config_path()), json.dumps(cases)],
                          env=cli_env(ros_env(next_domain())), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.ros
def test_node_declares_given_values_with_their_declared_type_and_rule():
    refused = {
        "duration:=soon": "duration: must be a floating-point number (got 'soon')",
        "duration:=2e7": "duration: must be a number in [0.0, 10000000.0] (got 20000000.0)",
        "mode:=fast": "mode: must be one of lockstep, realtime (got 'fast')",
        "min_subscribers:=1.5": "min_subscribers: must be an integer (got 1.5)",
        "control.r:=[1.0]": "control.r: must be a list of 2 numbers, each a number > 0 (got [1.0])",
        "vehicle.body_mass:=-3.0": "vehicle.body_mass: must be a number > 0 (got -3.0)",
    }
    given = ["-p", "duration:=2", "-p", "control.q:=[1, 2, 3, 4, 5]", "-p", "mode:=realtime", "-p",
             "vehicle.body_mass:=9000"]
    got, *errors = _declared(given, *(["-p", override] for override in refused))
    # integers given for floating-point parameters: the same numbers, kept as floats; types fixed, read-only
    assert got["duration"] == [2.0, "DOUBLE", False, True] and got["values_duration"] == 2.0
    assert got["control.q"] == [[1.0, 2.0, 3.0, 4.0, 5.0], "DOUBLE_ARRAY", False, True]
    assert got["model_q"] == [1.0, 2.0, 3.0, 4.0, 5.0] and got["mode"] == ["realtime", "STRING", False, True]
    assert got["vehicle.body_mass"] == [9000.0, "DOUBLE", False, True]
    assert got["sim.substeps"] == [load_params().sim.substeps, "INTEGER", False, True]
    assert errors == [{"error": message} for message in refused.values()]


# -- params files that are not what they seem: one line, exit 2, before any work, on every path ----


def _bad_params_files(d) -> dict[str, tuple[str, str]]:
    """{case: (path, words the refusal must say)}; each file is made here, on purpose, broken one way."""
    import os

    shipped = default_config_path().read_text()
    files = {}
    mixed = d / "mixed_list.yaml"  # PyYAML reads it; rcl refuses a list of integers and floats
    mixed.write_text(re.sub(r"(?m)^(\s*)q: .*$", r"\1q: [1, 2.5, 3, 4, 5]", shipped))
    files["rcl_cannot_parse"] = (str(mixed), "ROS cannot read")
    loop = d / "loop_a.yaml"
    os.symlink(d / "loop_b.yaml", loop)
    os.symlink(loop, d / "loop_b.yaml")
    files["symlink_loop"] = (str(loop), "loop of symbolic links")
    section = d / "no_wildcard.yaml"
    section.write_text(shipped.replace("/**:", "plant:", 1))
    files["no_wildcard_section"] = (str(section), "/**")
    binary = d / "binary.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    files["binary"] = (str(binary), "binary")
    twice = d / "twice.yaml"
    twice.write_text(re.sub(r"(?m)^(\s*)body_mass: .*$", r"\g<0>\n\1body_mass: 1.0", shipped, count=1))
    files["duplicate_key"] = (str(twice), "body_mass given twice")
    files["dev_zero"] = ("/dev/zero", "a device")
    fifo = d / "fifo.yaml"
    os.mkfifo(fifo)
    files["fifo"] = (str(fifo), "a FIFO")
    return files


CASES = ("rcl_cannot_parse", "symlink_loop", "no_wildcard_section", "binary", "duplicate_key", "dev_zero", "fifo")


@pytest.mark.ros
def test_params_file_faults_are_one_line_and_exit_2_before_any_work(tmp_path):
    import subprocess
    import sys
    import time

    from helpers import cli_env, next_domain

    from susp_ros.ros.runtime.env import ros_env

    files = _bad_params_files(tmp_path)
    assert set(files) == set(CASES)
    env = cli_env(ros_env(next_domain()))
    for case, (path, words) in files.items():
        # the offline loader (sim, report, calibrate...): every case but the one only rcl refuses
        if case != "rcl_cannot_parse":
            with pytest.raises(ConfigError) as err:
                load_params(path)
            assert words in str(err.value) and path in str(err.value), (case, str(err.value))
        # a node started with the file: one line, exit 2, before rcl or the node start (no log line)
        started = time.monotonic()
        node = subprocess.run([sys.executable, "-m", "susp_ros.ros.nodes.plant", "--ros-args", "--params-file", path],
                              env=env, capture_output=True, text=True, timeout=60)
        assert node.returncode == 2, (case, node.stderr)
        assert_one_line_error(node, words, path)
        assert time.monotonic() - started < 30, case  # /dev/zero and the FIFO are not read
        # the programs: run --config (nothing started, no bag), sim --config
        bag = tmp_path / f"bag_{case}"
        out = run_cli("susp_ros.run", "--scenario", "same_time", "--bag", str(bag), "--config", path, env=env)
        assert out.returncode == 2 and not bag.exists(), (case, out.stderr)
        assert_one_line_error(out, words)
        if case != "rcl_cannot_parse":
            out = run_cli("susp_ros.sim", "--scenario", "same_time", "--controller", "passive", "--config", path,
                          "--duration", "0.01")
            assert out.returncode == 2, (case, out.stderr)
            assert_one_line_error(out, words)


@pytest.mark.ros
def test_a_typed_override_rcl_drops_is_refused():
    """rcl keeps a params file's value when -p gives another type (-p sim.substeps:=2.0 over 4): the
    node reads its own command line, sees the override was not taken and refuses it in one line; a
    -p naming no parameter of the node (a typo) is refused too, and one rcl cannot parse is one line."""
    import subprocess
    import sys

    from helpers import cli_env, next_domain

    from susp_ros.ros.runtime.env import ros_env

    env = cli_env(ros_env(next_domain()))
    cases = (("sim.substeps:=2.0", ("-p sim.substeps:=2.0", "not taken", "an integer")),
             ("sim.substep:=2", ("-p sim.substep:=2", "no parameter sim.substep")),
             ("control.q:=[1, 2.5, 3, 4, 5]", ("ROS refused the command line", "same type")))
    for override, words in cases:
        node = subprocess.run([sys.executable, "-m", "susp_ros.ros.nodes.plant", "--ros-args", "--params-file",
                               str(default_config_path()), "-p", override, "-p", "startup_timeout:=0.1"],
                              env=env, capture_output=True, text=True, timeout=60)
        assert node.returncode == 2, node.stderr
        assert_one_line_error(node, *words)


# In a process of its own: ros2 param set's values as rclpy hands them to a node (YAML 1.1 reads
# 3.0e5 as the string '3.0e5'): the refusal says how to write the float; 3.0e+5 is taken.
_SET = r"""
import json, sys
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from susp_ros.ros.runtime.parameters import declare_model_parameters, install_validation

rclpy.init(args=["probe", "--ros-args", "--params-file", sys.argv[1]])
node = Node("controller")
declare_model_parameters(node, read_only_groups=("road", "sim"))
install_validation(node)
out = []
for value in ("3.0e5", 3.0e5, "heavy", ["1e5", "2e5"]):
    name = "control.skyhook_gain" if not isinstance(value, list) else "control.r"
    result = node.set_parameters([Parameter(name, value=value)])[0]
    out.append([result.successful, result.reason, node.get_parameter(name).value == value])
print(json.dumps(out))
"""


@pytest.mark.ros
def test_a_float_written_as_text_is_refused_saying_how_to_write_it():
    import subprocess
    import sys

    from helpers import cli_env, next_domain

    from susp_ros.ros.runtime.env import ros_env

    proc = subprocess.run([sys.executable, "-c", _SET, str(default_config_path())],
                          env=cli_env(ros_env(next_domain())), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    text, number, word, texts = json.loads(proc.stdout.strip().splitlines()[-1])
    assert text[0] is False and "wrong type" in text[1] and "3.0e+5" in text[1] and "300000.0" in text[1], text
    assert number == [True, "", True]
    assert word[0] is False and "wrong type" in word[1] and "e+" not in word[1], word  # no hint for a word
    assert texts[0] is False and "1e+5" in texts[1], texts


def test_both_hybrid_laws_take_their_keys_and_rules_from_one_schema():
    """knee_hybrid has a key per term of HYBRID_TERMS, bounded_hybrid one per term but the knees'
    (its knees off, mu = 1: no key to set them); each key's rule is the term's."""
    fields = {f.name: f for f in group_fields("control")}
    for law, prefix in HYBRID_LAWS.items():
        keys = {k for k in fields if k.startswith(f"{prefix}_")}
        want = set(HYBRID_TERMS) - (set(KNEES_OFF) if law == "bounded_hybrid" else set())
        assert keys == {f"{prefix}_{t}" for t in want} and set(hybrid_law_terms(law)) == want
        for term in want:
            f = fields[f"{prefix}_{term}"]
            assert f.metadata["rule"] is HYBRID_TERMS[term][0] and f.metadata["description"].startswith(law)
    params = load_params()
    assert hybrid_law_values(params.control, "bounded_hybrid")["passive_knee"] == 0.0
    assert hybrid_law_values(params.control, "knee_hybrid")["passive_knee"] == params.control.kh_passive_knee
    with pytest.raises(ConfigError, match=r"^control\.bh_passive_knee: unknown parameter$"):
        with_overrides(params, {"control.bh_passive_knee": 0.1})
    with pytest.raises(ConfigError, match=r"control\.bh_force_rebound: must be a number > 0"):
        with_overrides(params, {"control.bh_force_rebound": -1.0})
