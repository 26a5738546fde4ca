"""The rover's dynamic plant: rigid bodies and soft contacts in MuJoCo behind the interface of ``RoverSimulator``.

:class:`MujocoPlant` runs the model of :mod:`rover_traction.mujoco_model` for ``n_trials`` randomised trials of a
:class:`~rover_traction.tasks.Task`, each in its own ``MjModel`` copy (its friction and motor constants) and
``MjData``, stepped one after the other: one :meth:`~MujocoPlant.advance` is one control period of several
physics steps. It has :class:`~rover_traction.simulation.RoverSimulator`'s methods, state columns, sensors,
randomisation (the same draws from the same seed, so both plants run the same trials), outcomes and results, so
:func:`rover_traction.simulation.simulate` drives either (``plant=MujocoPlant``); its ground truth adds what the
quasi-static model cannot give: each wheel's contact force (normal, traction, lateral) averaged over the period,
the peak contact force, the deepest penetration and the mechanical energy against the motors' work.

Each physics step: MuJoCo's first half-step (positions, velocities, contacts), then the motor model 5-1 (the
current limited by the 8 rpm envelope at the wheel's present speed, which MuJoCo's actuators cannot express), then
the second half-step; after it the contact forces are read, and each wheel's friction coefficient is switched
between static and dynamic on its contact's slip speed (MuJoCo has one coefficient per contact; the switch takes
effect at the next step). The work between MuJoCo's calls is compiled by numba (about 10 us of a 100 us step).

Determinism: a trial is stepped by ``mj_step1``/``mj_step2`` on its own data, so the same seed gives the same
trial bit for bit on one machine. ``mujoco.rollout`` is not used: it rolls out open-loop controls, while the speed
envelope needs the state at every physics step; stepping it one physics step per call would cost more than it
saves, and a rollout call that does not carry the solver's warm start (``initial_warmstart``) starts each call
from a cold solver, which moves trajectories by millimetres (the feasibility study: 1-3 mm after 5 s) though
deterministically for a fixed call pattern. Parallel trials are run in worker processes instead.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from rover_model.errors import RoverModelError
from rover_model.kinematics import solve_posture_batch
from rover_model.planar import WheelState
from rover_model.stability import ROCKER_BOGIE_CYCLIC_ORDER, _nominal_stability, thesis_angle_margin
from rover_traction.mujoco_model import MujocoSettings, build_model, initial_qpos
from rover_traction.simulation import (SLIP_SPEED_FLOOR_M_S, Outcome, Randomisation, Readings, SensorParams,
                                       TrialResults, _holding_torques, check_command, check_run, draw_trials, noise_generators,
                                       tachometer_sample)
from rover_traction.tasks import Task

__all__ = ["MujocoPlant"]

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_FRICTION_DOF = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
_STICK, _SLIP_FORWARD, _SLIP_BACKWARD, _LIFTED = (int(s) for s in WheelState)
_ZERO3 = np.zeros(3)
_NO_FORCES = np.zeros((0, 3))


# Columns of a trial's running totals (MujocoPlant._totals).
(_T_ENERGY, _T_WORK, _T_FORCE, _T_DEPTH, _T_RATIO, _T_RISE, _T_LOW, _T_POWER) = range(8)
_T_WIDTH = 8


def _motor_kernel(command, qvel, qpos, energy, ctrl, dofs, qadr, actuators, k_out, i_max, omega_max, resistance,
                  drive, before, totals):
    """Before a physics step's second half: the motor model 5-1, the current the command asks (``command / k_out``)
    limited by the rating and by the 8 rpm envelope at each wheel's speed (the torque in the direction of motion
    falls to zero at ``omega_max``); writes the drive torques ``k_out i`` into ``drive`` and the actuators' ``ctrl``,
    the winding power ``sum R i^2`` (W) into ``totals``, and the wheel angles into ``before`` (the frictions act in
    MuJoCo as joint damping and frictionloss). Energy check: the mechanical energy less the motors' work so far,
    ``E - W``, can only fall (friction, damping and contacts dissipate); ``totals`` keeps its lowest value and the
    largest rise above it."""
    balance = energy[0] + energy[1] - totals[_T_WORK]
    totals[_T_LOW] = min(totals[_T_LOW], balance)
    totals[_T_RISE] = max(totals[_T_RISE], balance - totals[_T_LOW])
    power = 0.0
    for j in range(6):
        omega = qvel[dofs[j]]
        cmd = command[j]
        envelope = 1.0
        if cmd * omega > 0.0:
            envelope = min(max(1.0 - abs(omega) / omega_max[j], 0.0), 1.0)
        limit = i_max[j] * envelope
        current = min(max(cmd / k_out[j], -limit), limit)
        drive[j] = k_out[j] * current
        ctrl[actuators[j]] = drive[j]
        before[j] = qpos[qadr[j]]
        power += resistance[j] * current * current
    totals[_T_POWER] = power


def _contacts_kernel(ncon, geom, efc_address, frame, pos, dist, friction, efc_force, local, cvel, root_com,
                     wheel_of_geom, wheel_bodies, force_sum, normal_sum, point_sum, speed, touching, slipping,
                     geom_friction, wheel_geoms, mu_static, mu_dynamic, slip_speed, stick_speed, qpos, qadr, drive,
                     before, timestep, totals):
    """Accumulate each wheel's contact force (map frame, on the wheel), load-weighted normal and contact point of
    one physics step; measure each wheel's slip speed (its contact points' fastest tangential speed over the
    ground), keep its largest value over the period in ``speed`` and whether the wheel touched in ``touching``, and
    switch the wheel's friction between the static and dynamic coefficients on it (a wheel off the ground, as in
    the contacts' flicker while a wheel spins, keeps its coefficient until it touches again). ``local`` holds the
    contact-frame
    forces when the cone is pyramidal (empty: read the elliptic cone's from ``efc_force``). Adds the step's winding
    energy and the drive torques' work ``drive (angle - before)`` to ``totals`` and keeps there the largest contact
    force, N, the deepest penetration, m, and the largest friction ratio ``|f_tangential| / (mu f_normal)`` of a
    contact that sticks (slips slower than ``stick_speed``)."""
    totals[_T_ENERGY] += totals[_T_POWER] * timestep
    work = 0.0
    for j in range(6):
        work += drive[j] * (qpos[qadr[j]] - before[j])
    totals[_T_WORK] += work
    peak = totals[_T_FORCE]
    depth = totals[_T_DEPTH]
    ratio = totals[_T_RATIO]
    step_speed = np.zeros(6)
    step_touch = np.zeros(6, dtype=np.bool_)
    for c in range(ncon):
        second = wheel_of_geom[geom[c, 1]]
        w = second if second >= 0 else wheel_of_geom[geom[c, 0]]
        if w < 0:
            continue
        sign = 1.0 if second >= 0 else -1.0
        if local.shape[0] > 0:
            f0, f1, f2 = local[c, 0], local[c, 1], local[c, 2]
        else:
            a = efc_address[c]
            f0, f1, f2 = efc_force[a], efc_force[a + 1], efc_force[a + 2]
        body = wheel_bodies[w]
        n0, n1, n2 = sign * frame[c, 0], sign * frame[c, 1], sign * frame[c, 2]
        fx = sign * (f0 * frame[c, 0] + f1 * frame[c, 3] + f2 * frame[c, 6])
        fy = sign * (f0 * frame[c, 1] + f1 * frame[c, 4] + f2 * frame[c, 7])
        fz = sign * (f0 * frame[c, 2] + f1 * frame[c, 5] + f2 * frame[c, 8])
        force_sum[w, 0] += fx
        force_sum[w, 1] += fy
        force_sum[w, 2] += fz
        normal_sum[w, 0] += f0 * n0
        normal_sum[w, 1] += f0 * n1
        normal_sum[w, 2] += f0 * n2
        px, py, pz = pos[c, 0], pos[c, 1], pos[c, 2]
        point_sum[w, 0] += f0 * px
        point_sum[w, 1] += f0 * py
        point_sum[w, 2] += f0 * pz
        peak = max(peak, math.sqrt(fx * fx + fy * fy + fz * fz))
        depth = max(depth, -dist[c])
        # Velocity of the contact point on the wheel: v + w x (p - c), c the tree's centre of mass.
        rx, ry, rz = px - root_com[0], py - root_com[1], pz - root_com[2]
        wx, wy, wz = cvel[body, 0], cvel[body, 1], cvel[body, 2]
        vx = cvel[body, 3] + wy * rz - wz * ry
        vy = cvel[body, 4] + wz * rx - wx * rz
        vz = cvel[body, 5] + wx * ry - wy * rx
        vn = vx * n0 + vy * n1 + vz * n2
        tx, ty, tz = vx - vn * n0, vy - vn * n1, vz - vn * n2
        slide = math.sqrt(tx * tx + ty * ty + tz * tz)
        if f0 > 0.0:
            step_speed[w] = max(step_speed[w], slide)
            step_touch[w] = True
            if slide < stick_speed:
                ratio = max(ratio, math.sqrt(f1 * f1 + f2 * f2) / (friction[c, 0] * f0))
    for j in range(6):
        if step_touch[j]:
            touching[j] = True
            speed[j] = max(speed[j], step_speed[j])
            if step_speed[j] > slip_speed:
                slipping[j] = True
            elif step_speed[j] < stick_speed:
                slipping[j] = False
        geom_friction[wheel_geoms[j], 0] = mu_dynamic if slipping[j] else mu_static
    totals[_T_FORCE] = peak
    totals[_T_DEPTH] = depth
    totals[_T_RATIO] = ratio


def _observe_kernel(xpos, xmat, cvel, root_com, qvel, qpos, qfrc_actuator, qfrc_damper, nefc, efc_type, efc_id,
                    efc_force, wheel_bodies, wheel_dofs, wheel_qpos, chassis, radius, samples, force_sum, normal_sum,
                    point_sum, touching, speed_acc, slip_speed_out, stick_speed, start_angle, start_wheel, heading,
                    x_min, x_max, y_min, y_max, normal_out, traction_out, lateral_out, points_out, omega_out, angle_out,
                    slip_out, states_out, tau_out):
    """A control period's outputs of one trial from its state (kinematics and velocities computed) and the contacts
    accumulated over ``samples`` physics steps (which it clears, with ``touching`` and ``speed_acc``): per wheel, the
    mean contact force split along the load-weighted contact normal (projected into the wheel plane), the tangent
    in that plane and the axle; the force-weighted contact point; speed, angle, kinematic slip, contact state and
    output torque. Returns the right middle wheel centre's advance along the heading since the start, m, its speed
    along it, m/s, the body's tilt from the vertical, rad, and whether every wheel is over the terrain map."""
    inside = True
    advance = 0.0
    speed = 0.0
    for j in range(6):
        b = wheel_bodies[j]
        ax, ay, az = xmat[b, 1], xmat[b, 4], xmat[b, 7]              # the wheel's y axis: its axle
        nx, ny, nz = normal_sum[j, 0], normal_sum[j, 1], normal_sum[j, 2]
        if nx * nx + ny * ny + nz * nz == 0.0:
            nx, ny, nz = 0.0, 0.0, 1.0
        along = nx * ax + ny * ay + nz * az
        nx, ny, nz = nx - along * ax, ny - along * ay, nz - along * az
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / length, ny / length, nz / length
        tx, ty, tz = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx       # axle x normal: forward
        fx, fy, fz = force_sum[j, 0] / samples, force_sum[j, 1] / samples, force_sum[j, 2] / samples
        normal_out[j] = fx * nx + fy * ny + fz * nz
        traction_out[j] = fx * tx + fy * ty + fz * tz
        lateral_out[j] = fx * ax + fy * ay + fz * az
        load = normal_sum[j, 0] * nx + normal_sum[j, 1] * ny + normal_sum[j, 2] * nz
        cx, cy, cz = xpos[b, 0], xpos[b, 1], xpos[b, 2]
        for i in range(3):
            points_out[j, i] = point_sum[j, i] / load if load > 0.0 else 0.0
            force_sum[j, i] = 0.0
            normal_sum[j, i] = 0.0
            point_sum[j, i] = 0.0
        if not load > 0.0:
            points_out[j, 0], points_out[j, 1], points_out[j, 2] = cx - radius * nx, cy - radius * ny, cz - radius * nz
        rx, ry, rz = cx - root_com[0], cy - root_com[1], cz - root_com[2]
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        vx = cvel[b, 3] + wy * rz - wz * ry
        vy = cvel[b, 4] + wz * rx - wx * rz
        vz = cvel[b, 5] + wx * ry - wy * rx
        ground = vx * tx + vy * ty + vz * tz
        omega = qvel[wheel_dofs[j]]
        rim = omega * radius
        big = max(abs(rim), abs(ground))
        slip = 0.0
        if big >= SLIP_SPEED_FLOOR_M_S:
            slip = min(max(abs(rim - ground) / big, 0.0), 1.0)
        slip_out[j] = slip
        if not touching[j]:
            states_out[j] = _LIFTED
        elif speed_acc[j] <= stick_speed:
            states_out[j] = _STICK
        else:
            states_out[j] = _SLIP_FORWARD if rim > ground else _SLIP_BACKWARD
        omega_out[j] = omega
        angle_out[j] = qpos[wheel_qpos[j]] - start_angle[j]
        tau_out[j] = qfrc_actuator[wheel_dofs[j]] + qfrc_damper[wheel_dofs[j]]
        slip_speed_out[j] = speed_acc[j]
        touching[j] = False
        speed_acc[j] = 0.0
        if cx - radius < x_min or cx + radius > x_max or cy < y_min or cy > y_max:
            inside = False
        if j == 1:
            advance = ((cx - start_wheel[0]) * heading[0] + (cy - start_wheel[1]) * heading[1]
                       + (cz - start_wheel[2]) * heading[2])
            speed = vx * heading[0] + vy * heading[1] + vz * heading[2]
    for i in range(nefc):
        if efc_type[i] == _FRICTION_DOF:
            for j in range(6):
                if efc_id[i] == wheel_dofs[j]:
                    tau_out[j] += efc_force[i]
    tilt = math.acos(min(1.0, max(-1.0, xmat[chassis, 8])))
    return advance, speed, tilt, inside


def _compile():
    """The per-step kernels, compiled by numba (cached on disk) when it is installed, else plain Python."""
    try:
        import numba
    except ImportError:                                        # pragma: no cover - numba is a requirement
        return {"motor": _motor_kernel, "contacts": _contacts_kernel, "observe": _observe_kernel}
    jit = numba.njit(cache=True, nogil=True)
    return {"motor": jit(_motor_kernel), "contacts": jit(_contacts_kernel), "observe": jit(_observe_kernel)}


_KERNELS = _compile()


class _Copy:
    """A public state array of :class:`MujocoPlant`, read as a copy (a value kept from one period does not change
    with the next)."""

    def __init__(self, doc: str) -> None:
        self.__doc__ = doc

    def __set_name__(self, owner, name: str) -> None:
        self.store = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return getattr(obj, self.store).copy()


class MujocoPlant:
    """The dynamic plant: n randomised trials of a task in MuJoCo, one control period per :meth:`advance`.

    Parameters
    ----------
    task : Task
    n_trials : int
        Trials (each with its own randomisation, model copy and data).
    seed : int
        Seed of the randomisation and the sensor noise (:func:`~rover_traction.simulation.draw_trials`, as
        ``RoverSimulator``).
    control_rate_hz : float
        Control rate, Hz; the period must be a whole number of ``settings.timestep_s``.
    sensors : SensorParams
    randomisation : Randomisation
    hold_start : bool
        Whether :attr:`initial_torques_nm` are the static torques that hold the rover at its nominal start (as
        ``RoverSimulator``) or zeros; they are applied while the trials settle.
    settings : MujocoSettings

    Raises
    ------
    RoverModelError
        For invalid arguments, or when no posture exists at a trial's start.
    """

    s = _Copy("Path abscissa (n,), m: the start offset plus the right middle wheel centre's advance along the "
              "heading.")
    v = _Copy("Speed of the right middle wheel centre along the heading (n,), m/s.")
    acc = _Copy("Change of ``v`` over the last period per second (n,), m/s^2.")
    energy_j = _Copy("Winding energy so far (n,), J.")
    t_end = _Copy("Time each trial ended (the time limit while running) (n,), s.")
    odometry_distance_m = _Copy("Odometry distance along the heading (n,), m.")
    omega = _Copy("True wheel speeds (joint speeds relative to their links) (n, 6), rad/s.")
    wheel_angle = _Copy("Wheel rotation angles since the start (n, 6), rad.")
    tau_out = _Copy("Motor output torques at the last physics step: drive, viscous and Coulomb friction (n, 6), "
                    "N m.")
    command = _Copy("Commanded torques of the last period (zero once ended) (n, 6), N m.")
    normal = _Copy("Normal force of each wheel's contact, the period's mean (n, 6), N.")
    traction = _Copy("Traction force along each wheel's contact tangent in its plane, forward positive, the "
                     "period's mean (n, 6), N.")
    lateral = _Copy("Lateral contact force along each wheel's axle (the body's y, left positive), the period's "
                    "mean (n, 6), N.")
    contact_points_m = _Copy("Force-weighted contact point of each wheel over the period, map frame (n, 6, 3), m "
                             "(the wheel centre less a radius along the normal for a lifted wheel).")
    slip_speed_m_s = _Copy("Largest tangential speed of each wheel's contact points over the ground in the last "
                           "period (n, 6), m/s (0 off the ground).")
    kinematic_slip = _Copy("Kinematic wheel slip at the end of the last period (n, 6).")
    states = _Copy(":class:`~rover_model.planar.WheelState` over the last period (n, 6): LIFTED without contact in "
                   "it, STICK if its contacts slipped slower than ``stick_speed_m_s``, else the direction of the "
                   "slip.")
    slipping = _Copy("Wheels whose friction is the dynamic coefficient (n, 6).")
    done = _Copy("Trials that have ended (n,).")
    outcome = _Copy(":class:`~rover_traction.simulation.Outcome` of each trial (TIMEOUT while running) (n,).")
    ok = _Copy("Whether every wheel was over the terrain map at the end of the last period (n,).")
    max_contact_force_n = _Copy("Largest force of one contact so far (n,), N.")
    max_penetration_m = _Copy("Deepest wheel-ground penetration so far (n,), m.")
    motor_work_j = _Copy("Work of the motors' drive torques on the wheels so far (n,), J.")
    max_energy_rise_j = _Copy("Largest rise of the mechanical energy (kinetic and gravitational) less the motors' "
                              "work since time 0 above its lowest earlier value (n,), J: energy gained over an "
                              "interval beyond the motors' work in it (0 when nothing creates energy); with "
                              "weight_at='parts' only (the lumped weight is applied, not a potential).")

    def __init__(self, task: Task, *, n_trials: int = 1, seed: int = 0, control_rate_hz: float = 100.0,
                 sensors: SensorParams = SensorParams(), randomisation: Randomisation = Randomisation(),
                 hold_start: bool = True, settings: MujocoSettings = MujocoSettings()) -> None:
        check_run(n_trials, control_rate_hz, sensors)
        if not isinstance(settings, MujocoSettings):
            raise RoverModelError("settings must be a MujocoSettings")
        self.dt_s = 1.0 / float(control_rate_hz)
        substeps = round(self.dt_s / settings.timestep_s)
        if substeps < 1 or abs(substeps * settings.timestep_s - self.dt_s) > 1e-9 * self.dt_s:
            raise RoverModelError(f"the control period ({self.dt_s} s) must be a whole number of physics steps "
                                  f"(timestep_s {settings.timestep_s} s)")
        self.task, self.settings = task, settings
        self.n_trials = n = int(n_trials)
        self.seed = int(seed)
        self.sensors, self.randomisation = sensors, randomisation
        self.substeps = int(substeps)
        draws = draw_trials(task, randomisation, n, seed)
        self.mu_static, self.mu_dynamic, self.start_offset_m = draws.mu_static, draws.mu_dynamic, draws.start_offset_m
        self._k_out, self._tau_c, self._visc = draws.k_out_nm_per_a, draws.coulomb_nm, draws.viscous_nm_s_per_rad
        self._i_max, self._omega_max = draws.max_current_a, draws.max_speed_rad_s
        self._resistance = draws.resistance_ohm
        self.rover = rover = build_model(task.geometry, task.terrain, motors=task.motors, mu=task.mu_static,
                                         gravity_m_s2=task.gravity_m_s2, settings=settings)
        self.initial_torques_nm = np.broadcast_to(
            _holding_torques(task) if hold_start else np.zeros(6), (n, 6)).copy()
        c, sn = math.cos(task.heading_rad), math.sin(task.heading_rad)
        self._heading = np.array([c, sn, 0.0])
        start = solve_posture_batch(task.terrain, task.geometry, task.start_x_m + self.start_offset_m * c,
                                    task.start_y_m + self.start_offset_m * sn, np.full(n, task.heading_rad))
        if not np.all(start.status == 0):
            raise RoverModelError(f"task {task.name!r}: no posture at the start of trial "
                                  f"{int(np.argmax(start.status != 0))}")
        self._wheel_of_geom = np.full(rover.model.ngeom, -1, dtype=np.int64)
        self._wheel_of_geom[rover.wheel_geoms] = np.arange(6)
        self._lumped = settings.weight_at == "centre_of_mass"
        self._elliptic = settings.cone == "elliptic"
        self._weight = np.array([0.0, 0.0, -rover.weight_n])
        self._models, self._datas, self._initial = [], [], []
        for k in range(n):
            m = copy.deepcopy(rover.model)
            m.geom_friction[rover.wheel_geoms, 0] = self.mu_static[k]
            m.dof_damping[rover.wheel_dofs] = self._visc[k]
            m.dof_frictionloss[rover.wheel_dofs] = self._tau_c[k]
            limit = self._k_out[k] * self._i_max
            m.actuator_ctrlrange[rover.actuators] = np.stack([-limit, limit], -1)
            d = mujoco.MjData(m)
            d.qpos[:] = initial_qpos(rover, start.body_position_m[k], start.rotation[k],
                                     start.suspension_angles_rad[k])
            mujoco.mj_forward(m, d)
            self._models.append(m)
            self._datas.append(d)
        self._allocate()
        # What the step kernels read and write for each trial (views that stay valid: MjData's buffers are fixed).
        self._motor_args, self._contact_args = [], []
        for k, (m, d) in enumerate(zip(self._models, self._datas)):
            self._motor_args.append((d.qvel, d.qpos, d.energy, d.ctrl, rover.wheel_dofs, rover.wheel_qpos,
                                     rover.actuators, self._k_out[k], self._i_max, self._omega_max, self._resistance,
                                     self._drive[k], self._before[k], self._totals[k]))
            self._contact_args.append((d.cvel, d.subtree_com[rover.chassis_body], self._wheel_of_geom,
                                       rover.wheel_bodies, self._force_sum[k], self._normal_sum[k],
                                       self._point_sum[k], self._speed_acc[k], self._touching[k],
                                       self._slipping[k], m.geom_friction, rover.wheel_geoms,
                                       float(self.mu_static[k]), float(self.mu_dynamic[k]), settings.slip_speed_m_s,
                                       settings.stick_speed_m_s, d.qpos, rover.wheel_qpos, self._drive[k],
                                       self._before[k], settings.timestep_s, self._totals[k]))
        # Settle every trial at its start with the initial torques, then keep that state for reset().
        settle = round(settings.settle_s / settings.timestep_s)
        for k in range(n):
            for _ in range(settle):
                self._physics_step(k, self.initial_torques_nm[k])
            d = self._datas[k]
            state = np.empty(mujoco.mj_stateSize(self._models[k], _STATE))
            mujoco.mj_getState(self._models[k], d, state, _STATE)
            self._initial.append(state)
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _allocate(self) -> None:
        n = self.n_trials
        for name in ("s", "v", "acc", "t_end", "odometry_distance_m"):
            setattr(self, "_" + name, np.zeros(n))
        self._totals = np.zeros((n, _T_WIDTH))
        self._energy_j, self._motor_work_j = self._totals[:, _T_ENERGY], self._totals[:, _T_WORK]
        self._max_contact_force_n, self._max_penetration_m = self._totals[:, _T_FORCE], self._totals[:, _T_DEPTH]
        self._ratio_max, self._max_energy_rise_j = self._totals[:, _T_RATIO], self._totals[:, _T_RISE]
        self._lowest_balance = self._totals[:, _T_LOW]
        for name in ("omega", "wheel_angle", "tau_out", "command", "normal", "traction", "lateral",
                     "slip_speed_m_s", "kinematic_slip"):
            setattr(self, "_" + name, np.zeros((n, 6)))
        self._contact_points_m = np.zeros((n, 6, 3))
        self._states = np.zeros((n, 6), dtype=np.int8)
        self._slipping = np.zeros((n, 6), dtype=bool)
        self._done = np.zeros(n, dtype=bool)
        self._ok = np.ones(n, dtype=bool)
        self._outcome = np.full(n, int(Outcome.TIMEOUT), dtype=np.int64)
        # Per-period accumulators of the physics steps, per trial.
        self._force_sum = np.zeros((n, 6, 3))
        self._normal_sum = np.zeros((n, 6, 3))
        self._point_sum = np.zeros((n, 6, 3))
        self._touching = np.zeros((n, 6), dtype=bool)
        self._speed_acc = np.zeros((n, 6))
        self._slip_sum = np.zeros(n)
        self._slip_max = np.zeros(n)
        self._periods = np.zeros(n)
        self._progress_s = np.zeros(n)
        self._progress_t = np.zeros(n)
        self._start_wheel_m = np.zeros((n, 3))
        self._start_angle = np.zeros((n, 6))
        self._start_body_m = np.zeros((n, 3))
        self._held = np.zeros((n, 6))
        self._com_m = np.zeros((n, 3))
        self._drive = np.zeros((n, 6))
        self._before = np.zeros((n, 6))

    def _reset_state(self) -> None:
        n, rover = self.n_trials, self.rover
        self._rng, self._aux_rng = noise_generators(n, self.seed)
        self.step_count = 0
        self._next_sample = 0.0
        for arr in (self._acc, self._totals, self._odometry_distance_m, self._command, self._slip_sum,
                    self._slip_max, self._periods, self._progress_t, self._held):
            arr[...] = 0.0
        self._slipping[:] = False
        self._done[:] = False
        self._ok[:] = True
        self._outcome[:] = int(Outcome.TIMEOUT)
        self._t_end[:] = self.task.time_limit_s
        for k in range(n):
            m, d = self._models[k], self._datas[k]
            m.geom_friction[rover.wheel_geoms, 0] = self.mu_static[k]
            mujoco.mj_setState(m, d, self._initial[k], _STATE)
            mujoco.mj_forward(m, d)
            self._start_wheel_m[k] = d.xpos[rover.wheel_bodies[1]]
            self._start_angle[k] = d.qpos[rover.wheel_qpos]
            self._start_body_m[k] = d.qpos[0:3]
            self._lowest_balance[k] = d.energy[0] + d.energy[1]
            for arr in (self._force_sum, self._normal_sum, self._point_sum, self._touching, self._speed_acc):
                arr[k] = 0
            self._read_contacts(k, m, d)
            self._observe(k, 1)
        self._progress_s[:] = self._s
        for arr in (self._acc, self._max_contact_force_n, self._max_penetration_m, self._ratio_max):
            arr[:] = 0.0

    def reset(self) -> None:
        """Put every trial back at its settled start, at rest, with the same randomisation and noise sequence."""
        self._reset_state()

    @property
    def time_s(self) -> float:
        """Simulated time, s."""
        return self.step_count * self.dt_s

    @property
    def finished(self) -> bool:
        """Whether every trial has ended."""
        return bool(self._done.all())

    @property
    def stability_margin(self) -> np.ndarray:
        """The thesis's angle stability margin (3-46) of each trial (n,), from MuJoCo's contact points and centre
        of mass at the end of the last period (wheels off the ground left out)."""
        _, nominal = _nominal_stability(self.task.geometry)
        res = thesis_angle_margin(self._contact_points_m, self._com_m, (0.0, 0.0, -1.0),
                                  nominal_angles_rad=np.broadcast_to(nominal, (self.n_trials, 6)),
                                  in_contact=self._normal > 0.0, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
        return np.asarray(res.margin, dtype=float)

    # ------------------------------------------------------------------ sensors
    def sample_tachometers(self) -> np.ndarray:
        """The tachometer readings the controller sees now (n, 6), rad/s: sampled at the tachometer rate (noise,
        quantisation), held in between.  Call once per control period, before :meth:`advance`."""
        if self.time_s + 1e-12 >= self._next_sample:
            self._held[:] = tachometer_sample(self._omega, self._rng, self.sensors, self.randomisation)
            self._next_sample += 1.0 / self.sensors.tach_rate_hz
        return self._held.copy()

    def readings(self) -> Readings:
        """Every sensor and the ground truth now (the tachometers as last sampled); draws potentiometer and
        accelerometer noise."""
        n, rover, sd = self.n_trials, self.rover, self.sensors
        body = np.stack([d.qpos[0:3] for d in self._datas])
        quat = np.stack([d.qpos[3:7] for d in self._datas])
        velocity = np.stack([d.qvel[0:3] for d in self._datas])
        pots = np.stack([d.qpos[rover.suspension_qpos] for d in self._datas])
        accel = np.stack([d.sensordata[rover.accelerometer_adr:rover.accelerometer_adr + 3] for d in self._datas])
        pots = pots + sd.pot_noise_sd_rad * self._aux_rng.standard_normal((n, 4))
        accel = accel + sd.accel_noise_sd_m_s2 * self._aux_rng.standard_normal((n, 3))
        held = self._held.copy()
        odo = self._start_body_m + self._odometry_distance_m[:, None] * self._heading
        return Readings(time_s=self.time_s, wheel_speeds_rad_s=held, wheel_positions_rad=self.wheel_angle,
                        wheel_efforts_nm=self.tau_out, suspension_angles_rad=pots, acceleration_m_s2=accel,
                        odometry_position_m=odo, odometry_speed_m_s=self.task.geometry.wheel_radius_m * held.mean(-1),
                        heading_rad=float(self.task.heading_rad), body_position_m=body,
                        body_quaternion_xyzw=quat[:, [1, 2, 3, 0]] * np.where(quat[:, :1] < 0, -1.0, 1.0),
                        body_velocity_m_s=velocity, distance_m=self._s - self.start_offset_m, done=self.done,
                        outcome=self.outcome)

    # ------------------------------------------------------------------ dynamics
    def _physics_step(self, k: int, command: np.ndarray) -> None:
        """One physics step of trial k with the motors driven by ``command`` (6,) N m; accumulates the contacts."""
        m, d = self._models[k], self._datas[k]
        mujoco.mj_step1(m, d)
        _KERNELS["motor"](command, *self._motor_args[k])
        if self._lumped:
            rover = self.rover
            d.qfrc_applied[:] = 0.0
            mujoco.mj_applyFT(m, d, self._weight, _ZERO3, d.site_xpos[rover.com_site], rover.chassis_body,
                              d.qfrc_applied)
        mujoco.mj_step2(m, d)
        self._read_contacts(k, m, d)

    def _read_contacts(self, k: int, m, d) -> None:
        """Accumulate the wheels' contacts of trial k's last physics step (or ``mj_forward``) and switch their
        friction."""
        con, ncon = d.contact, d.ncon
        local = _NO_FORCES
        if ncon and not self._elliptic:
            local = np.empty((ncon, 3))
            out = np.empty(6)
            for i in range(ncon):
                mujoco.mj_contactForce(m, d, i, out)
                local[i] = out[:3]
        _KERNELS["contacts"](ncon, con.geom, con.efc_address, con.frame, con.pos, con.dist, con.friction,
                             d.efc_force, local, *self._contact_args[k])

    def _observe(self, k: int, samples: int) -> float:
        """Store the period's outputs of trial k from its state now and the contacts accumulated over ``samples``
        physics steps; return the body's tilt from the vertical, rad."""
        m, d, rover, terrain = self._models[k], self._datas[k], self.rover, self.task.terrain
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        self._com_m[k] = d.subtree_com[rover.chassis_body]
        advance, v, tilt, inside = _KERNELS["observe"](
            d.xpos, d.xmat, d.cvel, self._com_m[k], d.qvel, d.qpos, d.qfrc_actuator, d.qfrc_damper, d.nefc,
            d.efc_type, d.efc_id, d.efc_force, rover.wheel_bodies, rover.wheel_dofs, rover.wheel_qpos,
            rover.chassis_body, self.task.geometry.wheel_radius_m, float(samples), self._force_sum[k],
            self._normal_sum[k], self._point_sum[k], self._touching[k], self._speed_acc[k], self._slip_speed_m_s[k],
            self.settings.stick_speed_m_s, self._start_angle[k], self._start_wheel_m[k], self._heading,
            terrain.x_min_m, terrain.x_max_m, terrain.y_min_m, terrain.y_max_m, self._normal[k], self._traction[k],
            self._lateral[k], self._contact_points_m[k], self._omega[k], self._wheel_angle[k],
            self._kinematic_slip[k], self._states[k], self._tau_out[k])
        self._s[k] = self.start_offset_m[k] + advance
        self._acc[k] = (v - self._v[k]) / self.dt_s
        self._v[k] = v
        self._ok[k] = inside
        return tilt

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
        n, task = self.n_trials, self.task
        command = np.broadcast_to(check_command(command_torques_nm, n), (n, 6))
        now = self.step_count * self.dt_s + self.dt_s
        timeout = now >= task.time_limit_s - 1e-9
        self._command[self._done] = 0.0
        for k in np.flatnonzero(~self._done):
            row = command[k]
            for _ in range(self.substeps):
                self._physics_step(k, row)
            self._command[k] = row
            tilt = self._observe(k, self.substeps)
            self._slip_sum[k] += self._kinematic_slip[k].mean()
            self._slip_max[k] = max(self._slip_max[k], self._kinematic_slip[k].max())
            self._periods[k] += 1
            self._odometry_distance_m[k] += task.geometry.wheel_radius_m * self._held[k].mean() * self.dt_s
            s = self._s[k]
            if s > self._progress_s[k] + 1e-3:
                self._progress_s[k] = s
                self._progress_t[k] = now
            s0 = self.start_offset_m[k]
            kind = None
            if not self._ok[k]:
                kind = Outcome.NO_POSTURE
            elif tilt > self.settings.tipped_tilt_rad:
                kind = Outcome.TIPPED
            elif s - s0 >= task.goal_distance_m:
                kind = Outcome.REACHED
            elif s - s0 <= -task.slide_back_m:
                kind = Outcome.SLID_BACK
            elif now - self._progress_t[k] >= task.stall_time_s:
                kind = Outcome.STALLED
            elif timeout:
                kind = Outcome.TIMEOUT
            if kind is not None:
                self._outcome[k] = int(kind)
                self._done[k] = True
                self._t_end[k] = now
        self.step_count += 1

    def results(self) -> TrialResults:
        """Per-trial results so far."""
        return TrialResults(outcome=self.outcome, time_s=self.t_end, distance_m=self._s - self.start_offset_m,
                            mean_slip=self._slip_sum / np.maximum(self._periods, 1),
                            max_slip=self._slip_max.copy(), max_traction_ratio=self._ratio_max.copy(),
                            energy_j=self.energy_j, mu_static=self.mu_static.copy(),
                            mu_dynamic=self.mu_dynamic.copy())

