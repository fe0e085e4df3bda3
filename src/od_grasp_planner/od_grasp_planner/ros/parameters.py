"""Typed ROS parameters from a spec table: descriptions, ranges, choices, and a validation callback.

Each node lists its parameters as ``ParamSpec`` rows; ``declare_parameters`` declares them with
a ``ParameterDescriptor`` (description, FloatingPointRange / IntegerRange, allowed choices in
``additional_constraints``) and installs one on-set callback that rejects a bad value with a
reason naming the parameter. Values come from each package's ``config/<node>.yaml``
(``<node_name>: ros__parameters: ...``) passed as ``--ros-args --params-file <file>``; the spec
defaults apply when a file leaves a parameter out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

ParamValue = bool | int | float | str


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), description with units,
    optional inclusive numeric range, optional allowed string values, read-only flag (set at
    start-up only)."""

    name: str
    default: ParamValue
    description: str
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        # A float parameter also takes an integer (``-p time_scale:=20``); check() still types the value.
        d = ParameterDescriptor(name=self.name, description=self.description, read_only=self.read_only,
                                dynamic_typing=isinstance(self.default, float))
        if self.range is not None and isinstance(self.default, bool):
            raise ValueError(f"parameter {self.name}: a range makes no sense for a bool")
        if self.range is not None and isinstance(self.default, int):
            d.integer_range = [IntegerRange(from_value=int(self.range[0]), to_value=int(self.range[1]), step=1)]
        elif self.range is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.range[0]),
                                                         to_value=float(self.range[1]), step=0.0)]
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        return d

    def check(self, value: object) -> str | None:
        """None when ``value`` is acceptable, else the reason it is not."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            return f"{self.name} must be a {kind.__name__}, got {type(value).__name__} {value!r}"
        if kind is float and not math.isfinite(value):
            return f"{self.name} must be finite, got {value}"
        if self.range is not None and not self.range[0] <= value <= self.range[1]:
            return f"{self.name} = {value} is outside [{self.range[0]}, {self.range[1]}]"
        if self.choices and value not in self.choices:
            return f"{self.name} = {value!r} is not one of {', '.join(self.choices)}"
        return None


class NodeParameters:
    """Declared parameters of one node, kept current: ``params["time_scale"]`` or ``params.time_scale``."""

    def __init__(self, node: Node, specs: Sequence[ParamSpec]):
        self._specs = {s.name: s for s in specs}
        self._values: dict[str, ParamValue] = {}
        problems = []
        for spec in specs:
            try:
                value = node.declare_parameter(spec.name, spec.default, spec.descriptor()).value
            except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
                problems.append(f"{spec.name}: {exc}")
                continue
            if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            reason = spec.check(value)
            if reason:
                problems.append(reason)
            self._values[spec.name] = value
        if problems:
            raise ValueError(f"invalid parameters for node {node.get_name()}: " + "; ".join(problems))
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        reasons = []
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is None:
                continue
            if spec.read_only:
                reasons.append(f"{p.name} is read-only (set it at start-up)")
                continue
            reason = spec.check(p.value)
            if reason:
                reasons.append(reason)
        if reasons:
            return SetParametersResult(successful=False, reason="; ".join(reasons))
        for p in parameters:
            if p.name in self._specs:
                v = p.value
                self._values[p.name] = float(v) if isinstance(self._specs[p.name].default, float) else v
        return SetParametersResult(successful=True)

    def __getitem__(self, name: str) -> ParamValue:
        return self._values[name]

    def __getattr__(self, name: str) -> ParamValue:
        values = self.__dict__.get("_values", {})
        if name in values:
            return values[name]
        raise AttributeError(name)

    def as_dict(self) -> dict[str, ParamValue]:
        return dict(self._values)


def undeclared_overrides(node: Node) -> list[str]:
    """Parameters given to ``node`` at start-up (--params-file, -p) that it has not declared: a typo
    or another node's parameter, which rclpy would ignore without a word. Call after construction."""
    # rclpy keeps the start-up values in Node._parameter_overrides (no public accessor in Jazzy).
    given = getattr(node, "_parameter_overrides", {})
    return sorted(name for name in given if not node.has_parameter(name))


def planner_params(order_time_limit_s: float, speed_fraction: float | None = None,
                   carry_speed_fraction: float | None = None, **configuration):
    """pipeline.PlannerParams from the core's defaults with the nodes' parameters applied (so a
    default changed in the core reaches the nodes too): ``configuration`` names fields of
    ConfigurationParams, the speed fractions MotionParams'."""
    from dataclasses import replace

    from od_grasp_planner.pipeline import PlannerParams

    base = PlannerParams()
    speeds = {k: v for k, v in (("speed_fraction", speed_fraction), ("carry_speed_fraction", carry_speed_fraction))
              if v is not None}
    return replace(base, order_time_limit_s=order_time_limit_s,
                   configuration=replace(base.configuration, **configuration), motion=replace(base.motion, **speeds))
