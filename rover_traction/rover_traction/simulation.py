"""Closed-loop quasi-static simulation of a rocker-bogie rover driving straight over a terrain (thesis 4.2, 5.3).

The rover drives along its heading from a start pose; a traction controller (any object with ``reset`` and
``step``, e.g. :mod:`rover_traction`) commands the six wheel torques at the control rate from tachometer readings.
Each control period:

1. **Posture and loads.** The posture along the straight path is solved once per task by the exact inverse
   kinematics (2.4) on a fine grid of the path abscissa ``s`` (the right middle wheel's horizontal distance from the
   start) and interpolated; so are the two sides' planar problems and body loads of 3.2 (weight at the centre of
   mass, transverse forces, body balance) and the stability margin of 3.5.1.
2. **Motors** (5-1). The amplifiers are current sources: the commanded torque sets the current (saturated at the
   rating, and, through the supply voltage, falling to zero at the rated 8 rpm in the direction of rotation); the
   output torque loses the viscous ``b w`` and the Coulomb ``tau_c sgn(w)`` friction of each motor.
   At rest the Coulomb friction holds the rover (stiction) as long as the net force does not exceed it.
3. **Contacts** (4.2). :func:`rover_model.planar.planar_response` gives each side's normal and traction forces and
   which wheels stick, slip (traction exactly ``mu_d N``) or lose contact. A wheel that slips keeps the dynamic
   coefficient until its rim speed matches the ground again (static friction only re-engages on re-sticking:
   this is what makes slipping costly on the 18 degree slope of 5.3.2.1).
4. **Motion.** The body's x'' force (horizontal along the heading) accelerates the rover's mass; sticking wheels
   roll with the ground (their speed follows the path: ``w = g(s) ds/dt / r`` with ``g`` the wheel centre's
   speed along its ground tangent per unit of ``s``, which differs from wheel to wheel on uneven ground); slipping
   and lifted wheels spin up or down by 4-5, ``dw/dt = (tau - r T) / I``, with the wheel's inertia including the
   motor rotor seen through the gear head.
5. **Sensors.** Tachometers (noise, quantisation, sample-and-hold at their rate); potentiometers and the
   accelerometer are recorded in the trace.

Outcomes: ``REACHED`` the goal distance, ``STALLED`` (no progress for ``stall_time_s``), ``SLID_BACK`` (behind
the start by ``slide_back_m``), ``TIPPED`` (force-angle margin <= 0), ``TIMEOUT``, ``NO_POSTURE`` (the path
leaves the terrain or the linkage's range). Many trials run in lockstep as one batch; each trial's friction,
start and motor constants are randomised around nominal (seeded, deterministic).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from rover_model.errors import RoverModelError
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import quaternion_xyzw, solve_posture_batch
from rover_model.planar import PlanarSide, WheelState, planar_response
from rover_model.stability import stability_margin
from rover_model.statics import side_loads
from rover_traction.controller import WheelMeasurements
from rover_traction.tasks import TASK_NAMES, Task, make_task

__all__ = ["Outcome", "Task", "SensorParams", "Randomisation", "TrialResults", "Trace", "SimulationResult",
           "Readings", "RoverSimulator", "TASK_NAMES", "make_task", "simulate", "wheel_inertia_kgm2"]

#: Rotor inertia of the Portescap 23 mm motor assumed here, kg m^2 (not given in the thesis).
ROTOR_INERTIA_KGM2 = 1.5e-7


class Outcome(enum.IntEnum):
    """How a trial ended."""

    REACHED = 0
    STALLED = 1
    SLID_BACK = 2
    TIPPED = 3
    TIMEOUT = 4
    NO_POSTURE = 5


@dataclass(frozen=True)
class SensorParams:
    """Sensors of the lab rover (MOD 1.1, Appendix D): tachometers, potentiometers, an accelerometer.

    Attributes
    ----------
    tach_noise_sd_rad_s : float
        Standard deviation of the tachometer noise, rad/s.
    tach_resolution_rad_s : float
        Quantisation step of the tachometer reading, rad/s (0 for none).
    tach_rate_hz : float
        Tachometer sample rate, Hz (readings are held between samples).
    pot_noise_sd_rad : float
        Potentiometer noise, rad.
    accel_noise_sd_m_s2 : float
        Accelerometer noise, m/s^2.
    """

    tach_noise_sd_rad_s: float = 0.01
    tach_resolution_rad_s: float = 0.005
    tach_rate_hz: float = 100.0
    pot_noise_sd_rad: float = 0.002
    accel_noise_sd_m_s2: float = 0.02


@dataclass(frozen=True)
class Randomisation:
    """Spreads of the per-trial randomisation around nominal (relative standard deviations unless in m).

    ``mu_rel_sd`` scales both friction coefficients of a trial by one factor; ``start_sd_m`` moves the start along
    the heading; ``motor_rel_sd`` scales each motor's torque constant and friction; ``sensor_noise`` switches the
    tachometer noise on.
    """

    mu_rel_sd: float = 0.05
    start_sd_m: float = 0.005
    motor_rel_sd: float = 0.05
    sensor_noise: bool = True


@dataclass(frozen=True)
class TrialResults:
    """Per-trial results, arrays (n_trials,).

    Attributes
    ----------
    outcome : ndarray of int
        :class:`Outcome` values.
    time_s : ndarray
        Time at which the trial ended, s.
    distance_m : ndarray
        Distance advanced along the heading (negative if it slid back), m.
    mean_slip, max_slip : ndarray
        Kinematic wheel slip ``|w r - v_rim| / max(|w r|, |v_rim|)`` (0 rolling, 1 spinning or dragged), averaged
        over time and wheels, and its largest value.
    max_traction_ratio : ndarray
        Largest ``|T| / (mu_s N)`` of a sticking wheel (3-48), how close a wheel came to slipping.
    energy_j : ndarray
        Winding energy of the six motors (3-38 integrated), J.
    mu_static, mu_dynamic : ndarray
        The trial's friction.
    """

    outcome: np.ndarray
    time_s: np.ndarray
    distance_m: np.ndarray
    mean_slip: np.ndarray
    max_slip: np.ndarray
    max_traction_ratio: np.ndarray
    energy_j: np.ndarray
    mu_static: np.ndarray
    mu_dynamic: np.ndarray

    @property
    def success_rate(self) -> float:
        """Fraction of trials that reached the goal."""
        return float(np.mean(self.outcome == Outcome.REACHED))


@dataclass(frozen=True)
class Trace:
    """Time histories of trial 0 (arrays (T,), (T, 6) in wheel order, (T, 4) suspension potentiometers, (T, 3)
    accelerometer specific force in the body frame, m/s^2)."""

    time_s: np.ndarray
    position_m: np.ndarray
    speed_m_s: np.ndarray
    normal_forces_n: np.ndarray
    traction_forces_n: np.ndarray
    torques_nm: np.ndarray
    commanded_torques_nm: np.ndarray
    wheel_speeds_rad_s: np.ndarray
    measured_wheel_speeds_rad_s: np.ndarray
    wheel_states: np.ndarray
    suspension_angles_rad: np.ndarray
    acceleration_m_s2: np.ndarray


@dataclass(frozen=True)
class SimulationResult:
    """Results of :func:`simulate`."""

    task: Task
    controller: str
    trials: TrialResults
    trace: Trace | None
    control_rate_hz: float
    seed: int
    steps: int = field(default=0)


def _holding_torques(task: Task) -> np.ndarray:
    """Wheel torques that hold the rover at rest at the task's start (zeros if none exists), (6,) N m."""
    from rover_model.kinematics import solve_posture
    from rover_model.statics import solve_statics

    pose = solve_posture(task.terrain, task.geometry, task.start_x_m, task.start_y_m, task.heading_rad)
    res = solve_statics(task.terrain, task.geometry, pose, mu=task.mu_static, objective="traction",
                        gravity_m_s2=task.gravity_m_s2, motors=task.motors)
    return np.asarray(res.wheel_torques_nm) if bool(res.feasible) else np.zeros(6)


def wheel_inertia_kgm2(geometry: RoverGeometry, motors) -> np.ndarray:
    """Each wheel's inertia about its axle with the motor rotor seen through the gear head, (6,) kg m^2."""
    wheel = 0.5 * geometry.mass.wheel_mass_kg * geometry.wheel_radius_m ** 2
    return np.array([wheel + ROTOR_INERTIA_KGM2 * m.gear_ratio ** 2 for m in motors])


# ---------------------------------------------------------------------------------------------------- path table
@dataclass(frozen=True)
class _PathTable:
    s: np.ndarray                 # (S,)
    ok: np.ndarray                # (S,) posture solved
    points: np.ndarray            # (S, 2, 3, 2)
    angles: np.ndarray            # (S, 2, 3)
    bogie: np.ndarray             # (S, 2, 2)
    rocker: np.ndarray            # (S, 2, 2)
    fz: np.ndarray                # (S, 2)
    my: np.ndarray                # (S, 2)
    fx_in: np.ndarray             # (S,)
    gain: np.ndarray              # (S, 6) wheel-centre speed along its ground tangent per unit ds
    margin: np.ndarray            # (S,) force-angle margin
    suspension: np.ndarray        # (S, 4)
    pitch: np.ndarray             # (S,)
    body: np.ndarray              # (S, 3) body position in map, m
    body_ds: np.ndarray           # (S, 3) its derivative along s
    body_ds2: np.ndarray          # (S, 3) its second derivative along s, 1/m
    rotation: np.ndarray          # (S, 3, 3) body-to-map rotation


def _path_table(task: Task, s_lo: float, s_hi: float, ds: float) -> _PathTable:
    s = np.arange(s_lo, s_hi + ds, ds)
    c, sn = math.cos(task.heading_rad), math.sin(task.heading_rad)
    batch = solve_posture_batch(task.terrain, task.geometry, task.start_x_m + s * c, task.start_y_m + s * sn,
                                np.full(s.shape, task.heading_rad))
    ok = batch.ok
    if not ok.any():
        raise RoverModelError(f"task {task.name!r}: no posture anywhere along the path")
    fill = np.where(ok, np.arange(s.size), np.nonzero(ok)[0][0])
    # Rows without a posture take the first solved one's values (they are masked by ``ok``), not a second solve.
    sub = batch if ok.all() else replace(batch, **{
        f.name: getattr(batch, f.name)[fill] for f in fields(batch)
        if isinstance(getattr(batch, f.name), np.ndarray) and getattr(batch, f.name).shape[:1] == s.shape})
    loads = side_loads(task.geometry, sub, gravity_m_s2=task.gravity_m_s2)
    stab = stability_margin(sub, task.geometry, gravity_m_s2=task.gravity_m_s2)
    # Rolling gain: wheel centre velocity along its ground tangent per unit of s.
    centers = sub.wheel_centers_m
    dc = np.gradient(centers, ds, axis=0)                        # (S, 6, 3)
    yaw = np.full(s.shape, task.heading_rad)
    xpp = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)
    zpp = np.cross(xpp, sub.rotation[:, :, 1])
    alpha = sub.contact_angles_rad
    tangent = np.cos(alpha)[..., None] * xpp[:, None] + np.sin(alpha)[..., None] * zpp[:, None]
    gain = np.einsum("skj,skj->sk", dc, tangent)
    sides = loads.sides
    return _PathTable(s=s, ok=ok, points=np.array(sides.contact_points_m), angles=np.array(sides.contact_angles_rad),
                      bogie=np.array(sides.bogie_pivot_m), rocker=np.array(sides.rocker_pivot_m),
                      fz=loads.force_z_n, my=loads.moment_y_nm, fx_in=loads.input_force_n[:, 0], gain=gain,
                      margin=np.asarray(stab.force_angle_margin), suspension=sub.suspension_angles_rad,
                      pitch=sub.pitch_rad, body=sub.body_position_m,
                      body_ds=np.gradient(sub.body_position_m, ds, axis=0),
                      body_ds2=np.gradient(np.gradient(sub.body_position_m, ds, axis=0), ds, axis=0),
                      rotation=sub.rotation)


def _interp(table: _PathTable, s: np.ndarray):
    """Linear interpolation of the table at abscissae s (n,); returns the arrays and the posture-ok mask."""
    x = (s - table.s[0]) / (table.s[1] - table.s[0])
    i = np.clip(np.floor(x).astype(np.int64), 0, table.s.size - 2)
    w = np.clip(x - i, 0.0, 1.0)
    inside = (x >= 0) & (x <= table.s.size - 1)
    ok = inside & table.ok[i] & table.ok[i + 1]

    def lerp(arr):
        a, b = arr[i], arr[i + 1]
        ww = w.reshape((-1,) + (1,) * (a.ndim - 1))
        return a + ww * (b - a)

    return ok, lerp


# ---------------------------------------------------------------------------------------------------- simulator
@dataclass(frozen=True)
class Readings:
    """What the rover's sensors and the simulator report after a step, arrays with a leading trial axis (n, ...).

    Attributes
    ----------
    time_s : float
        Simulated time, s.
    wheel_speeds_rad_s : ndarray (n, 6)
        Tachometer readings (noisy, quantised, held between samples), rad/s.
    wheel_positions_rad : ndarray (n, 6)
        Wheel rotation angles since the start (integrated true speeds), rad.
    wheel_efforts_nm : ndarray (n, 6)
        Output torques of the motors at the last step (after saturation and friction), N m.
    suspension_angles_rad : ndarray (n, 4)
        Potentiometer readings of the right rocker, right bogie, left rocker, left bogie (noisy), rad.
    acceleration_m_s2 : ndarray (n, 3)
        Accelerometer: specific force (acceleration minus gravity) in the body frame (noisy), m/s^2.
    odometry_position_m : ndarray (n, 3)
        Wheel odometry of the body position in ``map`` (starts at the true start pose, integrates the tachometers'
        mean rim speed along the heading, so it drifts when wheels slip), m.
    odometry_speed_m_s : ndarray (n,)
        Odometry speed (mean tachometer rim speed), m/s.
    heading_rad : float
        Heading of the straight path (odometry yaw), rad.
    body_position_m : ndarray (n, 3)
        True body position in ``map``, m.
    body_quaternion_xyzw : ndarray (n, 4)
        True body orientation (body to map).
    body_velocity_m_s : ndarray (n, 3)
        True body velocity in ``map``, m/s.
    distance_m : ndarray (n,)
        Distance advanced along the heading since the start, m.
    done : ndarray of bool (n,)
        Trials that have ended (their state no longer changes).
    outcome : ndarray of int (n,)
        :class:`Outcome` of ended trials (``TIMEOUT`` while running).
    """

    time_s: float
    wheel_speeds_rad_s: np.ndarray
    wheel_positions_rad: np.ndarray
    wheel_efforts_nm: np.ndarray
    suspension_angles_rad: np.ndarray
    acceleration_m_s2: np.ndarray
    odometry_position_m: np.ndarray
    odometry_speed_m_s: np.ndarray
    heading_rad: float
    body_position_m: np.ndarray
    body_quaternion_xyzw: np.ndarray
    body_velocity_m_s: np.ndarray
    distance_m: np.ndarray
    done: np.ndarray
    outcome: np.ndarray


class RoverSimulator:
    """The closed-loop simulator's plant: motors, contacts, body and wheel motion, sensors, for n trials at once.

    This is the one stateful object of the module; :func:`simulate` drives it with a controller, the ROS sim node
    with the torque commands it receives.  One :meth:`advance` is one control period.

    Parameters
    ----------
    task : Task
    n_trials : int
        Trials run in lockstep (each with its own randomisation).
    seed : int
        Seed of the randomisation and the sensor noise.
    control_rate_hz : float
        Control (and integration) rate, Hz.
    sensors : SensorParams
    randomisation : Randomisation
    path_step_m : float
        Spacing of the precomputed posture table along the path, m.
    hold_start : bool
        Whether :attr:`initial_torques_nm` are the torques that hold the rover at rest at its nominal start (the
        static distribution of least slip ratio) or zeros.

    Raises
    ------
    RoverModelError
        For invalid arguments, or when no posture exists anywhere along the path.
    """

    def __init__(self, task: Task, *, n_trials: int = 1, seed: int = 0, control_rate_hz: float = 100.0,
                 sensors: SensorParams = SensorParams(), randomisation: Randomisation = Randomisation(),
                 path_step_m: float = 0.002, hold_start: bool = True) -> None:
        if isinstance(n_trials, bool) or int(n_trials) != n_trials or int(n_trials) < 1:
            raise RoverModelError(f"n_trials must be a whole number >= 1; got {n_trials!r}")
        if not (math.isfinite(control_rate_hz) and control_rate_hz > 0):
            raise RoverModelError(f"control_rate_hz must be > 0 Hz; got {control_rate_hz!r}")
        if not (math.isfinite(path_step_m) and 0 < path_step_m <= 0.05):
            raise RoverModelError(f"path_step_m must be in (0, 0.05] m; got {path_step_m!r}")
        if not (math.isfinite(sensors.tach_rate_hz) and sensors.tach_rate_hz > 0):
            raise RoverModelError(f"SensorParams.tach_rate_hz must be > 0 Hz; got {sensors.tach_rate_hz!r}")
        self.task = task
        self.n_trials = int(n_trials)
        self.seed = int(seed)
        self.dt_s = 1.0 / float(control_rate_hz)
        self.sensors = sensors
        self.randomisation = randomisation
        n = self.n_trials
        rng = np.random.default_rng(seed)
        self._rng = rng
        self._aux_rng = np.random.default_rng([int(seed), 1])     # potentiometers and accelerometer
        mu_scale = np.clip(1.0 + randomisation.mu_rel_sd * rng.standard_normal(n), 0.2, None)
        self.mu_static = task.mu_static * mu_scale
        self.mu_dynamic = task.mu_dynamic * mu_scale
        self.start_offset_m = randomisation.start_sd_m * rng.standard_normal(n)
        motor_scale = np.clip(1.0 + randomisation.motor_rel_sd * rng.standard_normal((n, 6)), 0.2, None)
        m = task.motors
        self._k_out = np.array([x.output_torque_constant_nm_per_a for x in m]) * motor_scale
        self._tau_c = np.array([x.coulomb_friction_nm for x in m]) * motor_scale
        self._visc = np.array([x.viscous_friction_nm_s_per_rad for x in m]) * motor_scale
        self._i_max = np.array([x.max_current_a for x in m])
        self._omega_max = np.array([x.max_output_speed_rad_s for x in m])
        self._resistance = np.array([x.resistance_ohm for x in m])
        self._inertia = wheel_inertia_kgm2(task.geometry, m)
        s0 = self.start_offset_m
        s_lo = min(-task.slide_back_m - 0.02, float(s0.min()) - 0.02)
        self._table = _path_table(task, s_lo, task.goal_distance_m + float(s0.max()) + 0.02, path_step_m)
        self._start_body_m = _interp(self._table, s0)[1](self._table.body)
        self.initial_torques_nm = np.broadcast_to(
            _holding_torques(task) if hold_start else np.zeros(6), (n, 6)).copy()
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        n = self.n_trials
        self._rng = np.random.default_rng(self.seed)
        self._rng.standard_normal(n)                          # the randomisation draws, as at construction
        self._rng.standard_normal(n)
        self._rng.standard_normal((n, 6))
        self._aux_rng = np.random.default_rng([self.seed, 1])
        self.step_count = 0
        self.s = self.start_offset_m.copy()
        self.v = np.zeros(n)
        self.acc = np.zeros(n)
        self.omega = np.zeros((n, 6))
        self.wheel_angle = np.zeros((n, 6))
        self.slipping = np.zeros((n, 6), dtype=bool)
        self.done = np.zeros(n, dtype=bool)
        self.outcome = np.full(n, Outcome.TIMEOUT, dtype=np.int64)
        self.t_end = np.full(n, self.task.time_limit_s)
        self.energy_j = np.zeros(n)
        self._slip_sum = np.zeros(n)
        self._slip_max = np.zeros(n)
        self._ratio_max = np.zeros(n)
        self._steps_alive = np.zeros(n)
        self._last_progress_s = self.s.copy()
        self._last_progress_t = np.zeros(n)
        self._held = np.zeros((n, 6))
        self._next_sample = 0.0
        self.odometry_distance_m = np.zeros(n)
        self.tau_out = np.zeros((n, 6))
        self.command = np.zeros((n, 6))
        self.normal = np.zeros((n, 6))
        self.traction = np.zeros((n, 6))
        self.states = np.zeros((n, 6), dtype=np.int64)
        self.ok = np.ones(n, dtype=bool)

    def reset(self) -> None:
        """Put every trial back at its start, at rest, with the same randomisation and noise sequence."""
        self._reset_state()

    @property
    def time_s(self) -> float:
        """Simulated time, s."""
        return self.step_count * self.dt_s

    @property
    def finished(self) -> bool:
        """Whether every trial has ended."""
        return bool(self.done.all())

    # ------------------------------------------------------------------ sensors
    def sample_tachometers(self) -> np.ndarray:
        """The tachometer readings the controller sees now (n, 6), rad/s: sampled at the tachometer rate (noise,
        quantisation), held in between.  Call once per control period, before :meth:`advance`."""
        sensors, time = self.sensors, self.time_s
        if time + 1e-12 >= self._next_sample:
            meas = self.omega.copy()
            if self.randomisation.sensor_noise and sensors.tach_noise_sd_rad_s > 0:
                meas = meas + sensors.tach_noise_sd_rad_s * self._rng.standard_normal(meas.shape)
            if sensors.tach_resolution_rad_s > 0:
                meas = np.round(meas / sensors.tach_resolution_rad_s) * sensors.tach_resolution_rad_s
            self._held = meas
            self._next_sample += 1.0 / sensors.tach_rate_hz
        return self._held

    def readings(self) -> Readings:
        """Every sensor and the ground truth now (the tachometers as last sampled); draws potentiometer and
        accelerometer noise."""
        n, task, table = self.n_trials, self.task, self._table
        ok, lerp = _interp(table, self.s)
        body = lerp(table.body)
        body_ds = lerp(table.body_ds)
        rotation = lerp(table.rotation)
        u, _, vt = np.linalg.svd(rotation)                    # re-orthonormalise the interpolated rotation
        rotation = u @ vt
        velocity = body_ds * self.v[:, None]
        accel = body_ds * self.acc[:, None] + lerp(table.body_ds2) * (self.v ** 2)[:, None]
        specific = accel + np.array([0.0, 0.0, task.gravity_m_s2])
        body_accel = np.einsum("nji,nj->ni", rotation, specific)
        sd = self.sensors
        pots = lerp(table.suspension) + sd.pot_noise_sd_rad * self._aux_rng.standard_normal((n, 4))
        body_accel = body_accel + sd.accel_noise_sd_m_s2 * self._aux_rng.standard_normal((n, 3))
        c, sn = math.cos(task.heading_rad), math.sin(task.heading_rad)
        odo = self._start_body_m + self.odometry_distance_m[:, None] * np.array([c, sn, 0.0])
        r = task.geometry.wheel_radius_m
        return Readings(time_s=self.time_s, wheel_speeds_rad_s=self._held.copy(),
                        wheel_positions_rad=self.wheel_angle.copy(), wheel_efforts_nm=self.tau_out.copy(),
                        suspension_angles_rad=pots, acceleration_m_s2=body_accel, odometry_position_m=odo,
                        odometry_speed_m_s=r * self._held.mean(-1), heading_rad=float(task.heading_rad),
                        body_position_m=body, body_quaternion_xyzw=quaternion_xyzw(rotation),
                        body_velocity_m_s=velocity, distance_m=self.s - self.start_offset_m,
                        done=self.done.copy(), outcome=self.outcome.copy())

    # ------------------------------------------------------------------ dynamics
    def advance(self, command_torques_nm) -> None:
        """Apply the commanded wheel torques for one control period and advance every running trial.

        Parameters
        ----------
        command_torques_nm : array_like (n, 6) or (6,)
            Commanded output torques, N m, wheel order (ended trials ignore theirs).

        Raises
        ------
        RoverModelError
            If the commands are not finite or of the wrong shape.
        """
        n, dt, task = self.n_trials, self.dt_s, self.task
        command = np.asarray(command_torques_nm, dtype=float)
        if command.shape not in ((6,), (n, 6)):
            raise RoverModelError(f"command torques must have shape (6,) or ({n}, 6); got {command.shape}")
        if not np.all(np.isfinite(command)):
            raise RoverModelError("command torques must be finite")
        command = np.broadcast_to(command, (n, 6))
        g = task.geometry
        r = g.wheel_radius_m
        mass = g.total_mass_kg
        table = self._table
        k_out, tau_c, visc = self._k_out, self._tau_c, self._visc
        omega, v, s = self.omega, self.v, self.s
        act = ~self.done
        time = self.time_s
        ok, lerp = _interp(table, s)
        command = np.where(act[:, None], command, 0.0)
        # The supply voltage limits the speed (8 rpm at the output, 5.2.3): the torque the motor can add in the
        # direction it turns falls linearly to zero at the rated speed.
        envelope = np.where(command * omega > 0.0, np.clip(1.0 - np.abs(omega) / self._omega_max, 0.0, 1.0), 1.0)
        current = np.clip(command / k_out, -self._i_max * envelope, self._i_max * envelope)
        tau_motor = k_out * current
        moving = np.abs(omega) > 1e-6
        # Turning wheels lose the viscous and Coulomb friction (5-1); at rest the Coulomb friction is a reserve
        # that holds the drive train against the net force (below).
        tau_out = tau_motor - visc * omega - np.where(moving, tau_c * np.sign(omega), 0.0)
        sides = PlanarSide(contact_points_m=lerp(table.points), contact_angles_rad=lerp(table.angles),
                           bogie_pivot_m=lerp(table.bogie), rocker_pivot_m=lerp(table.rocker), wheel_radius_m=r)
        mu_d = self.mu_dynamic
        mu_s_eff = np.where(self.slipping, mu_d[:, None], self.mu_static[:, None]).reshape(n, 2, 3)
        resp = planar_response(sides, tau_out.reshape(n, 2, 3), lerp(table.fz), lerp(table.my),
                               mu_static=mu_s_eff, mu_dynamic=np.broadcast_to(mu_d[:, None, None], (n, 2, 3)),
                               wheel_inertia_kgm2=self._inertia.reshape(2, 3))
        normal = resp.normal_forces_n.reshape(n, 6)
        traction = resp.traction_forces_n.reshape(n, 6)
        states = resp.wheel_states.reshape(n, 6)
        force = lerp(table.fx_in) - resp.body_force_x_n.sum(-1)
        gain = lerp(table.gain)
        # Stiction of the drive train at rest: the rover stays put while the Coulomb friction can hold it.
        at_rest = np.abs(v) < 1e-6
        hold = np.sum(np.where(states == WheelState.STICK, tau_c * np.abs(gain), 0.0), -1) / r
        stick = states == WheelState.STICK
        # The gear heads' viscous friction makes the rover's speed stiff (time constant m r^2 / (6 b) of a few
        # milliseconds): it is integrated implicitly, its force at the new speed -c (v_new - v) added to the
        # explicit net force.
        damping = np.sum(np.where(stick, visc * gain * gain, 0.0), -1) / (r * r)
        drive = np.where(at_rest, force - np.sign(force) * hold, force)
        acc = np.where(at_rest & (np.abs(force) <= hold), 0.0, drive / (mass + damping * dt))
        acc = np.where(ok & act, acc, 0.0)
        spin = np.nan_to_num(resp.wheel_angular_acceleration_rad_s2.reshape(n, 6))
        v_new = np.where(act, v + acc * dt, v)
        # Wheels: sticking ones roll with the ground; slipping or lifted ones spin by 4-5.
        rim = gain * v_new[:, None] / r
        omega_new = np.where(stick, rim, omega + spin * dt)
        # A slipping wheel re-sticks when its rim speed crosses the ground's.
        crossed = ~stick & (np.sign(omega_new - rim) != np.sign(omega - gain * v[:, None] / r))
        omega_new = np.where(crossed, rim, omega_new)
        self.slipping = (~stick & ~crossed) & (states != WheelState.LIFTED)
        omega = np.where(act[:, None], omega_new, omega)
        self.wheel_angle = np.where(act[:, None], self.wheel_angle + omega * dt, self.wheel_angle)
        self.odometry_distance_m = np.where(act, self.odometry_distance_m + r * self._held.mean(-1) * dt,
                                            self.odometry_distance_m)
        s = np.where(act, s + v_new * dt, s)
        v = v_new
        # Measures.
        with np.errstate(invalid="ignore", divide="ignore"):
            ground = gain * v[:, None]
            denom = np.maximum(np.maximum(np.abs(omega * r), np.abs(ground)), 1e-9)
            kin_slip = np.clip(np.abs(omega * r - ground) / denom, 0.0, 1.0)
            kin_slip = np.where(np.abs(omega * r) + np.abs(ground) < 1e-6, 0.0, kin_slip)
            tr = np.where(stick & (normal > 0), np.abs(traction) / (mu_s_eff.reshape(n, 6) * normal), 0.0)
        self.energy_j += np.where(act, np.sum(self._resistance * current ** 2, -1) * dt, 0.0)
        self._slip_sum += np.where(act, kin_slip.mean(-1), 0.0)
        self._slip_max = np.where(act, np.maximum(self._slip_max, kin_slip.max(-1)), self._slip_max)
        self._ratio_max = np.where(act, np.maximum(self._ratio_max, tr.max(-1)), self._ratio_max)
        self._steps_alive += act
        self.omega, self.v, self.s, self.acc = omega, v, s, acc
        self.tau_out, self.command, self.normal, self.traction, self.states = tau_out, command, normal, traction, states
        self.kinematic_slip = kin_slip
        self.ok = ok
        # Outcomes.
        self.step_count += 1
        now = time + dt
        progressed = s > self._last_progress_s + 1e-3
        self._last_progress_s = np.where(progressed, s, self._last_progress_s)
        self._last_progress_t = np.where(progressed, now, self._last_progress_t)
        margin = lerp(table.margin)
        s0 = self.start_offset_m
        ends = [
            (~ok, Outcome.NO_POSTURE),
            (margin <= 0.0, Outcome.TIPPED),
            (s - s0 >= task.goal_distance_m, Outcome.REACHED),
            (s - s0 <= -task.slide_back_m, Outcome.SLID_BACK),
            (now - self._last_progress_t >= task.stall_time_s, Outcome.STALLED),
            (np.full(n, now >= task.time_limit_s - 1e-9), Outcome.TIMEOUT),
        ]
        for cond, kind in ends:
            new = act & cond & ~self.done
            self.outcome[new] = kind
            self.t_end[new] = now
            self.done |= new
        self.stability_margin = margin

    def results(self) -> TrialResults:
        """Per-trial results so far."""
        return TrialResults(outcome=self.outcome.copy(), time_s=self.t_end.copy(),
                            distance_m=self.s - self.start_offset_m,
                            mean_slip=self._slip_sum / np.maximum(self._steps_alive, 1),
                            max_slip=self._slip_max.copy(), max_traction_ratio=self._ratio_max.copy(),
                            energy_j=self.energy_j.copy(), mu_static=self.mu_static, mu_dynamic=self.mu_dynamic)


# ---------------------------------------------------------------------------------------------------- simulation
def simulate(task: Task, controller, *, n_trials: int = 1, seed: int = 0, control_rate_hz: float = 100.0,
             sensors: SensorParams = SensorParams(), randomisation: Randomisation = Randomisation(),
             trace: bool = False, progress=None, path_step_m: float = 0.002,
             hold_start: bool = True) -> SimulationResult:
    """Run ``n_trials`` randomised trials of a task in lockstep with one (batched) controller.

    Parameters
    ----------
    task : Task
    controller
        A traction controller (``reset(initial_torques (n, 6))``, ``step(measurements, dt_s) -> (n, 6)``), e.g.
        ``rover_traction.make_controller("fuzzy")``; it is reset to the simulator's initial torques.
    n_trials : int
    seed : int
        Seed of the randomisation and the sensor noise (the run is deterministic for a seed).
    control_rate_hz : float
        Control (and integration) rate, Hz.
    sensors : SensorParams
    randomisation : Randomisation
    trace : bool
        Record the time histories of trial 0.
    progress : callable(float), optional
        Called with the fraction of simulated time done, about every 5 %.
    path_step_m : float
        Spacing of the precomputed posture table along the path, m.
    hold_start : bool
        Start the controller from the torques that hold the rover at rest at its nominal start (the static
        distribution of least slip ratio, :func:`rover_model.statics.solve_statics` with ``objective="traction"``),
        as a rover that was parked there; zero torques otherwise (or where no static equilibrium exists).

    Returns
    -------
    SimulationResult
    """
    sim = RoverSimulator(task, n_trials=n_trials, seed=seed, control_rate_hz=control_rate_hz, sensors=sensors,
                         randomisation=randomisation, path_step_m=path_step_m, hold_start=hold_start)
    n, dt = sim.n_trials, sim.dt_s
    omega_d = np.full((n, 6), task.desired_wheel_speed_rad_s)
    controller.reset(sim.initial_torques_nm)
    rec: dict = {k: [] for k in Trace.__dataclass_fields__} if trace else None
    n_steps = int(math.ceil(task.time_limit_s / dt - 1e-9))
    report_every = max(1, n_steps // 20)
    steps = 0
    for step in range(n_steps):
        if sim.finished:
            break
        time = sim.time_s
        held = sim.sample_tachometers()
        alive0 = not sim.done[0]
        command = np.asarray(controller.step(WheelMeasurements(held, omega_d, time_s=time), dt), dtype=float)
        sim.advance(command)
        steps = step + 1
        if rec is not None and alive0:
            rd = sim.readings()
            rec["time_s"].append(sim.time_s)
            rec["position_m"].append(sim.s[0])
            rec["speed_m_s"].append(sim.v[0])
            rec["normal_forces_n"].append(sim.normal[0])
            rec["traction_forces_n"].append(sim.traction[0])
            rec["torques_nm"].append(sim.tau_out[0])
            rec["commanded_torques_nm"].append(sim.command[0])
            rec["wheel_speeds_rad_s"].append(sim.omega[0])
            rec["measured_wheel_speeds_rad_s"].append(held[0])
            rec["wheel_states"].append(sim.states[0])
            rec["suspension_angles_rad"].append(rd.suspension_angles_rad[0])
            rec["acceleration_m_s2"].append(rd.acceleration_m_s2[0])
        if progress is not None and (step % report_every == 0):
            progress(min(1.0, sim.time_s / task.time_limit_s))
    if progress is not None:
        progress(1.0)
    tr_obj = None
    if rec is not None and rec["time_s"]:
        tr_obj = Trace(**{k: np.asarray(v) for k, v in rec.items()})
    return SimulationResult(task=task, controller=getattr(controller, "name", type(controller).__name__),
                            trials=sim.results(), trace=tr_obj, control_rate_hz=float(control_rate_hz),
                            seed=int(seed), steps=steps)
