"""The graph of one recorded run, in one place: which nodes, with which parameters, in which
processes, started by which command lines.

:func:`graph_spec` is the single source of the wiring that ``python -m susp_ros.run``, the
launch file ``launch/suspension.launch.py`` and the node tests start; :func:`graph_processes`
puts its nodes in processes, and :func:`process_command` (:func:`node_command` for a node alone)
is each process's command line. It is pure (no rclpy, no launch): it validates the request and
returns plain values, so it is tested without ROS.

:func:`check_request` checks everything a run is asked for (controller, scenario, mode,
duration, bag target, CPUs) against the model of its params file, before any node starts.

Every node of one run gets the same ``run_id`` (:func:`susp_ros.wire.conventions.new_run_id`),
which it reports on ``/suspension/config``; a node that hears another run on its domain says so.

Only node parameters appear here; the model (``vehicle.*``, ``road.*``, ...) comes from the
shared params file, which every node reads under ``/**``. Node parameters are passed per
node (``-p name:=value`` after the params file, or a launch ``Node(name=...)`` dict), so
they always win over the file.
"""

from __future__ import annotations

import difflib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from susp_ros.control import CONTROLLERS, ROS_CONTROLLERS, check_ros_controller, make_controller, reads_road_ahead
from susp_ros.control import road_ahead_periods as law_periods_ahead
from susp_ros.errors import InputError, UserError
from susp_ros.files import check_new_dir
from susp_ros.model.params import Params, load_params
from susp_ros.model.rules import Rule, check_duration
from susp_ros.model.scenarios import make_road
from susp_ros.ros.runtime.command_source import check_node_name
from susp_ros.ros.runtime.cpus import CPU_MODES, graph_cpus
from susp_ros.wire.conventions import CLOCKS, EXTERNAL, MODES, NO_BAG, RUN_ID_KEY, new_run_id

# Start order: the recorder first (it must hear everything), the plant last (it starts t_0).
NODE_ORDER = ("recorder", "road", "controller", "plant")
#: The package's controller node as the graph names it: the plant applies its commands only.
PACKAGE_CONTROLLER = "/controller"
# Road periods sent ahead of each /clock beyond what the law reads ahead (the road node's
# ahead_periods is this plus the law's road_ahead_periods): lock-step needs only t_k+1, but a sample
# that is already there never makes the plant wait; realtime must cover the graph's latency (and
# the 10 periods between two /clock messages at the telemetry rate).
LOOKAHEAD = {"lockstep": 20, "realtime": 50}
# Realtime: /clock and the per-quantity views at 100 Hz, each in its own period (joint_states
# every period): one or two publishes per tick instead of eight lets the plant keep its 1 kHz clock.
TELEMETRY_RATE_HZ = 100.0
#: What a run's controller may be: a control law of the package's controller node, or
#: :data:`~susp_ros.wire.conventions.EXTERNAL` (no controller node: the user's own node commands).
CONTROLLER_CHOICES = (*ROS_CONTROLLERS, EXTERNAL)


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: its name (= the ``lib/susp_ros`` executable) and parameters."""

    name: str
    parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def executable(self) -> str:
        return self.name

    @property
    def module(self) -> str:
        """The Python module ``ros2 run susp_ros <name>`` runs."""
        return f"susp_ros.ros.nodes.{self.name}"


# Bag bytes per control period (11 messages of the graph with their MCAP records), rounded up: what a
# run of a given length needs on disk.
BAG_BYTES_PER_PERIOD = 2600


def bag_target(bag: str | Path | None) -> Path | None:
    """The bag folder a bag argument names, or None for :data:`~susp_ros.wire.conventions.NO_BAG`
    (``none``) and None: no recorder. An empty argument is refused (it names no folder)."""
    if bag is None or str(bag) == NO_BAG:
        return None
    if not str(bag):
        raise InputError(f"bag: must name a bag folder, or be {NO_BAG!r} for no recorder (got '')")
    return Path(bag)


def check_bag_target(bag: Path, periods: int = 0, prefix: str = "--") -> None:
    """Refuse a bag path that exists and is not an empty directory, whose nearest existing parent
    is not a writable directory, or without room for ``periods`` recorded control periods plus
    50 MB. Creates nothing. ``prefix``: of the argument names in the messages (``--`` for a
    program's options, ``""`` for launch arguments)."""
    check_new_dir(bag, f"{prefix}bag")
    parent = next(p for p in (bag, *bag.parents) if p.exists())  # where the bag's bytes will go
    st = os.statvfs(parent)
    free = st.f_bavail * st.f_frsize
    if free < 50 * 1024 * 1024:
        raise UserError(f"{bag}: less than 50 MB free on {parent}")
    need = periods * BAG_BYTES_PER_PERIOD + 50 * 1024 * 1024
    if need > free:
        raise UserError(
            f"{bag}: a bag of {periods} control periods needs about {need / 2**30:.3g} GiB, "
            f"only {free / 2**30:.3g} GiB free on {parent} (shorten {prefix}duration)"
        )


def check_request(
    params: Params,
    scenario: str,
    controller: str,
    mode: str = "lockstep",
    duration_s: float | str | None = 0.0,
    bag: str | Path | None = None,
    *,
    cpus: str = "auto",
    clock: str = "timer",
    prefix: str = "",
) -> tuple[float, Path | None]:
    """Check a run's request before any node starts; (duration [s], bag folder or None).

    ``params``: the model of the run's params file (already checked). The controller must be one
    of :data:`CONTROLLER_CHOICES`, the scenario one the road node builds from ``params``
    (the same rule and message as offline), ``mode`` one of the modes, the duration a finite
    number of seconds (None or 0: ``road.duration``), ``bag`` (see :func:`bag_target`) a folder
    that can be created, empty, with room for the run. ``prefix``: of the argument names in the
    messages (``--`` for a program's options).

    Raises
    ------
    InputError
        One line naming the argument and the rule (a :class:`UserError` for the bag folder).
    """
    Rule.one_of(MODES).check(f"{prefix}mode", mode)
    check_ros_controller(controller, f"{prefix}controller")
    Rule.one_of(CONTROLLER_CHOICES).check(f"{prefix}controller", controller)
    Rule.one_of(CPU_MODES).check(f"{prefix}cpus", cpus)
    Rule.one_of(CLOCKS).check(f"{prefix}clock", clock)
    if not isinstance(scenario, str) or not scenario:
        raise InputError(f"{prefix}scenario: must be a non-empty string (got {scenario!r})")
    make_road(params, scenario)
    zero = 0.0 if duration_s is None else duration_s
    duration = check_duration(zero, f"{prefix}duration", zero_means="road.duration") or params.road.duration
    target = bag_target(bag)
    if target is not None:
        check_bag_target(target, int(duration * params.sim.control_rate) + 1, prefix)
    return duration, target


def road_ahead_of(controller: str, params: Params | None = None) -> int:
    """N: the periods of road ahead of t_k that law ``controller`` reads with the model ``params``
    (None: the shipped params file); 0 for a law that reads none, ``external`` and an unknown name."""
    cls = CONTROLLERS.get(controller) if isinstance(controller, str) else None
    if cls is None or not reads_road_ahead(cls):
        return 0
    return law_periods_ahead(make_controller(controller, params if params is not None else load_params()))


def graph_spec(
    scenario: str,
    controller: str,
    mode: str = "lockstep",
    duration_s: float | str = 0.0,
    bag: str | Path | None = None,
    *,
    custom_data: str = "",
    cpus: str = "auto",
    run_id: str | None = None,
    clock: str = "timer",
    controller_node: str = "",
    params: Params | None = None,
) -> list[NodeSpec]:
    """The nodes of one run, in start order, with their node parameters.

    Parameters
    ----------
    scenario, controller
        Road scenario (road node ``scenario``) and control law (controller ``controller_type``);
        checked by the nodes themselves against the same rules as the offline engine.
        ``external`` starts no controller node: the plant waits for a node of the user's
        publishing ``/suspension/orifice/command`` (docs/controller.md).
    mode
        ``lockstep`` (sim time, deterministic) or ``realtime`` (1 kHz wall clock).
    duration_s
        Run length [s] of sim time; 0 means ``road.duration`` of the params file.
    bag
        Bag directory for the recorder; ``None`` or ``"none"`` leaves the recorder out.
    custom_data
        Extra ``key=value;...`` pairs for the bag's metadata. The scenario, controller, mode and
        duration there always come from what the nodes report, never from here.
    cpus
        ``auto``: each node's ``cpu`` as :func:`susp_ros.ros.runtime.cpus.graph_cpus` plans it for the
        CPUs this process may use (plant and controller on one, recorder and road on another, with 2
        or more); ``off``: none, the OS places them.
    run_id
        The run's id, given to every node (None: a new one, :func:`~susp_ros.wire.conventions.new_run_id`).
    clock
        Realtime: the plant's ``clock`` (``timer``, its CPU kept awake, or ``spin``: its process never
        sleeps, one CPU at 100 %, no tick lost to a CPU coming back late from sleep); lock-step has none.
    controller_node
        With ``external``: the node whose commands the plant applies (its ``controller_node``, e.g.
        ``/my_controller``); ``""``: the first node to answer x_0. The package's controller is
        ``/controller``; a name given with a built-in controller is refused.
    params
        The model of the run's params file (None: the shipped one), for a law that reads the road ahead:
        the road node's ``ahead_periods`` is :data:`LOOKAHEAD` of the mode plus the law's
        ``road_ahead_periods`` (:func:`road_ahead_of`), so the controller has its horizon.
    """
    Rule.one_of(MODES).check("mode", mode)
    if not isinstance(scenario, str) or not scenario:
        raise InputError(f"scenario: must be a non-empty string (got {scenario!r})")
    if not isinstance(controller, str) or not controller:
        raise InputError(f"controller: must be a non-empty string (got {controller!r})")
    check_ros_controller(controller, "controller")
    Rule.one_of(CONTROLLER_CHOICES).check("controller", controller)
    Rule.one_of(CPU_MODES).check("cpus", cpus)
    Rule.one_of(CLOCKS).check("clock", clock)
    try:
        controller_node = check_node_name(controller_node, "controller_node")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if controller_node and controller != EXTERNAL:
        raise InputError(f"controller_node: only with controller {EXTERNAL} (the package's controller is "
                         f"{PACKAGE_CONTROLLER}; got {controller_node!r} with {controller!r})")
    duration = check_duration(duration_s, "duration", zero_means="road.duration")
    bag = bag_target(bag)
    run_id = new_run_id() if run_id is None else run_id
    if not isinstance(run_id, str) or not run_id.isalnum():
        raise InputError(f"run_id: must be letters and digits (got {run_id!r})")
    recorded = bag is not None
    extra = 1 if recorded else 0  # the recorder is one more subscriber of every topic
    nodes = []
    if recorded:
        recorder: dict[str, Any] = {"bag": str(bag)}
        if custom_data:
            recorder["custom_data"] = custom_data
        nodes.append(NodeSpec("recorder", recorder))
    ahead = road_ahead_of(controller, params)
    reader = controller in CONTROLLERS and reads_road_ahead(CONTROLLERS[controller])  # the controller subscribes
    nodes.append(
        NodeSpec(
            "road",
            # the road runs ahead of the plant's clock, off the critical path of each period; far enough
            # ahead for the law, and it waits for the controller's subscription when the law reads it
            {"scenario": scenario, "min_subscribers": 1 + extra + (1 if reader else 0),
             "ahead_periods": LOOKAHEAD[mode] + ahead},
        )
    )
    if controller != EXTERNAL:
        nodes.append(NodeSpec("controller", {"controller_type": controller, "min_subscribers": 1 + extra}))
    plant = {"mode": mode, "duration": duration, "min_subscribers": extra,
             "controller_node": controller_node if controller == EXTERNAL else PACKAGE_CONTROLLER}
    if mode == "realtime":
        plant["telemetry_rate"] = TELEMETRY_RATE_HZ
        plant["clock"] = clock
    nodes.append(NodeSpec("plant", plant))
    pinned = graph_cpus(cpus)
    for spec in nodes:
        spec.parameters[RUN_ID_KEY] = run_id
        if spec.name in pinned:
            spec.parameters["cpu"] = pinned[spec.name]
    return nodes


#: The nodes a composed process can run (``ros2 run susp_ros graph --nodes ...``).
COMPOSABLE = NODE_ORDER
#: The composed process: its ``lib/susp_ros`` executable (the name ``run`` reports it by).
GRAPH = "graph"


@dataclass(frozen=True)
class ProcessSpec:
    """One process of a run: a node alone (its own executable) or several composed in ``graph``."""

    nodes: tuple[NodeSpec, ...]
    composed: bool = False

    @property
    def name(self) -> str:
        """The executable: the node's own, or :data:`GRAPH`."""
        return GRAPH if self.composed else self.nodes[0].name

    @property
    def module(self) -> str:
        """The Python module ``ros2 run susp_ros <name>`` runs."""
        return "susp_ros.ros.nodes.composed" if self.composed else self.nodes[0].module

    @property
    def node_names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.nodes)

    def arguments(self) -> list[str]:
        """The process's own arguments (before ``--ros-args``): the composed one's ``--nodes``."""
        return ["--nodes", ",".join(self.node_names)] if self.composed else []

    def ros_arguments(self) -> list[str]:
        """Every node's parameters as ``-p`` arguments: ``-p node:name:=value`` when composed (for
        that node only, as rcl reads it), ``-p name:=value`` for a node alone."""
        if not self.composed:
            return ros_args(self.nodes[0].parameters)
        return [arg for n in self.nodes for arg in ros_args(n.parameters, node=n.name)]


def node_command(node: str, config: Path, parameters: dict[str, object],
                 python: tuple[str, ...] = (sys.executable, "-m")) -> list[str]:
    """Command line of one node: the module ``ros2 run susp_ros <node>`` runs, with the shared
    params file and the node's parameters as ``-p name:=value`` (after the file, so they win).
    ``python``: what runs a module (the benchmark's probe wraps it)."""
    return [
        *python, f"susp_ros.ros.nodes.{node}",
        "--ros-args", "--params-file", str(config), *ros_args(parameters), "--log-level", "info",
    ]


def process_command(process: ProcessSpec, config: Path, python: tuple[str, ...] = (sys.executable, "-m")) -> list[str]:
    """Command line of one process of a run: :func:`node_command` for a node alone; the composed
    ``graph`` with its ``--nodes`` and every node's parameters as ``-p node:name:=value``."""
    if not process.composed:
        return node_command(process.name, config, process.nodes[0].parameters, python)
    return [
        *python, process.module, *process.arguments(),
        "--ros-args", "--params-file", str(config), *process.ros_arguments(), "--log-level", "info",
    ]


def composed_flag(value: str | bool, name: str = "composed") -> bool:
    """A composed argument (``composed:=true``) as a bool: true or false, as launch writes them."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text not in ("true", "false"):
        raise InputError(f"{name}: must be true or false (got {value!r})")
    return text == "true"


def check_launch_arguments(argv: Sequence[str], declared: Sequence[str],
                           launch_file: str = "suspension.launch.py") -> None:
    """The ``name:=value`` items of a launch command line (``ros2 launch``'s, the launch context's
    ``argv``) name only ``declared`` arguments: launch itself takes any name and ignores one nobody
    reads, so a misspelled ``controler:=passive`` would run the default controller.

    Raises
    ------
    InputError
        One line naming the first unknown argument, the nearest declared name and the declared ones.
    """
    known = list(declared)
    for item in argv:
        name, sep, _ = str(item).partition(":=")
        if sep and name not in known:
            near = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean {near[0]}?)" if near else ""
            raise InputError(f"{name}:={item.partition(':=')[2]}: {launch_file} has no argument {name!r}{hint}; "
                             f"its arguments: {', '.join(known)}")


def graph_processes(nodes: list[NodeSpec], composed: bool = False) -> list[ProcessSpec]:
    """The processes that run ``nodes`` (:func:`graph_spec`), in start order: one per node, or
    (``composed``) all of them in one :data:`GRAPH` process."""
    if composed:
        return [ProcessSpec(tuple(nodes), composed=True)]
    return [ProcessSpec((n,)) for n in nodes]


def ros_args(parameters: dict[str, Any], node: str | None = None) -> list[str]:
    """``-p name:=value`` arguments for ``--ros-args`` (values as YAML scalars rcl parses back);
    ``node``: ``-p node:name:=value``, for that node of a composed process only."""
    prefix = f"{node}:" if node else ""
    out: list[str] = []
    for name, value in parameters.items():
        out += ["-p", f"{prefix}{name}:={_yaml_scalar(value)}"]
    return out


def _yaml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        return text if any(c in text for c in ".eEn") else text + ".0"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_scalar(v) for v in value) + "]"
    text = str(value)
    # Quote strings that YAML would read as another type or that hold YAML syntax.
    if text == "" or text.lower() in ("true", "false", "yes", "no", "on", "off", "null", "~") or any(
        c in text for c in ":#{}[],&*!|>'\"%@`"
    ) or _looks_numeric(text):
        return "'" + text.replace("'", "''") + "'"
    return text


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def add_foxglove(nodes: list[NodeSpec], port: int) -> NodeSpec:
    """The Foxglove bridge node for a run of ``nodes`` (:func:`graph_spec`), on ``port``; every node of
    ``nodes`` that waits for a number of subscribers (``min_subscribers``) waits for one more, the
    bridge, which subscribes to every topic: it counts as a subscriber, so without this the plant
    could take it for its controller and start before the controller listens."""
    Rule.integer(1, 65535).check("foxglove", port)
    for spec in nodes:
        if "min_subscribers" in spec.parameters:
            spec.parameters["min_subscribers"] += 1
    return NodeSpec("foxglove", {"port": port})
