"""The registry's controller names are exactly what the node, the stack, its launch file and rover-eval accept.

Each user is asked for every name of :data:`rover_traction.registry.CONTROLLER_NAMES` and for one name that is
not in it: the installed ``traction_controller`` through ``SetParameters`` (as ``ros2 param set`` does), the
stack's command line and ``StackOptions``, the launch file's ``controller`` argument, ``rover-eval
--controller`` (the launch file's choices: ``test_stack_launch.py``).  The node's gain parameters are the
registry's gain fields.
"""

import signal

import pytest
from ros_helpers import GraphClient, node_fixture, stop

from rover_traction.registry import CONTROLLER_NAMES, gain_fields

pytestmark = pytest.mark.ros

UNKNOWN = "bangbang"
start_node = node_fixture("rover_nodes", "traction_controller")


def test_the_stack_accepts_exactly_the_registry_s_names():
    from rover_nodes import stack

    for name in CONTROLLER_NAMES:
        assert stack._parser().parse_args(["--controller", name]).controller == name
        assert stack.StackOptions(controller=name).controller == name
    with pytest.raises(SystemExit):
        stack._parser().parse_args(["--controller", UNKNOWN])
    with pytest.raises(ValueError, match=UNKNOWN):
        stack.StackOptions(controller=UNKNOWN)


def test_rover_eval_accepts_exactly_the_registry_s_names():
    from rover_traction import evaluation

    assert evaluation._parser().parse_args(["--controller", *CONTROLLER_NAMES]).controller == list(CONTROLLER_NAMES)
    with pytest.raises(SystemExit):
        evaluation._parser().parse_args(["--controller", UNKNOWN])


def test_the_node_accepts_exactly_the_registry_s_names(start_node, graph_client):
    from rover_nodes.traction_controller_node import PARAMETERS

    gains = [g.name for g in gain_fields()]
    assert [name for name in PARAMETERS.names if "." in name] == gains
    node = start_node()
    client = graph_client(GraphClient, "controller_registry_test", target="traction_controller")
    for name in (*CONTROLLER_NAMES[1:], CONTROLLER_NAMES[0]):
        result = client.set_parameter("controller", name)
        assert result.successful, f"{name}: {result.reason}\n{node.log()}"
        assert client.get_parameters("controller") == [name]
    result = client.set_parameter("controller", UNKNOWN)
    assert not result.successful and f"unknown traction controller {UNKNOWN!r}" in result.reason
    assert client.get_parameters(*gains) == [g.default for g in gain_fields()]
    stop(node, signal.SIGINT)
