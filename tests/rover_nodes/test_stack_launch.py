"""stack.launch.py starts what the stack starts.

``launch`` and ``launch_ros`` are not installable here, so the launch file runs against small recording
stand-ins of the four names it uses (DeclareLaunchArgument, OpaqueFunction, LaunchConfiguration, Node): the
test checks the launch file's own logic (arguments, node list, parameter files, overrides), not ROS launch.
"""

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from rover_nodes import stack

pytestmark = pytest.mark.ros      # the launch file imports rover_msgs_py (rclpy)

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "rover_nodes" / "launch" / "stack.launch.py"


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def launch_module(monkeypatch, tmp_path):
    launch = types.ModuleType("launch")
    launch.LaunchDescription = lambda entities: list(entities)
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = _Recorder
    actions.OpaqueFunction = _Recorder
    substitutions = types.ModuleType("launch.substitutions")
    substitutions.LaunchConfiguration = _LaunchConfiguration
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = _Recorder
    ament = types.ModuleType("ament_index_python.packages")
    ament.get_package_share_directory = lambda package: str(tmp_path / "share" / package)
    # The real package stays importable after the test: stand in for its submodule attribute as well.
    import ament_index_python
    import ament_index_python.packages  # noqa: F401  (loaded, so monkeypatch restores it)
    monkeypatch.setattr(ament_index_python, "packages", ament)
    for name, module in (("launch", launch), ("launch.actions", actions), ("launch.substitutions", substitutions),
                         ("launch_ros", launch_ros), ("launch_ros.actions", ros_actions),
                         ("ament_index_python.packages", ament)):
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("stack_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_launch_arguments_default_to_the_stack_s_defaults(launch_module):
    entities = launch_module.generate_launch_description()
    arguments = {e.args[0]: e.kwargs["default_value"] for e in entities if "default_value" in e.kwargs}
    assert arguments["scenario"] == stack.DEFAULT_SCENARIO
    assert arguments["controller"] == stack.DEFAULT_CONTROLLER
    assert all(e.kwargs.get("description") for e in entities if "default_value" in e.kwargs)


def test_launch_choices_are_the_registry_s_and_the_tasks(launch_module):
    from rover_traction.registry import CONTROLLER_NAMES
    from rover_traction.tasks import TASK_NAMES

    choices = {e.args[0]: e.kwargs.get("choices") for e in launch_module.generate_launch_description()
               if "default_value" in e.kwargs}
    assert choices["controller"] == list(CONTROLLER_NAMES)
    assert choices["scenario"] == list(TASK_NAMES)


@pytest.mark.parametrize("lockstep", ["true", "false"])
def test_launch_nodes_are_the_stack_s_nodes(launch_module, tmp_path, lockstep):
    entities = launch_module.generate_launch_description()
    opaque = [e for e in entities if "function" in e.kwargs][0]
    context = {"scenario": "flat", "controller": "pi", "geometry": "fsrl", "lockstep": lockstep,
               "real_time_factor": "2.0", "control_rate_hz": "50.0"}
    nodes = opaque.kwargs["function"](context)
    options = stack.StackOptions(scenario="flat", controller="pi", lockstep=lockstep == "true",
                                 real_time_factor=2.0, control_rate_hz=50.0)
    terrain_file = nodes[0].kwargs["parameters"][1]["terrain"]
    expected = stack.stack_nodes(options, terrain_file)
    assert [n.kwargs["name"] for n in nodes] == [e.name for e in expected]
    for node, want in zip(nodes, expected):
        assert (node.kwargs["package"], node.kwargs["executable"]) == (want.package, want.executable)
        config, overrides = node.kwargs["parameters"]
        assert config == str(tmp_path / "share" / want.package / "config" / want.params_file)
        assert overrides == dict(want.parameters)
    # The terrain file is the scenario's terrain.
    from rover_model.terrain import from_file
    from rover_traction.tasks import make_task
    import numpy as np
    assert np.array_equal(from_file(terrain_file).heights_m, make_task("flat").terrain.heights_m)


def test_every_node_of_the_stack_has_its_parameter_file():
    root = Path(__file__).resolve().parents[2]
    for node in stack.stack_nodes(stack.StackOptions(), "terrain.npz"):
        config = root / node.package / "config" / node.params_file
        assert config.is_file(), config
        assert f"{node.name}:" in config.read_text()
