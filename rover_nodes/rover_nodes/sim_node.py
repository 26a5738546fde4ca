"""``sim``: the closed-loop rover simulator behind the motors and tachometers, over DDS.

The node runs :class:`rover_traction.simulation.RoverSimulator` (one trial) and closes its loop through the
graph: it takes the six wheel torque commands on ``/wheel_effort_controller/commands`` and publishes, after every
simulated control period, what the rover's sensors read and where it truly is.  A traction controller
(``rover_traction traction_controller``) steps once per ``/joint_states`` message and answers with one command.

Topics (names, types and QoS from :mod:`rover_msgs_py.interface`; every stamp in simulated time)
-------------------------------------------------------------------------------------------------
``/clock`` (``CLOCK_QOS``)
    Simulated time, every step.  The node publishes it and never runs on it: its own pacing uses timers on the
    steady (wall) clock.
``/joint_states``
    Every step: the wheels' position (rad, integrated since the start), velocity (the tachometer reading, rad/s:
    noisy, quantised, held between tachometer samples) and effort (the motor's output torque over the last
    period, N m); the suspension joints' position (the potentiometers, rad).
``/imu`` (``SENSOR_QOS``)
    The body accelerometer's specific force, m/s^2 (orientation and rates marked unknown).
``/odom``
    Wheel odometry of ``base_link`` in ``odom`` (which coincides with ``map`` at the start of a trial): the
    odometry position, a yaw-only orientation (the heading) and ``twist.linear.x`` the mean tachometer rim speed.
``/sim/ground_truth/pose``
    The true body pose in ``map``.

    ``/joint_states`` goes out first each step; ``/imu``, ``/odom`` and the ground truth only while they have a
    subscriber (the noise of every sample is drawn all the same).
``/diagnostics``
    Once a wall second, and at once on events (outcome, pause, reset, watchdog, refused commands), one status
    ``"<node>: simulator"`` with :data:`rover_msgs_py.interface.SIM_DIAGNOSTIC_KEYS`.  WARN while the watchdog
    holds zero torques on a running trial; ERROR when the trial ended ``NO_POSTURE`` or ``TIPPED`` and when a
    command was refused (or a sample could not be published) since the previous status.

Modes
-----
Real time (``lockstep`` false)
    A steady-clock timer steps once per ``1 / (control_rate_hz * real_time_factor)`` s of wall time with the
    newest valid command, or zero torques when it is older than ``command_timeout_s`` of simulated time (the
    watchdog), then publishes.  A step that starts a whole period late skips the missed periods (no catch-up
    burst): simulated time then falls behind, and ``missed_periods``, ``late_steps`` and the achieved
    ``real_time_factor`` say by how much.
Lockstep (``lockstep`` true)
    The node publishes a sample, waits for a valid command that arrives after that publication and steps at
    once with it: the simulation runs as fast as the controller answers.  Without an answer within
    ``lockstep_timeout_s`` of wall time it steps with zero torques (counted in ``lockstep_timeouts``); while no
    one subscribes to ``/joint_states`` it waits.  Commands carry no stamp, so an answer that comes after the
    timeout is taken as the answer to the next sample.

Services
--------
``/sim/reset`` (``std_srvs/Trigger``)
    Restart the trial at its start, at rest, with the same randomisation and noise sequence.  Simulated time does
    not jump back: ``/clock`` (and every stamp) continues one control period after the last sample, while the
    trial's own time (``time_s``) starts again at 0.  The pose, the odometry and the wheel angles go back to the
    start; the watchdog forgets the last command.
``/sim/pause`` (``std_srvs/SetBool``)
    ``data = true`` pauses (no step, no ``/clock``; the diagnostics go on), ``false`` resumes.  In lockstep, a
    resume steps at once if a command answered the last sample during the pause, and (re)publishes that sample
    otherwise.

Parameters
----------
:data:`PARAMETERS` (ranges enforced by rclpy; ``config/sim.yaml`` lists them at their defaults):

{parameters}

The model parameters
(:data:`MODEL_PARAMETERS`) build a new simulator when set: the value is refused with the reason if it cannot,
and otherwise the trial restarts on the new model as ``/sim/reset`` restarts it.  The pacing parameters apply at
once; ``start_paused`` is read-only.  At start-up, a value that cannot give a simulator stops the node with the
reason (exit status 1).

Run with ``ros2 run rover_nodes sim`` (or the colcon-installed executable), e.g.
``sim --ros-args -p scenario:=flat -p lockstep:=true``.  Unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (or the older
``ROS_LOCALHOST_ONLY``) is set, discovery is kept to this machine (``LOCALHOST``).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from rover_model.errors import RoverModelError
from rover_model.geometry import PRESETS, preset
from rover_model.terrain import StepThenSlopeLayout
from rover_msgs_py.conversions import (clock_message, diagnostic_array, diagnostic_status,
                                       imu_message, odometry_message, rover_joint_state, stamp_from_seconds)
from rover_msgs_py.errors import MessageError
from rover_msgs_py.inputs import InputGate, read_torques
from rover_msgs_py.interface import (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, GROUND_TRUTH_POSE_TOPIC, IMU_TOPIC,
                                     JOINT_STATES_TOPIC, MAP_FRAME, N_WHEELS, ODOM_TOPIC, SIM_DIAGNOSTIC_KEYS,
                                     SIM_PAUSE_SERVICE, SIM_RESET_SERVICE, SIM_WATCHDOG_STATES,
                                     WHEEL_EFFORT_COMMAND_TOPIC, create_publisher, create_service,
                                     create_subscription)
from rover_msgs_py.node_runtime import STARTUP_ERRORS, run_node
from rover_msgs_py.parameters import ParameterSpec, ParameterTable
from rover_traction.simulation import (TASK_NAMES, Outcome, Randomisation, RoverSimulator, SensorParams,
                                       make_task)

__all__ = ["PARAMETERS", "PARAMETER_DEFAULTS", "MODEL_PARAMETERS", "ON_FINISH_CHOICES",
           "DIAGNOSTICS_PERIOD_S", "SimConfigurationError", "build_simulator", "yaw_quaternion_xyzw",
           "CommandWatchdog", "PacingMeter", "SimNode", "main"]

#: Period of the periodic ``/diagnostics`` status, wall seconds.
DIAGNOSTICS_PERIOD_S = 1.0
#: What the node does when the trial ends: keep the final state and report it, or restart the trial.
ON_FINISH_CHOICES = ("hold", "reset")
#: An event publishes a status at once unless one went out less than this ago (wall s); the next one reports it.
MIN_STATUS_INTERVAL_S = 0.1
#: Interval of the throttled warnings (refused commands, missed periods, lockstep timeouts), wall seconds.
LOG_THROTTLE_S = 2.0
#: A real-time step is late when it starts more than this fraction of a period after it was due.
LATE_FRACTION = 0.5
#: Outcomes that make the status ERROR (the others end a trial normally).
FAULT_OUTCOMES = (Outcome.NO_POSTURE, Outcome.TIPPED)
# Sim-time tolerance of the watchdog comparison (stamps are sums of control periods), s.
_AGE_TOL_S = 1e-9
_SEED_MAX = 2**31 - 1
_NO_COMMAND, _OK, _STALE = SIM_WATCHDOG_STATES


class SimConfigurationError(RuntimeError):
    """The parameters given at start-up cannot build a simulator (the message says why)."""


# ------------------------------------------------------------------------------------------------------ parameters
_DEFAULT_SENSORS = SensorParams()
# The custom scenario's defaults are the thesis's step-then-slope course (to the micrometre and the degree).
_CUSTOM_DEFAULTS = StepThenSlopeLayout()

#: Every parameter of the node, in declaration order.
PARAMETERS = ParameterTable([
    ParameterSpec("scenario", "step_then_slope", "task of rover_traction.tasks", choices=TASK_NAMES),
    ParameterSpec("custom_slope_deg", round(math.degrees(_CUSTOM_DEFAULTS.slope_angle_rad), 6), "slope of the custom scenario after its step (0: none)", unit="deg",
                  range=(0.0, 45.0)),
    ParameterSpec("custom_step_height_m", round(_CUSTOM_DEFAULTS.step_height_m, 6), "step of the custom scenario (0: none)", unit="m",
                  range=(0.0, 0.3)),
    ParameterSpec("geometry", "fsrl", "rover geometry preset", choices=tuple(sorted(PRESETS))),
    ParameterSpec("mu_static", 0.0, "static wheel-ground friction coefficient (0: the scenario's own)", unit="1",
                  range=(0.0, 5.0)),
    ParameterSpec("mu_dynamic", 0.0, "dynamic wheel-ground friction coefficient, <= mu_static (0: the "
                  "scenario's own)", unit="1", range=(0.0, 5.0)),
    ParameterSpec("seed", 0, "seed of the randomisation and of the sensor noise", range=(0, _SEED_MAX)),
    ParameterSpec("randomise", False, "randomise friction, start and motors around nominal (rover_traction "
                  "Randomisation); false: the nominal rover"),
    ParameterSpec("tach_noise_sd_rad_s", _DEFAULT_SENSORS.tach_noise_sd_rad_s,
                  "standard deviation of the tachometer noise", unit="rad/s", range=(0.0, 10.0)),
    ParameterSpec("tach_resolution_rad_s", _DEFAULT_SENSORS.tach_resolution_rad_s,
                  "quantisation step of the tachometers (0: none)", unit="rad/s", range=(0.0, 1.0)),
    ParameterSpec("tach_rate_hz", _DEFAULT_SENSORS.tach_rate_hz,
                  "tachometer sample rate (readings held in between)", unit="Hz", range=(1.0, 10000.0)),
    ParameterSpec("pot_noise_sd_rad", _DEFAULT_SENSORS.pot_noise_sd_rad,
                  "standard deviation of the suspension potentiometer noise", unit="rad", range=(0.0, 0.5)),
    ParameterSpec("accel_noise_sd_m_s2", _DEFAULT_SENSORS.accel_noise_sd_m_s2,
                  "standard deviation of the accelerometer noise", unit="m/s^2", range=(0.0, 10.0)),
    ParameterSpec("control_rate_hz", 100.0, "control (and integration) rate: one step per period", unit="Hz",
                  range=(1.0, 1000.0)),
    ParameterSpec("real_time_factor", 1.0, "simulated seconds per wall second in real-time mode", unit="1",
                  range=(0.01, 100.0)),
    ParameterSpec("lockstep", False, "step on each command (as fast as the controller answers) instead of on a "
                  "wall-clock timer"),
    ParameterSpec("command_timeout_s", 0.1, "commands older than this (simulated time) give zero torques",
                  unit="s", range=(0.001, 10.0)),
    ParameterSpec("lockstep_timeout_s", 1.0, "in lockstep, wall time to wait for the controller's answer before "
                  "stepping with zero torques", unit="s", range=(0.001, 60.0)),
    ParameterSpec("start_paused", False, "start paused (resume with /sim/pause false)", read_only=True),
    ParameterSpec("on_finish", "hold", "when the trial ends: hold (stop and keep reporting the outcome) or "
                  "reset (restart the trial)", choices=ON_FINISH_CHOICES),
    ParameterSpec("clock_period_s", 0.0, "simulated time between /clock messages (0: every step); every sample's "
                  "stamp is exact whatever this is, only the nodes' clocks advance in these steps", unit="s",
                  range=(0.0, 1.0)),
])
__doc__ = __doc__.replace("{parameters}", PARAMETERS.rst())
#: Default value of every parameter by name.
PARAMETER_DEFAULTS: Mapping[str, Any] = PARAMETERS.defaults
#: Parameters that need a new simulator (setting one restarts the trial).
MODEL_PARAMETERS = ("scenario", "custom_slope_deg", "custom_step_height_m", "geometry", "mu_static", "mu_dynamic",
                    "seed", "randomise", "tach_noise_sd_rad_s", "tach_resolution_rad_s", "tach_rate_hz",
                    "pot_noise_sd_rad", "accel_noise_sd_m_s2", "control_rate_hz")
_PACING_PARAMETERS = ("real_time_factor", "lockstep", "command_timeout_s", "lockstep_timeout_s", "on_finish",
                      "clock_period_s")


def build_simulator(values: Mapping[str, Any]) -> RoverSimulator:
    """The simulator (one trial) that parameter values describe.

    Parameters
    ----------
    values : mapping
        Values of :data:`MODEL_PARAMETERS` (missing ones take :data:`PARAMETER_DEFAULTS`).

    Returns
    -------
    rover_traction.simulation.RoverSimulator
        ``hold_start=True``; ``Randomisation()`` if ``randomise`` is true, else no randomisation (the nominal
        rover) with the tachometer noise of ``tach_noise_sd_rad_s``.

    Raises
    ------
    RoverModelError
        For a value :data:`PARAMETERS` refuses (ranges aside, which rclpy checks) or a combination that gives no
        task or no simulator (e.g. ``mu_dynamic`` above ``mu_static``, a course with no posture along its path).
    """
    v = {**PARAMETER_DEFAULTS, **{k: values[k] for k in MODEL_PARAMETERS if k in values}}
    reason = PARAMETERS.refusal(Parameter(name, value=v[name]) for name in MODEL_PARAMETERS)
    if reason:
        raise RoverModelError(reason)
    friction = {key: float(v[key]) for key in ("mu_static", "mu_dynamic") if v[key] > 0.0}
    task = make_task(v["scenario"], geometry=preset(v["geometry"]), slope_deg=float(v["custom_slope_deg"]),
                     step_height_m=float(v["custom_step_height_m"]), **friction)
    sensors = SensorParams(tach_noise_sd_rad_s=float(v["tach_noise_sd_rad_s"]),
                           tach_resolution_rad_s=float(v["tach_resolution_rad_s"]),
                           tach_rate_hz=float(v["tach_rate_hz"]), pot_noise_sd_rad=float(v["pot_noise_sd_rad"]),
                           accel_noise_sd_m_s2=float(v["accel_noise_sd_m_s2"]))
    randomisation = (Randomisation() if v["randomise"]
                     else Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0, sensor_noise=True))
    return RoverSimulator(task, n_trials=1, seed=int(v["seed"]), control_rate_hz=float(v["control_rate_hz"]),
                          sensors=sensors, randomisation=randomisation, hold_start=True)


def yaw_quaternion_xyzw(yaw_rad: float) -> np.ndarray:
    """The quaternion (x, y, z, w) of a rotation by ``yaw_rad`` about z, shape (4,)."""
    return np.array([0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)])


# --------------------------------------------------------------------------------------------------- state logic
class CommandWatchdog:
    """The newest valid torque command and its age in simulated time.

    States (:data:`rover_msgs_py.interface.SIM_WATCHDOG_STATES`): ``"no_command"`` before the first command (or
    after :meth:`reset`), ``"ok"`` while the newest one is at most ``timeout_s`` old, ``"stale"`` after that or
    after :meth:`expire`.  Only ``"ok"`` drives the motors; the others give zero torques.

    Parameters
    ----------
    timeout_s : float
        Largest command age that still drives, simulated s.
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = float(timeout_s)
        self.reset()

    def reset(self) -> None:
        """Forget the command."""
        self._torques: np.ndarray | None = None
        self._received_s = 0.0
        self._expired = False

    def accept(self, torques_nm: np.ndarray, now_s: float) -> None:
        """Take a valid command (six torques, N m) received at simulated time ``now_s``."""
        self._torques = np.array(torques_nm, dtype=float)
        self._received_s = float(now_s)
        self._expired = False

    def expire(self) -> None:
        """Make the command stale now (its answer did not come in time)."""
        self._expired = self._torques is not None

    @property
    def expired(self) -> bool:
        """Whether :meth:`expire` made the command stale (until the next one)."""
        return self._expired

    def age_s(self, now_s: float) -> float:
        """Age of the newest command at ``now_s``, simulated s (``inf`` without one)."""
        return math.inf if self._torques is None else float(now_s) - self._received_s

    def state(self, now_s: float) -> str:
        """``"no_command"``, ``"ok"`` or ``"stale"`` at ``now_s``."""
        if self._torques is None:
            return _NO_COMMAND
        if self._expired or self.age_s(now_s) > self.timeout_s + _AGE_TOL_S:
            return _STALE
        return _OK

    def torques_nm(self, now_s: float) -> np.ndarray:
        """The torques to apply at ``now_s``: the command while ``"ok"``, zeros otherwise, (6,) N m."""
        if self.state(now_s) == _OK:
            return self._torques.copy()
        return np.zeros(N_WHEELS)


class PacingMeter:
    """Late and missed periods of a periodic wall-clock step.

    Each :meth:`tick` is one step; a step due at ``t`` that starts at ``t + d`` missed ``floor(d / period)``
    periods (the timer does not catch up) and is late when ``d > LATE_FRACTION * period``.
    """

    def __init__(self) -> None:
        self.missed_periods = 0
        self.late_steps = 0
        self.period_s = 1.0
        self._due_s = 0.0

    def start(self, now_s: float, period_s: float) -> None:
        """(Re)start the schedule: the next step is due one period after ``now_s`` (wall s)."""
        self.period_s = float(period_s)
        self._due_s = float(now_s) + self.period_s

    def tick(self, now_s: float) -> int:
        """Account for a step starting at ``now_s`` (wall s); return the periods it missed."""
        lateness = float(now_s) - self._due_s
        missed = max(0, int(math.floor(lateness / self.period_s + 1e-9)))
        if lateness > LATE_FRACTION * self.period_s:
            self.late_steps += 1
        self.missed_periods += missed
        self._due_s += (missed + 1) * self.period_s
        return missed


def _pose_stamped(position_m: np.ndarray, quaternion_xyzw: np.ndarray, stamp: Time, frame_id: str) -> PoseStamped:
    """A ``PoseStamped`` from a position (3,) m and a unit quaternion (4,) (x, y, z, w); MessageError unless
    finite.  (rover_msgs_py.conversions builds poses from a ``Posture`` only.)"""
    position = np.asarray(position_m, dtype=float)
    q = np.asarray(quaternion_xyzw, dtype=float)
    if position.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(position)) and np.all(np.isfinite(q))):
        raise MessageError(f"the ground-truth pose must be 3 + 4 finite values; got {position!r}, {q!r}.")
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(x) for x in position)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in q / np.linalg.norm(q))
    return msg


# ---------------------------------------------------------------------------------------------------------- node
class SimNode(Node):
    """Runs the rover simulator, steps it on a wall-clock timer or on each command, publishes its sensors.

    Raises
    ------
    SimConfigurationError
        If the start-up parameters cannot build a simulator.
    """

    def __init__(self, node_name: str = "sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._declared = False
        self._pending_sim: RoverSimulator | None = None   # built by the validation, adopted once the values are set
        self._pending_pacing = False

        # Registered before declaring, so that launch-time values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        PARAMETERS.declare(self)
        self._declared = True
        try:
            self._sim = build_simulator(self._values())
        except RoverModelError as error:
            raise SimConfigurationError(str(error)) from None

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._inputs = InputGate(self)
        self._watchdog = CommandWatchdog(self._value("command_timeout_s"))
        self._pacing = PacingMeter()
        self._paused = bool(self._value("start_paused"))
        self._clock_offset_s = 0.0           # /clock = offset + trial time: monotonic over resets
        self._readings = None                # the sample of the current step (taken once per step)
        self._sampled_step = -1
        self._published_step = -1            # step of the last sample published in this trial (-1: none)
        self._clock_published_s = -math.inf  # /clock of the last Clock message
        self._answer_pending = False         # lockstep: a command answered the last sample while paused
        self._outcome_reported = False
        self._watchdog_state = _NO_COMMAND   # as last logged
        self._waiting_logged = False
        self._counts = dict(steps=0, lockstep_timeouts=0, invalid_commands=0, resets=0, publish_errors=0)
        self._events = dict(invalid=0, publish_errors=0)   # since the previous status
        self._last_invalid = ""
        self._last_status_wall = -math.inf
        self._rtf = 0.0
        self._rtf_window = (self._wall(), 0.0)

        self._pubs = {topic: create_publisher(self, topic)
                      for topic in (CLOCK_TOPIC, JOINT_STATES_TOPIC, IMU_TOPIC, ODOM_TOPIC, GROUND_TRUTH_POSE_TOPIC,
                                    DIAGNOSTICS_TOPIC)}
        self._command_sub = create_subscription(self, WHEEL_EFFORT_COMMAND_TOPIC, self._on_command)
        self._reset_srv = create_service(self, SIM_RESET_SERVICE, self._on_reset)
        self._pause_srv = create_service(self, SIM_PAUSE_SERVICE, self._on_pause)
        self._step_timer = self.create_timer(self._step_period_s(), self._on_step_timer, clock=self._steady)
        self._lockstep_timer = self.create_timer(self._value("lockstep_timeout_s"), self._on_lockstep_timeout,
                                                 clock=self._steady)
        self._diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD_S, self._on_diagnostics_timer,
                                                    clock=self._steady)
        self.get_logger().info(self._start_text())
        holding = ", ".join(f"{x:.4f}" for x in self._sim.initial_torques_nm[0])
        self.get_logger().info(f"waiting for torque commands on {WHEEL_EFFORT_COMMAND_TOPIC}; zero torques until "
                               f"the first one (the torques that hold the rover at its start: [{holding}] N m)")
        self._arm()
        if not self._paused:
            self._publish_sample()
        self._publish_diagnostics()

    # ------------------------------------------------------------------------------------------ parameters
    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _values(self, parameters: list[Parameter] = ()) -> dict:
        """The parameter values as they would be after setting ``parameters``."""
        return PARAMETERS.values(self, parameters)

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse values that give no simulator; build the new simulator before accepting."""
        self._pending_sim = None
        reason = PARAMETERS.refusal(parameters)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        try:
            if self._declared and any(p.name in MODEL_PARAMETERS for p in parameters):
                self._pending_sim = build_simulator(self._values(parameters))
        except RoverModelError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._pending_pacing = self._declared and any(p.name in _PACING_PARAMETERS for p in parameters)
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """Adopt the simulator built by the validation, or apply new pacing values."""
        if self._pending_sim is not None:
            sim, self._pending_sim = self._pending_sim, None
            changed = ", ".join(f"{p.name}={p.value!r}" for p in parameters)
            self._restart_trial(sim, f"parameters set ({changed})")
            self.get_logger().info(self._start_text())
        if self._pending_pacing:
            self._pending_pacing = False
            self._watchdog.timeout_s = float(self._value("command_timeout_s"))
            self._arm()
            self.get_logger().info(f"pacing: {self._mode_text()}")
            if self._finished() and self._value("on_finish") == "reset":
                self._restart_trial(self._sim, "on_finish=reset")
            self._publish_diagnostics()

    # ------------------------------------------------------------------------------------------ state
    def _wall(self) -> float:
        return time.monotonic()

    @property
    def _clock_s(self) -> float:
        """Simulated time of the current sample on /clock, s."""
        return self._clock_offset_s + self._sim.time_s

    def _lockstep(self) -> bool:
        return bool(self._value("lockstep"))

    def _finished(self) -> bool:
        return bool(self._sim.done[0])

    def _running(self) -> bool:
        return not self._paused and not self._finished()

    def _step_period_s(self) -> float:
        return 1.0 / (float(self._value("control_rate_hz")) * float(self._value("real_time_factor")))

    def _arm(self) -> None:
        """Set the timers for the mode and the rates, restarting their schedule from now."""
        self._step_timer.timer_period_ns = int(round(self._step_period_s() * 1e9))
        self._lockstep_timer.timer_period_ns = int(round(float(self._value("lockstep_timeout_s")) * 1e9))
        if self._lockstep():
            self._step_timer.cancel()
            self._lockstep_timer.reset()
        else:
            self._lockstep_timer.cancel()
            self._step_timer.reset()
            self._pacing.start(self._wall(), self._step_period_s())
        self._rtf_window = (self._wall(), self._clock_s)

    def _restart_trial(self, sim: RoverSimulator, reason: str) -> None:
        """Start the trial again (on ``sim``) at its start; /clock continues one period after the last sample."""
        self._clock_offset_s += self._sim.time_s + self._sim.dt_s
        self._sim = sim
        self._sim.reset()
        self._watchdog.reset()
        self._readings, self._sampled_step, self._published_step = None, -1, -1
        self._answer_pending = False
        self._outcome_reported = False
        self._counts["resets"] += 1
        self._log_watchdog()
        self.get_logger().info(f"trial restarted ({reason}) at clock {self._clock_s:.3f} s"
                               + (", paused" if self._paused else ""))
        self._arm()
        if not self._paused:
            self._publish_sample()
        self._publish_diagnostics()

    # ------------------------------------------------------------------------------------------ stepping
    def _sample(self):
        """The readings of the current step, taken once per step (the tachometers are sampled then)."""
        if self._sampled_step != self._sim.step_count:
            self._sim.sample_tachometers()
            self._readings = self._sim.readings()
            self._sampled_step = self._sim.step_count
        return self._readings

    def _step(self, torques_nm: np.ndarray) -> None:
        """Advance one control period with ``torques_nm`` and publish the new sample."""
        self._sample()   # the tachometers of this period, if not yet taken
        try:
            self._sim.advance(torques_nm)
        except RoverModelError as error:   # not reached with validated commands; zero torques are always valid
            self.get_logger().error(f"command not applied ({error}); stepping with zero torques",
                                    throttle_duration_sec=LOG_THROTTLE_S)
            self._sim.advance(np.zeros(N_WHEELS))
        self._counts["steps"] += 1
        self._answer_pending = False
        self._publish_sample()
        self._log_watchdog()
        if self._finished() and not self._outcome_reported:
            self._report_outcome()

    def _on_step_timer(self) -> None:
        """Real-time mode: one step per timer period with the newest fresh command."""
        if self._lockstep() or not self._running():
            return
        missed = self._pacing.tick(self._wall())
        if missed:
            self.get_logger().warning(
                f"real time not kept: {self._pacing.missed_periods} control periods missed so far (a step takes "
                f"longer than {1e3 * self._pacing.period_s:.1f} ms of wall time); simulated time falls behind",
                throttle_duration_sec=10.0)
        self._step(self._watchdog.torques_nm(self._clock_s))

    def _on_lockstep_timeout(self) -> None:
        """Lockstep: no answer within lockstep_timeout_s of the last sample; step with zero torques."""
        if not self._lockstep() or not self._running():
            return
        if self._pubs[JOINT_STATES_TOPIC].get_subscription_count() == 0:
            if not self._waiting_logged:
                self.get_logger().info(f"lockstep: waiting for a subscriber on {JOINT_STATES_TOPIC}")
                self._waiting_logged = True
            return
        self._waiting_logged = False
        if self._published_step != self._sim.step_count:
            self._publish_sample()
            return
        self._counts["lockstep_timeouts"] += 1
        self._watchdog.expire()
        self.get_logger().warning(
            f"lockstep: no command within {self._value('lockstep_timeout_s')} s of the sample at "
            f"{self._clock_s:.3f} s; stepping with zero torques ({self._counts['lockstep_timeouts']} so far)",
            throttle_duration_sec=LOG_THROTTLE_S)
        self._step(np.zeros(N_WHEELS))

    def _on_command(self, msg) -> None:
        """Validate a torque command; in lockstep, step with it at once."""
        torques = self._inputs.admit(WHEEL_EFFORT_COMMAND_TOPIC, msg, read_torques,
                                     label="refused torque command")
        if torques is None:   # malformed, non-finite or beyond the plausible torque (rover_msgs_py.inputs)
            self._counts["invalid_commands"] += 1
            self._events["invalid"] += 1
            self._last_invalid = self._inputs.last_refusal
            self._publish_diagnostics(event=True)
            return
        self._watchdog.accept(torques, self._clock_s)
        if not self._lockstep():
            return
        if self._running() and self._published_step == self._sim.step_count:
            self._step(torques)
        elif self._published_step == self._sim.step_count:
            self._answer_pending = True

    # ------------------------------------------------------------------------------------------ services
    def _on_reset(self, request, response):
        self._restart_trial(self._sim, f"{SIM_RESET_SERVICE} called")
        response.success = True
        response.message = (f"trial restarted at clock {self._clock_s:.3f} s (trial time 0; /clock keeps "
                            "increasing)")
        return response

    def _on_pause(self, request, response):
        pause = bool(request.data)
        response.success = True
        if pause == self._paused:
            response.message = "already paused" if pause else "already running"
        elif pause:
            self._paused = True
            response.message = f"paused at clock {self._clock_s:.3f} s"
            self.get_logger().info(response.message)
        else:
            self._paused = False
            self._arm()
            response.message = f"resumed at clock {self._clock_s:.3f} s"
            self.get_logger().info(response.message)
            if self._lockstep() and self._answer_pending and self._running():
                self._step(self._watchdog.torques_nm(self._clock_s))
            elif self._published_step != self._sim.step_count or self._lockstep():
                self._publish_sample()
        if self._finished():
            response.message += (f"; the trial ended ({Outcome(int(self._sim.outcome[0])).name}): "
                                 f"{SIM_RESET_SERVICE} restarts it")
        self._publish_diagnostics()
        return response

    # ------------------------------------------------------------------------------------------ publishing
    def _publish_sample(self) -> None:
        """Publish /clock and the sample of the current step.

        ``/joint_states`` goes first: it is what the controller answers, so in lockstep the controller works on it
        while this node builds and publishes the rest of the sample.  ``/imu``, ``/odom`` and the ground truth are
        built only while something subscribes to them (their noise is drawn all the same: a subscriber that comes
        later sees the same values as one that was there from the start).
        """
        rd = self._sample()
        clock_s = self._clock_s
        stamp = stamp_from_seconds(clock_s)
        due = self._clock_published_s + self._value("clock_period_s") - 1e-9
        if clock_s >= due or clock_s < self._clock_published_s:
            self._pubs[CLOCK_TOPIC].publish(clock_message(stamp))
            self._clock_published_s = clock_s
        sd = self._sim.sensors.accel_noise_sd_m_s2
        builders = (
            (JOINT_STATES_TOPIC, lambda: rover_joint_state(rd.wheel_positions_rad[0], rd.wheel_speeds_rad_s[0],
                                                           rd.wheel_efforts_nm[0], rd.suspension_angles_rad[0],
                                                           stamp)),
            (IMU_TOPIC, lambda: imu_message(rd.acceleration_m_s2[0], stamp,
                                            linear_acceleration_covariance=np.diag(np.full(3, sd * sd)))),
            (ODOM_TOPIC, lambda: odometry_message(rd.odometry_position_m[0], yaw_quaternion_xyzw(rd.heading_rad),
                                                  [float(rd.odometry_speed_m_s[0]), 0.0, 0.0], np.zeros(3), stamp)),
            (GROUND_TRUTH_POSE_TOPIC, lambda: _pose_stamped(rd.body_position_m[0], rd.body_quaternion_xyzw[0], stamp,
                                                            MAP_FRAME)),
        )
        self._published_step = self._sim.step_count
        if self._lockstep():
            self._lockstep_timer.reset()
        for topic, build in builders:
            if topic != JOINT_STATES_TOPIC and self._pubs[topic].get_subscription_count() == 0:
                continue
            try:
                msg = build()
            except MessageError as error:
                self._counts["publish_errors"] += 1
                self._events["publish_errors"] += 1
                self.get_logger().error(f"{topic} of the sample at {clock_s:.3f} s not published: {error}",
                                        throttle_duration_sec=LOG_THROTTLE_S)
                continue
            self._pubs[topic].publish(msg)

    def _log_watchdog(self) -> None:
        """Log the watchdog's transitions (and publish a status on each)."""
        state = self._watchdog.state(self._clock_s)
        if state == self._watchdog_state:
            return
        previous, self._watchdog_state = self._watchdog_state, state
        if state == _STALE and self._watchdog.expired:
            self.get_logger().warning(
                f"watchdog: no answer to the sample within lockstep_timeout_s = {self._value('lockstep_timeout_s')} "
                "s of wall time: zero torques")
        elif state == _STALE:
            self.get_logger().warning(
                f"watchdog: no valid command for {self._watchdog.age_s(self._clock_s):.3f} s of simulated time "
                f"(command_timeout_s = {self._watchdog.timeout_s} s): zero torques")
        elif state == _OK:
            self.get_logger().info("watchdog: commands " + ("resumed" if previous == _STALE else "received")
                                   + ", driving")
        else:
            self.get_logger().info("watchdog: waiting for the first command; zero torques")
        self._publish_diagnostics(event=True)

    def _report_outcome(self) -> None:
        self._outcome_reported = True
        res = self._sim.results()
        outcome = Outcome(int(res.outcome[0]))
        text = (f"trial ended: {outcome.name} at {float(res.time_s[0]):.2f} s of trial time after "
                f"{float(res.distance_m[0]):.4f} m (goal {self._sim.task.goal_distance_m:.4f} m; max slip "
                f"{float(res.max_slip[0]):.3f}, energy {float(res.energy_j[0]):.3f} J)")
        if outcome in FAULT_OUTCOMES:
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)
        if self._value("on_finish") == "reset":
            self._publish_diagnostics()
            self._restart_trial(self._sim, "on_finish=reset")
        else:
            self.get_logger().info(f"holding the final state (on_finish=hold); {SIM_RESET_SERVICE} restarts")
            self._publish_diagnostics()

    def _on_diagnostics_timer(self) -> None:
        wall = self._wall()
        start_wall, start_clock = self._rtf_window
        elapsed = wall - start_wall
        if not self._running():
            self._rtf = 0.0
        elif elapsed > 1e-3:
            self._rtf = max(0.0, self._clock_s - start_clock) / elapsed
        self._rtf_window = (wall, self._clock_s)
        self._publish_diagnostics()

    def _status(self) -> DiagnosticStatus:
        sim = self._sim
        res = sim.results()
        now = self._clock_s
        done = self._finished()
        outcome = Outcome(int(sim.outcome[0]))
        watchdog = self._watchdog.state(now)
        values = {
            "scenario": sim.task.name, "mode": "lockstep" if self._lockstep() else "real_time",
            "paused": self._paused, "time_s": sim.time_s, "clock_s": now, "steps": sim.step_count,
            "distance_m": float(res.distance_m[0]), "outcome": outcome.name if done else "running",
            "real_time_factor": self._rtf, "watchdog": watchdog, "command_age_s": self._watchdog.age_s(now),
            "missed_periods": self._pacing.missed_periods, "late_steps": self._pacing.late_steps,
            "lockstep_timeouts": self._counts["lockstep_timeouts"],
            "invalid_commands": self._counts["invalid_commands"], "resets": self._counts["resets"],
            "stability_margin": float(sim.stability_margin[0]) if sim.step_count else math.nan,
            "max_slip": float(res.max_slip[0]), "energy_j": float(res.energy_j[0]),
        }
        values = {key: values[key] for key in SIM_DIAGNOSTIC_KEYS} | {
            "total_steps": self._counts["steps"], "publish_errors": self._counts["publish_errors"],
            "mu_static": float(sim.mu_static[0]), "mu_dynamic": float(sim.mu_dynamic[0]),
            "control_rate_hz": 1.0 / sim.dt_s, "last_invalid_command": self._last_invalid}
        if done and outcome in FAULT_OUTCOMES:
            level, message = DiagnosticStatus.ERROR, f"trial ended {outcome.name} at {float(res.time_s[0]):.2f} s"
        elif self._events["invalid"]:
            level, message = DiagnosticStatus.ERROR, (f"refused {self._events['invalid']} invalid torque "
                                                      f"command(s): {self._last_invalid}")
        elif self._events["publish_errors"]:
            level, message = DiagnosticStatus.ERROR, "a sample could not be published (non-finite readings)"
        elif done:
            level, message = DiagnosticStatus.OK, (f"trial ended {outcome.name} at {float(res.time_s[0]):.2f} s "
                                                   f"after {float(res.distance_m[0]):.4f} m")
        elif self._paused:
            level, message = DiagnosticStatus.OK, f"paused at {sim.time_s:.2f} s"
        elif watchdog != _OK:
            level, message = DiagnosticStatus.WARN, ("no command yet: zero torques" if watchdog == _NO_COMMAND
                                                     else "commands stale: zero torques")
        else:
            level, message = DiagnosticStatus.OK, f"running, {sim.time_s:.2f} s, {float(res.distance_m[0]):.4f} m"
        return diagnostic_status(f"{self.get_name()}: simulator", *self._inputs.annotate(level, message, values))

    def _publish_diagnostics(self, event: bool = False) -> None:
        """Publish the status now; an event is skipped if a status went out very recently (the next reports it)."""
        wall = self._wall()
        if event and wall - self._last_status_wall < MIN_STATUS_INTERVAL_S:
            return
        status = self._status()
        self._pubs[DIAGNOSTICS_TOPIC].publish(diagnostic_array([status], stamp_from_seconds(self._clock_s)))
        self._last_status_wall = wall
        self._events = dict(invalid=0, publish_errors=0)

    # ------------------------------------------------------------------------------------------ text
    def _mode_text(self) -> str:
        if self._lockstep():
            return (f"lockstep (a step on each command, zero torques after {self._value('lockstep_timeout_s')} s "
                    "of wall time without one)")
        return (f"real time x{self._value('real_time_factor')} (a step every {1e3 * self._step_period_s():.2f} ms "
                f"of wall time); command timeout {self._value('command_timeout_s')} s")

    def _start_text(self) -> str:
        sim, task = self._sim, self._sim.task
        g = task.geometry
        random = (f"randomised (seed {sim.seed})" if self._value("randomise")
                  else f"nominal, sensor noise seed {sim.seed}")
        return (f"simulating scenario {self._value('scenario')!r} ({task.name}: goal {task.goal_distance_m:.3f} m "
                f"in {task.time_limit_s:.0f} s) with the {g.name!r} rover ({g.total_mass_kg:.2f} kg), {random}; "
                f"friction mu_s {float(sim.mu_static[0]):.3f}, mu_d {float(sim.mu_dynamic[0]):.3f}; control "
                f"{1.0 / sim.dt_s:g} Hz, tachometers {sim.sensors.tach_rate_hz:g} Hz; {self._mode_text()}"
                + ("; paused (resume with " + SIM_PAUSE_SERVICE + " false)" if self._paused else ""))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit status (0, or 1 for invalid parameters)."""
    return run_node(SimNode, "sim", args=args, startup_errors=(*STARTUP_ERRORS, SimConfigurationError))


if __name__ == "__main__":
    sys.exit(main())
