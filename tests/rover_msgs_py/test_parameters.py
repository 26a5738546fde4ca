"""rover_msgs_py.parameters on a real rclpy node: descriptors, rclpy's range checks, the table's own refusals.

A node of the test process declares a small table with the house pattern (on-set callback registered first,
calling ``ParameterTable.refusal``) and is set through ``set_parameters``, as the parameter services set it;
start-up values are given as ``parameter_overrides``, as ``--ros-args -p`` gives them.
"""

import math

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def ros(ros_domain_id):
    import rclpy
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.exceptions import InvalidParameterValueException
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from rover_msgs_py.parameters import ParameterSpec, ParameterTable

    def odd(value):
        if value % 2 == 0:
            raise ValueError(f"count must be odd; got {value}.")

    table = ParameterTable([
        ParameterSpec("rate_hz", 20.0, "most updates per second", unit="Hz", range=(0.1, 100.0)),
        ParameterSpec("spacing_m", 0.025, "grid spacing", unit="m", range=(0.001, 1.0), low_exclusive=True),
        ParameterSpec("count", 3, "how many", range=(1, 9), check=odd),
        ParameterSpec("gain", 1.5, "an unbounded gain", unit="1"),
        ParameterSpec("origin", [0.0, 0.0, 0.0], "a pose", unit="m, m, rad"),
        ParameterSpec("model", "exact", "contact model", choices=("exact", "plane")),
        ParameterSpec("frame", "map", "frame", read_only=True),
    ])

    class Probe(Node):
        def __init__(self, overrides=()):
            super().__init__("parameters_probe", parameter_overrides=list(overrides))
            self.add_on_set_parameters_callback(self._on_set)
            table.declare(self)

        def _on_set(self, parameters):
            reason = table.refusal(parameters)
            return SetParametersResult(successful=not reason, reason=reason)

    rclpy.init()
    yield type("Ros", (), dict(Probe=Probe, table=table, Parameter=Parameter, ParameterSpec=ParameterSpec,
                                InvalidParameterValueException=InvalidParameterValueException))
    rclpy.try_shutdown()


def _set(node, name, value):
    (result,) = node.set_parameters([node_parameter(name, value)])
    return result


def node_parameter(name, value):
    from rclpy.parameter import Parameter

    return Parameter(name, value=value)


def test_declared_with_descriptors_and_defaults(ros):
    node = ros.Probe()
    try:
        assert {name: node.get_parameter(name).value for name in ros.table.names} == {
            **ros.table.defaults, "origin": pytest.approx([0.0, 0.0, 0.0])}
        (d_rate, d_count, d_model, d_frame) = node.describe_parameters(["rate_hz", "count", "model", "frame"])
        assert d_rate.description == "most updates per second, Hz, in [0.1, 100.0]"
        assert (d_rate.floating_point_range[0].from_value, d_rate.floating_point_range[0].to_value) == (0.1, 100.0)
        assert (d_count.integer_range[0].from_value, d_count.integer_range[0].to_value) == (1, 9)
        assert d_model.additional_constraints == "one of: exact, plane"
        assert d_frame.read_only and not d_rate.read_only
        assert ros.table["spacing_m"].descriptor().description == "grid spacing, m, in (0.001, 1.0]"
    finally:
        node.destroy_node()


def test_rclpy_checks_ranges_and_the_table_the_rest(ros):
    node = ros.Probe()
    try:
        cases = [("rate_hz", 200.0, "rate_hz"), ("rate_hz", math.nan, "rate_hz"), ("count", 12, "count"),
                 ("spacing_m", 0.001, "spacing_m must be in (0.001, 1.0] m; got 0.001."),
                 ("count", 4, "count must be odd; got 4."),
                 ("gain", math.inf, "gain must be a finite number; got inf."),
                 ("gain", math.nan, "gain must be a finite number"),
                 ("origin", [0.0, math.nan, 0.0], "origin must hold finite numbers"),
                 ("model", "soft", "model must be one of exact, plane; got 'soft'."),
                 ("frame", "odom", "read-only"), ("rate_hz", 20, "type")]
        for name, value, words in cases:
            result = _set(node, name, value)
            assert not result.successful, f"{name}={value!r} was accepted"
            assert words in result.reason, f"{name}={value!r}: {result.reason!r}"
        assert {name: node.get_parameter(name).value for name in ("rate_hz", "count", "gain", "model")} == {
            "rate_hz": 20.0, "count": 3, "gain": 1.5, "model": "exact"}
        for name, value in [("rate_hz", 100.0), ("spacing_m", 1.0), ("count", 9), ("gain", -1e9), ("model", "plane"),
                            ("origin", [1.0, 2.0, 3.0])]:
            assert _set(node, name, value).successful, name
        assert ros.table.values(node, [node_parameter("gain", 2.0)])["gain"] == 2.0
    finally:
        node.destroy_node()


@pytest.mark.parametrize("name, value, words", [("rate_hz", 0.0, "rate_hz"), ("gain", math.nan, "finite"),
                                                ("model", "soft", "exact, plane"), ("count", 2, "odd")])
def test_start_up_values_pass_the_same_checks(ros, name, value, words):
    with pytest.raises(ros.InvalidParameterValueException, match=words):
        ros.Probe([node_parameter(name, value)])


def test_a_spec_refuses_a_default_it_would_refuse(ros):
    with pytest.raises(ValueError, match="outside"):
        ros.ParameterSpec("rate_hz", 0.0, "rate", range=(0.1, 1.0))
    with pytest.raises(ValueError, match="finite"):
        ros.ParameterSpec("gain", math.nan, "gain")
    with pytest.raises(TypeError):
        ros.ParameterSpec("rate_hz", 20.0, "rate", "Hz")   # unit and the rest are keywords
