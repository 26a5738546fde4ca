"""The rover's ROS interface: topics, message types, QoS profiles, frames, joints and units.

This module is the single place that names what goes over the ROS graph.  Nodes
import their topic names, message classes and QoS profiles from here, and bag
tools take the recorded QoS from :data:`TOPICS`.

Topics
------
==================================  ==================================  ==============  ===============================
Topic                               Type                                QoS             Content (SI units)
==================================  ==================================  ==============  ===============================
``/terrain``                        ``sensor_msgs/PointCloud2``         TERRAIN_QOS     organized ``n_rows x n_cols``
                                                                                        cloud, float32 ``x y z`` in m,
                                                                                        frame ``map``; row 0 = lowest y
``/clock``                          ``rosgraph_msgs/Clock``             CLOCK_QOS       simulated time
``/joint_states``                   ``sensor_msgs/JointState``          RELIABLE_QOS    wheels: position rad, velocity
                                                                                        rad/s, effort N m; suspension:
                                                                                        position rad
``/imu``                            ``sensor_msgs/Imu``                 SENSOR_QOS      body orientation, rates, accel.
``/odom``                           ``nav_msgs/Odometry``               RELIABLE_QOS    ``odom`` -> ``base_link``
``/sim/ground_truth/pose``          ``geometry_msgs/PoseStamped``       RELIABLE_QOS    true body pose in ``map``
``/cmd_vel``                        ``geometry_msgs/Twist``             COMMAND_QOS     body velocity command
``/wheel_effort_controller/         ``std_msgs/Float64MultiArray``      COMMAND_QOS     6 wheel torques, N m, wheel
commands``                                                                              order
``/posture``                        ``geometry_msgs/PoseStamped``       RELIABLE_QOS    estimated body pose in ``map``
``/posture/joint_states``           ``sensor_msgs/JointState``          RELIABLE_QOS    estimated suspension angles, rad
``/wheel_contacts/<wheel joint>``   ``geometry_msgs/WrenchStamped``     RELIABLE_QOS    force.z normal N, force.x
                                                                                        traction N, force.y lateral N,
                                                                                        torque.y drive torque N m
``/wheel_slip``                     ``std_msgs/Float64MultiArray``      RELIABLE_QOS    6 slip ratios, wheel order
``/diagnostics``                    ``diagnostic_msgs/DiagnosticArray`` RELIABLE_QOS    node and wheel statuses
``/rover/markers``                  ``visualization_msgs/MarkerArray``  RELIABLE_QOS    RViz markers
==================================  ==================================  ==============  ===============================

The names are absolute, so a node's namespace does not move them; remap them
(``--ros-args -r /terrain:=/rover1/terrain``) to run several rovers on one graph.

``/wheel_slip`` is a plain ``Float64MultiArray`` of six slip ratios in wheel
order: there is no standard message for per-wheel slip, and a flat array of
numbers is what plotting tools (rqt_plot, PlotJuggler, Foxglove) draw without
plugins.  The same holds for the torque command, which is the message the
``ros2_control`` ``forward_command_controller`` family (``effort_controllers``)
takes on ``<controller>/commands``.

Frames
------
REP 103 and REP 105: ``map`` (fixed world frame of the terrain, x east, y north,
z up), ``odom`` (continuous odometry frame) and ``base_link`` (the rover body,
x forward, y left, z up).  The contact wrenches are expressed in a per-wheel
contact frame ``<wheel joint>_contact`` (see :func:`contact_frame_id`) that is
not on ``/tf``: z along the ground normal, x the direction of travel in the
ground plane, y = z x x.

Joints
------
Wheel joints in the order of :data:`rover_model.kinematics.WHEEL_NAMES` (the
order of every six-element wheel array of the core): rear right, middle right,
front right, rear left, middle left, front left.  Suspension joints in the order
of :attr:`rover_model.kinematics.Posture.suspension_angles_rad`: right rocker,
right bogie, left rocker, left bogie.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from rover_model.kinematics import WHEEL_NAMES

from rover_msgs_py.errors import MessageError

__all__ = [
    # QoS
    "TERRAIN_QOS", "SENSOR_QOS", "RELIABLE_QOS", "COMMAND_QOS", "CLOCK_QOS",
    # frames
    "MAP_FRAME", "ODOM_FRAME", "BASE_FRAME",
    # joints
    "WHEEL_JOINTS", "SUSPENSION_JOINTS", "N_WHEELS", "N_SUSPENSION_JOINTS",
    # topics
    "TopicSpec", "TOPICS",
    "TERRAIN_TOPIC", "CLOCK_TOPIC", "JOINT_STATES_TOPIC", "IMU_TOPIC", "ODOM_TOPIC", "GROUND_TRUTH_POSE_TOPIC",
    "CMD_VEL_TOPIC", "WHEEL_EFFORT_COMMAND_TOPIC", "POSTURE_TOPIC", "POSTURE_JOINT_STATES_TOPIC",
    "WHEEL_CONTACTS_NAMESPACE", "WHEEL_CONTACT_TOPICS", "WHEEL_SLIP_TOPIC", "DIAGNOSTICS_TOPIC", "MARKERS_TOPIC",
    "wheel_contact_topic", "contact_frame_id", "wheel_index",
    # diagnostics
    "WHEEL_DIAGNOSTIC_KEYS", "ROVER_DIAGNOSTIC_KEYS", "CONTROLLER_DIAGNOSTIC_KEYS",
    "SLIP_WARN_RATIO", "TORQUE_WARN_RATIO",
]

# --------------------------------------------------------------------------------------------------- QoS profiles
#: Latched data (the terrain map): every late subscriber gets the last message.
TERRAIN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Sensor streams (IMU): best effort, depth 5, volatile; rclpy's ``qos_profile_sensor_data``.
SENSOR_QOS = qos_profile_sensor_data
#: State and estimate streams, diagnostics and markers: reliable, volatile, depth 10.
RELIABLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
#: Commands: reliable, depth 1 (only the newest command matters).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: ``/clock``: best effort, depth 1, volatile, the profile rclpy's time source subscribes with.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)

# --------------------------------------------------------------------------------------------------------- frames
#: Fixed world frame of the terrain (REP 105).
MAP_FRAME = "map"
#: Odometry frame (REP 105).
ODOM_FRAME = "odom"
#: Rover body frame (REP 105).
BASE_FRAME = "base_link"

# --------------------------------------------------------------------------------------------------------- joints
#: Wheel joint names, in the core's wheel order (``"wheel_" + rover_model.kinematics.WHEEL_NAMES``).
WHEEL_JOINTS: tuple[str, ...] = tuple(f"wheel_{name}" for name in WHEEL_NAMES)
#: Suspension joint names, in the order of ``Posture.suspension_angles_rad``.
SUSPENSION_JOINTS: tuple[str, ...] = ("rocker_right", "bogie_right", "rocker_left", "bogie_left")
#: Number of wheels.
N_WHEELS = len(WHEEL_JOINTS)
#: Number of suspension joints.
N_SUSPENSION_JOINTS = len(SUSPENSION_JOINTS)

if WHEEL_JOINTS != ("wheel_rear_right", "wheel_middle_right", "wheel_front_right",
                    "wheel_rear_left", "wheel_middle_left", "wheel_front_left"):
    raise ImportError(  # the published interface must not change silently with the core
        f"rover_model.kinematics.WHEEL_NAMES changed to {WHEEL_NAMES!r}; the ROS joint names are part of the "
        "public interface and must stay wheel_rear_right, ..., wheel_front_left.")


# --------------------------------------------------------------------------------------------------------- topics
@dataclass(frozen=True)
class TopicSpec:
    """One topic of the interface.

    Attributes
    ----------
    name : str
        Absolute topic name.
    msg_type : type
        Message class (for ``create_publisher`` / ``create_subscription``).
    qos : rclpy.qos.QoSProfile
        Profile publishers offer and subscribers ask.
    description : str
        Content and units.
    """

    name: str
    msg_type: Any
    qos: QoSProfile
    description: str

    @property
    def type_name(self) -> str:
        """Full interface name, e.g. ``"sensor_msgs/msg/PointCloud2"`` (as bags and ``ros2 topic`` write it)."""
        module = self.msg_type.__module__.split(".")[0]
        return f"{module}/msg/{self.msg_type.__name__}"


TERRAIN_TOPIC = "/terrain"
CLOCK_TOPIC = "/clock"
JOINT_STATES_TOPIC = "/joint_states"
IMU_TOPIC = "/imu"
ODOM_TOPIC = "/odom"
GROUND_TRUTH_POSE_TOPIC = "/sim/ground_truth/pose"
CMD_VEL_TOPIC = "/cmd_vel"
WHEEL_EFFORT_COMMAND_TOPIC = "/wheel_effort_controller/commands"
POSTURE_TOPIC = "/posture"
POSTURE_JOINT_STATES_TOPIC = "/posture/joint_states"
#: Namespace of the per-wheel contact wrenches; one topic per wheel joint under it.
WHEEL_CONTACTS_NAMESPACE = "/wheel_contacts"
WHEEL_SLIP_TOPIC = "/wheel_slip"
DIAGNOSTICS_TOPIC = "/diagnostics"
MARKERS_TOPIC = "/rover/markers"


def wheel_index(wheel: int | str) -> int:
    """Index in wheel order of a wheel given by index or joint name.

    Parameters
    ----------
    wheel : int or str
        0..5, or a name of :data:`WHEEL_JOINTS` (``"wheel_front_left"``).

    Returns
    -------
    int
        0..5.

    Raises
    ------
    MessageError
        If ``wheel`` is neither.
    """
    if isinstance(wheel, str):
        if wheel not in WHEEL_JOINTS:
            raise MessageError(f"unknown wheel joint {wheel!r}; the wheel joints are {', '.join(WHEEL_JOINTS)}.")
        return WHEEL_JOINTS.index(wheel)
    if isinstance(wheel, bool) or not hasattr(wheel, "__index__") or not 0 <= int(wheel) < N_WHEELS:
        raise MessageError(f"wheel index must be an int in 0..{N_WHEELS - 1}; got {wheel!r}.")
    return int(wheel)


def wheel_contact_topic(wheel: int | str) -> str:
    """Topic of one wheel's contact wrench, ``/wheel_contacts/<wheel joint>``.

    Parameters
    ----------
    wheel : int or str
        Wheel index 0..5 (wheel order) or wheel joint name.
    """
    return f"{WHEEL_CONTACTS_NAMESPACE}/{WHEEL_JOINTS[wheel_index(wheel)]}"


def contact_frame_id(wheel: int | str) -> str:
    """Frame id of one wheel's contact frame, ``<wheel joint>_contact`` (not published on ``/tf``)."""
    return f"{WHEEL_JOINTS[wheel_index(wheel)]}_contact"


#: Contact wrench topics, in wheel order.
WHEEL_CONTACT_TOPICS: tuple[str, ...] = tuple(wheel_contact_topic(i) for i in range(N_WHEELS))

_TOPIC_LIST = [
    TopicSpec(TERRAIN_TOPIC, PointCloud2, TERRAIN_QOS,
              "terrain map: organized cloud, height = n_rows (along y, row 0 = lowest y), width = n_cols "
              "(along x), float32 fields x y z in metres, frame map"),
    TopicSpec(CLOCK_TOPIC, Clock, CLOCK_QOS, "simulated time"),
    TopicSpec(JOINT_STATES_TOPIC, JointState, RELIABLE_QOS,
              "wheel joints: position rad, velocity rad/s, effort N m; suspension joints: position rad"),
    TopicSpec(IMU_TOPIC, Imu, SENSOR_QOS, "body orientation, angular velocity rad/s, linear acceleration m/s^2"),
    TopicSpec(ODOM_TOPIC, Odometry, RELIABLE_QOS, "odometry of base_link in odom"),
    TopicSpec(GROUND_TRUTH_POSE_TOPIC, PoseStamped, RELIABLE_QOS, "simulated true pose of base_link in map"),
    TopicSpec(CMD_VEL_TOPIC, Twist, COMMAND_QOS, "body velocity command: linear.x m/s, angular.z rad/s"),
    TopicSpec(WHEEL_EFFORT_COMMAND_TOPIC, Float64MultiArray, COMMAND_QOS,
              "six wheel torque commands, N m, wheel order"),
    TopicSpec(POSTURE_TOPIC, PoseStamped, RELIABLE_QOS, "estimated pose of base_link in map"),
    TopicSpec(POSTURE_JOINT_STATES_TOPIC, JointState, RELIABLE_QOS, "estimated suspension joint positions, rad"),
    *(TopicSpec(topic, WrenchStamped, RELIABLE_QOS,
                f"contact of {joint}: force.z normal N, force.x traction N, force.y lateral N, "
                "torque.y drive torque N m")
      for topic, joint in zip(WHEEL_CONTACT_TOPICS, WHEEL_JOINTS)),
    TopicSpec(WHEEL_SLIP_TOPIC, Float64MultiArray, RELIABLE_QOS, "six wheel slip ratios, wheel order"),
    TopicSpec(DIAGNOSTICS_TOPIC, DiagnosticArray, RELIABLE_QOS, "status of every node and wheel"),
    TopicSpec(MARKERS_TOPIC, MarkerArray, RELIABLE_QOS, "RViz markers of the rover and its contacts"),
]

#: Every topic of the interface by name (read-only mapping).
TOPICS: MappingProxyType = MappingProxyType({spec.name: spec for spec in _TOPIC_LIST})

# ---------------------------------------------------------------------------------------------------- diagnostics
#: Keys of each wheel's status of the force estimator (one status per wheel; its name contains the joint name).
WHEEL_DIAGNOSTIC_KEYS = ("normal_force_n", "traction_force_n", "slip_ratio", "torque_saturation_ratio")
#: Keys of the force estimator's rover status.
ROVER_DIAGNOSTIC_KEYS = ("stability_margin", "power_w", "energy_j")
#: Keys of the controller's status: the active controller and the age of the last command, seconds.
CONTROLLER_DIAGNOSTIC_KEYS = ("controller", "command_age_s")
#: A wheel's status is WARN from this slip ratio on.
SLIP_WARN_RATIO = 0.8
#: A wheel's status is WARN from this ratio of commanded to maximum torque on.
TORQUE_WARN_RATIO = 0.9

# ------------------------------------------------------------------------------------------------------- services
from std_srvs.srv import SetBool, Trigger  # noqa: E402  (imported with the services it serves)


@dataclass(frozen=True)
class ServiceSpec:
    """One service of the interface.

    Attributes
    ----------
    name : str
        Absolute service name.
    srv_type : type
        Service class (for ``create_service`` / ``create_client``).
    description : str
        What a call does.
    """

    name: str
    srv_type: Any
    description: str

    @property
    def type_name(self) -> str:
        """Full interface name, e.g. ``"std_srvs/srv/Trigger"``."""
        module = self.srv_type.__module__.split(".")[0]
        return f"{module}/srv/{self.srv_type.__name__}"


#: The simulator's reset: the trial restarts at its start pose, at rest; ``/clock`` keeps running forward.
SIM_RESET_SERVICE = "/sim/reset"
#: The simulator's pause: ``data = true`` pauses (no step, no ``/clock``), ``false`` resumes.
SIM_PAUSE_SERVICE = "/sim/pause"

#: Every service of the interface by name (read-only mapping).
SERVICES: MappingProxyType = MappingProxyType({spec.name: spec for spec in [
    ServiceSpec(SIM_RESET_SERVICE, Trigger,
                "restart the simulated trial at its start, at rest (sim time keeps increasing)"),
    ServiceSpec(SIM_PAUSE_SERVICE, SetBool, "pause (data true) or resume (data false) the simulation"),
]})

#: Keys of the simulator's status (``"<node>: simulator"``), in their order.  Times in simulated seconds except
#: ``real_time_factor`` (simulated per wall second); ``watchdog`` is one of :data:`SIM_WATCHDOG_STATES`.
SIM_DIAGNOSTIC_KEYS = ("scenario", "mode", "paused", "time_s", "clock_s", "steps", "distance_m", "outcome",
                       "real_time_factor", "watchdog", "command_age_s", "missed_periods", "late_steps",
                       "lockstep_timeouts", "invalid_commands", "resets", "stability_margin", "max_slip",
                       "energy_j")
#: Watchdog states of the simulator: no command since the start or the last reset, commands fresh, commands
#: older than ``command_timeout_s`` (zero torques applied).
SIM_WATCHDOG_STATES = ("no_command", "ok", "stale")

__all__ += ["ServiceSpec", "SERVICES", "SIM_RESET_SERVICE", "SIM_PAUSE_SERVICE", "SIM_DIAGNOSTIC_KEYS",
            "SIM_WATCHDOG_STATES"]
