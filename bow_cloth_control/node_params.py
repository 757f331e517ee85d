"""One declarative parameter schema per node: type, default, unit, range and description.

A node lists its parameters as :class:`Param` entries, calls :func:`declare_all` once at start-up
(which raises :class:`ParameterError` naming the parameter and the allowed range) and gets a plain dict
to build its frozen params dataclass from. :func:`guard_updates` rejects runtime updates that are out of
range, of the wrong type, or to parameters that cannot change while running (declared read-only), without changing
state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, make_dataclass
from typing import Any, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult


class ParameterError(ValueError):
    """An invalid parameter value; the message names the parameter and what is allowed."""


@dataclass(frozen=True)
class Param:
    """One parameter: ``default`` fixes its type (float, int, bool, str or a list of floats)."""

    name: str
    default: Any
    description: str
    unit: str = ""
    min: float | None = None  # inclusive bounds for numbers (for lists: of every element)
    max: float | None = None
    choices: tuple | None = None  # allowed strings
    length: int | None = None  # required list length
    dynamic: bool = False  # may change while the node runs

    def allowed(self) -> str:
        parts = []
        if self.min is not None or self.max is not None:
            lo = "-inf" if self.min is None else f"{self.min:g}"
            hi = "inf" if self.max is None else f"{self.max:g}"
            parts.append(f"[{lo}, {hi}]" + (f" {self.unit}" if self.unit else ""))
        if self.choices is not None:
            parts.append("one of " + ", ".join(map(str, self.choices)))
        if self.length is not None:
            parts.append(f"{self.length} values")
        return "; ".join(parts) or type(self.default).__name__

    def check(self, value: Any) -> Any:
        """The value converted to this parameter's type, or :class:`ParameterError`."""
        kind = type(self.default)
        try:
            if kind is bool:
                if not isinstance(value, bool):
                    raise TypeError
            elif kind is float:
                if isinstance(value, (bool, str)):
                    raise TypeError
                value = float(value)
            elif kind is int:
                if isinstance(value, bool) or int(value) != value:
                    raise TypeError
                value = int(value)
            elif kind is str:
                if not isinstance(value, str):
                    raise TypeError
            elif kind is list:
                if isinstance(value, (str, bytes)) or any(isinstance(x, (bool, str)) for x in value):
                    raise TypeError
                value = [float(x) for x in value]
        except (TypeError, ValueError):
            raise ParameterError(f"parameter '{self.name}' = {value!r}: expected {kind.__name__}"
                                 f" ({self.allowed()})") from None
        numbers = value if isinstance(value, list) else [value] if kind in (int, float) else []
        for x in numbers:
            bad = (not math.isfinite(x) or (self.min is not None and x < self.min)
                   or (self.max is not None and x > self.max))
            if bad:
                raise ParameterError(f"parameter '{self.name}' = {value!r} out of range: allowed {self.allowed()}")
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"parameter '{self.name}' = {value!r}: allowed {self.allowed()}")
        if self.length is not None and len(value) != self.length:
            raise ParameterError(f"parameter '{self.name}' has {len(value)} values: allowed {self.allowed()}")
        return value


def descriptor(p: Param) -> ParameterDescriptor:
    """The parameter's full descriptor: description with unit, range (``ros2 param describe`` shows it), and
    read-only unless it may change while the node runs."""
    desc = ParameterDescriptor(
        description=p.description + (f" [{p.unit}]" if p.unit else ""),
        additional_constraints=p.allowed(),
        read_only=not p.dynamic,
        dynamic_typing=type(p.default) in (float, list),  # `1` in a YAML file is taken as 1.0
    )
    lo = -math.inf if p.min is None else p.min
    hi = math.inf if p.max is None else p.max
    if type(p.default) is float and (p.min is not None or p.max is not None):
        desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    elif type(p.default) is int and p.min is not None and p.max is not None:
        desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
    return desc


def declare_all(node, schema: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node`` and return the validated values by name."""
    values = {}
    for p in schema:
        # declared open first, so that a bad value gets this module's message (naming the value and the range)
        # rather than rclpy's; then given its range and read-only flag
        desc = descriptor(p)
        open_desc = ParameterDescriptor(description=desc.description,
                                        additional_constraints=desc.additional_constraints,
                                        dynamic_typing=desc.dynamic_typing)
        default = list(p.default) if isinstance(p.default, list) else p.default
        values[p.name] = p.check(node.declare_parameter(p.name, default, open_desc).value)
        desc.type = node.describe_parameter(p.name).type  # as declared (NOT_SET where the typing is dynamic)
        node.set_descriptor(p.name, desc)
    return values


def guard_updates(node, schema: Sequence[Param], on_change=None) -> None:
    """Reject runtime parameter updates that are invalid or not dynamic; call ``on_change(name, value)``."""
    by_name = {p.name: p for p in schema}

    def callback(params):
        checked = []
        for param in params:
            spec = by_name.get(param.name)
            if spec is None:
                continue  # e.g. use_sim_time: rclpy's own
            if not spec.dynamic:
                return SetParametersResult(successful=False,
                                           reason=f"parameter '{param.name}' cannot change while running")
            try:
                checked.append((param.name, spec.check(param.value)))
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
        if on_change is not None:
            for name, value in checked:
                on_change(name, value)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def params_dataclass(name: str, schema: Sequence[Param], namespace: dict | None = None) -> type:
    """A frozen dataclass with one field per parameter of ``schema`` (the names are written once)."""

    return make_dataclass(name, [(p.name, type(p.default)) for p in schema], frozen=True, namespace=namespace)
