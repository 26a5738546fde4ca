"""``force_estimator``: wheel-ground forces, slip and torque ratios, stability and power of the rover.

From the terrain (``/terrain``), the estimated body pose (``/posture``) and the measured wheel torques
(``/joint_states`` efforts), the node computes with :mod:`rover_model` what thesis 3.5 and 4.2 evaluate for each
pose: every wheel's normal, traction and lateral force, its slip ratio and torque saturation ratio, the stability
margin and the electrical power of the six motors, with the energy spent so far.  It publishes them as standard
messages, draws the rover on ``/rover/markers`` (the graphical view of thesis 3.6) and reports one diagnostic
status per wheel and one for the rover.

Posture
-------
A ``PoseStamped`` carries the body pose only, not the suspension angles and contacts, so the node solves the full
posture again on the terrain it received, with the posture estimator's geometry and contact model (parameters
``geometry``, ``contact_model``), as the estimator solves it (:class:`rover_model.pose_tracking.PoseTracker`);
only when the terrain, the pose or the contact model changes.

Forces
------
:func:`rover_model.force_estimate.estimate_forces`: the quasi-static response of the rover to the measured torques
(thesis 4.2 on both sides, static friction ``mu_static`` and dynamic ``mu_dynamic``), the lateral forces of 3.2.3,
the slip ratio (3-48) and torque saturation ratio (3-47, ``tau_sat`` = ``geometry.max_wheel_torque_nm``) of each
wheel, the stability margin (3-46) and the winding power of the lab rover's six motors.  The energy integrates the
power over the joint states' stamps (:class:`rover_model.energy.EnergyMeter`); gaps longer than ``input_timeout_s``
and stamps that go backwards are not integrated.

Topics
------
Subscribed: ``/terrain``, ``/posture`` (``PoseStamped`` in ``map``),
``/joint_states`` (wheel efforts = measured output torques, N m; wheel velocities, rad/s).  Published, at most
``rate_hz`` times a second and only when an input, a parameter or the fault state changed:
``/wheel_contacts/<wheel joint>`` (six ``WrenchStamped`` in the wheel's contact frame: ``force.z`` normal N,
``force.x`` traction N, ``force.y`` lateral N, ``torque.y`` drive torque N m), ``/wheel_slip`` (six slip ratios,
wheel order) and ``/rover/markers`` (:mod:`rover_msgs_py.markers`; the terrain mesh when the terrain changes and
every :data:`TERRAIN_MARKER_PERIOD_S` seconds, for displays that join later); stamped with the joint state's
stamp.  Every ``diagnostics_period_s``: ``/diagnostics`` with one status per wheel, ``"<node>: <wheel joint>"``
(keys ``normal_force_n``, ``traction_force_n``, ``slip_ratio``, ``torque_saturation_ratio``, then
``lateral_force_n``, ``drive_torque_nm``, ``wheel_velocity_rad_s``, ``state``), and ``"<node>: rover"`` (keys
``stability_margin``, ``power_w``, ``energy_j``, then ``support_margin``, ``consistent``,
``orientation_error_rad``, ``net_force_x_n``, ``contact_model``, ``terrain``).

Levels: those of :mod:`rover_model.health` for each wheel and for the rover (with the node's
``stability_warn_margin`` and ``stability_error_margin``, and the angle between the pose's orientation and the
solved posture's).

Every incoming message passes :class:`rover_msgs_py.inputs.InputGate` (frame, stamp, conversion, the plausible
ranges of the topic table); a refused one is counted in the rover status (``rejected_messages``,
``rejected:<topic>:<reason>``) and replaces nothing: the last valid input is kept and ages (on the steady clock and
the node's, the larger), so a dead simulator makes the inputs stale; a refused terrain leaves the previous one in
use.  A stopped or jumping ``/clock`` raises the rover status to STALE or ERROR.

Faults: no terrain, a refused pose or joint state (until the next valid one), a pose off the map or without a
posture, an input older than ``input_timeout_s``.  Each is logged (again every :data:`LOG_THROTTLE_S` while it
lasts) and makes every status ERROR with the reason (the wheel keys and the rover's ``stability_margin`` and
``power_w`` then read ``nan``, unknown; ``energy_j`` keeps its total, of valid efforts only); the node publishes zero
wrenches and zero slip ratios once, stamped with its clock, deletes the rover markers, and keeps running.

Parameters
----------
:data:`PARAMETERS` (ranges enforced by rclpy), all but ``geometry`` settable at run time, with
``mu_dynamic <= mu_static`` and ``stability_error_margin <= stability_warn_margin``.  An invalid value is refused
with a reason; at start-up it stops the node with the reason (exit status 1):

{parameters}

Run with ``ros2 run rover_nodes force_estimator`` (or the colcon-installed executable), e.g.
``force_estimator --ros-args --params-file share/rover_nodes/config/force_estimator.yaml``.  Unless
``ROS_AUTOMATIC_DISCOVERY_RANGE`` (or the older ``ROS_LOCALHOST_ONLY``) is set, discovery is kept to this
machine (``LOCALHOST``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from rover_model import contact_kernel, statics_kernel
from rover_model.body_pose import CONTACT_MODELS
from rover_model.energy import EnergyMeter
from rover_model.errors import RoverModelError
from rover_model.force_estimate import ForceEstimate, estimate_forces, motor_power_w
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry
from rover_model.health import Level, orientation_error_rad, rover_level, wheel_level
from rover_model.kinematics import Posture
from rover_model.planar import WheelState
from rover_model.pose_tracking import PoseTracker
from rover_model.stability import stability_margin
from rover_model.terrain import Terrain
from rover_msgs_py import markers
from rover_msgs_py.conversions import contact_wrench, diagnostic_array, diagnostic_status, slip_to_message
from rover_msgs_py.errors import MessageError
from rover_msgs_py.inputs import InputGate, read_pose, read_terrain, read_wheels
from rover_msgs_py.interface import (DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, MARKERS_TOPIC, N_WHEELS,
                                     POSTURE_TOPIC, TERRAIN_TOPIC, TOPICS, WHEEL_CONTACT_TOPICS,
                                     WHEEL_DIAGNOSTIC_KEYS, WHEEL_JOINTS, WHEEL_SLIP_TOPIC, create_publisher,
                                     create_subscription)
from rover_msgs_py.node_runtime import run_node
from rover_msgs_py.parameters import ParameterSpec, ParameterTable

__all__ = ["CONTACT_MODELS", "TERRAIN_MARKER_PERIOD_S", "LOG_THROTTLE_S", "PARAMETERS", "ForceEstimator", "main"]

#: The terrain mesh is sent again this often, s, for displays that subscribe later.
TERRAIN_MARKER_PERIOD_S = 5.0
#: A lasting fault is logged again this often, s.
LOG_THROTTLE_S = 5.0

#: The node's parameters.
PARAMETERS = ParameterTable([
    ParameterSpec("geometry", "fsrl", "rover geometry, the posture estimator's: a preset (" + ", ".join(sorted(PRESETS))
                  + ") or a geometry parameter file (.yaml, RoverGeometry.save_yaml)", read_only=True),
    ParameterSpec("contact_model", "exact", "contact model of the posture solution, the posture estimator's",
                  choices=CONTACT_MODELS),
    ParameterSpec("mu_static", 0.6, "static friction coefficient under every wheel (slip ratio denominator, stick "
                  "limit)", unit="1", range=(0.01, 2.0)),
    ParameterSpec("mu_dynamic", 0.5, "dynamic friction coefficient: a slipping wheel carries mu_dynamic N (<= "
                  "mu_static)", unit="1", range=(0.0, 2.0)),
    ParameterSpec("rate_hz", 20.0, "largest rate of the wrench, slip and marker outputs", unit="Hz",
                  range=(0.1, 100.0)),
    ParameterSpec("force_arrow_scale_m_per_n", markers.DEFAULT_FORCE_ARROW_SCALE_M_PER_N,
                  "length of the force arrows per newton", unit="m/N", range=(1e-5, 1.0)),
    ParameterSpec("terrain_marker_max_points", markers.DEFAULT_TERRAIN_MAX_POINTS,
                  "point budget of the terrain mesh marker (6 points per drawn cell)", unit="points",
                  range=(markers.POINTS_PER_CELL, 2_000_000)),
    ParameterSpec("input_timeout_s", 1.0, "a pose or joint state older than this is stale (ERROR, zero outputs)",
                  unit="s", range=(0.01, 3600.0)),
    ParameterSpec("stability_warn_margin", 0.3, "rover status WARN at a stability margin (3-46) at or below this",
                  unit="1", range=(0.0, 1.0)),
    ParameterSpec("stability_error_margin", 0.1, "rover status ERROR at a stability margin (3-46) at or below "
                  "this (<= stability_warn_margin)", unit="1", range=(0.0, 1.0)),
    ParameterSpec("diagnostics_period_s", 1.0, "period of the /diagnostics statuses", unit="s", range=(0.05, 60.0)),
])
__doc__ = __doc__.replace("{parameters}", PARAMETERS.rst())

_WAITING = {topic: f"no {what} received on {topic}" for topic, what in (
    (TERRAIN_TOPIC, "terrain"), (POSTURE_TOPIC, "pose"), (JOINT_STATES_TOPIC, "joint state"))}
_STATE_NAMES = {WheelState.STICK: "stick", WheelState.SLIP_FORWARD: "slip_forward",
                WheelState.SLIP_BACKWARD: "slip_backward", WheelState.LIFTED: "lifted"}
#: The diagnostic level of each health level.
_LEVELS = {Level.OK: DiagnosticStatus.OK, Level.WARN: DiagnosticStatus.WARN, Level.ERROR: DiagnosticStatus.ERROR}


# ------------------------------------------------------------------------------------------------------- node
@dataclass(frozen=True)
class _Pose:
    position_m: np.ndarray
    quaternion_xyzw: np.ndarray


@dataclass(frozen=True)
class _Wheels:
    velocities_rad_s: np.ndarray
    efforts_nm: np.ndarray
    stamp: object


class ForceEstimator(Node):
    """Estimates the wheel forces of the rover from its pose and measured torques; diagnostics and markers."""

    def __init__(self, node_name: str = "force_estimator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._inputs = InputGate(self)
        self._declared = False
        self._pending_geometry: RoverGeometry | None = None   # loaded by the validation of ``geometry``
        # Registered before declaring, so that launch-time values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        PARAMETERS.declare(self)
        self._declared = True
        self._p = dict(PARAMETERS.values(self))
        self.geometry = self._pending_geometry

        self._terrain: Terrain | None = None
        self._terrain_fault = _WAITING[TERRAIN_TOPIC]
        self._pose: _Pose | None = None
        self._pose_fault = _WAITING[POSTURE_TOPIC]
        self._wheels: _Wheels | None = None
        self._wheels_fault = _WAITING[JOINT_STATES_TOPIC]
        self._posture: Posture | None = None
        self._posture_fault = ""
        self._tracker = PoseTracker(self.geometry)
        self._margins = None
        self._orientation_error_rad = math.nan
        self._estimate: ForceEstimate | None = None
        self._fault = ""
        self._changed = True           # something to publish
        self._published_fault: str | None = None
        self._logged_fault = ""
        self._logged_at = -math.inf
        self._terrain_marker = None
        self._terrain_marker_ns = None
        self._markers_cleared = False
        self._energy = EnergyMeter(self._p["input_timeout_s"])

        # Load (or compile) the compiled posture and statics kernels before joining the graph: loading them in
        # the first estimate takes seconds, while a lockstep simulator runs on without this node.
        contact_kernel.compiled()
        statics_kernel.compiled()
        self._wrench_pubs = [create_publisher(self, topic) for topic in WHEEL_CONTACT_TOPICS]
        self._slip_pub = create_publisher(self, WHEEL_SLIP_TOPIC)
        self._markers_pub = create_publisher(self, MARKERS_TOPIC)
        self._diagnostics_pub = create_publisher(self, DIAGNOSTICS_TOPIC)
        for topic, callback in ((TERRAIN_TOPIC, self._on_terrain), (POSTURE_TOPIC, self._on_pose),
                                (JOINT_STATES_TOPIC, self._on_joint_state)):
            create_subscription(self, topic, callback)
        # Timers on the steady clock: rate_hz is a budget of wall time (a lockstep simulation running faster than
        # real time must not make the node solve more often), and a paused /clock must not silence the status.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(1.0 / self._p["rate_hz"], self._on_timer, clock=self._steady)
        self._diagnostics_timer = self.create_timer(self._p["diagnostics_period_s"], self._publish_diagnostics,
                                                    clock=self._steady)
        self.get_logger().info(
            f"estimating wheel forces of geometry {self.geometry.name!r} ({self.geometry.total_mass_kg:g} kg), "
            f"contact model {self._p['contact_model']!r}, mu_static {self._p['mu_static']:g}, mu_dynamic "
            f"{self._p['mu_dynamic']:g}")

    # ------------------------------------------------------------------------------------------ parameters
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse values that cannot be used, alone or with the others (declared ones so far), with the reason."""
        reason = PARAMETERS.refusal(parameters)
        for p in parameters:
            if not reason and p.name == "geometry":  # read-only: only at declaration
                try:
                    self._pending_geometry = load_geometry(p.value)
                except RoverModelError as error:
                    reason = str(error)
        reason = reason or _combination_reason(PARAMETERS.values(self, parameters))
        return SetParametersResult(successful=not reason, reason=reason)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        if not self._declared:
            return
        names = PARAMETERS.changed(parameters)
        if not names:
            return
        self._p.update({name: self.get_parameter(name).value for name in names})
        self._changed = True
        if "rate_hz" in names:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self._p["rate_hz"], self._on_timer, clock=self._steady)
        if "diagnostics_period_s" in names:
            self.destroy_timer(self._diagnostics_timer)
            self._diagnostics_timer = self.create_timer(self._p["diagnostics_period_s"], self._publish_diagnostics,
                                                        clock=self._steady)
        if "input_timeout_s" in names:
            self._energy.max_gap_s = self._p["input_timeout_s"]
        if "terrain_marker_max_points" in names:
            self._terrain_marker = None
        self.get_logger().info("parameters set: " + ", ".join(f"{n}={self._p[n]!r}" for n in sorted(names)))

    # ------------------------------------------------------------------------------------------ inputs
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # A refused message (rover_msgs_py.inputs) replaces nothing: the last valid input stays, and ages.
    def _on_terrain(self, msg) -> None:
        terrain = self._inputs.admit(TERRAIN_TOPIC, msg, read_terrain)
        if terrain is None:
            return
        self._terrain, self._terrain_fault = terrain, ""
        n_rows, n_cols = terrain.shape
        self.get_logger().info(f"terrain received: {n_rows} x {n_cols} points, spacing {terrain.spacing_m:.6g} m")
        self._terrain_marker = None
        self._changed = True

    # A refused pose or joint state is reported (ERROR) until the next valid one, which clears it.
    def _on_pose(self, msg) -> None:
        pose = self._inputs.admit(POSTURE_TOPIC, msg, read_pose)
        if pose is None:
            self._pose_fault = f"invalid pose on {self._inputs.last_refusal}"
        else:
            self._pose, self._pose_fault = _Pose(*pose), ""
        self._changed = True

    def _on_joint_state(self, msg) -> None:
        wheels = self._inputs.admit(JOINT_STATES_TOPIC, msg, read_wheels)
        if wheels is None:
            self._wheels_fault = f"invalid joint state on {self._inputs.last_refusal}"
            self._changed = True
            return
        _, velocities, efforts = wheels
        self._wheels, self._wheels_fault = _Wheels(velocities, efforts, msg.header.stamp), ""
        self._energy.add(self._inputs.last(JOINT_STATES_TOPIC).stamp_s, float(np.sum(motor_power_w(efforts))))
        self._changed = True

    # ------------------------------------------------------------------------------------------ estimation
    def _input_fault(self) -> str:
        """Why no estimate can be made now ('' when the inputs are usable)."""
        for fault in (self._terrain_fault, self._pose_fault, self._wheels_fault):
            if fault:
                return fault
        for what, topic in (("pose", POSTURE_TOPIC), ("joint state", JOINT_STATES_TOPIC)):
            if self._inputs.age_s(topic) > self._p["input_timeout_s"]:   # steady clock or node clock
                return (f"stale {what}: none valid on {topic} for more than input_timeout_s = "
                        f"{self._p['input_timeout_s']:g} s")
        return ""

    def _update_posture(self) -> str:
        """Solve the posture if the terrain, pose or contact model changed; return the fault ('' if none)."""
        pose = self._pose
        if self._tracker.update(self._terrain, pose.position_m, pose.quaternion_xyzw, self._p["contact_model"]):
            self._posture, self._margins, self._posture_fault = None, None, self._tracker.fault
            posture = self._tracker.posture
            if posture is not None:
                try:
                    self._margins = stability_margin(posture, self.geometry)
                except RoverModelError as error:
                    self._posture_fault = f"no posture solution: {error}"
                else:
                    self._posture = posture
                    self._orientation_error_rad = orientation_error_rad(pose.quaternion_xyzw, posture)
        return self._posture_fault

    def _update(self) -> None:
        fault = self._input_fault() or self._update_posture()
        estimate = None
        if not fault:
            try:
                estimate = estimate_forces(self.geometry, self._posture, self._wheels.efforts_nm,
                                           mu_static=self._p["mu_static"], mu_dynamic=self._p["mu_dynamic"],
                                           margins=self._margins)
            except RoverModelError as error:
                fault = f"no force estimate: {error}"
        self._fault, self._estimate = fault, estimate
        self._log_fault(fault)

    def _log_fault(self, fault: str) -> None:
        """Log a new fault at once and a lasting one every LOG_THROTTLE_S of wall time; a recovery once.

        Waiting for a first message is expected at start-up: a warning; any other fault is an error.
        """
        now = time.monotonic()
        if fault and (fault != self._logged_fault or now - self._logged_at >= LOG_THROTTLE_S):
            if fault in _WAITING.values():
                self.get_logger().warning(fault)
            else:
                self.get_logger().error(fault)
            self._logged_at = now
        elif not fault and self._logged_fault:
            self.get_logger().info("inputs usable again: estimating")
        self._logged_fault = fault

    # ------------------------------------------------------------------------------------------ publishing
    def _on_timer(self) -> None:
        if not self._changed and not self._fault and self._input_fault():
            self._changed = True  # nothing new arrived, and an input went stale
        if self._changed:
            self._changed = False
            self._update()
            if not self._fault:
                try:
                    self._publish_estimate()
                except MessageError as error:   # a value no message can carry: report it, publish zeros
                    self._fault, self._estimate = f"no force estimate: {error}", None
                    self._log_fault(self._fault)
            if self._fault and self._fault != self._published_fault:
                self._publish_zero()
            self._published_fault = self._fault
        self._publish_terrain_marker()

    def _publish_estimate(self) -> None:
        e, stamp = self._estimate, self._wheels.stamp
        for i, pub in enumerate(self._wrench_pubs):
            pub.publish(contact_wrench(i, e.normal_forces_n[i], e.traction_forces_n[i], e.lateral_forces_n[i],
                                       e.drive_torques_nm[i], stamp))
        self._slip_pub.publish(slip_to_message(e.slip_ratios))
        levels = [_LEVELS[wheel_level(e, i)[0]] for i in range(N_WHEELS)]
        array = markers.rover_markers(self.geometry, self._posture, stamp, normal_forces_n=e.normal_forces_n,
                                      traction_forces_n=e.traction_forces_n, wheel_levels=levels,
                                      force_arrow_scale_m_per_n=self._p["force_arrow_scale_m_per_n"])
        self._publish_markers(array)

    def _publish_zero(self) -> None:
        stamp = self.get_clock().now()
        for i, pub in enumerate(self._wrench_pubs):
            pub.publish(contact_wrench(i, 0.0, 0.0, 0.0, 0.0, stamp))
        self._slip_pub.publish(slip_to_message(np.zeros(N_WHEELS)))
        self._publish_markers(markers.delete_rover_markers(stamp))

    def _publish_markers(self, array) -> None:
        if not self._markers_cleared:  # clear what an earlier run left on the displays
            array.markers.insert(0, markers.delete_all_marker())
            self._markers_cleared = True
            self._terrain_marker_ns = None  # the terrain mesh goes again right after
        self._markers_pub.publish(array)

    def _publish_terrain_marker(self) -> None:
        now = self._now_ns()
        due = (self._terrain_marker_ns is None
               or now - self._terrain_marker_ns >= TERRAIN_MARKER_PERIOD_S * 1e9)
        if self._terrain_marker is None:
            if self._terrain is None:
                marker = markers.delete_terrain_marker()
            else:
                try:
                    marker = markers.terrain_marker(self._terrain, self.get_clock().now(),
                                                    max_points=self._p["terrain_marker_max_points"])
                except MessageError as error:  # a terrain beyond the float32 range: nothing to draw
                    self.get_logger().error(f"terrain marker: {error}", throttle_duration_sec=LOG_THROTTLE_S)
                    return
            self._terrain_marker = TOPICS[MARKERS_TOPIC].msg_type(markers=[marker])
            due = True
        if due and self._markers_cleared:
            self._markers_pub.publish(self._terrain_marker)
            self._terrain_marker_ns = now

    def _publish_diagnostics(self) -> None:
        node = self.get_name()
        statuses = []
        e = self._estimate
        if self._fault or e is None:
            reason = self._fault or "no estimate yet"
            # Unknown values read nan (a 0 would claim a lost contact or a tipped rover).
            for joint in WHEEL_JOINTS:
                statuses.append(diagnostic_status(f"{node}: {joint}", DiagnosticStatus.ERROR, f"no estimate: {reason}",
                                                  dict.fromkeys(WHEEL_DIAGNOSTIC_KEYS, math.nan)))
            statuses.append(diagnostic_status(f"{node}: rover", *self._inputs.annotate(
                DiagnosticStatus.ERROR, reason,
                {"stability_margin": math.nan, "power_w": math.nan, "energy_j": self._energy.energy_j,
                 "contact_model": self._p["contact_model"]})))
        else:
            velocities = self._wheels.velocities_rad_s
            for i, joint in enumerate(WHEEL_JOINTS):
                level, message = wheel_level(e, i)
                statuses.append(diagnostic_status(f"{node}: {joint}", _LEVELS[level], message, {
                    "normal_force_n": float(e.normal_forces_n[i]), "traction_force_n": float(e.traction_forces_n[i]),
                    "slip_ratio": float(e.slip_ratios[i]), "torque_saturation_ratio": float(e.torque_ratios[i]),
                    "lateral_force_n": float(e.lateral_forces_n[i]), "drive_torque_nm": float(e.drive_torques_nm[i]),
                    "wheel_velocity_rad_s": float(velocities[i]),
                    "state": _STATE_NAMES[WheelState(int(e.wheel_states[i]))]}))
            level, message = rover_level(e, warn_margin=self._p["stability_warn_margin"],
                                         error_margin=self._p["stability_error_margin"],
                                         orientation_error_rad=self._orientation_error_rad)
            statuses.append(diagnostic_status(f"{node}: rover", *self._inputs.annotate(_LEVELS[level], message, {
                "stability_margin": e.stability_margin, "power_w": e.power_w, "energy_j": self._energy.energy_j,
                "support_margin": e.support_margin, "consistent": e.consistent,
                "orientation_error_rad": self._orientation_error_rad, "net_force_x_n": e.net_force_x_n,
                "contact_model": self._p["contact_model"], "terrain": self._terrain.fingerprint})))
        self._diagnostics_pub.publish(diagnostic_array(statuses, self.get_clock().now()))


# ------------------------------------------------------------------------------------------------ validation
def _combination_reason(values: dict) -> str:
    """Why a set of parameter values is refused as a whole ('' if it is acceptable)."""
    if "mu_dynamic" in values and "mu_static" in values and values["mu_dynamic"] > values["mu_static"]:
        return (f"mu_dynamic ({values['mu_dynamic']!r}) must not exceed mu_static ({values['mu_static']!r}): a "
                "slipping wheel cannot carry more traction than a sticking one.")
    if ("stability_error_margin" in values and "stability_warn_margin" in values
            and values["stability_error_margin"] > values["stability_warn_margin"]):
        return (f"stability_error_margin ({values['stability_error_margin']!r}) must not exceed "
                f"stability_warn_margin ({values['stability_warn_margin']!r}).")
    return ""


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit status (0, or 1 for an invalid parameter)."""
    return run_node(ForceEstimator, "force_estimator", args=args)


if __name__ == "__main__":
    sys.exit(main())
