"""Launch the rover node suite on one scenario: ``ros2 launch rover_nodes stack.launch.py``.

The same nodes, parameter files and overrides as ``ros2 run rover_nodes stack`` starts (both take them from
:func:`rover_nodes.stack.stack_nodes`); the stack also publishes the desired speed on ``/cmd_vel`` and
summarises the run, which a launch file does not (the traction controller's ``default_speed_m_s`` drives the
rover until a ``/cmd_vel`` arrives). Arguments::

    ros2 launch rover_nodes stack.launch.py scenario:=step_then_slope controller:=pi lockstep:=true
"""

import os
import tempfile
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from rover_msgs_py.node_runtime import default_discovery_range
from rover_nodes.stack import (DEFAULT_CONTROLLER, DEFAULT_SCENARIO, StackOptions, scenario_task, stack_nodes,
                                  write_terrain)
from rover_traction.registry import CONTROLLER_NAMES
from rover_traction.tasks import TASK_NAMES

# name, default, description, choices (None: any value)
ARGUMENTS = (
    ("scenario", DEFAULT_SCENARIO, "task of rover_traction.tasks to drive", TASK_NAMES),
    ("controller", DEFAULT_CONTROLLER, "traction controller", CONTROLLER_NAMES),
    ("geometry", "fsrl", "rover geometry preset", None),
    ("lockstep", "false", "step the simulator as fast as the controller answers", None),
    ("real_time_factor", "1.0", "simulated seconds per wall second (without lockstep)", None),
    ("control_rate_hz", "100.0", "simulator and control rate, Hz", None),
)


def _nodes(context):
    def arg(name):
        return LaunchConfiguration(name).perform(context)

    options = StackOptions(scenario=arg("scenario"), controller=arg("controller"), geometry=arg("geometry"),
                           lockstep=arg("lockstep").lower() in ("true", "1", "yes"),
                           real_time_factor=float(arg("real_time_factor")),
                           control_rate_hz=float(arg("control_rate_hz")))
    task = scenario_task(options)
    terrain = write_terrain(options, Path(tempfile.mkdtemp(prefix="rover_launch_")), task)
    actions = []
    for node in stack_nodes(options, terrain, task):
        config = os.path.join(get_package_share_directory(node.package), "config", node.params_file)
        actions.append(Node(package=node.package, executable=node.executable, name=node.name,
                            parameters=[config, dict(node.parameters)], output="screen"))
    return actions


def generate_launch_description():
    default_discovery_range()
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text,
                                **({} if choices is None else {"choices": list(choices)}))
          for name, default, text, choices in ARGUMENTS),
        OpaqueFunction(function=_nodes),
    ])
