"""ROS parameters: the model from the core's dataclasses, node parameters from small specs.

Each model parameter ``group.key`` of :mod:`susp_ros.model.params` of the groups a node reads
is declared in one loop with its description, unit and :class:`~susp_ros.model.rules.Rule`
(:func:`declare_model_parameters`; the groups of each node: its ``MODEL_GROUPS``, listed in
docs/ros.md); its value comes from the shared params file
(``--ros-args --params-file config/params.yaml``, the model under ``/**``) or from
``-p group.key:=value``. Node parameters (``mode``, ``scenario``, ...) are declared from
:class:`NodeParam` specs with their defaults; the shipped params file does not set them, so
``-p name:=value`` and launch arguments always reach them.

The rules a ROS user can rely on:

- A value given at start (``-p``, a params file) that breaks its rule or has another type stops
  the node with one line naming the parameter and the rule.
- A parameter keeps its declared type. An integer given for a floating-point parameter (a
  YAML ``2`` for ``duration``, ``[1, 2, 3, 4, 5]`` for ``control.q``) is taken as the same
  number in floating point; any other type is refused with the expected type as the reason.
- A parameter that cannot change while the node runs is ``read_only`` in its descriptor
  (``ros2 param describe`` says so; ``ros2 param set`` is refused by rclpy with that reason).
- Every change a node accepts takes effect from its next period; a change that breaks a
  rule of the model (or that the node cannot apply, e.g. LQR weights without a stabilizing
  gain) is refused with the rule as the reason, and the node keeps its values.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from susp_ros.errors import SuspRosError
from susp_ros.model.params import (
    GROUP_NAMES,
    ConfigError,
    Params,
    YamlValueLoader,
    group_fields,
    is_ros_layout,
    load_params,
    model_section,
    params_from_dict,
    params_to_dict,
    read_params_file,
)
from susp_ros.model.rules import Rule, markdown_cell, short_repr

_BIG = sys.float_info.max
_TYPE_NAMES = {
    Parameter.Type.BOOL: "a boolean",
    Parameter.Type.INTEGER: "an integer",
    Parameter.Type.DOUBLE: "a floating-point number",
    Parameter.Type.STRING: "a string",
    Parameter.Type.DOUBLE_ARRAY: "a list of floating-point numbers",
    Parameter.Type.INTEGER_ARRAY: "a list of integers",
    Parameter.Type.STRING_ARRAY: "a list of strings",
    Parameter.Type.BOOL_ARRAY: "a list of booleans",
}
_READ_ONLY_TEXT = "fixed while the node runs (restart the node to change it)"
#: The nodes whose NODE_PARAMS :func:`node_markdown_table` lists, in its order.
NODES = ("plant", "controller", "road", "recorder", "player", "foxglove")


@dataclass(frozen=True)
class NodeParam:
    """One node-specific parameter: name, default (which fixes its type), description, rule.

    ``rule``: the :class:`~susp_ros.model.rules.Rule` its value obeys, applied at start and on
    every change (None: any value of the default's type). ``read_only``: fixed once the node
    runs (the default: most node parameters shape the run).
    """

    name: str
    default: Any
    description: str
    rule: Rule | None = None
    read_only: bool = True

    def descriptor(self) -> ParameterDescriptor:
        return descriptor(self.description, self.rule, self.read_only)

    def reason(self, value: Any) -> str | None:
        """Why ``value`` is refused (None: accepted)."""
        return self.rule.reason(value) if self.rule is not None else None


def descriptor(description: str, rule: Rule | None, read_only: bool) -> ParameterDescriptor:
    """The ROS descriptor of a parameter: its description, its rule as text (and as a range where
    ROS can state one, so ``ros2 param describe`` shows it and rclpy enforces it too), read-only."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    constraints = [rule.constraint] if rule is not None else []
    if rule is not None and rule.int_range is not None:
        lo, hi = rule.int_range
        desc.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    if rule is not None and rule.float_range is not None:
        lo, hi = rule.float_range
        desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=min(hi, _BIG), step=0.0)]
    if read_only:
        constraints.append(_READ_ONLY_TEXT)
    desc.additional_constraints = "; ".join(constraints)
    return desc


def _as_declared(value: Any, declared: Parameter.Type) -> Any:
    """``value`` converted to the declared type where the number is the same (int -> float)."""
    if declared == Parameter.Type.DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if declared == Parameter.Type.DOUBLE_ARRAY and _is_int_list(value):
        return [float(v) for v in value]
    return value


def _is_int_list(value: Any) -> bool:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        return False
    items = list(value)
    return bool(items) and all(isinstance(v, int) and not isinstance(v, bool) for v in items)


def wrong_type(name: str, declared: Parameter.Type, given: Any, *, runtime: bool = False) -> str:
    """The refusal of a value of another type: what the parameter must be, and for a number written
    as text (``ros2 param set`` reads ``3.0e5`` as a string, as YAML 1.1 does) how to write it.
    ``runtime``: a change refused while the node runs (the reason says "wrong type", as rclpy's)."""
    what = ("wrong type, " if runtime else "") + f"must be {_TYPE_NAMES.get(declared, declared.name)}"
    text = f"{name}: {what} (got {short_repr(given)})"
    hint = _float_hint(given) if declared in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY) else None
    return text + (f"; {hint}" if hint else "")


def _float_hint(given: Any) -> str | None:
    items = given if isinstance(given, (list, tuple)) else [given]
    texts = [v for v in items if isinstance(v, str)]
    try:
        numbers = [float(v) for v in texts]
    except ValueError:
        return None
    if not texts or not all(math.isfinite(v) for v in numbers):
        return None
    example = texts[0]
    plain_float = repr(numbers[0])
    signed = example.lower().replace("e", "e+", 1) if "e" in example.lower() and "e-" not in example.lower() \
        and "e+" not in example.lower() else plain_float
    return (f"{example} is read as text: write a float with a signed exponent or a decimal point "
            f"({signed} or {plain_float})")


def _type_of(value: Any) -> Parameter.Type | None:
    try:
        return Parameter.Type.from_parameter_value(value)
    except TypeError:  # a list of mixed types
        return None


def _given(node: Node, name: str, default: Any) -> Any:
    """The value the node was given for ``name`` (``-p``, a params file), else ``default``.

    rclpy has no public read of its overrides, but declaring a parameter takes its override:
    declared with dynamic typing and undeclared at once, it shows the value as given, whatever
    its type, before the parameter is declared for good with its type and rule.
    """
    value = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
    node.undeclare_parameter(name)
    return value


def _declare(node: Node, name: str, default: Any, rule: Rule | None, desc: ParameterDescriptor) -> Any:
    """Declare one parameter with its given value, after checking it: a value of another type
    (an integer for a float is the same number) or one that breaks ``rule`` is a ConfigError
    naming the parameter and the rule."""
    declared = Parameter.Type.from_parameter_value(default)
    given = _given(node, name, default)
    value = _as_declared(given, declared)
    if _type_of(value) != declared:
        raise ConfigError(wrong_type(name, declared, given))
    reason = rule.reason(value) if rule is not None else None
    if reason:
        raise ConfigError(f"{name}: {reason}")
    return node.declare_parameter(name, value, desc, ignore_override=True).value


def declare_model_parameters(
    node: Node, defaults: Params | None = None, *, groups: Sequence[str] = GROUP_NAMES,
    read_only_groups: Sequence[str] = GROUP_NAMES,
) -> Params:
    """Declare every ``group.key`` of the model ``groups`` (the ones the node reads; description,
    range, read-only where fixed); returns the validated model (ConfigError naming the key on a
    bad value). The groups it does not declare keep the values of ``defaults``, else of the model
    the process was started with (:func:`start_model`): the node never reads them."""
    values = params_to_dict(defaults or load_params())
    for group in GROUP_NAMES:
        if group not in groups:
            continue
        for f in group_fields(group):
            md = f.metadata
            text = md["description"] + (f" [{md['unit']}]" if md["unit"] else "")
            desc = descriptor(text, md["rule"], group in read_only_groups)
            _declare(node, f"{group}.{f.name}", values[group][f.name], md["rule"], desc)
    return model_params(node, base=defaults)


_NOT_GIVEN = "\x00not given"


def refuse_renamed(node: Node, renamed: Mapping[str, str]) -> None:
    """Refuse a parameter the node had under an older name (``renamed``: old -> new), given by ``-p``
    or a params file: one line naming both (rcl would drop it without a word, or :func:`check_overrides`
    would say only that there is no such parameter).

    Raises
    ------
    ConfigError
        ``<node>: parameter <old> is now <new>``.
    """
    for old, new in renamed.items():
        if _given(node, old, _NOT_GIVEN) != _NOT_GIVEN:
            raise ConfigError(f"{node.get_name()}: parameter {old} is now {new} (write {new}:=..., "
                              "docs/ros.md#parameters)")


def declare_node_parameters(node: Node, specs: Sequence[NodeParam], renamed: Mapping[str, str] | None = None
                            ) -> dict[str, Any]:
    """Declare node-specific parameters from ``specs``; their values, each checked by its rules.

    The node's parameters are all declared then (each node declares its model first): the ``-p``
    overrides of the process's command line (:func:`start_overrides`) are checked against them
    here, before the node does anything (:func:`check_overrides`). ``renamed``: the names the node
    had before (old -> new), refused when given (:func:`refuse_renamed`)."""
    refuse_renamed(node, renamed or {})
    values = {}
    for spec in specs:
        values[spec.name] = _declare(node, spec.name, spec.default, spec.rule, spec.descriptor())
    check_overrides(node, _START_OVERRIDES)
    return values


def _value(p: Parameter) -> Any:
    v = p.value
    if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
        return [x for x in v]
    return v


def declared_groups(node: Node) -> list[str]:
    """The model groups ``node`` declares (:func:`declare_model_parameters`), in the model's order."""
    return [g for g in GROUP_NAMES if node.has_parameter(f"{g}.{group_fields(g)[0].name}")]


def model_params(node: Node, changes: Mapping[str, Any] | None = None, base: Params | None = None) -> Params:
    """The node's current model parameters (plus ``changes``), validated; ConfigError on a bad value.
    The groups the node does not declare come from ``base``, else from :func:`start_model`."""
    declared = declared_groups(node)
    data: dict[str, dict[str, Any]] = {}
    if len(declared) < len(GROUP_NAMES):
        data = {g: dict(v) for g, v in params_to_dict(base or start_model()).items() if g not in declared}
    for group in declared:
        data[group] = {f.name: _value(node.get_parameter(f"{group}.{f.name}")) for f in group_fields(group)}
    for name, value in (changes or {}).items():
        group, _, key = name.partition(".")
        if group in declared:
            data[group][key] = value
    return params_from_dict(data)


def install_validation(
    node: Node,
    *,
    on_model_change: Callable[[Params], str | None] | None = None,
    on_model_applied: Callable[[Params], None] | None = None,
    node_specs: Sequence[NodeParam] = (),
    on_node_change: Callable[[dict[str, Any]], None] | None = None,
) -> None:
    """Check every runtime change before it is accepted, and apply it once it is.

    - Integers given for floating-point parameters are converted first (pre-set callback).
    - Read-only parameters are refused by rclpy (their descriptor says so).
    - Model changes are validated as a whole; ``on_model_change(new_params)`` returns the reason
      to refuse them (the node is then unchanged), None to accept them (on-set callback).
    - Node parameter changes are checked by their spec (on-set callback).
    - Once the values are set: ``on_model_applied(new_params)`` and ``on_node_change({name:
      value})`` apply what changed (post-set callback).
    """
    specs = {s.name: s for s in node_specs}
    # A value of another type is refused by rclpy before the node's callback sees it, with a reason that
    # says nothing of how to write it; the pre-set callback keeps the node's reason for it here and
    # hands on the current value in its place, so that the set callback refuses it with that reason.
    wrong: dict[str, str] = {}
    accepted: list[Params] = []  # the model the set callback accepted, for the post-set callback

    def convert(parameters: list[Parameter]) -> list[Parameter]:
        wrong.clear()
        out = []
        for p in parameters:
            if node.has_parameter(p.name) and p.type_ != Parameter.Type.NOT_SET:
                declared = Parameter.Type(node.describe_parameter(p.name).type)
                value = _as_declared(p.value, declared)
                if _type_of(value) != declared:
                    wrong[p.name] = wrong_type(p.name, declared, _value(p), runtime=True)
                    p = node.get_parameter(p.name)
                elif value is not p.value:
                    p = Parameter(p.name, value=value)
            out.append(p)
        return out

    def validate(parameters: list[Parameter]) -> SetParametersResult:
        accepted.clear()
        for p in parameters:
            if p.name in wrong:
                return SetParametersResult(successful=False, reason=wrong.pop(p.name))
        model_changes: dict[str, Any] = {}
        for p in parameters:
            group = p.name.partition(".")[0]
            if group in GROUP_NAMES:
                model_changes[p.name] = _value(p)
            elif p.name in specs:
                reason = specs[p.name].reason(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f"{p.name}: {reason}")
        if model_changes:
            try:
                new = model_params(node, model_changes)
            except (SuspRosError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if on_model_change is not None:
                reason = on_model_change(new)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            accepted.append(new)
        return SetParametersResult(successful=True)

    def apply(parameters: list[Parameter]) -> None:
        if accepted and on_model_applied is not None:
            on_model_applied(accepted.pop())
        accepted.clear()
        node_changes = {p.name: p.value for p in parameters if p.name in specs}
        if node_changes and on_node_change is not None:
            on_node_change(node_changes)

    node.add_pre_set_parameters_callback(convert)
    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(apply)


# -- what a node is started with: its params files and -p overrides ----------------------------


def ros_arguments(args: Sequence[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """(params files, ``-p`` overrides as (name, text)) of a command line's ``--ros-args`` parts,
    in order (a ``--`` or the next ``--ros-args`` ends a part, as rcl reads them)."""
    files: list[str] = []
    overrides: list[tuple[str, str]] = []
    inside = False
    words = list(args)
    i = 0
    while i < len(words):
        word = words[i]
        if word == "--ros-args":
            inside = True
        elif word == "--":
            inside = False
        elif inside and word == "--params-file" and i + 1 < len(words):
            files.append(words[i + 1])
            i += 1
        elif inside and word in ("-p", "--param") and i + 1 < len(words):
            name, sep, text = words[i + 1].partition(":=")
            if sep:
                overrides.append((name, text))
            i += 1
        i += 1
    return files, overrides


def check_params_files(paths: Sequence[str]) -> Params | None:
    """Check the params files a node is started with, before ROS reads them; the model they give.

    Each must be a params file (:func:`~susp_ros.model.params.read_params_file`: a regular UTF-8
    YAML file, no key twice) in the ROS layout, and one that rcl parses (rcl refuses, for example,
    a list of mixed integers and floats, or a YAML alias); together their ``/**`` sections must give
    the whole model, valid (a file without one would leave the node on built-in values without a
    word). No files: None (the node takes the shipped params file's model).

    Raises
    ------
    ConfigError
        One line naming the file and what is wrong with it.
    """
    if not paths:
        return None
    merged: dict[str, dict[str, Any]] = {}
    for path in paths:
        data = read_params_file(path)
        if not is_ros_layout(data):
            raise ConfigError(f"{path}: not a ROS params file (it needs '<node or /**>: ros__parameters:' sections)")
        _check_rcl_parses(path)
        section = model_section(data)
        for group, values in (section or {}).items():
            if isinstance(values, Mapping):
                merged.setdefault(group, {}).update(values)
            else:
                merged[group] = values
    if not merged:
        raise ConfigError(f"{', '.join(map(str, paths))}: no model under '/**: ros__parameters:' (a node's "
                          "params files must give the model, e.g. config/params.yaml)")
    try:
        return params_from_dict(merged, source=str(paths[-1]))
    except (ConfigError, TypeError) as exc:
        raise ConfigError(f"{', '.join(map(str, paths))}: {exc}") from None


def _check_rcl_parses(path: str) -> None:
    """ConfigError unless rcl parses ``path`` as a params file (tried in a context of its own,
    which opens no connection; rcl's own log line about it is kept off stderr)."""
    import rclpy

    context = rclpy.Context()
    try:
        with rcl_log_silenced():
            context.init(args=["params_check", "--ros-args", "--params-file", str(path)])
    except RuntimeError as exc:  # rcl's RCLError (rclpy exports no public name for it)
        raise ConfigError(f"{path}: ROS cannot read this params file ({rcl_reason(exc)})") from None
    context.shutdown()


def rcl_reason(exc: BaseException) -> str:
    """What rcl says is wrong, from its error's text, without the C source locations (one line)."""
    why = " ".join(str(exc).split()).split("Error: ", 1)[-1].split(", at /")[0].strip()
    return short_repr(why, 160)[1:-1]


@contextmanager
def rcl_log_silenced():
    """Keep stderr (file descriptor 2) quiet while rcl parses a command line: rcl logs its own line
    about a refusal before it raises, and the caller reports the refusal in its one line."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_START_OVERRIDES: list[tuple[str, str]] = []
_PROCESS_NODES: list[str] = []  # the nodes of a composed process (empty: one node alone)
_START_MODEL: list[Params] = []  # the model of the process's params files (empty: the shipped one)


def start_overrides(overrides: Sequence[tuple[str, str]], nodes: Sequence[str] = (),
                    model: Params | None = None) -> None:
    """The ``-p`` overrides this process's node was started with (:func:`ros_arguments`), for
    :func:`declare_node_parameters` to check; set by the node's main before the node is made.
    ``nodes``: the names of the nodes of a composed process (``-p name:=value`` then needs only
    one of them to have ``name``: :func:`check_overrides_claimed`). ``model``: the model of its
    params files (:func:`check_params_files`; None: the shipped one), see :func:`start_model`."""
    _START_OVERRIDES[:] = list(overrides)
    _PROCESS_NODES[:] = list(nodes)
    _START_MODEL[:] = [model] if model is not None else []


def start_model() -> Params:
    """The model of the params files the process was started with (checked at the door:
    :func:`check_params_files`), else the shipped one: the values of the groups a node does not
    declare (it never reads them; see :func:`declare_model_parameters`)."""
    if not _START_MODEL:
        _START_MODEL.append(load_params())
    return _START_MODEL[0]


def _override_target(name: str) -> tuple[str | None, str]:
    """(node, parameter) of a ``-p`` name: ``plant:mode`` -> ("plant", "mode"); ``mode`` -> (None, "mode")."""
    target, sep, rest = name.partition(":")
    return (target.lstrip("/"), rest) if sep else (None, name)


def check_overrides(node: Node, overrides: Sequence[tuple[str, str]]) -> None:
    """Refuse a ``-p`` the node did not take: a name it does not declare (a typo), or a value rcl
    dropped because the params file gives the same parameter a value of another type (``-p
    sim.substeps:=2.0`` over the file's ``4`` leaves 4). ``overrides``: from :func:`ros_arguments`.

    Raises
    ------
    ConfigError
        One line naming the parameter, what was given and what to write.
    """
    for given_name, text in overrides:
        target, name = _override_target(given_name)
        if target is not None:  # -p <node>:<name>:=value is for that node only
            if _PROCESS_NODES and target not in _PROCESS_NODES:
                raise ConfigError(f"-p {given_name}:={text}: no node {target} in this process "
                                  f"({', '.join(_PROCESS_NODES)})")
            if target != node.get_name():
                continue
        if not node.has_parameter(name):
            if _PROCESS_NODES and target is None:  # another node of the process may have it
                continue
            raise ConfigError(f"-p {given_name}:={text}: {node.get_name()} has no parameter {name}")
        try:
            given = yaml.load(text, Loader=YamlValueLoader) if text else ""
        except yaml.YAMLError:
            continue  # rcl refused it already, or read it as a string
        have = _value(node.get_parameter(name))
        declared = Parameter.Type(node.describe_parameter(name).type)
        if _as_declared(given, declared) != have:
            what = _TYPE_NAMES.get(declared, declared.name)
            raise ConfigError(
                f"-p {name}:={text}: not taken (a params file gives {name} as {what}, {short_repr(have)}, and "
                f"ROS keeps the file's value when -p gives another type: write {what})"
            )


def check_overrides_claimed(nodes: Sequence[Node], overrides: Sequence[tuple[str, str]]) -> None:
    """A composed process: refuse a ``-p name:=value`` (rcl gives it to every node) that no node of
    the process has. ``overrides``: from :func:`ros_arguments`; each node checked its own already.

    Raises
    ------
    ConfigError
        One line naming the parameter and the nodes.
    """
    for given_name, text in overrides:
        target, name = _override_target(given_name)
        if target is None and not any(node.has_parameter(name) for node in nodes):
            names = ", ".join(node.get_name() for node in nodes)
            raise ConfigError(f"-p {given_name}:={text}: no node of this process ({names}) has a parameter {name}")


def _flat_keys(values: Mapping[str, Any], prefix: str = "") -> list[str]:
    """The parameter names of a ``ros__parameters`` mapping (nested keys joined by '.', as rcl does)."""
    keys = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        keys += _flat_keys(value, f"{name}.") if isinstance(value, Mapping) else [name]
    return keys


def check_param_sections(paths: Sequence[str], nodes: Mapping[str, Node]) -> None:
    """A composed process: every node section of its params files (``plant: ros__parameters:``)
    names a node of the process, and every key there is a parameter of that node (rcl would drop
    either without a word). ``/**`` and wildcard sections (``/*``, ``pla*``) are for any node.
    ``paths``: the files, already checked (:func:`check_params_files`); ``nodes``: name -> node.

    Raises
    ------
    ConfigError
        One line naming the file, the section and what is wrong.
    """
    for path in paths:
        for section, body in read_params_file(path).items():
            name = str(section).lstrip("/")
            if "*" in name or not isinstance(body, Mapping):
                continue
            node = nodes.get(name)
            if node is None:
                raise ConfigError(f"{path}: section {section}: no node {name} in this process ({', '.join(nodes)})")
            values = body.get("ros__parameters")
            for key in _flat_keys(values) if isinstance(values, Mapping) else ():
                if not node.has_parameter(key):
                    raise ConfigError(f"{path}: section {section}: {name} has no parameter {key}")


def node_markdown_table(nodes: Sequence[str] = NODES) -> str:
    """Every node parameter as a Markdown table: node, name, default, whether it may change at
    runtime, description with its rule (the specs the nodes declare, ``NODE_PARAMS`` of each)."""
    rows = ["| node | parameter | default | at runtime | description |", "|---|---|---|---|---|"]
    for node in nodes:
        for p in importlib.import_module(f"susp_ros.ros.nodes.{node}").NODE_PARAMS:
            default = repr(p.default) if isinstance(p.default, str) else str(p.default).lower() \
                if isinstance(p.default, bool) else str(p.default)
            text = p.description + (f" ({p.rule.markdown})" if p.rule is not None else "")
            cells = (node, f"`{p.name}`", f"`{default}`", "read-only" if p.read_only else "yes", text)
            rows.append("| " + " | ".join(markdown_cell(c) for c in cells) + " |")
    return "\n".join(rows)


def node_class(node: str) -> type:
    """The node class of module ``susp_ros.ros.nodes.<node>`` (the class there that declares its
    ``NODE_PARAMS``)."""
    module = importlib.import_module(f"susp_ros.ros.nodes.{node}")
    return next(c for c in vars(module).values() if isinstance(c, type) and c.__module__ == module.__name__
                and getattr(c, "NODE_PARAMS", None) is module.NODE_PARAMS)


def model_groups_markdown_table(nodes: Sequence[str] = NODES) -> str:
    """The model groups each node declares (its class's ``MODEL_GROUPS``) and which of them may
    change at runtime (the others are read-only), as a Markdown table."""
    rows = ["| node | model groups it declares | may change at runtime |", "|---|---|---|"]
    for node in nodes:
        cls = node_class(node)
        groups = tuple(cls.MODEL_GROUPS)
        fixed = groups if cls.READ_ONLY_GROUPS is None else tuple(cls.READ_ONLY_GROUPS)
        changes = [g for g in groups if g not in fixed]
        cells = (node, ", ".join(f"`{g}.*`" for g in groups) or "none",
                 ", ".join(f"`{g}.*`" for g in changes) or ("none (read-only)" if groups else ""))
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)
