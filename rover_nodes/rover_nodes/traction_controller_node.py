"""``traction_controller``: run a traction controller on ``/joint_states`` and command the wheel torques.

The node is event-driven: every ``/joint_states`` message is one tachometer sample and gives one controller
step and one torque command on ``/wheel_effort_controller/commands`` (six torques, N m, wheel order).  A
simulator can therefore run it in lockstep: publish a sample, wait for the command, integrate, repeat.

Data flow: ``sensor_msgs/JointState`` -> wheel velocities (rad/s, matched by joint name,
:func:`rover_msgs_py.conversions.joint_values`) -> :meth:`TractionController.step` of the active controller
(:func:`rover_traction.registry.make_controller`) -> :func:`rover_msgs_py.conversions.torques_to_command`.
Topics, message types and QoS profiles are those of :data:`rover_msgs_py.interface.TOPICS`.

Desired wheel speeds
--------------------
Skid steering (:func:`rover_traction.steering.desired_wheel_speeds`, with the track width and wheel radius of the
``geometry``) of the last ``/cmd_vel`` (``linear.x`` = v in m/s, ``angular.z`` = w in rad/s).  Before the first
``/cmd_vel`` every wheel gets ``default_speed_m_s / r``.  With ``cmd_vel_timeout_s`` > 0, a ``/cmd_vel`` older than
that on the node's clock (sim time when ``use_sim_time`` is true) gives zero desired speeds until the next one.

Model context
-------------
A controller that uses the rover model (:attr:`~rover_traction.controller.TractionController.uses_model_context`)
gets a :class:`~rover_traction.controller.ModelContext` with each sample: the ``geometry``, the posture at the
newest ``/posture`` on the newest ``/terrain`` (solved as the force estimator solves it, contact model
:data:`CONTEXT_CONTACT_MODEL`) and the normal forces of the newest ``/wheel_contacts/<wheel joint>`` wrenches, each
once its inputs arrived (None before); no topic carries a friction estimate, so ``mu_static`` is None.  The node
subscribes to those topics only while such a controller is active; the present controllers use none.

Control period
--------------
The period ``dt`` of a step is the difference of the header stamps of two consecutive valid samples (sim time
when the simulator stamps with it).  The controller *restarts* on

* the first sample, and the first after the watchdog fired;
* a sample whose stamp is not later than the previous one (``dt <= 0``: a repeated sample, a clock reset);
* a gap longer than ``max_period_s`` (the integration of a PI over a long gap would be wrong).

A restart resets the controller with the torques last commanded (bumpless: a PI then outputs exactly them,
the fuzzy controller adds one torque change to them) and steps it with the nominal ``control_period_s``.
Before its first step a controller is reset with zero torques.  Samples must therefore be stamped: unstamped
samples (all zero) restart the controller at each sample.

Switching controllers and gains
-------------------------------
``controller`` and the gains can be set while the rover drives (``ros2 param set /traction_controller
controller pi``, the standard ``SetParameters`` service).  The new controller (or the active one with its new
gains) is built and reset with the torques last commanded, and the next sample steps it: the switch takes
effect within one control period and is logged (INFO, from what to what, the node's clock and the last sample's
stamp).  Values that do not give a controller are refused with the reason the parameter dataclasses
(:class:`~rover_traction.pi.PIParams`, :class:`~rover_traction.fuzzy.FuzzyParams`) or the registry
(:mod:`rover_traction.registry`) give, and change nothing.  Gains of the inactive controller are validated and
kept for the next switch.

Safety
------
A watchdog on the steady clock (it keeps running when a simulator's ``/clock`` stops) checks every
:data:`WATCHDOG_PERIOD_S` the age of the last valid sample.  Once a sample (valid or not) has arrived, an age
above ``joint_states_timeout_s`` makes the node command zero torque (once on entering that state, then every
:data:`ZERO_REPEAT_PERIOD_S`), reset the controller to zero torques, log a WARN and report ERROR
``joint_states stale`` on ``/diagnostics``.  The next valid sample restarts the controller from zero torques.
Before any sample nothing is commanded.  Every message passes :class:`rover_msgs_py.inputs.InputGate`.  A sample
it refuses (a wheel joint missing or listed twice, velocities not as many as names, a non-finite or implausible
wheel velocity, a negative or future stamp; a stamp that goes back is a restart, above) gives no step and no
command, a throttled WARN and a WARN status; if only such samples arrive, the watchdog zeroes the torques.  A refused ``/cmd_vel`` (non-finite, or beyond its plausible range) is ignored
the same way; the previous one stays in force.  Refusals are counted per topic and reason in the status
(``rejected:<topic>:<reason>``); a stopped or jumping ``/clock`` raises it to STALE or ERROR.

Diagnostics
-----------
Every ``diagnostics_period_s`` one ``diagnostic_msgs/DiagnosticStatus`` named ``"<node name>: traction
controller"``: OK while controlling, WARN before the first sample or after a malformed sample, ERROR while the
watchdog holds zero torque.  Keys (:data:`~rover_msgs_py.interface.CONTROLLER_DIAGNOSTIC_KEYS` first):
``controller``, ``command_age_s`` (steady-clock age of the last command published, s), ``joint_states_age_s``
(of the last valid sample, s), ``steps``, ``switches``, ``restarts`` (dt <= 0 or gaps), ``stale_events``,
``bad_samples``, ``bad_cmd_vel``, ``period_s`` (last measured ``dt``), ``mean_period_s`` (mean ``dt`` since the
previous status), ``control_period_s`` (nominal), ``desired_right_rad_s``, ``desired_left_rad_s``,
``cmd_vel_speed_m_s``, ``cmd_vel_yaw_rate_rad_s``, ``cmd_vel_age_s``, ``cmd_vel_timed_out``, ``torques_nm``,
``geometry``, ``last_error``, ``model_context`` (the context's fields known, ``unused`` when the controller uses
none).  Ages and periods not yet defined are ``nan``.

Parameters
----------
:data:`PARAMETERS` (ranges enforced by rclpy): the node's own, then ``<controller>.<field>`` for every tunable
field of each controller's parameter dataclass (:func:`rover_traction.registry.gain_fields`), with
``max_period_s`` at least ``control_period_s``.  The torque limits default to the lab rover's motors; set them
for another rover (``lsr1``: 2.0 N m).  ``config/traction_controller.yaml`` (installed in
``share/rover_nodes/config``) lists every parameter at its default.  A start-up value that is refused stops the
node with the reason (exit status 1).

{parameters}

Run with ``ros2 run rover_nodes traction_controller`` (or the colcon-installed executable), e.g.
``traction_controller --ros-args -p controller:=pi -p use_sim_time:=true``.  Unless
``ROS_AUTOMATIC_DISCOVERY_RANGE`` (or the older ``ROS_LOCALHOST_ONLY``) is set, discovery is kept to this
machine (``LOCALHOST``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from rover_model.errors import RoverModelError
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry
from rover_model.pose_tracking import PoseTracker
from rover_model.terrain import Terrain
from rover_msgs_py.conversions import diagnostic_array, diagnostic_status, torques_to_command
from rover_msgs_py.errors import MessageError
from rover_msgs_py.inputs import InputGate, read_contact, read_pose, read_terrain, read_twist, read_wheel_velocities
from rover_msgs_py.interface import (CMD_VEL_TOPIC, CONTROLLER_DIAGNOSTIC_KEYS, DIAGNOSTICS_TOPIC,
                                     JOINT_STATES_TOPIC, N_WHEELS, POSTURE_TOPIC, TERRAIN_TOPIC,
                                     WHEEL_CONTACT_TOPICS, WHEEL_EFFORT_COMMAND_TOPIC,
                                     create_publisher, create_subscription)
from rover_msgs_py.node_runtime import STARTUP_ERRORS, run_node
from rover_msgs_py.parameters import ParameterSpec, ParameterTable
from rover_traction.controller import ModelContext, TractionController, WheelMeasurements
from rover_traction.registry import (CONTROLLER_NAMES, CONTROLLERS, controller_entry, gain_fields,
                                     make_controller, params_from_gains)
from rover_traction.steering import RIGHT_WHEELS, desired_wheel_speeds

__all__ = ["WATCHDOG_PERIOD_S", "ZERO_REPEAT_PERIOD_S", "LOG_THROTTLE_S", "CONTEXT_CONTACT_MODEL", "PARAMETERS",
           "PARAMETER_DEFAULTS", "NodeSettings", "settings_from_parameters", "TractionControllerNode", "main"]

#: Period of the watchdog's check of the sample age, s (steady clock).
WATCHDOG_PERIOD_S = 0.05
#: While the watchdog holds, zero torques are published again at this period, s.
ZERO_REPEAT_PERIOD_S = 1.0
#: Least interval between two log lines about the same kind of bad input, s.
LOG_THROTTLE_S = 2.0

#: Contact model of the posture of the model context.
CONTEXT_CONTACT_MODEL = "exact"

_NS_PER_S = 1_000_000_000

#: The node's parameters: its own, then the gains of every controller (``<controller>.<field>``).
PARAMETERS = ParameterTable([
    ParameterSpec("controller", "fuzzy", "active traction controller (" + ", ".join(CONTROLLER_NAMES) + "); a "
                  "change takes effect at the next sample, continuing from the torques last commanded",
                  check=controller_entry),
    ParameterSpec("geometry", "fsrl", "geometry preset (" + ", ".join(PRESETS) + ") or geometry parameter file "
                  "(YAML); wheel radius and track width of the skid steering"),
    ParameterSpec("default_speed_m_s", 0.025, "desired forward speed before any /cmd_vel (0.5 rad/s on the lab "
                  "rover's 0.05 m wheels)", unit="m/s", range=(-5.0, 5.0)),
    ParameterSpec("cmd_vel_timeout_s", 0.0, "age of /cmd_vel (node clock) beyond which the desired speeds are "
                  "zero; 0 = a /cmd_vel holds until the next", unit="s", range=(0.0, 3600.0)),
    ParameterSpec("control_period_s", 0.01, "nominal control period, used for the step of a restart", unit="s",
                  range=(0.0001, 1.0)),
    ParameterSpec("max_period_s", 0.1, "a longer gap between consecutive /joint_states stamps restarts the "
                  "controller (at least control_period_s)", unit="s", range=(0.0001, 10.0)),
    ParameterSpec("joint_states_timeout_s", 0.5, "age (steady clock) of the last valid /joint_states beyond which "
                  "zero torque is commanded", unit="s", range=(0.01, 60.0)),
    ParameterSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status (steady clock)", unit="s",
                  range=(0.05, 60.0), read_only=True),
    *(ParameterSpec(g.name, g.default, g.description, unit=g.unit, range=g.range) for g in gain_fields()),
])
__doc__ = __doc__.replace("{parameters}", PARAMETERS.rst())
#: Default of every parameter the node declares (``use_sim_time`` aside), by name.
PARAMETER_DEFAULTS: Mapping[str, Any] = PARAMETERS.defaults


@dataclass(frozen=True)
class NodeSettings:
    """The node's parameters, validated and turned into the core's objects.

    Attributes
    ----------
    controller : str
        One of :data:`~rover_traction.registry.CONTROLLER_NAMES`.
    geometry_source : str
        The ``geometry`` parameter (preset name or file path).
    geometry : RoverGeometry
    params : mapping
        Parameter dataclass of every controller by name (None for one without parameters).
    default_speed_m_s : float
        m/s.
    cmd_vel_timeout_s, control_period_s, max_period_s, joint_states_timeout_s, diagnostics_period_s : float
        s.  As the parameters of the same names.
    """

    controller: str
    geometry_source: str
    geometry: RoverGeometry
    params: Mapping[str, Any]
    default_speed_m_s: float
    cmd_vel_timeout_s: float
    control_period_s: float
    max_period_s: float
    joint_states_timeout_s: float
    diagnostics_period_s: float

    def params_of(self, controller: str) -> Any:
        """Parameters for :func:`make_controller` of a controller name (None for one without)."""
        return self.params[controller]


def settings_from_parameters(values: Mapping[str, Any], geometry: RoverGeometry | None = None) -> NodeSettings:
    """Validate a full set of parameter values and build the core's objects from them.

    Parameters
    ----------
    values : mapping
        A value for every name of :data:`PARAMETER_DEFAULTS`.
    geometry : RoverGeometry, optional
        The geometry ``values["geometry"]`` names, when already loaded.

    Returns
    -------
    NodeSettings

    Raises
    ------
    RoverModelError
        With the reason: an unknown controller (``ControllerError`` of the registry), gains refused by a
        controller's parameter dataclass (``ControllerError``), a geometry that cannot be loaded (``GeometryError``),
        or ``max_period_s`` below ``control_period_s``.
    """
    name = controller_entry(values["controller"]).name   # raises the core's ControllerError, which lists the names
    params = {entry.name: params_from_gains(entry.name, values) for entry in CONTROLLERS}
    if values["max_period_s"] < values["control_period_s"]:
        raise RoverModelError(f"max_period_s ({values['max_period_s']} s) must be at least control_period_s "
                              f"({values['control_period_s']} s).")
    return NodeSettings(
        controller=name, geometry_source=values["geometry"],
        geometry=load_geometry(values["geometry"]) if geometry is None else geometry, params=params,
        **{key: float(values[key]) for key in ("default_speed_m_s", "cmd_vel_timeout_s", "control_period_s",
                                                "max_period_s", "joint_states_timeout_s",
                                                "diagnostics_period_s")})


def _stamp_ns(stamp) -> int:
    """Nanoseconds of a header stamp (checked by the input gate)."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


class _ModelContextSource:
    """The model context of the controller from the graph, while the active controller uses one.

    The terrain (``/terrain``) and the estimated body pose (``/posture``) give the posture, solved as the force
    estimator solves it (:class:`rover_model.pose_tracking.PoseTracker`, :data:`CONTEXT_CONTACT_MODEL`); the force
    estimator's wrenches (``/wheel_contacts/<wheel joint>``) the normal forces.  Subscribed only while needed.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._subscriptions = []
        self._clear()

    def _clear(self) -> None:
        self._terrain: Terrain | None = None
        self._pose = None
        self._normal_forces_n = np.full(N_WHEELS, math.nan)
        self._tracker: PoseTracker | None = None

    @property
    def active(self) -> bool:
        """Whether the inputs are subscribed."""
        return bool(self._subscriptions)

    def start(self) -> None:
        """Subscribe to the inputs (nothing if subscribed)."""
        if self.active:
            return
        node = self._node
        self._subscriptions = [create_subscription(node, TERRAIN_TOPIC, self._on_terrain),
                               create_subscription(node, POSTURE_TOPIC, self._on_pose)]
        self._subscriptions += [create_subscription(node, topic, self._wrench_callback(i))
                                for i, topic in enumerate(WHEEL_CONTACT_TOPICS)]

    def stop(self) -> None:
        """Unsubscribe and forget the inputs."""
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)
        self._subscriptions = []
        self._clear()

    def _on_terrain(self, msg) -> None:
        terrain = self._node.inputs.admit(TERRAIN_TOPIC, msg, read_terrain)
        if terrain is not None:     # a refused terrain keeps the last valid one
            self._terrain = terrain

    def _on_pose(self, msg) -> None:
        pose = self._node.inputs.admit(POSTURE_TOPIC, msg, read_pose)
        if pose is not None:
            self._pose = pose

    def _wrench_callback(self, wheel: int):
        def on_wrench(msg) -> None:
            contact = self._node.inputs.admit(WHEEL_CONTACT_TOPICS[wheel], msg, read_contact)
            if contact is not None:
                self._normal_forces_n[wheel] = contact.normal_force_n
        return on_wrench

    def context(self, geometry: RoverGeometry) -> ModelContext:
        """The context now: the geometry, and the posture and normal forces once their inputs arrived."""
        posture = None
        if self._terrain is not None and self._pose is not None:
            if self._tracker is None or self._tracker.geometry is not geometry:
                self._tracker = PoseTracker(geometry)
            self._tracker.update(self._terrain, *self._pose, CONTEXT_CONTACT_MODEL)
            posture = self._tracker.posture
        forces = self._normal_forces_n if np.all(np.isfinite(self._normal_forces_n)) else None
        return ModelContext(geometry=geometry, posture=posture, normal_forces_n=forces)

    def known(self) -> str:
        """The context's fields known now, as text (``"unused"`` while not subscribed)."""
        if not self.active:
            return "unused"
        known = ["geometry"]
        if self._terrain is not None and self._pose is not None:
            known.append("posture")
        if np.all(np.isfinite(self._normal_forces_n)):
            known.append("normal_forces_n")
        return ", ".join(known)


class TractionControllerNode(Node):
    """Steps a traction controller on each ``/joint_states`` sample and publishes the wheel torques."""

    def __init__(self, node_name: str = "traction_controller", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.inputs = InputGate(self)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._declared = False
        self._pending: NodeSettings | None = None   # built by the validation, adopted once the values are set
        self._geometry_cache: tuple[str, RoverGeometry] | None = None

        # Registered before declaring, so that launch-time values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        PARAMETERS.declare(self)
        self._declared = True
        # Combinations (gains that fit together, periods) are checked once every value is in.
        self._settings = settings_from_parameters(self._values(), self._cached_geometry(self._values()["geometry"]))

        # Controller state.
        self._torques = np.zeros(N_WHEELS)          # the torques last commanded, N m
        self._model_context = _ModelContextSource(self)
        self._controller = self._build_controller(self._settings.controller)
        self._prev_stamp_ns: int | None = None       # stamp of the last valid sample (None: next step restarts)
        self._first_sample_ns: int | None = None     # steady time of the first sample, valid or not
        self._last_valid_ns: int | None = None       # steady time of the last valid sample
        self._last_command_ns: int | None = None     # steady time of the last command published
        self._last_zero_ns: int | None = None
        self._stale = False
        self._last_error = ""                        # why the last sample was refused ("" if it was valid)
        self._last_stamp_s = math.nan
        self._period_s = math.nan
        self._period_sum_s, self._period_count = 0.0, 0
        self._counts = dict.fromkeys(("steps", "switches", "restarts", "stale_events", "bad_samples",
                                      "bad_cmd_vel"), 0)
        # The last /cmd_vel: speed m/s, yaw rate rad/s, node-clock time ns.
        self._cmd_vel: tuple[float, float, int] | None = None

        self._command_pub = create_publisher(self, WHEEL_EFFORT_COMMAND_TOPIC)
        self._diagnostics_pub = create_publisher(self, DIAGNOSTICS_TOPIC)
        self._joint_states_sub = create_subscription(self, JOINT_STATES_TOPIC, self._on_joint_states)
        self._cmd_vel_sub = create_subscription(self, CMD_VEL_TOPIC, self._on_cmd_vel)
        self._watchdog_timer = self.create_timer(WATCHDOG_PERIOD_S, self._check_watchdog, clock=self._steady)
        self._diagnostics_timer = self.create_timer(self._settings.diagnostics_period_s,
                                                    self._publish_diagnostics, clock=self._steady)
        self.get_logger().info(
            f"traction controller {self._settings.controller!r} on {JOINT_STATES_TOPIC} -> "
            f"{WHEEL_EFFORT_COMMAND_TOPIC}, geometry {self._settings.geometry.name!r} (wheel radius "
            f"{self._settings.geometry.wheel_radius_m} m, track {self._settings.geometry.track_width_m} m)")
        self._publish_diagnostics()

    # ------------------------------------------------------------------------------------------ parameters
    def _values(self, parameters: list[Parameter] = ()) -> dict[str, Any]:
        """Every parameter as it would be after setting ``parameters`` (defaults for those not yet declared)."""
        return {**PARAMETER_DEFAULTS, **PARAMETERS.values(self, parameters)}

    def _cached_geometry(self, source: str) -> RoverGeometry:
        """The geometry of ``source``, loaded once per value."""
        if self._geometry_cache is None or self._geometry_cache[0] != source:
            self._geometry_cache = (source, load_geometry(source))
        return self._geometry_cache[1]

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse values that do not give a controller; build the new settings before accepting."""
        self._pending = None
        reason = PARAMETERS.refusal(parameters)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        try:
            for p in parameters:
                if p.name == "geometry":
                    self._cached_geometry(p.value)
            if self._declared and PARAMETERS.changed(parameters):
                values = self._values(parameters)
                self._pending = settings_from_parameters(values, self._cached_geometry(values["geometry"]))
        except (RoverModelError, MessageError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """Adopt the settings built by the validation once the values are set."""
        if self._pending is None:
            return
        old, new = self._settings, self._pending
        self._pending = None
        self._settings = new
        if new.geometry_source != old.geometry_source:
            self.get_logger().info(
                f"geometry {old.geometry_source!r} -> {new.geometry_source!r} ({new.geometry.name!r}: wheel radius "
                f"{new.geometry.wheel_radius_m} m, track {new.geometry.track_width_m} m)")
        if new.controller != old.controller:
            self._controller = self._build_controller(new.controller)
            self._counts["switches"] += 1
            self.get_logger().info(
                f"switched traction controller from {old.controller!r} to {new.controller!r} at "
                f"{self._time_text()}, continuing from torques {self._torques_text()} N m")
        elif new.params_of(new.controller) != old.params_of(old.controller):
            self._controller = self._build_controller(new.controller)
            self.get_logger().info(
                f"new {new.controller!r} parameters {new.params_of(new.controller)} at {self._time_text()}, "
                f"continuing from torques {self._torques_text()} N m")
        self._publish_diagnostics()

    def _build_controller(self, name: str) -> TractionController:
        """A controller of the current settings, reset with the torques last commanded (bumpless); its model
        context subscribed if it uses one."""
        controller = make_controller(name, self._settings.params_of(name))
        controller.reset(self._torques)
        if controller.uses_model_context:
            self._model_context.start()
        else:
            self._model_context.stop()
        return controller

    def _time_text(self) -> str:
        now_s = self.get_clock().now().nanoseconds / _NS_PER_S
        return f"t = {now_s:.3f} s (node clock; last sample stamp {self._last_stamp_s:.6f} s)"

    def _torques_text(self) -> str:
        return "[" + ", ".join(f"{t:.6g}" for t in self._torques) + "]"

    # ------------------------------------------------------------------------------------------ inputs
    def _on_cmd_vel(self, msg) -> None:
        velocity = self.inputs.admit(CMD_VEL_TOPIC, msg, read_twist, label=f"ignored {CMD_VEL_TOPIC}")
        if velocity is None:
            self._counts["bad_cmd_vel"] += 1
            return
        self._cmd_vel = (*velocity, self.get_clock().now().nanoseconds)

    def _cmd_vel_state(self) -> tuple[float, float, float, bool]:
        """Commanded speed (m/s), yaw rate (rad/s), age of the /cmd_vel (s, nan if none) and whether it timed out."""
        if self._cmd_vel is None:
            return self._settings.default_speed_m_s, 0.0, math.nan, False
        speed, yaw_rate, received_ns = self._cmd_vel
        age_s = (self.get_clock().now().nanoseconds - received_ns) / _NS_PER_S
        timeout_s = self._settings.cmd_vel_timeout_s
        if timeout_s > 0.0 and age_s > timeout_s:
            return 0.0, 0.0, age_s, True
        return speed, yaw_rate, age_s, False

    def _desired_speeds(self) -> np.ndarray:
        speed, yaw_rate, _, _ = self._cmd_vel_state()
        return desired_wheel_speeds(speed, yaw_rate, self._settings.geometry)

    def _on_joint_states(self, msg) -> None:
        now_ns = self._steady.now().nanoseconds
        if self._first_sample_ns is None:
            self._first_sample_ns = now_ns  # arms the watchdog
        # A stamp that goes back is a restart of the controller (see Control period), not a refusal.
        speeds = self.inputs.admit(JOINT_STATES_TOPIC, msg, read_wheel_velocities, monotonic=False,
                                   label=f"ignored {JOINT_STATES_TOPIC} sample")
        if speeds is None:
            self._counts["bad_samples"] += 1
            self._last_error = self.inputs.last_refusal
            return
        stamp_ns = _stamp_ns(msg.header.stamp)
        self._last_error = ""
        self._last_valid_ns = now_ns
        if self._stale:
            self._stale = False
            self.get_logger().info(f"{JOINT_STATES_TOPIC} fresh again: control resumes from zero torques")
        self._step(speeds, stamp_ns)

    # ------------------------------------------------------------------------------------------ control
    def _step(self, speeds: np.ndarray, stamp_ns: int) -> None:
        """One controller step on a valid sample, then publish the torques."""
        s = self._settings
        prev_ns, self._prev_stamp_ns = self._prev_stamp_ns, stamp_ns
        self._last_stamp_s = stamp_ns / _NS_PER_S
        dt_s = s.control_period_s
        if prev_ns is None:
            self._controller.reset(self._torques)
        else:
            measured_s = (stamp_ns - prev_ns) / _NS_PER_S
            if measured_s <= 0.0 or measured_s > s.max_period_s:
                self._counts["restarts"] += 1
                self._controller.reset(self._torques)
                self.get_logger().warn(
                    f"{JOINT_STATES_TOPIC} stamps {measured_s:.6g} s apart (allowed (0, {s.max_period_s}] s): "
                    f"controller restarted from the last torques with dt = {dt_s} s",
                    throttle_duration_sec=LOG_THROTTLE_S)
            else:
                dt_s = measured_s
                self._period_s = measured_s
                self._period_sum_s += measured_s
                self._period_count += 1
        try:
            context = self._model_context.context(s.geometry) if self._controller.uses_model_context else None
            measurements = WheelMeasurements(speeds, self._desired_speeds(), time_s=self._last_stamp_s,
                                             context=context)
            torques = self._controller.step(measurements, dt_s)
            command = torques_to_command(torques)
        except (RoverModelError, MessageError) as error:  # not expected: the inputs were checked
            self.get_logger().error(f"controller step failed, commanding zero torque: {error}",
                                    throttle_duration_sec=LOG_THROTTLE_S)
            self._last_error = str(error)
            self._command_zero()
            return
        self._counts["steps"] += 1
        self._torques = np.array(torques, dtype=float)
        self._publish_command(command)

    def _publish_command(self, command) -> None:
        self._command_pub.publish(command)
        self._last_command_ns = self._steady.now().nanoseconds

    def _command_zero(self) -> None:
        """Command zero torque and restart the controller from it at the next sample."""
        self._torques = np.zeros(N_WHEELS)
        self._controller.reset(self._torques)
        self._prev_stamp_ns = None
        self._publish_command(torques_to_command(self._torques))
        self._last_zero_ns = self._last_command_ns

    def _sample_age_s(self, now_ns: int) -> float:
        """Steady-clock age of the last valid sample (or of the first sample if none was valid), s; nan before."""
        reference = self._last_valid_ns if self._last_valid_ns is not None else self._first_sample_ns
        return math.nan if reference is None else (now_ns - reference) / _NS_PER_S

    def _check_watchdog(self) -> None:
        now_ns = self._steady.now().nanoseconds
        age_s = self._sample_age_s(now_ns)
        if math.isnan(age_s):
            return  # no sample yet: nothing was commanded
        timeout_s = self._settings.joint_states_timeout_s
        if not self._stale and age_s > timeout_s:
            self._stale = True
            self._counts["stale_events"] += 1
            self._command_zero()
            self.get_logger().warn(
                f"{JOINT_STATES_TOPIC} stale: no valid sample for {age_s:.3f} s (timeout {timeout_s} s); "
                "commanding zero torque")
            self._publish_diagnostics()
        elif self._stale and (now_ns - self._last_zero_ns) / _NS_PER_S >= ZERO_REPEAT_PERIOD_S:
            self._command_zero()

    # ------------------------------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        now_ns = self._steady.now().nanoseconds
        s = self._settings
        age_s = self._sample_age_s(now_ns)
        speed, yaw_rate, cmd_age_s, timed_out = self._cmd_vel_state()
        desired = desired_wheel_speeds(speed, yaw_rate, s.geometry)
        if self._stale:
            level = DiagnosticStatus.ERROR
            message = (f"joint_states stale: no valid sample for {age_s:.3f} s (timeout "
                       f"{s.joint_states_timeout_s} s), commanding zero torque")
        elif self._first_sample_ns is None:
            level, message = DiagnosticStatus.WARN, f"waiting for {JOINT_STATES_TOPIC}"
        elif self._last_error:
            level, message = DiagnosticStatus.WARN, f"bad {JOINT_STATES_TOPIC} sample: {self._last_error}"
        else:
            level, message = DiagnosticStatus.OK, f"controlling with {s.controller!r}"
        command_age_s = math.nan if self._last_command_ns is None else (now_ns - self._last_command_ns) / _NS_PER_S
        values = dict(zip(CONTROLLER_DIAGNOSTIC_KEYS, (s.controller, command_age_s)))
        values.update({
            "joint_states_age_s": age_s, **self._counts,
            "period_s": self._period_s,
            "mean_period_s": self._period_sum_s / self._period_count if self._period_count else math.nan,
            "control_period_s": s.control_period_s,
            "desired_right_rad_s": float(desired[RIGHT_WHEELS][0]),
            "desired_left_rad_s": float(desired[~RIGHT_WHEELS][0]),
            "cmd_vel_speed_m_s": speed, "cmd_vel_yaw_rate_rad_s": yaw_rate, "cmd_vel_age_s": cmd_age_s,
            "cmd_vel_timed_out": timed_out, "torques_nm": self._torques_text(),
            "geometry": s.geometry.name, "last_error": self._last_error, "model_context": self._model_context.known(),
        })
        self._period_sum_s, self._period_count = 0.0, 0
        status = diagnostic_status(f"{self.get_name()}: traction controller",
                                   *self.inputs.annotate(level, message, values))
        self._diagnostics_pub.publish(diagnostic_array([status], self.get_clock().now()))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit status (0, or 1 for an invalid parameter)."""
    return run_node(TractionControllerNode, "traction_controller", args=args,
                    startup_errors=(*STARTUP_ERRORS, RoverModelError))


if __name__ == "__main__":
    sys.exit(main())
