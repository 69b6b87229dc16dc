"""ROS parameters: the model from the core's dataclasses, node parameters from small specs.

Every model parameter ``group.key`` of :mod:`susp_ros.core.params` is declared in one loop
with its description, unit and valid range; its value comes from the shared params file
(``--ros-args --params-file config/params.yaml``, the model under ``/**``) or from
``-p group.key:=value``. Node parameters (``mode``, ``scenario``, ...) are declared from
:class:`NodeParam` specs with their defaults; the shipped params file does not set them, so
``-p name:=value`` and launch arguments always reach them.

The rules a ROS user can rely on:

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

import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.params import (
    GROUP_NAMES,
    ConfigError,
    Params,
    group_fields,
    load_params,
    params_from_dict,
    params_to_dict,
)
from ..errors import SuspRosError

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


@dataclass(frozen=True)
class NodeParam:
    """One node-specific parameter: name, default (which fixes its type), description, rules.

    ``read_only``: fixed once the node runs (the default: most node parameters shape the run).
    ``check(value) -> reason | None``: an extra rule, applied at start and on every change.
    """

    name: str
    default: Any
    description: str
    choices: tuple[str, ...] | None = None
    int_range: tuple[int, int] | None = None
    float_range: tuple[float, float] | None = None
    read_only: bool = True
    check: Callable[[Any], str | None] | None = None

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        rules = []
        if self.choices:
            rules.append("one of: " + ", ".join(self.choices))
        if self.int_range:
            desc.integer_range = [IntegerRange(from_value=self.int_range[0], to_value=self.int_range[1], step=1)]
        if self.float_range:
            lo, hi = float(self.float_range[0]), float(min(self.float_range[1], _BIG))
            desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        if self.read_only:
            rules.append("fixed while the node runs (restart the node to change it)")
        desc.additional_constraints = "; ".join(rules)
        return desc

    def reason(self, value: Any) -> str | None:
        """Why ``value`` is refused (None: accepted). Ranges are checked by rclpy itself."""
        if self.choices and value not in self.choices:
            return f"must be one of {', '.join(self.choices)} (got {value!r})"
        if self.check is not None:
            return self.check(value)
        return None


def _model_descriptor(description: str, rule: tuple, unit: str, read_only: bool) -> ParameterDescriptor:
    text = description + (f" [{unit}]" if unit else "")
    kind = rule[0]
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if kind == "range":
        desc.floating_point_range = [FloatingPointRange(from_value=float(rule[1]), to_value=float(rule[2]), step=0.0)]
        constraint = f"{rule[1]} <= value <= {rule[2]}"
    elif kind == "pos":
        constraint = "value > 0"
    elif kind == "nonneg":
        constraint = "value >= 0"
    elif kind == "int_pos":
        constraint = "integer >= 1"
    elif kind == "choice":
        constraint = "one of: " + ", ".join(rule[1:])
    elif kind == "vec":
        constraint = f"{rule[1]} numbers, each " + {"pos": "> 0", "nonneg": ">= 0"}[rule[2][0]]
    else:
        raise AssertionError(kind)
    if read_only:
        constraint += "; fixed while the node runs"
    desc.additional_constraints = constraint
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


def _declare(node: Node, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """Declare one parameter; a bad override becomes a ConfigError naming it and the rule."""
    declared = Parameter.Type.from_parameter_value(default)
    overrides = getattr(node, "_parameter_overrides", None)  # rclpy keeps -p / params-file values here
    if isinstance(overrides, dict) and name in overrides:
        given = overrides[name].value
        converted = _as_declared(given, declared)
        if converted is not given:
            overrides[name] = Parameter(name, value=converted)
    try:
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException:
        given = overrides[name].value if isinstance(overrides, dict) and name in overrides else None
        raise ConfigError(f"{name}: must be {_TYPE_NAMES.get(declared, declared.name)} (got {given!r})") from None
    except InvalidParameterValueException as exc:
        raise ConfigError(f"{name}: {_reason_text(exc)}") from None


def _reason_text(exc: Exception) -> str:
    text = str(exc)
    return text.split("Reason: ", 1)[-1] if "Reason: " in text else text


def declare_model_parameters(
    node: Node, defaults: Params | None = None, *, read_only_groups: Sequence[str] = GROUP_NAMES
) -> Params:
    """Declare every ``group.key`` of the model (description, range, read-only where fixed);
    returns the validated model (ConfigError naming the key on a bad value)."""
    values = params_to_dict(defaults or load_params())
    for group in GROUP_NAMES:
        for f in group_fields(group):
            md = f.metadata
            _declare(
                node,
                f"{group}.{f.name}",
                values[group][f.name],
                _model_descriptor(md["description"], md["rule"], md["unit"], group in read_only_groups),
            )
    return model_params(node)


def declare_node_parameters(node: Node, specs: Sequence[NodeParam]) -> dict[str, Any]:
    """Declare node-specific parameters from ``specs``; their values, each checked by its rules."""
    values = {}
    for spec in specs:
        value = _declare(node, spec.name, spec.default, spec.descriptor())
        reason = spec.reason(value)
        if reason:
            raise ConfigError(f"{spec.name}: {reason}")
        values[spec.name] = value
    return values


def _value(p: Parameter) -> Any:
    v = p.value
    if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
        return [x for x in v]
    return v


def model_params(node: Node, changes: Mapping[str, Any] | None = None) -> Params:
    """The node's current model parameters (plus ``changes``), validated; ConfigError on a bad value."""
    data: dict[str, dict[str, Any]] = {g: {} for g in GROUP_NAMES}
    for group in GROUP_NAMES:
        for f in group_fields(group):
            data[group][f.name] = _value(node.get_parameter(f"{group}.{f.name}"))
    for name, value in (changes or {}).items():
        group, _, key = name.partition(".")
        if group in data:
            data[group][key] = value
    return params_from_dict(data)


def install_validation(
    node: Node,
    *,
    on_model_change: Callable[[Params], str | None] | None = None,
    node_specs: Sequence[NodeParam] = (),
    on_node_change: Callable[[dict[str, Any]], None] | None = None,
) -> None:
    """Check every runtime change before it is accepted, and apply it once it is.

    - Integers given for floating-point parameters are converted first (pre-set callback).
    - Read-only parameters are refused by rclpy (their descriptor says so).
    - Model changes are validated as a whole; ``on_model_change(new_params)`` applies them or
      returns the reason to refuse (the node is then unchanged).
    - Node parameter changes are checked by their spec; ``on_node_change({name: value})`` is
      called once they are accepted.
    """
    specs = {s.name: s for s in node_specs}

    def convert(parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for p in parameters:
            if node.has_parameter(p.name):
                declared = Parameter.Type(node.describe_parameter(p.name).type)
                value = _as_declared(p.value, declared)
                if value is not p.value:
                    p = Parameter(p.name, value=value)
            out.append(p)
        return out

    def validate(parameters: list[Parameter]) -> SetParametersResult:
        model_changes: dict[str, Any] = {}
        node_changes: dict[str, Any] = {}
        for p in parameters:
            group = p.name.partition(".")[0]
            if group in GROUP_NAMES:
                model_changes[p.name] = _value(p)
            elif p.name in specs:
                reason = specs[p.name].reason(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f"{p.name}: {reason}")
                node_changes[p.name] = p.value
        if model_changes:
            try:
                new = model_params(node, model_changes)
            except (SuspRosError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if on_model_change is not None:
                reason = on_model_change(new)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        if node_changes and on_node_change is not None:
            on_node_change(node_changes)
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(convert)
    node.add_on_set_parameters_callback(validate)
