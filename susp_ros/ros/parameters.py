"""ROS parameters from the core's parameter dataclasses, in one loop.

Every model parameter ``group.key`` of :mod:`susp_ros.core.params` is declared
with its description, unit and valid range; values come from the params file
given with ``--ros-args --params-file`` (defaults: the package's params.yaml).
Changes at runtime are validated by the same rules as the file and refused
with the rule as the reason.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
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

_BIG = sys.float_info.max


def _descriptor(description: str, rule: tuple, unit: str) -> ParameterDescriptor:
    text = description + (f" [{unit}]" if unit else "")
    kind = rule[0]
    desc = ParameterDescriptor(description=text, dynamic_typing=True)
    if kind == "range":
        desc.floating_point_range = [FloatingPointRange(from_value=float(rule[1]), to_value=float(rule[2]), step=0.0)]
        desc.additional_constraints = f"{rule[1]} <= value <= {rule[2]}"
    elif kind == "pos":
        desc.additional_constraints = "value > 0"
    elif kind == "nonneg":
        desc.additional_constraints = "value >= 0"
    elif kind == "int_pos":
        desc.additional_constraints = "integer >= 1"
    elif kind == "choice":
        desc.additional_constraints = "one of: " + ", ".join(rule[1:])
    elif kind == "vec":
        desc.additional_constraints = f"{rule[1]} numbers, each " + {"pos": "> 0", "nonneg": ">= 0"}[rule[2][0]]
    return desc


def declare_model_parameters(node: Node, defaults: Params | None = None) -> None:
    """Declare every ``group.key`` of the model with description and range."""
    values = params_to_dict(defaults or load_params())
    for group in GROUP_NAMES:
        for f in group_fields(group):
            node.declare_parameter(
                f"{group}.{f.name}",
                values[group][f.name],
                _descriptor(f.metadata["description"], f.metadata["rule"], f.metadata["unit"]),
            )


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
            name = f"{group}.{f.name}"
            data[group][f.name] = _value(node.get_parameter(name))
    for name, value in (changes or {}).items():
        group, _, key = name.partition(".")
        if group in data:
            data[group][key] = value
    return params_from_dict(data)


def declare_node_parameter(
    node: Node,
    name: str,
    default: Any,
    description: str,
    *,
    choices: tuple[str, ...] | None = None,
    int_range: tuple[int, int] | None = None,
    float_range: tuple[float, float] | None = None,
) -> Any:
    """Declare one node-specific parameter with its description and range; returns its value."""
    desc = ParameterDescriptor(description=description)
    if choices:
        desc.additional_constraints = "one of: " + ", ".join(choices)
    if int_range:
        desc.integer_range = [IntegerRange(from_value=int_range[0], to_value=int_range[1], step=1)]
    if float_range:
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(float_range[0]), to_value=float(min(float_range[1], _BIG)), step=0.0)
        ]
    value = node.declare_parameter(name, default, desc).value
    if choices and value not in choices:
        raise ConfigError(f"{name}: must be one of {', '.join(choices)} (got {value!r})")
    return value


def install_validation(
    node: Node,
    on_model_change: Callable[[Params], str | None] | None = None,
    node_checks: Mapping[str, Callable[[Any], str | None]] | None = None,
) -> None:
    """Refuse runtime changes that break a rule; keep the node unchanged when refused.

    ``on_model_change(new_params)`` may refuse by returning a reason (e.g. the LQR gain
    cannot be computed); it is called only when the new values pass validation.
    ``node_checks[name](value)`` returns a reason to refuse a node-specific parameter.
    """

    def callback(parameters: list[Parameter]) -> SetParametersResult:
        model_changes = {}
        for p in parameters:
            group = p.name.partition(".")[0]
            if group in GROUP_NAMES:
                model_changes[p.name] = _value(p)
            elif node_checks and p.name in node_checks:
                reason = node_checks[p.name](p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f"{p.name}: {reason}")
        if model_changes:
            try:
                new = model_params(node, model_changes)
            except (ConfigError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if on_model_change is not None:
                reason = on_model_change(new)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
