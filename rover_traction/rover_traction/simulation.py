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

Speed. With numba (a requirement of the project) a control period is compiled code that steps the trials one by
one (the contacts by :func:`rover_model.planar.side_response_kernel`), about 10 us per trial; without it, or with
the environment variable ``ROVER_SIM_COMPILED=0``, numpy steps them as a batch (about 3 ms per period whatever the
batch size). The two do the same operations in the same order and give the same results to the last bit, which
matters: on the step of ``step_then_slope`` a relative change of 1e-16 in the friction moves the trial's end by
seconds. The first simulator of a process compiles the step (about 10 s) or loads it from numba's cache in
``__pycache__`` (about 1 s, numba's import included). Path tables are kept for the last few task objects and
start ranges, so simulators built again for the same task and seed (another controller, a reset run) reuse them.

Outcomes: ``REACHED`` the goal distance, ``STALLED`` (no progress for ``stall_time_s``), ``SLID_BACK`` (behind
the start by ``slide_back_m``), ``TIPPED`` (force-angle margin <= 0), ``TIMEOUT``, ``NO_POSTURE`` (the path
leaves the terrain or the linkage's range). Many trials run in lockstep as one batch; each trial's friction,
start and motor constants are randomised around nominal (seeded, deterministic).
"""

from __future__ import annotations

import enum
import hashlib
import math
import os
import weakref
from dataclasses import dataclass, field
from time import perf_counter

import numpy as np

from rover_model.errors import RoverModelError
from rover_model.geometry import RoverGeometry
from rover_model import planar, validation
from rover_model.kinematics import quaternion_xyzw, solve_posture_batch
from rover_model.planar import CONSISTENCY_RTOL, PlanarSide, WheelState, planar_response
from rover_model.stability import stability_margin
from rover_model.statics import side_loads
from rover_traction.controller import WheelMeasurements
from rover_traction.tasks import TASK_NAMES, Task, make_task

__all__ = ["Outcome", "Task", "SensorParams", "Randomisation", "TrialResults", "Trace", "SimulationResult",
           "Readings", "RoverSimulator", "TASK_NAMES", "make_task", "simulate", "wheel_inertia_kgm2", "TrialDraws",
           "draw_trials", "noise_generators", "tachometer_sample", "check_run"]

#: Rotor inertia of the Portescap 23 mm motor assumed here, kg m^2 (not given in the thesis).
ROTOR_INERTIA_KGM2 = 1.5e-7
#: Whether simulators step with the compiled control period when numba is installed (False: the numpy batch);
#: ``ROVER_SIM_COMPILED=0`` in the environment sets it to False.
_COMPILED_STEP = os.environ.get("ROVER_SIM_COMPILED", "1") != "0"
#: Kinematic slip counts as 0 while both a wheel's rim speed and its ground speed are below this, m/s (4 % of the
#: lab rover's 2.5 cm/s): at start-up and at standstill the ratio of two vanishing speeds says nothing about slip.
SLIP_SPEED_FLOOR_M_S = 1e-3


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
        Kinematic wheel slip ``|w r - v_rim| / max(|w r|, |v_rim|)`` (0 rolling, 1 spinning or dragged; 0 while both
        speeds are below :data:`SLIP_SPEED_FLOOR_M_S`), averaged over time and wheels, and its largest value.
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
    rows: np.ndarray              # (S, _T_WIDTH) what the compiled step reads, one row per s (layout: _T_*)
    sensors: np.ndarray           # (S, 22) what the readings interpolate: body, body_ds, body_ds2, rotation (9),
                                  # suspension (those five fields are views of it); one interpolation, not five


# Columns of _PathTable.rows.
_T_OK, _T_POINTS, _T_ANGLES, _T_BOGIE, _T_ROCKER, _T_FZ, _T_MY, _T_FX, _T_GAIN, _T_MARGIN = 0, 1, 13, 19, 23, 27, 29, \
    31, 32, 38
_T_WIDTH = 39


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
    sub = batch if ok.all() else batch[fill]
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
    parts = dict(s=s, ok=ok, points=np.array(sides.contact_points_m), angles=np.array(sides.contact_angles_rad),
                 bogie=np.array(sides.bogie_pivot_m), rocker=np.array(sides.rocker_pivot_m),
                 fz=np.array(loads.force_z_n), my=np.array(loads.moment_y_nm),
                 fx_in=np.array(loads.input_force_n[:, 0]),
                 gain=gain, margin=np.array(stab.force_angle_margin), suspension=np.array(sub.suspension_angles_rad),
                 pitch=np.array(sub.pitch_rad), body=np.array(sub.body_position_m),
                 body_ds=np.gradient(sub.body_position_m, ds, axis=0),
                 body_ds2=np.gradient(np.gradient(sub.body_position_m, ds, axis=0), ds, axis=0),
                 rotation=np.array(sub.rotation))
    n = s.size
    rows = np.concatenate([ok[:, None].astype(float), parts["points"].reshape(n, 12), parts["angles"].reshape(n, 6),
                           parts["bogie"].reshape(n, 4), parts["rocker"].reshape(n, 4), parts["fz"].reshape(n, 2),
                           parts["my"].reshape(n, 2), parts["fx_in"][:, None], gain, parts["margin"][:, None]], axis=1)
    sensors = np.concatenate([parts["body"], parts["body_ds"], parts["body_ds2"], parts["rotation"].reshape(n, 9),
                              parts["suspension"]], axis=1)
    # The five sensor columns are views of the block: one copy of the values.
    parts.update(body=sensors[:, 0:3], body_ds=sensors[:, 3:6], body_ds2=sensors[:, 6:9],
                 rotation=sensors[:, 9:18].reshape(n, 3, 3), suspension=sensors[:, 18:22])
    for arr in (*parts.values(), rows, sensors):
        arr.setflags(write=False)                 # tables are shared between simulators of the same task
    return _PathTable(rows=rows, sensors=sensors, **parts)


#: Path tables of recent tasks: id(task) -> (weak reference to the task, {(s_lo, s_hi, ds): _PathTable}).
_TABLE_CACHE: dict = {}
_TABLE_CACHE_TASKS = 8
_TABLE_CACHE_RANGES = 4


def _cached_path_table(task: Task, s_lo: float, s_hi: float, ds: float) -> _PathTable:
    """:func:`_path_table`, reused for the same task object and range (simulators built again for another
    controller, or by a node restarting a run).

    Tasks are frozen and their terrains' heights read-only, so a table stays valid for as long as its task lives;
    entries are keyed by the task's identity (checked through a weak reference, dropped with the task).
    """
    key = id(task)
    entry = _TABLE_CACHE.get(key)
    if entry is None or entry[0]() is not task:
        def forget(ref, key=key):
            if _TABLE_CACHE.get(key, (None,))[0] is ref:
                del _TABLE_CACHE[key]
        entry = (weakref.ref(task, forget), {})
        _TABLE_CACHE[key] = entry
        while len(_TABLE_CACHE) > _TABLE_CACHE_TASKS:
            del _TABLE_CACHE[next(iter(_TABLE_CACHE))]
    tables = entry[1]
    span = (float(s_lo), float(s_hi), float(ds))
    if span not in tables:
        if len(tables) >= _TABLE_CACHE_RANGES:
            del tables[next(iter(tables))]
        tables[span] = _path_table(task, *span)
    return tables[span]


def _interp(table: _PathTable, s: np.ndarray):
    """Linear interpolation of the table at abscissae s (n,); returns the arrays and the posture-ok mask."""
    if s.shape == (1,) and math.isfinite(s[0]):
        return _interp_one(table, float(s[0]))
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


def _interp_one(table: _PathTable, s: float):
    """:func:`_interp` of one abscissa with Python floats (the same values, without numpy's per-call cost)."""
    last = table.s.size - 1
    x = (s - float(table.s[0])) / (float(table.s[1]) - float(table.s[0]))
    i = min(max(math.floor(x), 0), last - 1)
    w = min(max(x - i, 0.0), 1.0)
    ok = np.array([0.0 <= x <= last and bool(table.ok[i]) and bool(table.ok[i + 1])])

    def lerp(arr):
        a, b = arr[i], arr[i + 1]
        return (a + w * (b - a))[None]

    return ok, lerp


# ---------------------------------------------------------------------------------------------------- compiled step
# The state of RoverSimulator lives in two arrays with one row per trial, which the compiled step updates in place
# and the numpy step reads and writes column by column; the public attributes are copies of their columns.
# Floats (_F_*): scalars, then blocks of six wheels.
(_F_S, _F_V, _F_ACC, _F_ENERGY, _F_SLIP_SUM, _F_SLIP_MAX, _F_RATIO_MAX, _F_STEPS, _F_PROGRESS_S, _F_PROGRESS_T,
 _F_T_END, _F_ODOMETRY, _F_MARGIN) = range(13)
_F_OMEGA, _F_ANGLE, _F_TAU, _F_COMMAND, _F_NORMAL, _F_TRACTION, _F_KIN_SLIP, _F_HELD = range(13, 61, 6)
_F_WIDTH = 61
# Integers (_I_*).
_I_DONE, _I_OUTCOME, _I_OK, _I_STATES, _I_SLIPPING = 0, 1, 2, 3, 9
_I_WIDTH = 15
# Per-trial constants (_P_*): friction, start offset, motor constants per wheel.
_P_MU_S, _P_MU_D, _P_START, _P_K_OUT, _P_TAU_C, _P_VISC = 0, 1, 2, 3, 9, 15
_P_WIDTH = 21
# Per-wheel constants (rows of the (4, 6) array): current limit, rated speed, winding resistance, inertia.
_W_I_MAX, _W_OMEGA_MAX, _W_RESISTANCE, _W_INERTIA = range(4)
# Constants the compiled step reads as globals.
_REACHED, _STALLED, _SLID_BACK, _TIPPED, _TIMEOUT, _NO_POSTURE = (int(o) for o in Outcome)
_STICK, _LIFTED = int(WheelState.STICK), int(WheelState.LIFTED)
_FLOAT_MAX = float(np.finfo(float).max)
_HELPERS = ("_np_sign", "_np_nan_to_num", "_np_clip")
_NO_NOISE = np.zeros((0, 6))


def _np_sign(x):
    """``np.sign`` of a float."""
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 if x == 0.0 else x


def _np_nan_to_num(x):
    """``np.nan_to_num`` of a float."""
    return 0.0 if x != x else _FLOAT_MAX if x > _FLOAT_MAX else -_FLOAT_MAX if x < -_FLOAT_MAX else x


def _np_clip(x, lo, hi):
    """``np.clip`` of a float (no NaN here)."""
    m = x if x > lo else lo
    return m if m < hi else hi


def _advance_kernel_source(token):
    """The compiled control period of :class:`RoverSimulator` (``token`` identifies the planar kernel it calls, so
    numba's cache of this function is rebuilt when ``rover_model.planar`` changes)."""

    def advance_kernel(f, st, p, w, rows, command, s_first, s_second, dt, r, mass, now, goal_m, slide_back_m,
                       stall_s, timeout, rtol):
        """One control period of every trial, in place: the numpy step of ``RoverSimulator._advance_numpy``
        operation for operation (same association of every sum), per trial."""
        if token == "":
            return
        n = f.shape[0]
        n_rows = rows.shape[0]
        tau = np.empty(6)
        current = np.empty(6)
        env_slope = np.empty(6)
        mu_eff = np.empty(6)
        gain = np.empty(6)
        out_n = np.empty(6)
        out_t = np.empty(6)
        spin = np.empty(6)
        new_states = np.empty(6, dtype=np.int64)
        for k in range(n):
            act = st[k, _I_DONE] == 0
            s = f[k, _F_S]
            v = f[k, _F_V]
            # Path table at s (_interp).
            x = (s - s_first) / (s_second - s_first)
            i = np.int64(math.floor(x))
            i = 0 if i < 0 else n_rows - 2 if i > n_rows - 2 else i
            wt = _np_clip(x - i, 0.0, 1.0)
            ok = (x >= 0) and (x <= n_rows - 1) and rows[i, _T_OK] != 0.0 and rows[i + 1, _T_OK] != 0.0
            a, b = rows[i], rows[i + 1]
            row = k if command.shape[0] > 1 else 0
            # Motors.
            for j in range(6):
                cmd = command[row, j] if act else 0.0
                om = f[k, _F_OMEGA + j]
                envelope = _np_clip(1.0 - abs(om) / w[_W_OMEGA_MAX, j], 0.0, 1.0) if cmd * om > 0.0 else 1.0
                i_max = w[_W_I_MAX, j]
                cur = _np_clip(cmd / p[k, _P_K_OUT + j], -i_max * envelope, i_max * envelope)
                current[j] = cur
                limited = (cmd * om > 0.0 and envelope > 0.0 and envelope < 1.0
                           and abs(cmd / p[k, _P_K_OUT + j]) > i_max * envelope)
                env_slope[j] = p[k, _P_K_OUT + j] * i_max / w[_W_OMEGA_MAX, j] if limited else 0.0
                friction = p[k, _P_TAU_C + j] * _np_sign(om) if abs(om) > 1e-6 else 0.0
                tau[j] = p[k, _P_K_OUT + j] * cur - p[k, _P_VISC + j] * om - friction
                f[k, _F_COMMAND + j] = cmd
                mu_eff[j] = p[k, _P_MU_D] if st[k, _I_SLIPPING + j] != 0 else p[k, _P_MU_S]
                gain[j] = a[_T_GAIN + j] + wt * (b[_T_GAIN + j] - a[_T_GAIN + j])
            # Contacts, side by side.
            body_fx = 0.0
            for side in range(2):
                pt = _T_POINTS + 6 * side
                an = _T_ANGLES + 3 * side
                bo = _T_BOGIE + 2 * side
                ro = _T_ROCKER + 2 * side
                j0 = 3 * side
                hint = 16 * st[k, _I_STATES + j0] + 4 * st[k, _I_STATES + j0 + 1] + st[k, _I_STATES + j0 + 2]
                res = planar.side_response_kernel(
                    a[pt] + wt * (b[pt] - a[pt]), a[pt + 1] + wt * (b[pt + 1] - a[pt + 1]),
                    a[pt + 2] + wt * (b[pt + 2] - a[pt + 2]), a[pt + 3] + wt * (b[pt + 3] - a[pt + 3]),
                    a[pt + 4] + wt * (b[pt + 4] - a[pt + 4]), a[pt + 5] + wt * (b[pt + 5] - a[pt + 5]),
                    a[an] + wt * (b[an] - a[an]), a[an + 1] + wt * (b[an + 1] - a[an + 1]),
                    a[an + 2] + wt * (b[an + 2] - a[an + 2]),
                    a[bo] + wt * (b[bo] - a[bo]), a[bo + 1] + wt * (b[bo + 1] - a[bo + 1]),
                    a[ro] + wt * (b[ro] - a[ro]), a[ro + 1] + wt * (b[ro + 1] - a[ro + 1]), r,
                    tau[j0], tau[j0 + 1], tau[j0 + 2],
                    a[_T_FZ + side] + wt * (b[_T_FZ + side] - a[_T_FZ + side]),
                    a[_T_MY + side] + wt * (b[_T_MY + side] - a[_T_MY + side]),
                    mu_eff[j0], mu_eff[j0 + 1], mu_eff[j0 + 2], p[k, _P_MU_D], p[k, _P_MU_D], p[k, _P_MU_D],
                    w[_W_INERTIA, j0], w[_W_INERTIA, j0 + 1], w[_W_INERTIA, j0 + 2], hint, rtol)
                for q in range(3):
                    out_n[j0 + q] = res[q]
                    out_t[j0 + q] = res[3 + q]
                    new_states[j0 + q] = np.int64(res[7 + q])
                    spin[j0 + q] = _np_nan_to_num(res[10 + q])
                body_fx = res[6] if side == 0 else body_fx + res[6]
            # Body and wheel motion.
            force = (a[_T_FX] + wt * (b[_T_FX] - a[_T_FX])) - body_fx
            at_rest = abs(v) < 1e-6
            hold = 0.0
            damping = 0.0
            for j in range(6):
                stick = new_states[j] == _STICK
                h = p[k, _P_TAU_C + j] * abs(gain[j]) if stick else 0.0
                d = (p[k, _P_VISC + j] + env_slope[j]) * gain[j] * gain[j] if stick else 0.0
                hold = h if j == 0 else hold + h
                damping = d if j == 0 else damping + d
            hold = hold / r
            damping = damping / (r * r)
            drive = force - _np_sign(force) * hold if at_rest else force
            acc = 0.0 if (at_rest and abs(force) <= hold) else drive / (mass + damping * dt)
            if not (ok and act):
                acc = 0.0
            v_new = v + acc * dt if act else v
            if act and v * v_new < 0.0:
                v_new = 0.0          # Coulomb friction stops the motion within the period (see advance)
            held_sum = 0.0
            energy = 0.0
            slip_sum = 0.0
            slip_max = 0.0
            ratio_max = 0.0
            for j in range(6):
                stick = new_states[j] == _STICK
                om = f[k, _F_OMEGA + j]
                rim = gain[j] * v_new / r
                om_new = rim if stick else om + spin[j] * dt
                crossed = (not stick) and (_np_sign(om_new - rim) != _np_sign(om - gain[j] * v / r))
                if crossed:
                    om_new = rim
                st[k, _I_SLIPPING + j] = 1 if ((not stick) and (not crossed) and new_states[j] != _LIFTED) else 0
                if act:
                    om = om_new
                    f[k, _F_ANGLE + j] = f[k, _F_ANGLE + j] + om * dt
                f[k, _F_OMEGA + j] = om
                held = f[k, _F_HELD + j]
                held_sum = held if j == 0 else held_sum + held
                # Measures.
                ground = gain[j] * v_new
                wr = om * r
                denom = max(max(abs(wr), abs(ground)), 1e-9)
                ks = _np_clip(abs(wr - ground) / denom, 0.0, 1.0)
                if max(abs(wr), abs(ground)) < SLIP_SPEED_FLOOR_M_S:
                    ks = 0.0
                tr = abs(out_t[j]) / (mu_eff[j] * out_n[j]) if (stick and out_n[j] > 0) else 0.0
                e = w[_W_RESISTANCE, j] * (current[j] * current[j])
                energy = e if j == 0 else energy + e
                slip_sum = ks if j == 0 else slip_sum + ks
                slip_max = ks if j == 0 else max(slip_max, ks)
                ratio_max = tr if j == 0 else max(ratio_max, tr)
                f[k, _F_KIN_SLIP + j] = ks
                f[k, _F_TAU + j] = tau[j]
                f[k, _F_NORMAL + j] = out_n[j]
                f[k, _F_TRACTION + j] = out_t[j]
                st[k, _I_STATES + j] = new_states[j]
            if act:
                f[k, _F_ODOMETRY] = f[k, _F_ODOMETRY] + r * (held_sum / 6.0) * dt
                s = s + v_new * dt
                f[k, _F_ENERGY] = f[k, _F_ENERGY] + energy * dt
                f[k, _F_SLIP_SUM] = f[k, _F_SLIP_SUM] + slip_sum / 6.0
                f[k, _F_SLIP_MAX] = max(f[k, _F_SLIP_MAX], slip_max)
                f[k, _F_RATIO_MAX] = max(f[k, _F_RATIO_MAX], ratio_max)
                f[k, _F_STEPS] = f[k, _F_STEPS] + 1.0
            f[k, _F_S] = s
            f[k, _F_V] = v_new
            f[k, _F_ACC] = acc
            st[k, _I_OK] = 1 if ok else 0
            # Outcomes.
            if s > f[k, _F_PROGRESS_S] + 1e-3:
                f[k, _F_PROGRESS_S] = s
                f[k, _F_PROGRESS_T] = now
            margin = a[_T_MARGIN] + wt * (b[_T_MARGIN] - a[_T_MARGIN])
            f[k, _F_MARGIN] = margin
            if act:
                s0 = p[k, _P_START]
                kind = -1
                if not ok:
                    kind = _NO_POSTURE
                elif margin <= 0.0:
                    kind = _TIPPED
                elif s - s0 >= goal_m:
                    kind = _REACHED
                elif s - s0 <= -slide_back_m:
                    kind = _SLID_BACK
                elif now - f[k, _F_PROGRESS_T] >= stall_s:
                    kind = _STALLED
                elif timeout:
                    kind = _TIMEOUT
                if kind >= 0:
                    st[k, _I_OUTCOME] = kind
                    st[k, _I_DONE] = 1
                    f[k, _F_T_END] = now

    return advance_kernel


def _sample_kernel(f, noise, sd, step):
    """The tachometer sample of :meth:`RoverSimulator.sample_tachometers` in place (``noise`` (n, 6) or empty for
    none; ``step`` 0 for no quantisation): ``np.round`` is ``np.rint``, half to even."""
    for k in range(f.shape[0]):
        for j in range(6):
            value = f[k, _F_OMEGA + j]
            if noise.shape[0] > 0:
                value = value + sd * noise[k, j]
            if step > 0:
                value = np.rint(value / step) * step
            f[k, _F_HELD + j] = value


_kernel_state: dict = {}


def _compiled_advance():
    """The numba-compiled control period (cached on disk by numba; compiled or loaded once per process), or None
    when numba is not installed. Sets ``_kernel_state["load_s"]`` to the seconds the first call took."""
    if "kernel" not in _kernel_state:
        start = perf_counter()
        kernel = None
        if planar.compiled_side_response() is not None:
            import numba
            with open(planar.__file__, "rb") as source:
                token = hashlib.sha256(source.read()).hexdigest()
            namespace = globals()
            for name in _HELPERS:                          # before the step, which looks them up when compiled
                if not hasattr(namespace[name], "py_func"):
                    namespace[name] = numba.njit(cache=True, nogil=True, inline="always")(namespace[name])
            kernel = numba.njit(cache=True, nogil=True)(_advance_kernel_source(token))
            # Compile (or load) now, for the argument types RoverSimulator passes, with no trial to step.
            rows = np.zeros((2, _T_WIDTH))
            rows.setflags(write=False)
            kernel(np.zeros((0, _F_WIDTH)), np.zeros((0, _I_WIDTH), dtype=np.int64), np.zeros((0, _P_WIDTH)),
                   np.zeros((4, 6)), rows, np.zeros((1, 6)), 0.0, 1.0, 0.01, 0.05, 1.0, 0.01, 1.0, 0.02, 8.0, False,
                   CONSISTENCY_RTOL)
            sample = numba.njit(cache=True, nogil=True)(_sample_kernel)
            sample(np.zeros((0, _F_WIDTH)), np.zeros((0, 6)), 0.01, 0.005)
            _kernel_state["sample"] = sample
        _kernel_state["kernel"] = kernel
        _kernel_state["load_s"] = perf_counter() - start
    return _kernel_state["kernel"]


# ---------------------------------------------------------------------------------------------------- trials
@dataclass(frozen=True)
class TrialDraws:
    """The per-trial randomisation of a run around a task's nominal values (:class:`Randomisation`), with the
    motors' fixed constants; every plant draws it with :func:`draw_trials`, so one seed gives every plant the
    same trials.

    Attributes
    ----------
    mu_static, mu_dynamic, start_offset_m : ndarray (n,)
        Friction (both scaled by one factor) and the start's offset along the heading, m.
    k_out_nm_per_a, coulomb_nm, viscous_nm_s_per_rad : ndarray (n, 6)
        Each motor's output torque constant ``r k``, Coulomb and viscous friction, scaled by one factor per wheel.
    max_current_a, max_speed_rad_s, resistance_ohm : ndarray (6,)
        Current limit, rated output speed and winding resistance (not randomised).
    """

    mu_static: np.ndarray
    mu_dynamic: np.ndarray
    start_offset_m: np.ndarray
    k_out_nm_per_a: np.ndarray
    coulomb_nm: np.ndarray
    viscous_nm_s_per_rad: np.ndarray
    max_current_a: np.ndarray
    max_speed_rad_s: np.ndarray
    resistance_ohm: np.ndarray


def _standard_draws(n_trials: int, seed: int):
    """The generator of a run and its standard normal draws for friction (n,), start (n,) and motors (n, 6)."""
    rng = np.random.default_rng(seed)
    return rng, rng.standard_normal(n_trials), rng.standard_normal(n_trials), rng.standard_normal((n_trials, 6))


def draw_trials(task: Task, randomisation: Randomisation, n_trials: int, seed: int) -> TrialDraws:
    """The trials of a run: friction, start and motor draws from ``default_rng(seed)``, in that order."""
    _, mu_draw, start_draw, motor_draw = _standard_draws(int(n_trials), seed)
    mu_scale = np.clip(1.0 + randomisation.mu_rel_sd * mu_draw, 0.2, None)
    start = randomisation.start_sd_m * start_draw
    motor_scale = np.clip(1.0 + randomisation.motor_rel_sd * motor_draw, 0.2, None)
    m = task.motors
    return TrialDraws(
        mu_static=task.mu_static * mu_scale, mu_dynamic=task.mu_dynamic * mu_scale, start_offset_m=start,
        k_out_nm_per_a=np.array([x.output_torque_constant_nm_per_a for x in m]) * motor_scale,
        coulomb_nm=np.array([x.coulomb_friction_nm for x in m]) * motor_scale,
        viscous_nm_s_per_rad=np.array([x.viscous_friction_nm_s_per_rad for x in m]) * motor_scale,
        max_current_a=np.array([x.max_current_a for x in m]),
        max_speed_rad_s=np.array([x.max_output_speed_rad_s for x in m]),
        resistance_ohm=np.array([x.resistance_ohm for x in m]))


def noise_generators(n_trials: int, seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The sensor noise of a run: the tachometers' generator (``default_rng(seed)`` past the draws of
    :func:`draw_trials`) and the potentiometers' and accelerometer's (``default_rng([seed, 1])``)."""
    return _standard_draws(int(n_trials), seed)[0], np.random.default_rng([int(seed), 1])


def tachometer_sample(omega_rad_s: np.ndarray, rng: np.random.Generator, sensors: SensorParams,
                      randomisation: Randomisation) -> np.ndarray:
    """Tachometer readings (n, 6) of true wheel speeds, rad/s: noise (when ``randomisation.sensor_noise``) and
    quantisation (``np.round``, half to even)."""
    meas = np.array(omega_rad_s, dtype=float)
    sd, step = float(sensors.tach_noise_sd_rad_s), float(sensors.tach_resolution_rad_s)
    if randomisation.sensor_noise and sd > 0:
        meas = meas + sd * rng.standard_normal(meas.shape)
    if step > 0:
        meas = np.round(meas / step) * step
    return meas


def check_run(n_trials, control_rate_hz, sensors: SensorParams) -> None:
    """Raise RoverModelError unless a plant's trial count, control rate and tachometer rate are valid."""
    if isinstance(n_trials, bool) or int(n_trials) != n_trials or int(n_trials) < 1:
        raise RoverModelError(f"n_trials must be a whole number >= 1; got {n_trials!r}")
    validation.positive(control_rate_hz, "control_rate_hz", unit="Hz")
    validation.positive(sensors.tach_rate_hz, "SensorParams.tach_rate_hz", unit="Hz")


def check_command(command_torques_nm, n_trials: int) -> np.ndarray:
    """A plant's commanded torques as a float array of shape (6,) or (n_trials, 6), N m; RoverModelError unless
    finite and of one of those shapes."""
    command = np.array(command_torques_nm, dtype=float)
    if command.shape not in ((6,), (n_trials, 6)):
        raise RoverModelError(f"command torques must have shape (6,) or ({n_trials}, 6); got {command.shape}")
    # A sum of a few Python floats is finite exactly when every term is: cheaper than numpy for one trial.
    finite = math.isfinite(sum(command.ravel().tolist())) if command.size <= 60 else False
    if not finite and not np.all(np.isfinite(command)):
        raise RoverModelError("command torques must be finite")
    return command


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


class _Column:
    """A public state array of :class:`RoverSimulator`: one column (or block of six) of its state store, read as
    a copy (so a value kept from one period does not change with the next), assigned in place."""

    def __init__(self, store: str, start: int, width: int | None, dtype, doc: str) -> None:
        self.store, self.dtype, self.__doc__ = store, dtype, doc
        self.index = start if width is None else slice(start, start + width)

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return getattr(obj, self.store)[:, self.index].astype(self.dtype)

    def __set__(self, obj, value) -> None:
        getattr(obj, self.store)[:, self.index] = value


class RoverSimulator:
    """The closed-loop simulator's plant: motors, contacts, body and wheel motion, sensors, for n trials at once.

    This is the one stateful object of the module; :func:`simulate` drives it with a controller, the ROS sim node
    with the torque commands it receives.  One :meth:`advance` is one control period.

    With numba installed a control period is compiled code (:func:`rover_model.planar.side_response_kernel` for
    the contacts) that steps the trials one by one; without it, numpy steps them as a batch
    (:func:`rover_model.planar.planar_response`). Both do the same arithmetic in the same order and give the same
    results to the last bit. The state arrays (``s``, ``omega``, ``states``, ...) read as copies.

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

    s = _Column("_f", _F_S, None, float, "Path abscissa of each trial (n,), m.")
    v = _Column("_f", _F_V, None, float, "Speed along the path (n,), m/s.")
    acc = _Column("_f", _F_ACC, None, float, "Acceleration along the path at the last step (n,), m/s^2.")
    energy_j = _Column("_f", _F_ENERGY, None, float, "Winding energy so far (n,), J.")
    t_end = _Column("_f", _F_T_END, None, float, "Time each trial ended (the time limit while running) (n,), s.")
    odometry_distance_m = _Column("_f", _F_ODOMETRY, None, float, "Odometry distance along the heading (n,), m.")
    stability_margin = _Column("_f", _F_MARGIN, None, float, "Force-angle stability margin at the last step (n,).")
    omega = _Column("_f", _F_OMEGA, 6, float, "True wheel speeds (n, 6), rad/s.")
    wheel_angle = _Column("_f", _F_ANGLE, 6, float, "Wheel rotation angles since the start (n, 6), rad.")
    tau_out = _Column("_f", _F_TAU, 6, float, "Motor output torques at the last step (n, 6), N m.")
    command = _Column("_f", _F_COMMAND, 6, float, "Commanded torques at the last step (zero once ended) (n, 6), N m.")
    normal = _Column("_f", _F_NORMAL, 6, float, "Normal forces at the last step (n, 6), N.")
    traction = _Column("_f", _F_TRACTION, 6, float, "Traction forces at the last step (n, 6), N.")
    kinematic_slip = _Column("_f", _F_KIN_SLIP, 6, float, "Kinematic wheel slip at the last step (n, 6).")
    done = _Column("_i", _I_DONE, None, bool, "Trials that have ended (n,).")
    outcome = _Column("_i", _I_OUTCOME, None, np.int64, ":class:`Outcome` of each trial (TIMEOUT while running) (n,).")
    ok = _Column("_i", _I_OK, None, bool, "Whether the path table had a posture at the last step (n,).")
    states = _Column("_i", _I_STATES, 6, np.int8, ":class:`~rover_model.planar.WheelState` at the last step (n, 6).")
    slipping = _Column("_i", _I_SLIPPING, 6, bool, "Wheels slipping at the dynamic friction (n, 6).")

    def __init__(self, task: Task, *, n_trials: int = 1, seed: int = 0, control_rate_hz: float = 100.0,
                 sensors: SensorParams = SensorParams(), randomisation: Randomisation = Randomisation(),
                 path_step_m: float = 0.002, hold_start: bool = True) -> None:
        check_run(n_trials, control_rate_hz, sensors)
        validation.bounded(path_step_m, "path_step_m", low=0, high=0.05, low_open=True, unit="m")
        self.task = task
        self.n_trials = int(n_trials)
        self.seed = int(seed)
        self.dt_s = 1.0 / float(control_rate_hz)
        self.sensors = sensors
        self.randomisation = randomisation
        n = self.n_trials
        draws = draw_trials(task, randomisation, n, seed)
        self.mu_static, self.mu_dynamic, self.start_offset_m = draws.mu_static, draws.mu_dynamic, draws.start_offset_m
        self._k_out, self._tau_c, self._visc = draws.k_out_nm_per_a, draws.coulomb_nm, draws.viscous_nm_s_per_rad
        self._i_max, self._omega_max = draws.max_current_a, draws.max_speed_rad_s
        self._resistance = draws.resistance_ohm
        m = task.motors
        self._inertia = wheel_inertia_kgm2(task.geometry, m)
        s0 = self.start_offset_m
        s_lo = min(-task.slide_back_m - 0.02, float(s0.min()) - 0.02)
        self._table = _cached_path_table(task, s_lo, task.goal_distance_m + float(s0.max()) + 0.02, path_step_m)
        self._start_body_m = _interp(self._table, s0)[1](self._table.body)
        self.initial_torques_nm = np.broadcast_to(
            _holding_torques(task) if hold_start else np.zeros(6), (n, 6)).copy()
        # What the compiled step reads: per-trial and per-wheel constants.
        self._p = np.concatenate([self.mu_static[:, None], self.mu_dynamic[:, None], s0[:, None], self._k_out,
                                  self._tau_c, self._visc], axis=1)
        self._w = np.stack([self._i_max, self._omega_max, self._resistance, self._inertia])
        self._kernel = _compiled_advance() if _COMPILED_STEP else None
        self._kernel_constants = tuple(float(x) for x in (
            self._table.s[0], self._table.s[1], self.dt_s, task.geometry.wheel_radius_m, task.geometry.total_mass_kg,
            task.goal_distance_m, task.slide_back_m, task.stall_time_s, task.time_limit_s))
        self._f = np.zeros((n, _F_WIDTH))
        self._i = np.zeros((n, _I_WIDTH), dtype=np.int64)
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        n = self.n_trials
        self._rng, self._aux_rng = noise_generators(n, self.seed)
        self.step_count = 0
        f, st = self._f, self._i
        f[:] = 0.0
        st[:] = 0
        f[:, _F_S] = self.start_offset_m
        f[:, _F_PROGRESS_S] = self.start_offset_m
        f[:, _F_T_END] = self.task.time_limit_s
        st[:, _I_OUTCOME] = Outcome.TIMEOUT
        st[:, _I_OK] = 1
        self._next_sample = 0.0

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
        return bool(self._i[0, _I_DONE] if self.n_trials == 1 else self._i[:, _I_DONE].all())

    # ------------------------------------------------------------------ sensors
    def sample_tachometers(self) -> np.ndarray:
        """The tachometer readings the controller sees now (n, 6), rad/s: sampled at the tachometer rate (noise,
        quantisation), held in between.  Call once per control period, before :meth:`advance`."""
        sensors, time = self.sensors, self.time_s
        if time + 1e-12 >= self._next_sample:
            noisy = self.randomisation.sensor_noise and sensors.tach_noise_sd_rad_s > 0
            sd, step = float(sensors.tach_noise_sd_rad_s), float(sensors.tach_resolution_rad_s)
            if self._kernel is not None:
                noise = self._rng.standard_normal((self.n_trials, 6)) if noisy else _NO_NOISE
                _kernel_state["sample"](self._f, noise, sd, step if step > 0 else 0.0)
            else:
                self._f[:, _F_HELD:_F_HELD + 6] = tachometer_sample(self._f[:, _F_OMEGA:_F_OMEGA + 6], self._rng,
                                                                    sensors, self.randomisation)
            self._next_sample += 1.0 / sensors.tach_rate_hz
        return self._f[:, _F_HELD:_F_HELD + 6].copy()

    def readings(self) -> Readings:
        """Every sensor and the ground truth now (the tachometers as last sampled); draws potentiometer and
        accelerometer noise."""
        n, task, table = self.n_trials, self.task, self._table
        s, v, held = self.s, self.v, self._f[:, _F_HELD:_F_HELD + 6].copy()
        ok, lerp = _interp(table, s)
        block = lerp(table.sensors)
        body, body_ds, body_ds2 = block[:, 0:3], block[:, 3:6], block[:, 6:9]
        u, _, vt = np.linalg.svd(block[:, 9:18].reshape(n, 3, 3))   # re-orthonormalise the interpolated rotation
        rotation = u @ vt
        velocity = body_ds * v[:, None]
        accel = body_ds * self.acc[:, None] + body_ds2 * (v ** 2)[:, None]
        specific = accel + np.array([0.0, 0.0, task.gravity_m_s2])
        body_accel = np.einsum("nji,nj->ni", rotation, specific)
        sd = self.sensors
        pots = block[:, 18:22] + sd.pot_noise_sd_rad * self._aux_rng.standard_normal((n, 4))
        body_accel = body_accel + sd.accel_noise_sd_m_s2 * self._aux_rng.standard_normal((n, 3))
        c, sn = math.cos(task.heading_rad), math.sin(task.heading_rad)
        odo = self._start_body_m + self.odometry_distance_m[:, None] * np.array([c, sn, 0.0])
        r = task.geometry.wheel_radius_m
        return Readings(time_s=self.time_s, wheel_speeds_rad_s=held,
                        wheel_positions_rad=self.wheel_angle, wheel_efforts_nm=self.tau_out,
                        suspension_angles_rad=pots, acceleration_m_s2=body_accel, odometry_position_m=odo,
                        odometry_speed_m_s=r * held.mean(-1), heading_rad=float(task.heading_rad),
                        body_position_m=body, body_quaternion_xyzw=quaternion_xyzw(rotation),
                        body_velocity_m_s=velocity, distance_m=s - self.start_offset_m,
                        done=self.done, outcome=self.outcome)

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
        n = self.n_trials
        command = check_command(command_torques_nm, n)
        if self._kernel is None:
            self._advance_numpy(np.broadcast_to(command, (n, 6)))
        else:
            now = self.step_count * self.dt_s + self.dt_s
            s_first, s_second, dt, r, mass, goal, slide_back, stall, time_limit = self._kernel_constants
            self._kernel(self._f, self._i, self._p, self._w, self._table.rows, command.reshape(-1, 6), s_first,
                         s_second, dt, r, mass, now, goal, slide_back, stall, now >= time_limit - 1e-9,
                         CONSISTENCY_RTOL)
        self.step_count += 1

    def _advance_numpy(self, command: np.ndarray) -> None:
        """One control period of every trial as a numpy batch (the reference of the compiled step)."""
        n, dt, task = self.n_trials, self.dt_s, self.task
        f, st = self._f, self._i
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
        # Where the envelope limits the current, the motor's torque falls with the speed at k i_max / w_max
        # (N m s/rad): as stiff as the viscous friction, so it joins the implicit damping below (explicitly, the
        # rover at the speed limit would jump between two speeds every period).
        limited = ((command * omega > 0.0) & (envelope > 0.0) & (envelope < 1.0)
                   & (np.abs(command / k_out) > self._i_max * envelope))
        env_slope = np.where(limited, k_out * self._i_max / self._omega_max, 0.0)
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
        damping = np.sum(np.where(stick, (visc + env_slope) * gain * gain, 0.0), -1) / (r * r)
        drive = np.where(at_rest, force - np.sign(force) * hold, force)
        acc = np.where(at_rest & (np.abs(force) <= hold), 0.0, drive / (mass + damping * dt))
        acc = np.where(ok & act, acc, 0.0)
        spin = np.nan_to_num(resp.wheel_angular_acceleration_rad_s2.reshape(n, 6))
        v_new = np.where(act, v + acc * dt, v)
        # A speed that would change sign within one period stops at zero instead: the drive train's Coulomb friction
        # (in the net force while moving) brings the rover to rest, and from rest the stiction test above decides
        # whether it starts the other way. Without this the explicit step overshoots zero and the rover creeps.
        v_new = np.where(act & (v * v_new < 0.0), 0.0, v_new)
        # Wheels: sticking ones roll with the ground; slipping or lifted ones spin by 4-5.
        rim = gain * v_new[:, None] / r
        omega_new = np.where(stick, rim, omega + spin * dt)
        # A slipping wheel re-sticks when its rim speed crosses the ground's.
        crossed = ~stick & (np.sign(omega_new - rim) != np.sign(omega - gain * v[:, None] / r))
        omega_new = np.where(crossed, rim, omega_new)
        self.slipping = (~stick & ~crossed) & (states != WheelState.LIFTED)
        omega = np.where(act[:, None], omega_new, omega)
        held = f[:, _F_HELD:_F_HELD + 6]
        self.wheel_angle = np.where(act[:, None], self.wheel_angle + omega * dt, self.wheel_angle)
        self.odometry_distance_m = np.where(act, self.odometry_distance_m + r * held.mean(-1) * dt,
                                            self.odometry_distance_m)
        s = np.where(act, s + v_new * dt, s)
        v = v_new
        # Measures.
        with np.errstate(invalid="ignore", divide="ignore"):
            ground = gain * v[:, None]
            denom = np.maximum(np.maximum(np.abs(omega * r), np.abs(ground)), 1e-9)
            kin_slip = np.clip(np.abs(omega * r - ground) / denom, 0.0, 1.0)
            kin_slip = np.where(np.maximum(np.abs(omega * r), np.abs(ground)) < SLIP_SPEED_FLOOR_M_S, 0.0, kin_slip)
            tr = np.where(stick & (normal > 0), np.abs(traction) / (mu_s_eff.reshape(n, 6) * normal), 0.0)
        f[:, _F_ENERGY] += np.where(act, np.sum(self._resistance * current ** 2, -1) * dt, 0.0)
        f[:, _F_SLIP_SUM] += np.where(act, kin_slip.mean(-1), 0.0)
        f[:, _F_SLIP_MAX] = np.where(act, np.maximum(f[:, _F_SLIP_MAX], kin_slip.max(-1)), f[:, _F_SLIP_MAX])
        f[:, _F_RATIO_MAX] = np.where(act, np.maximum(f[:, _F_RATIO_MAX], tr.max(-1)), f[:, _F_RATIO_MAX])
        f[:, _F_STEPS] += act
        self.omega, self.v, self.s, self.acc = omega, v, s, acc
        self.tau_out, self.command, self.normal, self.traction, self.states = tau_out, command, normal, traction, states
        self.kinematic_slip = kin_slip
        self.ok = ok
        # Outcomes.
        now = time + dt
        progressed = s > f[:, _F_PROGRESS_S] + 1e-3
        f[:, _F_PROGRESS_S] = np.where(progressed, s, f[:, _F_PROGRESS_S])
        f[:, _F_PROGRESS_T] = np.where(progressed, now, f[:, _F_PROGRESS_T])
        margin = lerp(table.margin)
        s0 = self.start_offset_m
        ends = [
            (~ok, Outcome.NO_POSTURE),
            (margin <= 0.0, Outcome.TIPPED),
            (s - s0 >= task.goal_distance_m, Outcome.REACHED),
            (s - s0 <= -task.slide_back_m, Outcome.SLID_BACK),
            (now - f[:, _F_PROGRESS_T] >= task.stall_time_s, Outcome.STALLED),
            (np.full(n, now >= task.time_limit_s - 1e-9), Outcome.TIMEOUT),
        ]
        done = ~act
        for cond, kind in ends:
            new = act & cond & ~done
            st[new, _I_OUTCOME] = kind
            f[new, _F_T_END] = now
            done |= new
        self.done = done
        self.stability_margin = margin

    def results(self) -> TrialResults:
        """Per-trial results so far."""
        f = self._f
        return TrialResults(outcome=self.outcome, time_s=self.t_end, distance_m=self.s - self.start_offset_m,
                            mean_slip=f[:, _F_SLIP_SUM] / np.maximum(f[:, _F_STEPS], 1),
                            max_slip=f[:, _F_SLIP_MAX].copy(), max_traction_ratio=f[:, _F_RATIO_MAX].copy(),
                            energy_j=self.energy_j, mu_static=self.mu_static, mu_dynamic=self.mu_dynamic)


# ---------------------------------------------------------------------------------------------------- simulation
def simulate(task: Task, controller, *, n_trials: int = 1, seed: int = 0, control_rate_hz: float = 100.0,
             sensors: SensorParams = SensorParams(), randomisation: Randomisation = Randomisation(),
             trace: bool = False, progress=None, path_step_m: float = 0.002,
             hold_start: bool = True, plant=None) -> SimulationResult:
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
    plant : callable, optional
        Builds the plant instead of :class:`RoverSimulator` (``path_step_m`` is then not passed), called as
        ``plant(task, n_trials=, seed=, control_rate_hz=, sensors=, randomisation=, hold_start=)``, e.g.
        :class:`rover_traction.mujoco_plant.MujocoPlant` or a ``functools.partial`` of it with its settings.

    Returns
    -------
    SimulationResult
    """
    common = dict(n_trials=n_trials, seed=seed, control_rate_hz=control_rate_hz, sensors=sensors,
                  randomisation=randomisation, hold_start=hold_start)
    sim = (RoverSimulator(task, path_step_m=path_step_m, **common) if plant is None else plant(task, **common))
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
        alive0 = rec is not None and not sim.done[0]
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
