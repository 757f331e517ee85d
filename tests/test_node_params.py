"""The parameter schema helper: start-up validation and guarded runtime updates."""
import math

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates

SCHEMA = (Param("rate", 100.0, "a rate", "Hz", 1.0, 1000.0, dynamic=True),
          Param("count", 3, "a count", "", 0, 10),
          Param("mode", "a", "a mode", choices=("a", "b")),
          Param("flag", True, "a flag"),
          Param("vec", [0.0, 0.0], "a vector", "m", -1.0, 1.0, length=2))


def test_check_messages_name_the_parameter_and_range():
    with pytest.raises(ParameterError, match=r"'rate' = -1.0 out of range: allowed \[1, 1000\] Hz"):
        SCHEMA[0].check(-1.0)
    with pytest.raises(ParameterError, match="'rate'.*out of range"):
        SCHEMA[0].check(math.nan)
    with pytest.raises(ParameterError, match="'count' = 2.5: expected int"):
        SCHEMA[1].check(2.5)
    with pytest.raises(ParameterError, match="'mode' = 'c': allowed one of a, b"):
        SCHEMA[2].check("c")
    with pytest.raises(ParameterError, match="'flag'"):
        SCHEMA[3].check(1)
    with pytest.raises(ParameterError, match="'vec' has 3 values"):
        SCHEMA[4].check([0, 0, 0])
    assert SCHEMA[0].check(5) == 5.0 and isinstance(SCHEMA[0].check(5), float)


def test_declare_and_guard(ros_context):
    node = Node("p", context=ros_context, parameter_overrides=[Parameter("rate", value=50),
                                                                 Parameter("vec", value=[1, -1])])
    try:
        values = declare_all(node, SCHEMA)
        assert values["rate"] == 50.0 and values["vec"] == [1.0, -1.0] and values["mode"] == "a"
        seen = []
        guard_updates(node, SCHEMA, lambda n, v: seen.append((n, v)))
        assert not node.set_parameters([Parameter("rate", value=-3.0)])[0].successful
        assert node.get_parameter("rate").value == 50
        result = node.set_parameters([Parameter("count", value=4)])[0]
        assert not result.successful and "read-only parameter: count" in result.reason
        # the descriptors carry the ranges and the read-only flags (what `ros2 param describe` shows)
        rate, count, vec = (node.describe_parameter(n) for n in ("rate", "count", "vec"))
        assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (1.0, 1000.0)
        assert (count.integer_range[0].from_value, count.integer_range[0].to_value) == (0, 10)
        assert not rate.read_only and count.read_only and vec.read_only
        assert "[Hz]" in rate.description and "[1, 1000] Hz" in rate.additional_constraints
        assert node.set_parameters([Parameter("rate", value=20.0)])[0].successful
        assert seen == [("rate", 20.0)]
    finally:
        node.destroy_node()


def test_declare_rejects_bad_override(ros_context):
    node = Node("q", context=ros_context, parameter_overrides=[Parameter("count", value=11)])
    try:
        with pytest.raises(ParameterError, match=r"'count' = 11 out of range: allowed \[0, 10\]"):
            declare_all(node, SCHEMA)
    finally:
        node.destroy_node()
