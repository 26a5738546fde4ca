"""Conversions between ROS 2 messages and the rover's numpy data types.

Each message is turned into numpy arrays or :mod:`rover_model` dataclasses once,
at the boundary, so that nothing past it touches ROS.

* :mod:`rover_msgs_py.interface` - topic names, message types, QoS profiles,
  frames, joint names and diagnostic keys: the rover's ROS interface, and the
  helpers that make every node's publishers, subscriptions, services and clients.
* :mod:`rover_msgs_py.parameters` - ``ParameterSpec`` / ``ParameterTable``: how
  every node declares, describes and checks its parameters.
* :mod:`rover_msgs_py.conversions` - pure functions between messages and arrays,
  validating what comes in.
* :mod:`rover_msgs_py.inputs` - ``InputGate``, which every node's incoming messages pass: frames, stamps,
  the conversions, the topic table's plausible ranges; refusals counted per topic and reason; the ``/clock`` guard.
* :mod:`rover_msgs_py.errors` - :class:`MessageError`, raised for malformed messages.
* :mod:`rover_msgs_py.node_runtime` - ``run_node``, which every node's ``main()``
  calls: discovery range, start-up errors, clean exit on SIGINT/SIGTERM.
* Bags (rosbag2's format, without rclpy; imported on their own): :mod:`~rover_msgs_py.bag_qos`
  (recorded QoS), :mod:`~rover_msgs_py.bag_metadata` (``metadata.yaml``, versions 1-9),
  :mod:`~rover_msgs_py.bag_types` (message definitions, CDR decoding), :mod:`~rover_msgs_py.bag_storage`
  (MCAP and sqlite3 files), :mod:`~rover_msgs_py.bag_writer`, :mod:`~rover_msgs_py.bag_reader`.

Unlike :mod:`rover_model` and :mod:`rover_traction`, this package imports rclpy
and the message packages.
"""

from rover_msgs_py.conversions import (WheelContact, clock_message, command_to_torques, contact_wrench,
                                       diagnostic_array, diagnostic_status, joint_state_to_suspension,
                                       joint_state_to_wheels, joint_values, level_name, message_to_slip,
                                       pointcloud_to_terrain, pose_stamped_to_arrays, posture_to_joint_state,
                                       posture_to_pose_stamped, rover_joint_state, seconds_from_stamp,
                                       slip_to_message, stamp_from_seconds, status_values, terrain_to_pointcloud,
                                       torques_to_command, twist_to_velocity, velocity_to_twist,
                                       wheel_array_message, wheel_array_values, wheel_joint_state, worst_level,
                                       wrench_to_contact)
from rover_msgs_py.errors import MessageError
from rover_msgs_py.interface import (BASE_FRAME, CLOCK_QOS, COMMAND_QOS, MAP_FRAME, ODOM_FRAME, RELIABLE_QOS,
                                     SENSOR_QOS, SUSPENSION_JOINTS, TERRAIN_QOS, TOPIC_TABLE, TOPICS,
                                     WHEEL_CONTACT_TOPICS, WHEEL_JOINTS, TopicSpec, contact_frame_id,
                                     create_client, create_publisher, create_service, create_subscription,
                                     wheel_contact_topic, wheel_index)
from rover_msgs_py.parameters import ParameterSpec, ParameterTable

__all__ = [
    "MessageError",
    # interface
    "TOPICS", "TOPIC_TABLE", "TopicSpec", "TERRAIN_QOS", "SENSOR_QOS", "RELIABLE_QOS", "COMMAND_QOS", "CLOCK_QOS",
    "MAP_FRAME", "ODOM_FRAME", "BASE_FRAME", "WHEEL_JOINTS", "SUSPENSION_JOINTS", "WHEEL_CONTACT_TOPICS",
    "wheel_contact_topic", "contact_frame_id", "wheel_index",
    "create_publisher", "create_subscription", "create_service", "create_client",
    # parameters
    "ParameterSpec", "ParameterTable",
    # conversions
    "stamp_from_seconds", "seconds_from_stamp", "clock_message",
    "terrain_to_pointcloud", "pointcloud_to_terrain",
    "posture_to_pose_stamped", "pose_stamped_to_arrays", "posture_to_joint_state", "joint_state_to_suspension",
    "wheel_joint_state", "rover_joint_state", "joint_values", "joint_state_to_wheels",
    "wheel_array_message", "wheel_array_values", "torques_to_command", "command_to_torques",
    "slip_to_message", "message_to_slip", "velocity_to_twist", "twist_to_velocity",
    "WheelContact", "contact_wrench", "wrench_to_contact",
    "diagnostic_status", "diagnostic_array", "status_values", "level_name", "worst_level",
]
