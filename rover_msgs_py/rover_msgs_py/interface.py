"""The rover's ROS interface: topics, message types, QoS profiles, frames, joints and units.

This module is the single place that names what goes over the ROS graph.  Nodes
import their topic names, message classes and QoS profiles from here, and bag
tools take the recorded QoS from :data:`TOPICS`.

Topics
------
{topic_table}

The table is :data:`TOPIC_TABLE` (one row for the six ``/wheel_contacts/<wheel joint>`` topics), this text is
rendered from it; :data:`TOPICS` holds every topic by name.  Nodes create their publishers, subscriptions,
services and clients with :func:`create_publisher`, :func:`create_subscription`, :func:`create_service` and
:func:`create_client`, which take the name, type and QoS from the table.  Publishers and subscriptions accept
QoS overrides at start-up (rclpy's ``QoSOverridingOptions.with_default_policies()``: history, depth,
reliability), e.g. ``--ros-args -p qos_overrides./odom.subscription.reliability:=best_effort``; the table's
profile is the default.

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
front right, rear left, middle left, front left.  Suspension joints are
:data:`rover_model.kinematics.SUSPENSION_NAMES`, in the order of
:attr:`rover_model.kinematics.Posture.suspension_angles_rad`: right rocker,
right bogie, left rocker, left bogie.
"""

from __future__ import annotations

import copy
import math
import textwrap
from collections.abc import Callable
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.qos_overriding_options import InvalidQosOverridesError, QoSOverridingOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Empty, SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from rover_model.health import SLIP_WARN_RATIO, TORQUE_WARN_RATIO
from rover_model.kinematics import SUSPENSION_NAMES, WHEEL_NAMES

from rover_msgs_py.errors import MessageError

__all__ = [
    # QoS
    "TERRAIN_QOS", "SENSOR_QOS", "RELIABLE_QOS", "COMMAND_QOS", "CLOCK_QOS", "QOS_PROFILES", "qos_name",
    # frames
    "MAP_FRAME", "ODOM_FRAME", "BASE_FRAME",
    # joints
    "WHEEL_JOINTS", "SUSPENSION_JOINTS", "N_WHEELS", "N_SUSPENSION_JOINTS",
    # topics
    "Limit", "TopicSpec", "TOPIC_TABLE", "TOPICS", "topic_spec",
    "TERRAIN_TOPIC", "CLOCK_TOPIC", "JOINT_STATES_TOPIC", "IMU_TOPIC", "ODOM_TOPIC", "GROUND_TRUTH_POSE_TOPIC",
    "CMD_VEL_TOPIC", "WHEEL_EFFORT_COMMAND_TOPIC", "POSTURE_TOPIC", "POSTURE_JOINT_STATES_TOPIC",
    "WHEEL_CONTACTS_NAMESPACE", "WHEEL_CONTACT_TOPICS", "WHEEL_SLIP_TOPIC", "DIAGNOSTICS_TOPIC", "MARKERS_TOPIC",
    "wheel_contact_topic", "contact_frame_id", "wheel_index",
    # services
    "ServiceSpec", "SERVICES", "SIM_RESET_SERVICE", "SIM_PAUSE_SERVICE", "CONTROLLER_SET_PARAMETERS_SERVICE",
    "BAG_PLAYER_NODE", "PLAYER_PAUSE_SERVICE", "PLAYER_RESUME_SERVICE", "PLAYER_TOGGLE_PAUSED_SERVICE",
    "PLAYER_IS_PAUSED_SERVICE", "PLAYER_PLAY_NEXT_SERVICE",
    # endpoints
    "create_publisher", "create_subscription", "create_service", "create_client",
    "create_recorded_publisher", "create_recorded_subscription",
    # tables
    "topic_table_rst", "topic_table_markdown", "service_table_markdown",
    # diagnostics
    "WHEEL_DIAGNOSTIC_KEYS", "ROVER_DIAGNOSTIC_KEYS", "CONTROLLER_DIAGNOSTIC_KEYS",
    "SLIP_WARN_RATIO", "TORQUE_WARN_RATIO", "SIM_DIAGNOSTIC_KEYS", "SIM_WATCHDOG_STATES",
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
#: The named profiles, by name.
QOS_PROFILES: MappingProxyType = MappingProxyType({"TERRAIN_QOS": TERRAIN_QOS, "SENSOR_QOS": SENSOR_QOS,
                                                   "RELIABLE_QOS": RELIABLE_QOS, "COMMAND_QOS": COMMAND_QOS,
                                                   "CLOCK_QOS": CLOCK_QOS})


def qos_name(profile: QoSProfile) -> str:
    """The name of one of the :data:`QOS_PROFILES` (the object itself), e.g. ``"RELIABLE_QOS"``."""
    for name, named in QOS_PROFILES.items():
        if named is profile:
            return name
    raise MessageError(f"{profile!r} is not one of the named profiles {', '.join(QOS_PROFILES)}.")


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
#: Suspension joint names in the order of ``Posture.suspension_angles_rad``: ``kinematics.SUSPENSION_NAMES``.
SUSPENSION_JOINTS: tuple[str, ...] = tuple(SUSPENSION_NAMES)
#: Number of wheels.
N_WHEELS = len(WHEEL_JOINTS)
#: Number of suspension joints.
N_SUSPENSION_JOINTS = len(SUSPENSION_JOINTS)

if (WHEEL_JOINTS, SUSPENSION_JOINTS) != (
        ("wheel_rear_right", "wheel_middle_right", "wheel_front_right", "wheel_rear_left", "wheel_middle_left",
         "wheel_front_left"), ("rocker_right", "bogie_right", "rocker_left", "bogie_left")):
    raise ImportError(  # the published interface must not change silently with the core
        f"rover_model.kinematics.WHEEL_NAMES or SUSPENSION_NAMES changed to {WHEEL_NAMES!r}, {SUSPENSION_NAMES!r}; "
        "the ROS joint names are part of the public interface and must stay wheel_rear_right, ..., "
        "wheel_front_left and rocker_right, bogie_right, rocker_left, bogie_left.")


# --------------------------------------------------------------------------------------------------------- topics
def _interface_name(cls: type, kind: str) -> str:
    """``<package>/<kind>/<Name>`` of a message or service class (``kind`` ``"msg"`` or ``"srv"``)."""
    return f"{cls.__module__.split('.')[0]}/{kind}/{cls.__name__}"


@dataclass(frozen=True)
class Limit:
    """The plausible range of one quantity an incoming message carries: every element within ``[low, high]``.

    Attributes
    ----------
    quantity : str
        Name of the quantity, with its unit (``"wheel_velocity_rad_s"``), as :mod:`rover_msgs_py.inputs` reads it.
    low, high : float
        Bounds, in the quantity's unit.
    unit : str
        The unit, for the tables and the reasons of a refusal.
    """

    quantity: str
    low: float
    high: float
    unit: str

    def text(self) -> str:
        """``quantity in [low, high] unit``."""
        return f"{self.quantity} in [{self.low:g}, {self.high:g}] {self.unit}"


def _within(quantity: str, bound: float, unit: str) -> Limit:
    return Limit(quantity, -bound, bound, unit)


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
        Profile publishers offer and subscribers ask (one of :data:`QOS_PROFILES`).
    description : str
        Content and units.
    publisher : str
        Who publishes it (a node of ``rover_nodes``, or the user).
    frame : str or None
        The ``header.frame_id`` an incoming message must carry (None: not checked, or no header).
    limits : tuple of Limit
        Plausible ranges of what a subscriber reads from it; a message outside one is refused as implausible.
    """

    name: str
    msg_type: Any
    qos: QoSProfile
    description: str
    publisher: str = ""
    frame: str | None = None
    limits: tuple[Limit, ...] = ()

    def limit(self, quantity: str) -> Limit:
        """The :class:`Limit` of ``quantity``; MessageError if the topic states none."""
        for limit in self.limits:
            if limit.quantity == quantity:
                return limit
        raise MessageError(f"{self.name} states no plausible range of {quantity!r}; it states "
                           f"{', '.join(lim.quantity for lim in self.limits) or 'none'}.")

    @property
    def type_name(self) -> str:
        """Full interface name, e.g. ``"sensor_msgs/msg/PointCloud2"`` (as bags and ``ros2 topic`` write it)."""
        return _interface_name(self.msg_type, "msg")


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
_WHEEL_CONTACT_ROW = f"{WHEEL_CONTACTS_NAMESPACE}/<wheel joint>"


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

#: Plausible torque, N m: five times the largest motor rating of the geometry presets (lsr1, 2 N m).
PLAUSIBLE_TORQUE_NM = 10.0
#: Plausible wheel rate, rad/s (the lab rover's motors reach about 2 rad/s at the wheel).
PLAUSIBLE_WHEEL_RATE_RAD_S = 100.0
#: Plausible horizontal extent of a map, m, from its origin.
PLAUSIBLE_EXTENT_M = 1e5

#: The interface's topics as documented: one row per topic, one row for the six wheel contact topics.
TOPIC_TABLE: tuple[TopicSpec, ...] = (
    TopicSpec(TERRAIN_TOPIC, PointCloud2, TERRAIN_QOS,
              "terrain map: organized cloud, height = n_rows (along y, row 0 = lowest y), width = n_cols (along x), "
              "float32 fields x y z in metres, frame map", "terrain_server", MAP_FRAME,
              (_within("terrain_xy_m", PLAUSIBLE_EXTENT_M, "m"), _within("terrain_height_m", 1e4, "m"))),
    TopicSpec(CLOCK_TOPIC, Clock, CLOCK_QOS, "simulated time", "sim"),
    TopicSpec(JOINT_STATES_TOPIC, JointState, RELIABLE_QOS,
              "wheel joints: position rad, velocity rad/s (tachometers), effort N m (output torque); suspension "
              "joints: position rad (potentiometers)", "sim", None,
              (_within("wheel_position_rad", 1e7, "rad"), _within("wheel_velocity_rad_s", PLAUSIBLE_WHEEL_RATE_RAD_S,
                                                                    "rad/s"),
               _within("wheel_effort_nm", PLAUSIBLE_TORQUE_NM, "N m"), _within("suspension_position_rad", math.pi,
                                                                               "rad"))),
    TopicSpec(IMU_TOPIC, Imu, SENSOR_QOS,
              "accelerometer: specific force in base_link, m/s^2; orientation and rates unknown (covariance[0] = "
              "-1)", "sim", BASE_FRAME, (_within("linear_acceleration_m_s2", 160.0, "m/s^2"),)),
    TopicSpec(ODOM_TOPIC, Odometry, RELIABLE_QOS,
              "wheel odometry of base_link in odom (= map at the start); drifts when wheels slip", "sim", ODOM_FRAME,
              (_within("position_m", PLAUSIBLE_EXTENT_M, "m"), _within("linear_velocity_m_s", 10.0, "m/s"),
               _within("angular_velocity_rad_s", 20.0, "rad/s"))),
    TopicSpec(GROUND_TRUTH_POSE_TOPIC, PoseStamped, RELIABLE_QOS, "simulated true pose of base_link in map", "sim"),
    TopicSpec(CMD_VEL_TOPIC, Twist, COMMAND_QOS, "body velocity command: linear.x m/s, angular.z rad/s (skid "
              "steering)", "the user (the stack)", None,
              (_within("speed_m_s", 5.0, "m/s"), _within("yaw_rate_rad_s", 10.0, "rad/s"))),
    TopicSpec(WHEEL_EFFORT_COMMAND_TOPIC, Float64MultiArray, COMMAND_QOS,
              "six wheel torque commands, N m, wheel order", "traction_controller", None,
              (_within("torque_nm", PLAUSIBLE_TORQUE_NM, "N m"),)),
    TopicSpec(POSTURE_TOPIC, PoseStamped, RELIABLE_QOS, "estimated pose of base_link in map", "posture_estimator",
              MAP_FRAME, (_within("position_m", PLAUSIBLE_EXTENT_M, "m"),)),
    TopicSpec(POSTURE_JOINT_STATES_TOPIC, JointState, RELIABLE_QOS, "estimated suspension joint positions, rad",
              "posture_estimator"),
    TopicSpec(_WHEEL_CONTACT_ROW, WrenchStamped, RELIABLE_QOS,
              "contact of the wheel, in its contact frame: force.z normal N, force.x traction N, force.y lateral N, "
              "torque.y drive torque N m", "force_estimator", None,
              (_within("force_n", 1e5, "N"), _within("drive_torque_nm", PLAUSIBLE_TORQUE_NM, "N m"))),
    TopicSpec(WHEEL_SLIP_TOPIC, Float64MultiArray, RELIABLE_QOS,
              "six slip ratios abs(T) / (mu_s N), wheel order", "force_estimator"),
    TopicSpec(DIAGNOSTICS_TOPIC, DiagnosticArray, RELIABLE_QOS, "status of every node and wheel", "every node"),
    TopicSpec(MARKERS_TOPIC, MarkerArray, RELIABLE_QOS,
              "RViz markers: rover links, wheels, terrain mesh, force arrows", "force_estimator"),
)


def _expanded(row: TopicSpec) -> tuple[TopicSpec, ...]:
    if row.name != _WHEEL_CONTACT_ROW:
        return (row,)
    return tuple(replace(row, name=topic, frame=contact_frame_id(i)) for i, topic in enumerate(WHEEL_CONTACT_TOPICS))


#: Every topic of the interface by name (read-only mapping), the wheel contact topics one by one.
TOPICS: MappingProxyType = MappingProxyType({spec.name: spec for row in TOPIC_TABLE for spec in _expanded(row)})


def topic_spec(topic: str) -> TopicSpec:
    """The :class:`TopicSpec` of an interface topic.

    Raises
    ------
    MessageError
        If ``topic`` is not one of :data:`TOPICS`.
    """
    spec = TOPICS.get(topic)
    if spec is None:
        raise MessageError(f"{topic!r} is not a topic of the rover's interface; the topics are "
                           f"{', '.join(TOPICS)}.")
    return spec


# ------------------------------------------------------------------------------------------------------- services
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
    server : str
        The node that offers it.
    """

    name: str
    srv_type: Any
    description: str
    server: str = ""

    @property
    def type_name(self) -> str:
        """Full interface name, e.g. ``"std_srvs/srv/Trigger"``."""
        return _interface_name(self.srv_type, "srv")


#: The simulator's reset: the trial restarts at its start pose, at rest; ``/clock`` keeps running forward.
SIM_RESET_SERVICE = "/sim/reset"
#: The simulator's pause: ``data = true`` pauses (no step, no ``/clock``), ``false`` resumes.
SIM_PAUSE_SERVICE = "/sim/pause"

#: The traction controller's parameter service (rclpy's own): how the stack switches the controller at run time.
CONTROLLER_SET_PARAMETERS_SERVICE = "/traction_controller/set_parameters"
#: Node name of the bag player; its controls are services under it, with rosbag2's names.
BAG_PLAYER_NODE = "rosbag2_player"
PLAYER_PAUSE_SERVICE = f"/{BAG_PLAYER_NODE}/pause"
PLAYER_RESUME_SERVICE = f"/{BAG_PLAYER_NODE}/resume"
PLAYER_TOGGLE_PAUSED_SERVICE = f"/{BAG_PLAYER_NODE}/toggle_paused"
PLAYER_IS_PAUSED_SERVICE = f"/{BAG_PLAYER_NODE}/is_paused"
PLAYER_PLAY_NEXT_SERVICE = f"/{BAG_PLAYER_NODE}/play_next"

#: Every service of the interface by name (read-only mapping).
SERVICES: MappingProxyType = MappingProxyType({spec.name: spec for spec in [
    ServiceSpec(SIM_RESET_SERVICE, Trigger,
                "restart the simulated trial at its start, at rest (sim time keeps increasing)", "sim"),
    ServiceSpec(SIM_PAUSE_SERVICE, SetBool, "pause (data true) or resume (data false) the simulation", "sim"),
    ServiceSpec(CONTROLLER_SET_PARAMETERS_SERVICE, SetParameters,
                "set the controller's parameters (controller, gains), as ros2 param set does", "traction_controller"),
    ServiceSpec(PLAYER_PAUSE_SERVICE, Empty, "pause the playback", "bag play"),
    ServiceSpec(PLAYER_RESUME_SERVICE, Empty, "resume the playback", "bag play"),
    ServiceSpec(PLAYER_TOGGLE_PAUSED_SERVICE, Empty, "pause a running playback, resume a paused one", "bag play"),
    ServiceSpec(PLAYER_IS_PAUSED_SERVICE, Trigger, "success is whether the playback is paused", "bag play"),
    ServiceSpec(PLAYER_PLAY_NEXT_SERVICE, Trigger, "while paused, publish the next message (success: one was left)",
                "bag play"),
]})


def _service_spec(name: str) -> ServiceSpec:
    spec = SERVICES.get(name)
    if spec is None:
        raise MessageError(f"{name!r} is not a service of the rover's interface; the services are "
                           f"{', '.join(SERVICES)}.")
    return spec


# ------------------------------------------------------------------------------------------------------ endpoints
def _overridable(topic: str, create: Callable[..., Any], *args) -> Any:
    """Create a publisher or subscription whose QoS start-up parameters may override the table's profile."""
    spec = topic_spec(topic)
    # rclpy writes the overrides into the profile it is given: each endpoint gets its own copy.
    try:
        return create(spec.msg_type, spec.name, *args, copy.copy(spec.qos),
                      qos_overriding_options=QoSOverridingOptions.with_default_policies())
    except RuntimeError as error:   # rclpy's answer to an override value that names no policy
        raise InvalidQosOverridesError(f"QoS overrides of {spec.name}: {error}") from None


def create_publisher(node: Node, topic: str):
    """A publisher of ``node`` on an interface topic, with the table's type and QoS (overridable at start-up).

    Parameters
    ----------
    node : rclpy.node.Node
    topic : str
        One of :data:`TOPICS` (the name before remapping).

    Returns
    -------
    rclpy.publisher.Publisher

    Raises
    ------
    MessageError
        If ``topic`` is not an interface topic.
    rclpy.qos_overriding_options.InvalidQosOverridesError
        If a ``qos_overrides.<topic>.publisher.*`` start-up parameter names no policy value.
    """
    return _overridable(topic, node.create_publisher)


def create_subscription(node: Node, topic: str, callback: Callable[[Any], None]):
    """A subscription of ``node`` to an interface topic, with the table's type and QoS (overridable at start-up).

    Parameters and errors as :func:`create_publisher`; ``callback(msg)`` is called with each message.
    """
    return _overridable(topic, lambda msg_type, name, qos, **kw: node.create_subscription(
        msg_type, name, callback, qos, **kw))


def create_recorded_publisher(node: Node, topic: str, msg_type: type, qos: QoSProfile):
    """A publisher of any topic with the QoS it was recorded with (the bag player), overridable at start-up.

    The suite's own nodes use :func:`create_publisher`; a tool that carries other topics, with the profiles
    their publishers offered (:mod:`rover_msgs_py.bag_qos`), uses this and :func:`create_recorded_subscription`.
    """
    return node.create_publisher(msg_type, topic, qos,
                                 qos_overriding_options=QoSOverridingOptions.with_default_policies())


def create_recorded_subscription(node: Node, topic: str, msg_type: type, qos: QoSProfile,
                                 callback: Callable[[Any], None]):
    """A raw subscription (serialized CDR bytes to ``callback``) to any topic with a given QoS (the recorder)."""
    return node.create_subscription(msg_type, topic, callback, qos, raw=True)


def create_service(node: Node, service: str, callback: Callable[[Any, Any], Any]):
    """A server of ``node`` for an interface service (one of :data:`SERVICES`); ``callback(request, response)``."""
    spec = _service_spec(service)
    return node.create_service(spec.srv_type, spec.name, callback)


def create_client(node: Node, service: str):
    """A client of ``node`` for an interface service (one of :data:`SERVICES`)."""
    spec = _service_spec(service)
    return node.create_client(spec.srv_type, spec.name)


# --------------------------------------------------------------------------------------------------------- tables
def _policy(value) -> str:
    return value.name.lower().replace("_", " ")


def _qos_text(profile: QoSProfile) -> str:
    return (f"{qos_name(profile)} ({_policy(profile.reliability)}, {_policy(profile.durability)}, depth "
            f"{profile.depth})")


def _short_type(type_name: str) -> str:
    package, _, name = type_name.split("/")
    return f"{package}/{name}"


def topic_table_markdown() -> str:
    """:data:`TOPIC_TABLE` as the README's Markdown table (topic, type, QoS profile, from, content)."""
    lines = ["| topic | type | QoS profile | from | content | frame, plausible ranges of what comes in |",
             "|---|---|---|---|---|---|"]
    for row in TOPIC_TABLE:
        qos = _qos_text(row.qos)
        name, _, rest = qos.partition(" ")
        checks = ([f"frame `{row.frame}`"] if row.frame else []) + [lim.text() for lim in row.limits]
        if row.name == _WHEEL_CONTACT_ROW:
            checks.insert(0, "frame `<wheel joint>_contact`")
        lines.append(f"| `{row.name}` | `{_short_type(row.type_name)}` | `{name}` {rest} | {row.publisher} | "
                     f"{row.description} | {'; '.join(checks) or '-'} |")
    return "\n".join(lines)


def service_table_markdown() -> str:
    """:data:`SERVICES` as the README's Markdown table (service, type, from, effect)."""
    lines = ["| service | type | from | effect |", "|---|---|---|---|"]
    lines += [f"| `{s.name}` | `{_short_type(s.type_name)}` | {s.server} | {s.description} |"
              for s in SERVICES.values()]
    return "\n".join(lines)


def topic_table_rst(width: int = 116) -> str:
    """:data:`TOPIC_TABLE` as a reStructuredText simple table (topic, type, QoS, content), ``width`` columns."""
    rows = [(f"``{r.name}``", f"``{_short_type(r.type_name)}``", qos_name(r.qos), r.description)
            for r in TOPIC_TABLE]
    head = ("Topic", "Type", "QoS", "Content (SI units)")
    widths = [max(len(head[i]), *(len(r[i]) for r in rows)) for i in range(3)]
    widths.append(width - sum(widths) - 2 * 3)
    rule = "  ".join("=" * w for w in widths)

    def line(cells):
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()

    out = [rule, line(head), rule]
    for row in rows:
        content = textwrap.wrap(row[3], widths[3])
        out.append(line((*row[:3], content[0])))
        out += [line(("", "", "", more)) for more in content[1:]]
    out.append(rule)
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------------- diagnostics
#: Keys of each wheel's status of the force estimator (one status per wheel; its name contains the joint name).
WHEEL_DIAGNOSTIC_KEYS = ("normal_force_n", "traction_force_n", "slip_ratio", "torque_saturation_ratio")
#: Keys of the force estimator's rover status.
ROVER_DIAGNOSTIC_KEYS = ("stability_margin", "power_w", "energy_j")
#: Keys of the controller's status: the active controller and the age of the last command, seconds.
CONTROLLER_DIAGNOSTIC_KEYS = ("controller", "command_age_s")
#: Keys of the simulator's status (``"<node>: simulator"``), in their order.  Times in simulated seconds except
#: ``real_time_factor`` (simulated per wall second); ``watchdog`` is one of :data:`SIM_WATCHDOG_STATES`.
SIM_DIAGNOSTIC_KEYS = ("scenario", "mode", "paused", "time_s", "clock_s", "steps", "distance_m", "outcome",
                       "real_time_factor", "watchdog", "command_age_s", "missed_periods", "late_steps",
                       "lockstep_timeouts", "invalid_commands", "resets", "stability_margin", "max_slip",
                       "energy_j")
#: Watchdog states of the simulator: no command since the start or the last reset, commands fresh, commands
#: older than ``command_timeout_s`` (zero torques applied).
SIM_WATCHDOG_STATES = ("no_command", "ok", "stale")

__doc__ = __doc__.replace("{topic_table}", topic_table_rst())


if __name__ == "__main__":   # the README's tables: python -m rover_msgs_py.interface
    print(topic_table_markdown() + "\n\n" + service_table_markdown())
