"""The physical robot has no ``/clock``: the bridge's nodes run on the wall clock, and refuse to do otherwise."""
from __future__ import annotations

from rclpy.parameter import Parameter

from bow_cloth_control.node_params import ParameterError


def wall_clock_kwargs(kwargs: dict) -> dict:
    """A node's keyword arguments with ``use_sim_time`` false unless the caller overrides parameters itself."""
    kwargs.setdefault("parameter_overrides", [Parameter("use_sim_time", value=False)])
    return kwargs


def require_wall_clock(node) -> None:
    """:class:`ParameterError` if the node was started with ``use_sim_time:=true``."""
    if node.get_parameter("use_sim_time").value:
        raise ParameterError("use_sim_time must be false: the physical robot has no /clock")
