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
(a rejected terrain leaves the previous one in use); OK otherwise.

Parameters
----------
``geometry`` (string, read-only, default ``"fsrl"``)
    Rover geometry: a preset (``fsrl``, ``lsr1``) or a geometry parameter file (``.yaml``).
``contact_model`` (string, default ``"exact"``)
    ``exact`` or ``plane`` (see :mod:`rover_model.kinematics`).
``rate_hz`` (double, Hz, [0.1, 1000], default 20)
    Most estimates per second.
``suspension_warn_rad``, ``tilt_warn_rad`` (double, rad, [0, pi], default 0.05)
    WARN thresholds of the disagreements.
``odom_timeout_s`` (double, s, [0.01, 3600], default 1)
    Odometry older than this is stale (ERROR); measurements older than this are not compared.
``odom_origin_in_map`` (double[3], [m, m, rad], default [0, 0, 0])
    Pose ``[x, y, yaw]`` of the ``odom`` frame in ``map``.
``diagnostics_period_s`` (double, s, [0.05, 60], default 1)
    Period of the ``/diagnostics`` status.
``imu_time_constant_s`` (double, s, [0, 60], default 0.5)
    Time constant of the accelerometer's low-pass filter (0: none).
``imu_static_tolerance_m_s2`` (double, m/s^2, [0, 100], default 0.5)
    The tilt is compared while the filtered specific force is within this of ``gravity_m_s2``.
``gravity_m_s2`` (double, m/s^2, [0.1, 100], default 9.80665)
    Magnitude of gravity where the rover drives.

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
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState, PointCloud2

from rover_model.attitude import GravityFilter, yaw_roll_pitch_rad
from rover_model.body_pose import CONTACT_MODELS, BodyPosture, heading_rotation, solve_posture_at_body
from rover_model.errors import OffMapError, RoverModelError
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry
from rover_model.terrain import Terrain
from rover_model.units import STANDARD_GRAVITY_M_S2
from rover_msgs_py.conversions import (diagnostic_array, diagnostic_status, imu_to_acceleration,
                                       joint_state_to_suspension, odometry_to_arrays, pointcloud_to_terrain,
                                       posture_to_joint_state, posture_to_pose_stamped, seconds_from_stamp)
from rover_msgs_py.errors import MessageError
from rover_msgs_py.interface import (BASE_FRAME, DIAGNOSTICS_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC, ODOM_FRAME,
                                     ODOM_TOPIC, POSTURE_JOINT_STATES_TOPIC, POSTURE_TOPIC, RELIABLE_QOS,
                                     SENSOR_QOS, SUSPENSION_JOINTS, TERRAIN_QOS, TERRAIN_TOPIC)
from rover_msgs_py.node_runtime import run_node

__all__ = ["map_pose_from_odometry", "PostureEstimator", "POSTURE_DIAGNOSTIC_KEYS", "CONTACT_MODELS", "main"]

#: Keys of the ``"<node>: posture"`` status, in order.
POSTURE_DIAGNOSTIC_KEYS = (
    "posture_status", "x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad",
    "suspension_disagreement_rad", "suspension_disagreement_joint", "tilt_disagreement_rad",
    "imu_roll_rad", "imu_pitch_rad", "imu_quasi_static", "solve_time_ms", "posture_solves", "body_residual_m",
    "odom_age_s", "joint_states_age_s", "imu_age_s", "estimates", "rejected_messages", "last_rejected",
    "contact_model", "geometry", "terrain")

_LOG_THROTTLE_S = 5.0
_NS_PER_S = 1e9


# ------------------------------------------------------------------------------------------------ odometry
def map_pose_from_odometry(position_m, orientation_xyzw, odom_origin_in_map) -> tuple[float, float, float]:
    """The body's map pose ``(x_m, y_m, yaw_rad)`` from an odometry pose and the ``odom`` frame's map pose.

    Parameters
    ----------
    position_m : array_like, shape (3,)
        Body position in ``odom``, m (z is not used).
    orientation_xyzw : array_like, shape (4,)
        Body orientation in ``odom``; only its yaw (yaw-roll-pitch order) is used.
    odom_origin_in_map : array_like, shape (3,)
        ``[x_m, y_m, yaw_rad]`` of the ``odom`` frame in ``map``.

    Returns
    -------
    x_m, y_m, yaw_rad : float
        ``yaw_rad`` in [-pi, pi].
    """
    x0, y0, yaw0 = (float(v) for v in odom_origin_in_map)
    yaw_odom = float(yaw_roll_pitch_rad(orientation_xyzw)[0])
    xy = heading_rotation(yaw0) @ np.asarray(position_m, dtype=float)[:2] + (x0, y0)
    return float(xy[0]), float(xy[1]), math.remainder(yaw_odom + yaw0, 2.0 * math.pi)


# ------------------------------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class _Range:
    low: float
    high: float
    unit: str
    description: str


_FLOAT_PARAMETERS = {
    "rate_hz": (20.0, _Range(0.1, 1000.0, "Hz", "most posture estimates per second")),
    "suspension_warn_rad": (0.05, _Range(0.0, math.pi, "rad", "WARN above this largest difference between "
                                                              "measured and estimated suspension angles")),
    "tilt_warn_rad": (0.05, _Range(0.0, math.pi, "rad", "WARN above this difference between the "
                                                        "accelerometer's and the estimated roll or pitch")),
    "odom_timeout_s": (1.0, _Range(0.01, 3600.0, "s", "odometry older than this is stale (ERROR); older "
                                                      "measurements are not compared")),
    "diagnostics_period_s": (1.0, _Range(0.05, 60.0, "s", "period of the /diagnostics status")),
    "imu_time_constant_s": (0.5, _Range(0.0, 60.0, "s", "time constant of the accelerometer low-pass filter "
                                                        "(0: no filtering)")),
    "imu_static_tolerance_m_s2": (0.5, _Range(0.0, 100.0, "m/s^2", "the tilt is compared while the filtered "
                                                                   "specific force is within this of gravity")),
    "gravity_m_s2": (STANDARD_GRAVITY_M_S2, _Range(0.1, 100.0, "m/s^2", "magnitude of gravity")),
}
_FILTER_PARAMETERS = ("imu_time_constant_s", "imu_static_tolerance_m_s2", "gravity_m_s2")
_RESTART_PARAMETERS = ("contact_model", "odom_origin_in_map")  # a new value re-estimates the newest odometry


def _check_parameter(parameter: Parameter) -> None:
    """Raise ValueError with the reason if ``parameter`` has a value the node cannot use."""
    name, value = parameter.name, parameter.value
    if name in _FLOAT_PARAMETERS:
        rng = _FLOAT_PARAMETERS[name][1]
        if not (isinstance(value, float) and math.isfinite(value) and rng.low <= value <= rng.high):
            raise ValueError(f"{name} must be a number of {rng.unit} in [{rng.low}, {rng.high}]; got {value!r}.")
    elif name == "contact_model":
        if value not in CONTACT_MODELS:
            raise ValueError(f"contact_model must be one of {', '.join(CONTACT_MODELS)}; got {value!r}.")
    elif name == "odom_origin_in_map":
        values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
        if values is None or len(values) != 3 or not all(
                isinstance(v, float) and math.isfinite(v) for v in values):
            raise ValueError(f"odom_origin_in_map must be three finite numbers [x_m, y_m, yaw_rad]; got {value!r}.")


# -------------------------------------------------------------------------------------------------------- node
@dataclass(frozen=True)
class _Odometry:
    """A valid odometry message, converted: its stamp, the body's pose in ``odom``, when it was received (ns).

    Its map pose is computed when it is estimated (with the ``odom_origin_in_map`` of that moment): most messages
    of a fast simulation are superseded before the estimate timer runs.
    """

    stamp: object
    position_m: np.ndarray
    orientation_xyzw: np.ndarray
    received_ns: int


@dataclass(frozen=True)
class _Estimate:
    solution: BodyPosture
    solve_time_ms: float


class PostureEstimator(Node):
    """Estimates the posture from ``/terrain`` and ``/odom``; compares it with ``/joint_states`` and ``/imu``."""

    def __init__(self, node_name: str = "posture_estimator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._terrain: Terrain | None = None
        self._geometry: RoverGeometry | None = None
        self._pending_geometry: RoverGeometry | None = None
        self._newest: _Odometry | None = None      # newest valid odometry
        self._unsolved = False                     # ... not estimated yet
        self._odom_error = ""                      # why the newest odometry was refused
        self._estimate: _Estimate | None = None    # the newest estimate, None after a failure
        self._failure: tuple[str, str] | None = None   # (code, text) of the newest estimate's failure
        self._offset: np.ndarray | None = None     # warm start of solve_posture_at_body
        self._measured: tuple[np.ndarray, int] | None = None   # suspension angles, received (ns)
        self._imu_received_ns: int | None = None
        self._rejected = 0
        self._last_rejected = ""
        self._bad_inputs: dict[str, str] = {}      # topic -> reason, while its newest message is rejected
        self._published = 0
        self._estimate_timer = None
        self._diagnostics_timer = None

        # Registered before declaring, so that launch-time values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.declare_parameter("geometry", "fsrl", ParameterDescriptor(
            description="rover geometry: preset (" + ", ".join(sorted(PRESETS)) + ") or geometry parameter "
                        "file (.yaml)", read_only=True))
        self.declare_parameter("contact_model", "exact", ParameterDescriptor(
            description="wheel-ground contact model of the kinematics: " + " or ".join(CONTACT_MODELS)))
        for name, (default, rng) in _FLOAT_PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=f"{rng.description}, {rng.unit}, in [{rng.low}, {rng.high}]",
                floating_point_range=[FloatingPointRange(from_value=rng.low, to_value=rng.high, step=0.0)]))
        self.declare_parameter("odom_origin_in_map", [0.0, 0.0, 0.0], ParameterDescriptor(
            description="pose [x_m, y_m, yaw_rad] of the odom frame in the map frame (m, m, rad)"))
        self._geometry, self._pending_geometry = self._pending_geometry, None
        self._filter = self._make_filter()

        self._pose_pub = self.create_publisher(PoseStamped, POSTURE_TOPIC, RELIABLE_QOS)
        self._joints_pub = self.create_publisher(JointState, POSTURE_JOINT_STATES_TOPIC, RELIABLE_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, RELIABLE_QOS)
        self.create_subscription(PointCloud2, TERRAIN_TOPIC, self._on_terrain, TERRAIN_QOS)
        self.create_subscription(Odometry, ODOM_TOPIC, self._on_odometry, RELIABLE_QOS)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_states, RELIABLE_QOS)
        self.create_subscription(Imu, IMU_TOPIC, self._on_imu, SENSOR_QOS)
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
        try:
            for p in parameters:
                if p.name == "geometry":
                    self._pending_geometry = load_geometry(p.value)
                else:
                    _check_parameter(p)
        except (ValueError, RoverModelError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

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

    def _reject(self, topic: str, error: Exception, level: str = "warn") -> None:
        self._rejected += 1
        self._last_rejected = f"{topic}: {error}"
        # One call site per severity: rclpy's throttled logging is keyed by call site and severity.
        if level == "error":
            self.get_logger().error(f"dropped a {topic} message: {error}", throttle_duration_sec=_LOG_THROTTLE_S)
        else:
            self.get_logger().warning(f"dropped a {topic} message: {error}", throttle_duration_sec=_LOG_THROTTLE_S)

    def _on_terrain(self, msg: PointCloud2) -> None:
        try:
            terrain = pointcloud_to_terrain(msg, name="terrain")
        except MessageError as error:
            self._bad_inputs[TERRAIN_TOPIC] = str(error)
            self._reject(TERRAIN_TOPIC, error)
            return
        self._bad_inputs.pop(TERRAIN_TOPIC, None)
        self._terrain, self._offset = terrain, None
        n_rows, n_cols = terrain.shape
        self.get_logger().info(
            f"terrain {n_rows} x {n_cols} points, spacing {terrain.spacing_m:.6g} m, x in [{terrain.x_min_m:.4g}, "
            f"{terrain.x_max_m:.4g}] m, y in [{terrain.y_min_m:.4g}, {terrain.y_max_m:.4g}] m")
        if self._newest is not None and not self._odom_error:
            self._unsolved = True   # estimate the newest odometry again, on the new terrain

    def _on_odometry(self, msg: Odometry) -> None:
        try:
            position, orientation, _, _ = odometry_to_arrays(msg, ODOM_FRAME, child_frame_id=BASE_FRAME)
            seconds_from_stamp(msg.header.stamp)
        except MessageError as error:
            self._odom_rejected(error)
            return
        self._odom_error = ""
        self._newest = _Odometry(stamp=msg.header.stamp, position_m=position, orientation_xyzw=orientation,
                                 received_ns=self._now_ns())
        self._unsolved = True

    def _odom_rejected(self, error: Exception) -> None:
        self._odom_error = str(error)
        self._unsolved = False
        self._reject(ODOM_TOPIC, error, "error")

    def _on_joint_states(self, msg: JointState) -> None:
        if not any(name in SUSPENSION_JOINTS for name in msg.name):
            return   # a joint state of other joints (the wheels alone) is not for this node
        try:
            angles = joint_state_to_suspension(msg)
        except MessageError as error:
            self._bad_inputs[JOINT_STATES_TOPIC] = str(error)
            self._reject(JOINT_STATES_TOPIC, error)
            return
        self._bad_inputs.pop(JOINT_STATES_TOPIC, None)
        self._measured = (angles, self._now_ns())

    def _on_imu(self, msg: Imu) -> None:
        now = self._now_ns()
        try:
            acceleration = imu_to_acceleration(msg, BASE_FRAME)
            stamp_s = seconds_from_stamp(msg.header.stamp)
            self._filter.update(acceleration, stamp_s if stamp_s > 0.0 else now / _NS_PER_S)
        except (MessageError, RoverModelError) as error:
            self._bad_inputs[IMU_TOPIC] = str(error)
            self._reject(IMU_TOPIC, error)
            return
        self._bad_inputs.pop(IMU_TOPIC, None)
        self._imu_received_ns = now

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
    def _age_s(self, received_ns: int | None, now_ns: int) -> float:
        return math.nan if received_ns is None else (now_ns - received_ns) / _NS_PER_S

    def _status(self) -> DiagnosticStatus:
        now = self._now_ns()
        timeout = self._param("odom_timeout_s")
        odom_age = self._age_s(None if self._newest is None else self._newest.received_ns, now)
        joints_age = self._age_s(None if self._measured is None else self._measured[1], now)
        imu_age = self._age_s(self._imu_received_ns, now)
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
                difference = np.abs(self._measured[0] - p.suspension_angles_rad)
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
            rejected_messages=self._rejected, last_rejected=self._last_rejected,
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
        return diagnostic_status(f"{self.get_name()}: posture", level, message, values)

    def _publish_diagnostics(self) -> None:
        self._diagnostics_pub.publish(diagnostic_array([self._status()], self.get_clock().now()))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit status (0, or 1 for an invalid parameter)."""
    return run_node(PostureEstimator, "posture_estimator", args=args,
                    startup_errors=(InvalidParameterValueException, InvalidParameterTypeException))


if __name__ == "__main__":
    sys.exit(main())
