"""``posture_estimator``: the rover's posture from the terrain map and odometry, compared with its sensors.

The node solves the thesis's inverse kinematics (:func:`rover_model.kinematics.solve_posture`, 2.4.5-2.4.6) on
the terrain of ``/terrain`` at the pose of ``/odom``, publishes the estimated body pose on ``/posture`` and the
estimated rocker and bogie angles on ``/posture/joint_states``, and compares them with what the rover measures:
the suspension potentiometers (the suspension joints of ``/joint_states``) and the tilt of gravity in its
accelerometer (``/imu``).  Where wheels slip, wheel odometry overstates the distance travelled: the estimate runs
ahead of the rover and, on uneven ground, its suspension angles and tilt stop matching the measured ones.  The
disagreements are published on ``/diagnostics`` once a second, in one status named ``"<node>: posture"``.

Odometry
--------
``/odom`` (``nav_msgs/Odometry``, frame ``odom``, child ``base_link``) gives the pose of ``base_link``, the body
centre (the midpoint of the rocker-body pivots, :attr:`~rover_model.kinematics.Posture.body_position_m`).  The
``odom`` frame is taken to coincide with ``map`` (the simulator starts its odometry at the true start pose in map
coordinates) unless ``odom_origin_in_map`` gives its pose in ``map``.  Only the position ``(x, y)`` and the heading
(yaw, read from the orientation in the kinematics' yaw-roll-pitch order) are used; height, roll, pitch and the
suspension follow from the terrain.  The kinematics is posed at the right middle wheel, so the node finds the wheel
position whose posture puts the body at the odometry's ``(x, y)``
(:func:`rover_model.body_pose.solve_posture_at_body`).  While a wheel climbs a step the body can stand still or
move back as the wheels advance, so several postures may share one body position there; the node follows the one
continuous with its previous estimate (it starts from the previous estimate's wheel-to-body offset), which is the
one a rover driving on reaches.

Each odometry message is estimated at most once, at most ``rate_hz`` times a second (a timer takes the newest
message received since its last run; a solve that takes longer than the period lowers the rate).  Both outputs
carry the odometry message's stamp.  A bad message (non-finite values, a quaternion that is not of unit norm,
another frame) is dropped with a throttled log line and an ERROR status until a good one arrives; the last good
estimate is not published again.

Comparisons
-----------
``suspension_disagreement_rad`` is the largest absolute difference between the measured and estimated suspension
angles (the newest of each).  ``tilt_disagreement_rad`` is the larger of the roll and pitch differences between
the estimate and the tilt of the low-passed accelerometer (:class:`rover_model.attitude.GravityFilter`, time
constant ``imu_time_constant_s``).  The accelerometer measures gravity's direction only when the body does not
accelerate: the tilt is compared (and can raise a WARN) only while the filtered magnitude is within
``imu_static_tolerance_m_s2`` of ``gravity_m_s2`` (``imu_quasi_static``); a sustained acceleration still biases
it by about ``atan(a / g)``.  Measurements older than ``odom_timeout_s`` are not compared (the value is ``nan``).

Diagnostics levels: ERROR while there is no terrain, no odometry yet, the newest odometry is invalid or older than
``odom_timeout_s``, the rover is off the map, or no posture touches the ground with six wheels; WARN when a
disagreement exceeds its threshold or the newest ``/joint_states``, ``/imu`` or ``/terrain`` message was rejected
(a rejected message replaces nothing: the previous terrain, angles and acceleration stay in use); OK otherwise.
Every message passes :class:`rover_msgs_py.inputs.InputGate` (frame, stamp, conversion, the plausible ranges of
the topic table); refusals are counted per topic and reason (``rejected:<topic>:<reason>``, ``rejected_messages``,
``last_rejected``); the ages are on the steady clock and the node's (the larger); a stopped or jumping ``/clock``
makes the status STALE or ERROR.

Parameters
----------
:data:`PARAMETERS` (ranges enforced by rclpy; a refused value changes nothing):

{parameters}

Run with ``ros2 run rover_nodes posture_estimator`` (or the colcon-installed executable), e.g.
``posture_estimator --ros-args -p geometry:=lsr1 -p contact_model:=plane``, or with the parameter file
``share/rover_nodes/config/posture_estimator.yaml``.  An invalid start value stops the node with the reason
(exit status 1).  Unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (or the older ``ROS_LOCALHOST_ONLY``) is set,
discovery is kept to this machine (``LOCALHOST``).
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
from rover_model.attitude import GravityFilter
from rover_model.body_pose import CONTACT_MODELS, BodyPosture, solve_posture_at_body
from rover_model.errors import OffMapError, RoverModelError
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry
from rover_model.odometry import map_pose_from_odometry
from rover_model.terrain import Terrain
from rover_model.units import STANDARD_GRAVITY_M_S2
from rover_msgs_py.conversions import (diagnostic_array, diagnostic_status, posture_to_joint_state,
                                       posture_to_pose_stamped)
from rover_msgs_py.errors import MessageError
from rover_msgs_py.inputs import InputGate, Refusal, read_imu, read_odometry, read_suspension, read_terrain
from rover_msgs_py.interface import (DIAGNOSTICS_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC,
                                     POSTURE_JOINT_STATES_TOPIC, POSTURE_TOPIC, SUSPENSION_JOINTS, TERRAIN_TOPIC,
                                     create_publisher, create_subscription)
from rover_msgs_py.node_runtime import run_node
from rover_msgs_py.parameters import ParameterSpec, ParameterTable

__all__ = ["PARAMETERS", "PostureEstimator", "POSTURE_DIAGNOSTIC_KEYS", "CONTACT_MODELS", "main"]

#: Keys of the ``"<node>: posture"`` status, in order.
POSTURE_DIAGNOSTIC_KEYS = (
    "posture_status", "x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad",
    "suspension_disagreement_rad", "suspension_disagreement_joint", "tilt_disagreement_rad",
    "imu_roll_rad", "imu_pitch_rad", "imu_quasi_static", "solve_time_ms", "posture_solves", "body_residual_m",
    "odom_age_s", "joint_states_age_s", "imu_age_s", "estimates", "rejected_messages", "last_rejected",
    "contact_model", "geometry", "terrain")
# The ages above are on the steady clock and the node's clock (the larger): see rover_msgs_py.inputs.

_LOG_THROTTLE_S = 5.0
_NS_PER_S = 1e9


# ------------------------------------------------------------------------------------------------- parameters
def _three_numbers(value) -> None:
    if len(value) != 3:
        raise ValueError(f"odom_origin_in_map must be three finite numbers [x_m, y_m, yaw_rad]; got {list(value)!r}.")


#: The node's parameters.
PARAMETERS = ParameterTable([
    ParameterSpec("geometry", "fsrl", "rover geometry: preset (" + ", ".join(sorted(PRESETS)) + ") or geometry "
                  "parameter file (.yaml)", read_only=True),
    ParameterSpec("contact_model", "exact", "wheel-ground contact model of the kinematics: "
                  + " or ".join(CONTACT_MODELS), choices=CONTACT_MODELS),
    ParameterSpec("rate_hz", 20.0, "most posture estimates per second", unit="Hz", range=(0.1, 1000.0)),
    ParameterSpec("suspension_warn_rad", 0.05, "WARN above this largest difference between measured and estimated "
                  "suspension angles", unit="rad", range=(0.0, math.pi)),
    ParameterSpec("tilt_warn_rad", 0.05, "WARN above this difference between the accelerometer's and the "
                  "estimated roll or pitch", unit="rad", range=(0.0, math.pi)),
    ParameterSpec("odom_timeout_s", 1.0, "odometry older than this is stale (ERROR); older measurements are not "
                  "compared", unit="s", range=(0.01, 3600.0)),
    ParameterSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status", unit="s", range=(0.05, 60.0)),
    ParameterSpec("imu_time_constant_s", 0.5, "time constant of the accelerometer low-pass filter (0: no "
                  "filtering)", unit="s", range=(0.0, 60.0)),
    ParameterSpec("imu_static_tolerance_m_s2", 0.5, "the tilt is compared while the filtered specific force is "
                  "within this of gravity", unit="m/s^2", range=(0.0, 100.0)),
    ParameterSpec("gravity_m_s2", STANDARD_GRAVITY_M_S2, "magnitude of gravity", unit="m/s^2", range=(0.1, 100.0)),
    ParameterSpec("odom_origin_in_map", [0.0, 0.0, 0.0], "pose [x_m, y_m, yaw_rad] of the odom frame in the map "
                  "frame", unit="m, m, rad", check=_three_numbers),
])
__doc__ = __doc__.replace("{parameters}", PARAMETERS.rst())
_FILTER_PARAMETERS = ("imu_time_constant_s", "imu_static_tolerance_m_s2", "gravity_m_s2")
_RESTART_PARAMETERS = ("contact_model", "odom_origin_in_map")  # a new value re-estimates the newest odometry


# -------------------------------------------------------------------------------------------------------- node
@dataclass(frozen=True)
class _Odometry:
    """A valid odometry message, converted: its stamp, the body's pose in ``odom``.

    Its map pose is computed when it is estimated (with the ``odom_origin_in_map`` of that moment): most messages
    of a fast simulation are superseded before the estimate timer runs.
    """

    stamp: object
    position_m: np.ndarray
    orientation_xyzw: np.ndarray


@dataclass(frozen=True)
class _Estimate:
    solution: BodyPosture
    solve_time_ms: float


class PostureEstimator(Node):
    """Estimates the posture from ``/terrain`` and ``/odom``; compares it with ``/joint_states`` and ``/imu``."""

    def __init__(self, node_name: str = "posture_estimator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._inputs = InputGate(self)
        self._terrain: Terrain | None = None
        self._geometry: RoverGeometry | None = None
        self._pending_geometry: RoverGeometry | None = None
        self._newest: _Odometry | None = None      # newest valid odometry
        self._unsolved = False                     # ... not estimated yet
        self._odom_error = ""                      # why the newest odometry was refused
        self._estimate: _Estimate | None = None    # the newest estimate, None after a failure
        self._failure: tuple[str, str] | None = None   # (code, text) of the newest estimate's failure
        self._offset: np.ndarray | None = None     # warm start of solve_posture_at_body
        self._measured: np.ndarray | None = None   # suspension angles, rad
        self._bad_inputs: dict[str, str] = {}      # topic -> reason, while its newest message is rejected
        self._published = 0
        self._estimate_timer = None
        self._diagnostics_timer = None

        # Registered before declaring, so that launch-time values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        PARAMETERS.declare(self)
        self._geometry, self._pending_geometry = self._pending_geometry, None
        self._filter = self._make_filter()

        # Load (or compile) the compiled posture and statics kernels before joining the graph: loading them in
        # the first estimate takes seconds, while a lockstep simulator runs on without this node.
        contact_kernel.compiled()
        statics_kernel.compiled()
        self._pose_pub = create_publisher(self, POSTURE_TOPIC)
        self._joints_pub = create_publisher(self, POSTURE_JOINT_STATES_TOPIC)
        self._diagnostics_pub = create_publisher(self, DIAGNOSTICS_TOPIC)
        for topic, callback in ((TERRAIN_TOPIC, self._on_terrain), (ODOM_TOPIC, self._on_odometry),
                                (JOINT_STATES_TOPIC, self._on_joint_states), (IMU_TOPIC, self._on_imu)):
            create_subscription(self, topic, callback)
        self._make_timers()
        self.get_logger().info(
            f"estimating the posture of geometry {self.get_parameter('geometry').value!r} with the "
            f"{self.get_parameter('contact_model').value!r} contact model; waiting for {TERRAIN_TOPIC} and "
            f"{ODOM_TOPIC}")

    # ------------------------------------------------------------------------------------------ parameters
    def _param(self, name: str):
        return self.get_parameter(name).value

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse values the node cannot use, with the reason; load the geometry before accepting it."""
        reason = PARAMETERS.refusal(parameters)
        for p in parameters:
            if not reason and p.name == "geometry":   # read-only: at start-up only
                try:
                    self._pending_geometry = load_geometry(p.value)
                except RoverModelError as error:
                    reason = str(error)
        return SetParametersResult(successful=not reason, reason=reason)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        names = {p.name for p in parameters}
        if self._diagnostics_timer is None:   # still declaring
            return
        if names & {"rate_hz", "diagnostics_period_s"}:
            self._make_timers()
        if names & set(_FILTER_PARAMETERS):
            self._filter = self._make_filter()
        if names & set(_RESTART_PARAMETERS):
            self._offset = None
            if self._newest is not None and not self._odom_error:
                self._unsolved = True   # estimate it again, in the new map frame or with the new model

    def _make_filter(self) -> GravityFilter:
        return GravityFilter(self._param("imu_time_constant_s"), self._param("gravity_m_s2"),
                             self._param("imu_static_tolerance_m_s2"))

    def _make_timers(self) -> None:
        for timer in (self._estimate_timer, self._diagnostics_timer):
            if timer is not None:
                self.destroy_timer(timer)
        # Both on the steady clock: rate_hz is a budget of wall time (a lockstep simulation running 10x faster than
        # real time must not make the node solve 10x more often), and a paused /clock must not silence the status.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._estimate_timer = self.create_timer(1.0 / self._param("rate_hz"), self._estimate_newest, clock=steady)
        self._diagnostics_timer = self.create_timer(self._param("diagnostics_period_s"), self._publish_diagnostics,
                                                    clock=steady)

    # ------------------------------------------------------------------------------------------ inputs
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # A message the input gate refuses is counted there and changes nothing: the last valid input stays, and ages.
    def _admit(self, topic: str, msg, reader):
        value = self._inputs.admit(topic, msg, reader)
        if value is None:
            self._bad_inputs[topic] = self._inputs.last_refusal
        else:
            self._bad_inputs.pop(topic, None)
        return value

    def _on_terrain(self, msg) -> None:
        terrain = self._admit(TERRAIN_TOPIC, msg, read_terrain)
        if terrain is None:
            return
        self._terrain, self._offset = terrain, None
        n_rows, n_cols = terrain.shape
        self.get_logger().info(
            f"terrain {n_rows} x {n_cols} points, spacing {terrain.spacing_m:.6g} m, x in [{terrain.x_min_m:.4g}, "
            f"{terrain.x_max_m:.4g}] m, y in [{terrain.y_min_m:.4g}, {terrain.y_max_m:.4g}] m")
        if self._newest is not None and not self._odom_error:
            self._unsolved = True   # estimate the newest odometry again, on the new terrain

    def _on_odometry(self, msg) -> None:
        odometry = self._admit(ODOM_TOPIC, msg, read_odometry)
        if odometry is None:    # reported (ERROR) until the next valid one; the last estimate stays
            self._odom_error, self._unsolved = self._bad_inputs.pop(ODOM_TOPIC), False
            return
        position, orientation, _, _ = odometry
        self._odom_error = ""
        self._newest = _Odometry(stamp=msg.header.stamp, position_m=position, orientation_xyzw=orientation)
        self._unsolved = True

    def _odom_rejected(self, error: Exception) -> None:
        """The newest odometry, accepted by the gate, cannot be estimated (its attitude): refused as implausible."""
        self._odom_error = str(error)
        self._unsolved = False
        self._inputs.refuse(ODOM_TOPIC, Refusal("implausible", str(error)))

    def _on_joint_states(self, msg) -> None:
        if not any(name in SUSPENSION_JOINTS for name in msg.name):
            return   # a joint state of other joints (the wheels alone) is not for this node
        angles = self._admit(JOINT_STATES_TOPIC, msg, read_suspension)
        if angles is not None:
            self._measured = angles

    def _on_imu(self, msg) -> None:
        acceleration = self._admit(IMU_TOPIC, msg, read_imu)
        if acceleration is None:
            return
        stamp_s = self._inputs.last(IMU_TOPIC).stamp_s
        try:
            self._filter.update(acceleration, stamp_s if stamp_s > 0.0 else self._now_ns() / _NS_PER_S)
        except RoverModelError as error:    # a stamp the filter cannot take (it went back: a new time line)
            self._filter = self._make_filter()
            self.get_logger().warning(f"{IMU_TOPIC} filter restarted: {error}", throttle_duration_sec=_LOG_THROTTLE_S)

    # ------------------------------------------------------------------------------------------ estimate
    def _estimate_newest(self) -> None:
        """Estimate the newest odometry if it has not been, and publish the posture."""
        odometry = self._newest
        if not self._unsolved or odometry is None or self._terrain is None or self._geometry is None:
            return
        self._unsolved = False
        try:
            x_m, y_m, yaw_rad = map_pose_from_odometry(odometry.position_m, odometry.orientation_xyzw,
                                                       self._param("odom_origin_in_map"))
        except RoverModelError as error:   # an orientation odometry_to_arrays let through but attitude refuses
            self._odom_rejected(error)
            return
        start = time.perf_counter()
        try:
            solution = solve_posture_at_body(self._terrain, self._geometry, x_m, y_m, yaw_rad,
                                             contact=self._param("contact_model"), offset_guess_m=self._offset)
        except OffMapError as error:
            self._fail("off_map", f"the rover is off the map: {error}")
            return
        except RoverModelError as error:   # PostureError, or a terrain the model cannot use
            self._fail("no_posture", f"no posture: {error}")
            return
        elapsed_ms = 1e3 * (time.perf_counter() - start)
        try:
            pose = posture_to_pose_stamped(solution.posture, odometry.stamp)
            joints = posture_to_joint_state(solution.posture, odometry.stamp)
        except MessageError as error:
            self._fail("no_posture", f"the posture cannot be published: {error}")
            return
        self._pose_pub.publish(pose)
        self._joints_pub.publish(joints)
        self._published += 1
        self._offset = solution.offset_m
        self._estimate = _Estimate(solution=solution, solve_time_ms=elapsed_ms)
        self._failure = None

    def _fail(self, code: str, text: str) -> None:
        self._estimate, self._failure, self._offset = None, (code, text), None
        self.get_logger().error(text, throttle_duration_sec=_LOG_THROTTLE_S)

    # ------------------------------------------------------------------------------------------ diagnostics
    def _status(self):
        timeout = self._param("odom_timeout_s")
        odom_age, joints_age, imu_age = (self._inputs.age_s(topic) for topic in (ODOM_TOPIC, JOINT_STATES_TOPIC,
                                                                                 IMU_TOPIC))
        estimate = self._estimate
        values: dict = {key: math.nan for key in POSTURE_DIAGNOSTIC_KEYS}
        errors, warnings = [], []

        if self._terrain is None:
            code, errors = "no_terrain", [f"no terrain received on {TERRAIN_TOPIC}"]
        elif self._odom_error:
            code, errors = "invalid_odometry", [f"invalid odometry: {self._odom_error}"]
        elif self._newest is None:
            code, errors = "no_odometry", [f"no odometry received on {ODOM_TOPIC}"]
        elif self._failure is not None:
            code, errors = self._failure[0], [self._failure[1]]
        elif estimate is None:
            code = "waiting"
        else:
            code = "ok"
        if self._newest is not None and odom_age > timeout:
            errors.append(f"odometry is stale: the newest is {odom_age:.3g} s old (odom_timeout_s {timeout} s)")
            if code == "ok":
                code = "stale_odometry"

        suspension = tilt = math.nan
        worst_joint = ""
        tilt_estimate = self._filter.tilt()
        if estimate is not None:
            p = estimate.solution.posture
            values.update(x_m=float(p.body_position_m[0]), y_m=float(p.body_position_m[1]),
                          z_m=float(p.body_position_m[2]), yaw_rad=p.yaw_rad, roll_rad=p.roll_rad,
                          pitch_rad=p.pitch_rad, solve_time_ms=estimate.solve_time_ms,
                          posture_solves=estimate.solution.solves,
                          body_residual_m=estimate.solution.body_residual_m)
            if self._measured is not None and joints_age <= timeout:
                difference = np.abs(self._measured - p.suspension_angles_rad)
                i = int(np.argmax(difference))
                suspension, worst_joint = float(difference[i]), SUSPENSION_JOINTS[i]
                if suspension > self._param("suspension_warn_rad"):
                    warnings.append(f"measured {worst_joint} differs from the estimate by {suspension:.3g} rad "
                                    f"(> suspension_warn_rad {self._param('suspension_warn_rad')})")
            if tilt_estimate is not None and imu_age <= timeout:
                tilt = max(abs(tilt_estimate.roll_rad - p.roll_rad), abs(tilt_estimate.pitch_rad - p.pitch_rad))
                if tilt_estimate.quasi_static and tilt > self._param("tilt_warn_rad"):
                    warnings.append(f"the accelerometer's tilt differs from the estimate by {tilt:.3g} rad "
                                    f"(> tilt_warn_rad {self._param('tilt_warn_rad')})")
        for topic, reason in self._bad_inputs.items():
            warnings.append(f"the newest {topic} message was rejected: {reason}")

        values.update(
            posture_status=code, suspension_disagreement_rad=suspension, suspension_disagreement_joint=worst_joint,
            tilt_disagreement_rad=tilt,
            imu_roll_rad=math.nan if tilt_estimate is None else tilt_estimate.roll_rad,
            imu_pitch_rad=math.nan if tilt_estimate is None else tilt_estimate.pitch_rad,
            imu_quasi_static=False if tilt_estimate is None else tilt_estimate.quasi_static,
            odom_age_s=odom_age, joint_states_age_s=joints_age, imu_age_s=imu_age, estimates=self._published,
            contact_model=self._param("contact_model"), geometry=self._param("geometry"),
            terrain="" if self._terrain is None else self._terrain.fingerprint)
        if estimate is None:
            values["posture_solves"] = 0
        if errors:
            level, message = DiagnosticStatus.ERROR, "; ".join(errors + warnings)
        elif warnings:
            level, message = DiagnosticStatus.WARN, "; ".join(warnings)
        elif code == "waiting":
            level, message = DiagnosticStatus.OK, "estimating the first posture"
        else:
            notes = ["posture estimated"]
            notes.append(f"no recent {JOINT_STATES_TOPIC} suspension angles to compare" if math.isnan(suspension)
                         else "suspension angles agree")
            if math.isnan(tilt):
                notes.append(f"no recent {IMU_TOPIC} acceleration to compare")
            else:
                notes.append("tilt agrees" if tilt_estimate.quasi_static
                             else "tilt not compared: the body accelerates (imu_quasi_static false)")
            level, message = DiagnosticStatus.OK, "; ".join(notes)
        return diagnostic_status(f"{self.get_name()}: posture", *self._inputs.annotate(level, message, values))

    def _publish_diagnostics(self) -> None:
        self._diagnostics_pub.publish(diagnostic_array([self._status()], self.get_clock().now()))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit status (0, or 1 for an invalid parameter)."""
    return run_node(PostureEstimator, "posture_estimator", args=args)


if __name__ == "__main__":
    sys.exit(main())
