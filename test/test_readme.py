"""The README's commands and figures, as a user meets them.

Every command line in the README's shell blocks is either run here, from a fresh directory, with
the outputs it names checked against values derived independently (the offline engine, the
committed reference results), or named in ``NOT_RUN_HERE`` with the reason; the commands of the
external-controller section run together (graph and the user's node at once); those of the ROS way
(a system ROS install) are checked for what they name. The generated
results table must be what ``scripts/update_readme.py`` makes from ``report/metrics.json``, the
robustness table what it makes from ``report/robustness/summary.json``, the bound table what it
makes from ``report/bound/summary.json``.
"""

from __future__ import annotations

import ast
import csv
import importlib
import importlib.util
import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import ROOT, cli_env, next_domain
from PIL import Image

from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.engine.experiment import run
from susp_ros.engine.period import CSV_COLUMNS
from susp_ros.model.layout import SIM_CSV_COLUMNS
from susp_ros.model.params import load_params
from susp_ros.ros.runtime.env import LOOPBACK_PROFILE, RMW, ros_env
from susp_ros.ros.spec import check_request
from susp_ros.wire import topics as tp
from susp_ros.wire.conventions import DEFAULT_DOMAIN_ID

README = ROOT / "README.md"
# Commands the suite cannot run inside itself, with the reason (CI runs the second; the first is
# the main job, checked from a fresh clone before every landing and by its own tests of job.py).
NOT_RUN_HERE = {
    "bash scripts/main.sh": "the main job (6 graph runs, about 90 s); its parts are tested in test_reference.py",
    "bash scripts/test.sh": "this test suite itself",
    "bash scripts/test.sh --quick": "a selection of this test suite",
}
# The README's ROS way: the ros2 CLI and launch are not on PyPI, so those commands are checked for
# what they name (test_readme_ros_way_names_what_the_package_installs); test_colcon.py builds the
# package with colcon and runs an installed executable.
ROS_WAY = "ros-way"


# The README's section on a controller of the user's own: its commands run together, in
# test_readme_external_controller_quick_start.
EXTERNAL = "quickstart-external"


def _commands(text: str | None = None) -> list[str]:
    """Every command line of the ```bash blocks of ``text`` (default: the README), comments stripped."""
    out = []
    text = README.read_text(encoding="utf-8") if text is None else text
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #", 1)[0].strip()
            if line:
                out.append(line)
    return out


def _section(name: str) -> str:
    """The README's text between ``<!-- name:begin -->`` and ``<!-- name:end -->``."""
    text = README.read_text(encoding="utf-8")
    match = re.search(rf"<!-- {name}:begin -->\n(.*?)<!-- {name}:end -->", text, re.S)
    assert match, f"README.md has no {name} section"
    return match.group(1)


def _python_commands() -> list[str]:
    """The single runs: the README's ``.venv/bin/python`` lines outside the external-controller section."""
    external = set(_commands(_section(EXTERNAL)))
    return [c for c in _commands() if c.startswith(".venv/bin/python ") and c not in external]


def test_every_readme_command_is_run_here_or_says_why_not():
    commands = _commands()
    assert commands, "the README shows no command"
    external = _commands(_section(EXTERNAL))
    ros_way = _commands(_section(ROS_WAY))
    for c in commands:
        assert c in NOT_RUN_HERE or c in external or c in ros_way or c.startswith(".venv/bin/python -m susp_ros."), c
    for c in NOT_RUN_HERE:
        assert c in commands, f"NOT_RUN_HERE names {c!r}, which the README no longer shows"
        assert (ROOT / shlex.split(c)[1]).is_file(), c


def _run(command: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    argv = shlex.split(command)
    argv[0] = sys.executable  # the README's .venv/bin/python is this interpreter
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _reference(key: str) -> dict:
    return json.loads((ROOT / "report" / "metrics.json").read_text())[key]


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


@pytest.mark.slow
@pytest.mark.ros
def test_readme_single_runs_give_the_reference_results(tmp_path):
    """The README's single offline run and single recorded ROS run, from a directory outside the
    repository: the offline metrics equal the reference results the README's table is made from,
    and the bag holds the whole run, labelled complete; its info names the topics and its export
    has sim's columns and one row per recorded state."""
    env = cli_env({"ROS_DOMAIN_ID": str(next_domain())})
    commands = _python_commands()
    assert any("susp_ros.sim" in c for c in commands) and any("susp_ros.run" in c for c in commands)
    for command in commands:
        done = _run(command, tmp_path, env)
        assert done.returncode == 0, (command, done.stderr[-3000:])
        argv = shlex.split(command)
        if argv[2] == "susp_ros.bags":  # the recorded run's tools, on the bag the run line wrote
            if argv[3] == "info":
                out = done.stdout
                assert "/suspension/joint_states" in out and "scenario: different_time" in out, out
            else:
                exported = tmp_path / argv[argv.index("--csv") + 1]
                with open(exported, newline="") as fh:
                    rows = list(csv.DictReader(fh))
                assert list(rows[0]) == list(SIM_CSV_COLUMNS)
                assert len(rows) == len(read_bag(tmp_path / argv[4])["/suspension/joint_states"])
            continue
        opts = dict(zip(argv[3::2], argv[4::2], strict=False))
        scenario, controller = opts["--scenario"], opts["--controller"]
        if argv[2] == "susp_ros.sim":
            metrics = json.loads((tmp_path / opts["--metrics-json"]).read_text())
            ref = _reference(f"{scenario}/{controller}")
            for name in ("body_displacement", "body_acceleration", "roll_angle", "suspension_deflection"):
                for kind in ("rms", "max"):
                    assert _close(metrics[name][kind], ref[name][kind]), (name, kind)
            with open(tmp_path / opts["--csv"], newline="") as fh:
                rows = list(csv.DictReader(fh))
            assert len(rows) == metrics["run"]["duration_s"] / metrics["run"]["period_s"] + 1
            assert float(rows[-1]["t"]) == pytest.approx(metrics["run"]["duration_s"])
        else:
            bag = read_bag(tmp_path / opts["--bag"])
            label = bag.metadata["custom_data"]
            assert (label["scenario"], label["controller"], label["status"]) == (scenario, controller, "complete")
            assert int(label["periods"]) == len(bag["/suspension/joint_states"])


def _launch_arguments() -> set[str]:
    """The argument names the launch file declares (its ARGUMENTS; read without importing launch)."""
    tree = ast.parse((ROOT / "launch" / "suspension.launch.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(n, "id", "") == "ARGUMENTS" for n in node.targets):
            return {entry.elts[0].value for entry in node.value.elts}
    raise AssertionError("the launch file has no ARGUMENTS")


def test_readme_ros_way_names_what_the_package_installs(tmp_path):
    """The README's ROS way, checked without a ROS install: the exports give the domain, the RMW and
    the installed loopback profile under both names; every ``ros2 run`` names an executable of
    setup.py and parameters that node declares, with values its rules take; ``ros2 launch`` names
    the launch file and arguments it declares, with values the launch file's own check takes;
    ``ros2 topic echo`` a topic of the topic table."""
    commands = _commands(_section(ROS_WAY))
    assert commands[0] == "colcon build && source install/setup.bash", commands[0]
    exports = {}
    for c in (c for c in commands if c.startswith("export ")):
        exports |= dict(word.split("=", 1) for word in shlex.split(c)[1:])
    assert (ROOT / "config" / LOOPBACK_PROFILE).is_file()
    assert exports == {
        "ROS_DOMAIN_ID": str(DEFAULT_DOMAIN_ID), "RMW_IMPLEMENTATION": RMW,
        "FASTRTPS_DEFAULT_PROFILES_FILE": f"$PWD/install/susp_ros/share/susp_ros/config/{LOOPBACK_PROFILE}",
        "FASTDDS_DEFAULT_PROFILES_FILE": "$FASTRTPS_DEFAULT_PROFILES_FILE",
    }, exports
    scripts = dict(re.findall(r'f"(\w+) = \{PACKAGE\}\.ros\.nodes\.(\w+):main"', (ROOT / "setup.py").read_text()))
    runs = [shlex.split(c) for c in commands if c.startswith("ros2 run ")]
    assert sorted(argv[3] for argv in runs) == ["controller", "plant", "road"]
    params = load_params()
    for argv in runs:
        assert argv[:3] == ["ros2", "run", "susp_ros"] and argv[4] == "--ros-args" and argv[3] in scripts, argv
        specs = {p.name: p for p in importlib.import_module(f"susp_ros.ros.nodes.{scripts[argv[3]]}").NODE_PARAMS}
        assert argv[5::2] == ["-p"] * len(argv[6::2]), argv
        for name, value in (word.split(":=", 1) for word in argv[6::2]):
            typed = yaml.safe_load(value)  # a -p value as rcl reads it
            assert name in specs and type(typed) is type(specs[name].default), (argv[3], name, value)
            assert specs[name].reason(typed) is None, (argv[3], name, specs[name].reason(typed))
            if name == "scenario":
                check_request(params, typed, "passive")
    (launch,) = [shlex.split(c) for c in commands if c.startswith("ros2 launch ")]
    assert launch[2] == "susp_ros" and (ROOT / "launch" / launch[3]).is_file(), launch
    args = dict(word.split(":=", 1) for word in launch[4:])
    assert set(args) <= _launch_arguments(), args
    check_request(params, args["scenario"], args["controller"], args.get("mode", "lockstep"),
                  args.get("duration", 0.0), tmp_path / args["bag"])
    echoes = [shlex.split(c)[3] for c in commands if c.startswith("ros2 topic echo ")]
    assert echoes and all(t in tp.BY_NAME for t in echoes), echoes


def test_readme_results_table_is_the_reference_results():
    """The README's generated results table equals what update_readme.py makes of report/metrics.json."""
    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = mod.results_table(json.loads((ROOT / "report" / "metrics.json").read_text()))
    text = README.read_text(encoding="utf-8")
    assert mod.replace_block(text, "results", table, "README.md") == text, "run python scripts/update_readme.py"


def test_readme_robustness_table_is_the_robustness_summary():
    """The README's generated robustness table equals what update_readme.py makes of
    report/robustness/summary.json."""
    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = mod.robustness_table(json.loads((ROOT / "report" / "robustness" / "summary.json").read_text()))
    text = README.read_text(encoding="utf-8")
    assert "<!-- robustness:begin -->" in text
    assert mod.replace_block(text, "robustness", table, "README.md") == text, "run python scripts/update_readme.py"


def test_readme_bound_table_is_the_bound_summary():
    """The README's generated bound table equals what update_readme.py makes of report/bound/summary.json,
    and names every law of the summary but passive with its mean / worst G."""
    spec = importlib.util.spec_from_file_location("update_readme", ROOT / "scripts" / "update_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    summary = json.loads((ROOT / "report" / "bound" / "summary.json").read_text())
    table = mod.bound_table(summary)
    text = README.read_text(encoding="utf-8")
    assert "<!-- bound:begin -->" in text
    assert mod.replace_block(text, "bound", table, "README.md") == text, "run python scripts/update_readme.py"
    for name, e in summary["laws"].items():
        if name != "passive":
            assert f"| `{name}` | {mod._g(e['mean_g'])} / {mod._g(e['worst_g'])} |" in table, name


def _words(command: str) -> list[str]:
    """The argv of a README ``.venv/bin/python`` line, run by this interpreter."""
    argv = shlex.split(command)
    assert argv[0] == ".venv/bin/python", command
    return [sys.executable, *argv[1:]]


@pytest.mark.slow
@pytest.mark.ros
def test_readme_external_controller_quick_start(tmp_path):
    """The README's external-controller commands as a user runs them: ``run --controller external``
    from a fresh directory and, at the same time, the example node from the repository with the
    README's environment (the README's domain 77 is run's default; here both get the test's own
    leased domain); then the animation of the bag. The bag is complete, labelled external with the
    example's node, and equals the offline engine's built-in skyhook (within 1e-9 of each column's
    range: the example's law is written independently, so the two differ by round-off); the GIF
    has its frames."""
    run_cmd, node_cmd, animate_cmd = _commands(_section(EXTERNAL))
    assert "-m susp_ros.run" in run_cmd and "--controller external" in run_cmd, run_cmd
    assert "--animate" in animate_cmd, animate_cmd
    # the node's line: VAR=value ... .venv/bin/python examples/skyhook_node.py PARAMS
    words = shlex.split(node_cmd)
    assigned = {}
    while "=" in words[0]:
        key, value = words.pop(0).split("=", 1)
        assigned[key] = value
    assert assigned["ROS_DOMAIN_ID"] == str(DEFAULT_DOMAIN_ID)  # what run uses without ROS_DOMAIN_ID
    domain = next_domain()
    node_env = ros_env(domain)  # the loopback environment; the README's profile must be the one it sets
    readme_profile = Path(assigned["FASTDDS_DEFAULT_PROFILES_FILE"].replace("$PWD", str(ROOT)))
    assert set(assigned) == {"ROS_DOMAIN_ID", "FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"}, \
        assigned
    assert assigned["FASTRTPS_DEFAULT_PROFILES_FILE"] == assigned["FASTDDS_DEFAULT_PROFILES_FILE"]
    assert readme_profile.resolve() == Path(node_env["FASTDDS_DEFAULT_PROFILES_FILE"]).resolve()
    opts = dict(zip(shlex.split(run_cmd)[3::2], shlex.split(run_cmd)[4::2], strict=False))
    graph = subprocess.Popen(_words(run_cmd), cwd=tmp_path, env=cli_env({"ROS_DOMAIN_ID": str(domain)}),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = subprocess.Popen(_words(shlex.join(words)), cwd=ROOT, env=node_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _, err = graph.communicate(timeout=300)
        node_out, _ = node.communicate(timeout=60)  # it leaves by itself once the plant has left
    finally:
        for proc in (graph, node):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert graph.returncode == 0, err[-3000:]
    assert node.returncode == 0 and "plant has left" in node_out, node_out[-3000:]
    assert f"FASTDDS_DEFAULT_PROFILES_FILE={node_env['FASTDDS_DEFAULT_PROFILES_FILE']}" in err  # what run prints
    bag_dir = tmp_path / opts["--bag"]
    duration = float(opts["--duration"])
    bag = read_bag(bag_dir)
    label = recorded_label(bag)
    assert (label["scenario"], label["controller"], label["controller_node"]) == (
        opts["--scenario"], "external", "/skyhook_example"), label
    periods = round(duration * 1000) + 1  # 1 kHz
    assert label["status"] == "complete" and int(label["periods"]) == periods == bag.counts[tp.JOINT_STATES.name]
    assert bag.counts[tp.MARKERS.name] == round(duration * 50) + 1  # the picture at 50 Hz of sim time
    cols = bag_columns(bag_dir)
    builtin, _ = run(load_params(), opts["--scenario"], "skyhook", duration_s=duration)
    for name in CSV_COLUMNS:  # within 1e-9 of each column's range (pressures span 1e7 Pa: round-off is 1e-8)
        scale = max(float(np.ptp(builtin[name])), 1e-300)
        np.testing.assert_allclose(cols[name], builtin[name], rtol=0, atol=1e-9 * scale, err_msg=name)

    done = subprocess.run(_words(animate_cmd), cwd=tmp_path, env=cli_env(), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    argv = shlex.split(animate_cmd)
    assert argv[argv.index("--animate") + 1] == opts["--bag"]
    gif = tmp_path / argv[argv.index("--out") + 1]
    with Image.open(gif) as im:
        assert im.n_frames == math.floor(duration * 20 + 1e-9) + 1  # the default 20 fps, both ends in
