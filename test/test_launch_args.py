"""The launch file refuses a launch argument it does not declare (``controler:=passive``) in one line,
before any node, without ``launch`` (not on PyPI).

The launch file itself is loaded and its node function run, with stand-ins for the few names it
takes from ``launch`` and ``launch_ros`` when those are not importable (a launch configuration
reads the context's values; a node records that it was made): what is checked is the file's own
code, ``ros2 launch``'s handling of the exception (its one error line, exit status 1) is launch's.
"""

from __future__ import annotations

import importlib.util
import sys
import types

import pytest
from helpers import ROOT

from susp_ros.errors import InputError
from susp_ros.ros.spec import check_launch_arguments

LAUNCH_FILE = ROOT / "launch" / "suspension.launch.py"


class _Made(list):
    """Every stand-in action made, in order."""


MADE = _Made()


class _Action:
    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs
        MADE.append(self)


class _Node(_Action):
    pass


class _LaunchConfiguration:
    def __init__(self, name: str, default: str = "") -> None:
        self.name, self.default = name, default

    def perform(self, context) -> str:
        return context.launch_configurations.get(self.name, self.default)


class _Context:
    def __init__(self, argv: list[str], values: dict[str, str]) -> None:
        self.argv, self.launch_configurations, self.is_shutdown = argv, values, False


def _stand_ins() -> dict[str, types.ModuleType]:
    mods = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.event_handlers", "launch.events", "launch.substitutions", "launch_ros",
        "launch_ros.actions")}
    mods["launch"].LaunchDescription = _Action
    for name in ("DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler"):
        setattr(mods["launch.actions"], name, _Action)
    mods["launch.event_handlers"].OnProcessExit = _Action
    mods["launch.events"].Shutdown = _Action
    mods["launch.substitutions"].LaunchConfiguration = _LaunchConfiguration
    mods["launch_ros.actions"].Node = _Node
    return mods


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file as a module, on the real launch when importable, else on the stand-ins; its
    name on the command line (as ``ros2 launch susp_ros suspension.launch.py ...`` puts it)."""
    real = importlib.util.find_spec("launch") is not None and importlib.util.find_spec("launch_ros") is not None
    if not real:
        for name, module in _stand_ins().items():
            monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setattr(sys, "argv", ["ros2", "launch", "susp_ros", LAUNCH_FILE.name])
    spec = importlib.util.spec_from_file_location("suspension_launch_args", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    MADE.clear()
    return module, real


def _values(tmp_path, **change) -> dict[str, str]:
    return {"scenario": "different_time", "controller": "passive", "mode": "lockstep", "duration": "0.5",
            "bag": str(tmp_path / "bag"), "params_file": str(ROOT / "config" / "params.yaml"), **change}


def test_a_misspelled_argument_is_refused_in_one_line_before_any_node(launch_file, tmp_path):
    module, real = launch_file
    declared = [name for name, _, _ in module.ARGUMENTS]
    assert "controller" in declared and "controler" not in declared
    argv = ["scenario:=different_time", "controler:=passive"]
    values = _values(tmp_path)
    values.pop("controller")
    values["controler"] = "passive"  # launch keeps it as a configuration nobody reads
    with pytest.raises(InputError) as err:
        module._nodes(_Context(argv, values))
    text = str(err.value)
    assert "\n" not in text and text.startswith("controler:=passive: suspension.launch.py has no argument "
                                                "'controler' (did you mean controller?); its arguments: scenario, ")
    assert text.endswith(", ".join(declared))
    if not real:
        assert not [a for a in MADE if isinstance(a, _Node)]  # no node made
    assert not (tmp_path / "bag").exists()


@pytest.mark.skipif(importlib.util.find_spec("launch_ros") is not None,
                    reason="the stand-ins' node record; with launch_ros installed test_graph_spec checks the nodes")
def test_declared_arguments_pass_and_the_nodes_are_made(launch_file, tmp_path):
    module, _ = launch_file
    argv = [f"{name}:={value}" for name, value in _values(tmp_path).items()]
    actions = module._nodes(_Context(argv, _values(tmp_path)))
    nodes = [a for a in actions if isinstance(a, _Node)]
    assert sorted(n.kwargs["name"] for n in nodes) == ["controller", "plant", "recorder", "road"]


@pytest.mark.skipif(importlib.util.find_spec("launch_ros") is not None,
                    reason="the stand-ins' node record; with launch_ros installed test_graph_spec checks the nodes")
def test_a_law_that_reads_the_road_ahead_gets_a_road_that_sends_that_far(launch_file, tmp_path):
    """controller:=preview_lqr: the road node's ahead_periods covers the law's horizon of the params file."""
    from susp_ros.model.params import load_params
    from susp_ros.ros.spec import LOOKAHEAD

    module, _ = launch_file
    values = _values(tmp_path, controller="preview_lqr")
    actions = module._nodes(_Context([f"{name}:={value}" for name, value in values.items()], values))
    nodes = {a.kwargs["name"]: a.kwargs["parameters"][-1] for a in actions if isinstance(a, _Node)}
    p = load_params()
    n = int(round(p.control.preview_horizon * p.sim.control_rate))
    assert nodes["controller"]["controller_type"] == "preview_lqr"
    assert nodes["road"]["ahead_periods"] == LOOKAHEAD["lockstep"] + n and n > 0


def test_an_including_launch_files_command_line_is_not_this_files(launch_file, tmp_path, monkeypatch):
    """Included from another launch file, the command line (and the context's argv) is that file's: its
    own arguments are not this file's to refuse; the values this file reads are still checked."""
    module, real = launch_file
    monkeypatch.setattr(sys, "argv", ["ros2", "launch", "my_pkg", "outer.launch.py", "robot:=one"])
    if not real:
        actions = module._nodes(_Context(["robot:=one"], _values(tmp_path)))
        assert [a for a in actions if isinstance(a, _Node)]
    with pytest.raises(InputError, match=r"^controller"):
        module._nodes(_Context(["robot:=one"], _values(tmp_path, controller="nope")))


def test_the_check_itself():
    check_launch_arguments(["a:=1", "b:=", "--noninteractive", "c:=x:=y"], ["a", "b", "c"])  # names only
    with pytest.raises(InputError, match=r"^zz:=1: suspension.launch.py has no argument 'zz'; its arguments: a, b$"):
        check_launch_arguments(["a:=1", "zz:=1"], ["a", "b"])
    with pytest.raises(InputError, match=r"^modes:=realtime: x.launch.py has no argument 'modes' \(did you mean mode"):
        check_launch_arguments(["modes:=realtime"], ["mode", "bag"], launch_file="x.launch.py")
