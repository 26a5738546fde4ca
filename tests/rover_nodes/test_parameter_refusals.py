"""No node takes a non-finite or out-of-range value: not on the command line, not from a parameter file (exit 1
with the reason), not through the parameter services (refused with a reason, the old value kept).

For each node, every settable double parameter with a range is tried with NaN, +inf and a value beyond its range
through ``SetParameters`` (``ros2 param set``); one of them at start-up (``-p``) and from a parameter file.
"""

import importlib
import math

import pytest
from ros_helpers import GraphClient, assert_refused_at_start

pytestmark = pytest.mark.ros

MODULES = {"terrain_server": "terrain_server_node", "sim": "sim_node", "traction_controller":
           "traction_controller_node", "posture_estimator": "posture_estimator_node",
           "force_estimator": "force_estimator_node"}
START_TIMEOUT_S = 30.0


def _doubles(node):
    table = importlib.import_module(f"rover_nodes.{MODULES[node]}").PARAMETERS
    return [s for s in table if isinstance(s.default, float) and s.range is not None]


@pytest.mark.parametrize("node", list(MODULES))
def test_non_finite_and_out_of_range_values_are_refused(node, installed, graph_client, tmp_path):
    specs = _doubles(node)
    if not specs:
        pytest.skip(f"{node} has no double parameter with a range")
    first = specs[0]
    # Start-up: the command line and a parameter file.
    assert_refused_at_start(installed.run("rover_nodes", node, "--ros-args", "-p", f"{first.name}:=.nan"),
                            START_TIMEOUT_S, first.name)
    params = tmp_path / "bad.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    {first.name}: .inf\n")
    assert_refused_at_start(installed.run("rover_nodes", node, "--ros-args", "--params-file", str(params)),
                            START_TIMEOUT_S, first.name)
    # Run time: the parameter services.
    process = installed.run("rover_nodes", node)
    client = graph_client(GraphClient, f"{node}_refusals", target=node)
    settable = [s for s in specs if not s.read_only]
    before = client.get_parameters(*(s.name for s in settable))
    for spec in settable:
        low, high = spec.range
        for value in (math.nan, math.inf, high + abs(high) + 1.0):
            result = client.set_parameter(spec.name, value)
            assert not result.successful and result.reason, (spec.name, value)
    assert client.get_parameters(*(s.name for s in settable)) == before
    assert process.poll() is None, process.log()
