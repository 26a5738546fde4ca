"""Quasi-static 3-D force analysis of a rocker-bogie rover (thesis chapter 3) on a solved posture.

Steps, as in the thesis:

1. **Input wrench** (3.2.2). The weight of the whole rover (every mass of the distribution, the manipulator in its
   configuration and the carried samples) acts at its centre of mass; with an optional external wrench (a
   manipulator pushing on a rock) it is lumped into one wrench ``F_i = (F, M)`` at the body centre (the midpoint
   of the rocker-body pivots), written in R'' (x'' heading, y'' left across the body, z'' up, 2.4.1).
2. **Transverse forces** (3.2.3, 3-1 to 3-9). Every wheel's lateral force along y'' comes from an equal lateral
   compliance: the six lateral deflections lie on one straight line per side along x'' with a common slope and
   the same rear-wheel deflection on both sides (3-3 to 3-7), they balance ``F_y`` (3-1) and make no moment about
   z'' (3-2). The spring constant cancels. Their moments about x'' through each rocker pivot (3-13, 3-14) load
   the body balance.
3. **Body balance** (3.2.4, 3-15 to 3-26). The body's six equations split the wrench between the two rocker
   pivots: ``Fx_r, l = Fx/2 +- Mz/w``, ``My_r = My_l = My/2`` (3-20), ``Fz_r, l = Fz/2 -+ (Mx - Mx_r - Mx_l)/w``,
   written here from the body's free-body diagram in REP 103 signs (the printed 3-19, 3-25 and 3-26 carry
   typos: ``F_zi`` for ``F_zr``/``F_zl`` and a missing factor).
4. **Planar rocker-bogie statics** (3.3) of each side, with that side's load at its rocker pivot, and the torque
   distribution (3.4) chosen by :func:`rover_model.distribution.torque_distribution`: the exact ``power``
   optimum of 3-41 (with the motors' own winding constants), the ``traction`` optimum (least largest slip ratio),
   or the thesis's ``thesis`` search of 3.4.2. Friction may differ per wheel.

Which balances hold exactly. The force balance holds along all three axes to solver precision; the moment about
y'' holds exactly; the moments about x'' and z'' hold exactly for the model's zero-width rocker-bogie of 3.2.4
(all of a side's forces applied in its mid-plane). With the contacts on the circle that actually touches (up
to half a wheel width off the mid-plane, 2.4.4), the in-plane forces add an x''/z'' moment of the order
``N w_wheel / 2`` that the model does not balance; :attr:`StaticsResult.residual_moment_nm` reports it
(computed with the true contact points).

Wheel order everywhere: rear right, middle right, front right, rear left, middle left, front left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rover_model import validation
from rover_model.distribution import (CONSTRAINT_NAMES, motor_power_weights, slip_ratio, torque_distribution,
                                      torque_saturation_ratio)
from rover_model.errors import StaticsError
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import Posture, PostureBatch
from rover_model.mass import rover_center_of_mass
from rover_model.motor import FSRL_MOTORS, MotorParams
from rover_model.planar import PlanarResponse, PlanarSide, compiled_side_response, planar_response_one
from rover_model.planar import planar_response as _planar_response
from rover_model.stability import EARTH_GRAVITY_M_S2

__all__ = ["StaticsResult", "RoverResponse", "SideLoads", "solve_statics", "planar_response", "side_loads",
           "path_energy"]

_SIDES = ("right", "left")
_POSITION = ("rear", "middle", "front")


@dataclass(frozen=True)
class SideLoads:
    """The body's load on each side and the transverse forces (thesis 3.2), arrays over (...,).

    Attributes
    ----------
    force_x_n, force_z_n, moment_y_nm : ndarray (..., 2)
        Load the body applies to the right and left rocker at its pivot: force along x'' and z'' (negative under
        gravity), N, and moment about +y'', N m (the planar convention of :mod:`rover_model.planar`).
    lateral_forces_n : ndarray (..., 6)
        Ground force on each wheel along y'' (3.2.3), N.
    input_force_n, input_moment_nm : ndarray (..., 3)
        The lumped input wrench in R'' at the body centre (3.2.2), N and N m.
    center_of_mass_m : ndarray (..., 3)
        Centre of mass of the rover, map frame, m.
    sides : PlanarSide
        The two side problems (batch shape (..., 2)).
    """

    force_x_n: np.ndarray
    force_z_n: np.ndarray
    moment_y_nm: np.ndarray
    lateral_forces_n: np.ndarray
    input_force_n: np.ndarray
    input_moment_nm: np.ndarray
    center_of_mass_m: np.ndarray
    sides: PlanarSide


@dataclass(frozen=True)
class StaticsResult:
    """Forces and torques of a static equilibrium of the rover (thesis 3.2-3.5), for one pose or a batch.

    Attributes
    ----------
    feasible : ndarray of bool (...)
        A static equilibrium meeting every constraint of table 3-1 exists on both sides (for ``power`` and
        ``traction``); False means the rover slides, a wheel lifts or a motor saturates whatever the torques.
    singular : ndarray of bool (...)
        A side is in a singular configuration of B-8/B-9 (not solved).
    normal_forces_n, traction_forces_n, lateral_forces_n : ndarray (..., 6)
        N_i (along the contact normal in the wheel plane), T_i (along the ground tangent, forward positive) and
        the lateral force along y'', N. NaN where not feasible.
    wheel_torques_nm : ndarray (..., 6)
        tau_i = r T_i, N m.
    contact_forces_n : ndarray (..., 6, 3)
        Each wheel's total ground force, map frame, N.
    power_w : ndarray (...)
        Winding power of the six motors, 3-41 with each motor's constants, W.
    slip_ratios : ndarray (..., 6)
        T_i / (mu_i N_i) (3-48), signed.
    torque_ratios : ndarray (..., 6)
        |tau_i| / tau_sat (3-47).
    max_slip_ratio : ndarray (...)
        Largest |slip ratio|.
    active_constraints, conflicting_constraints : ndarray of bool (..., 2, 15)
        Per side (right, left), the table 3-1 constraints active at the solution, and a minimal conflicting set
        where there is none (see :meth:`active` / :meth:`conflicts` for labels).
    residual_force_n, residual_moment_nm : ndarray (..., 3)
        Net force and moment on the rover about its body centre, map frame, with the true contact points: the force
        is zero to solver precision, the moment shows the zero-width approximation (module docstring).
    loads : SideLoads
    objective : str
    """

    feasible: np.ndarray
    singular: np.ndarray
    normal_forces_n: np.ndarray
    traction_forces_n: np.ndarray
    lateral_forces_n: np.ndarray
    wheel_torques_nm: np.ndarray
    contact_forces_n: np.ndarray
    power_w: np.ndarray
    slip_ratios: np.ndarray
    torque_ratios: np.ndarray
    max_slip_ratio: np.ndarray
    active_constraints: np.ndarray
    conflicting_constraints: np.ndarray
    residual_force_n: np.ndarray
    residual_moment_nm: np.ndarray
    loads: SideLoads
    objective: str

    def _labels(self, mask) -> tuple[str, ...]:
        out = []
        for s, side in enumerate(_SIDES):
            for k in np.flatnonzero(mask[s]):
                name = CONSTRAINT_NAMES[k]
                for i, pos in enumerate(_POSITION, start=1):
                    name = name.replace(f"T{i}", f"T_{pos}").replace(f"N{i}", f"N_{pos}").replace(
                        f"mu{i}", f"mu_{pos}")
                out.append(f"{side} side, table 3-1 no. {k + 1}: {name}")
        return tuple(out)

    def active(self, index=()) -> tuple[str, ...]:
        """The active constraints of pose ``index`` (``()`` for a single pose), as readable labels."""
        return self._labels(self.active_constraints[index])

    def conflicts(self, index=()) -> tuple[str, ...]:
        """The conflicting constraints of pose ``index`` where no equilibrium exists, as readable labels."""
        return self._labels(self.conflicting_constraints[index])


@dataclass(frozen=True)
class RoverResponse:
    """Quasi-static response of the rover to given wheel torques (thesis 4.2 on both sides).

    Attributes
    ----------
    normal_forces_n, traction_forces_n : ndarray (..., 6)
        N_i and T_i, N (zero on lifted wheels; +-mu_d N on slipping ones).
    wheel_states : ndarray of int8 (..., 6)
        :class:`rover_model.planar.WheelState` values (stick, slip forward, slip backward, lifted).
    wheel_angular_acceleration_rad_s2 : ndarray (..., 6) or None
        (tau - r T) / I for slipping and lifted wheels (4-5), zero for sticking ones.
    side_force_x_n : ndarray (..., 2)
        Force along x'' the body applies to each rocker to hold it (planar ``body_force_x_n``), N.
    net_force_x_n : ndarray (...)
        Net force along x'' on the rover: the input wrench's F_x minus what the body gives the sides, N; positive
        accelerates the rover forward.
    acceleration_m_s2 : ndarray (...)
        ``net_force_x_n`` over the rover's mass, m/s^2.
    consistent : ndarray of bool (...)
        Both sides found a consistent state combination.
    loads : SideLoads
    """

    normal_forces_n: np.ndarray
    traction_forces_n: np.ndarray
    wheel_states: np.ndarray
    wheel_angular_acceleration_rad_s2: np.ndarray | None
    side_force_x_n: np.ndarray
    net_force_x_n: np.ndarray
    acceleration_m_s2: np.ndarray
    consistent: np.ndarray
    loads: SideLoads


# ---------------------------------------------------------------------------------------------------- helpers
def _posture_arrays(posture):
    """The posture's arrays with a leading batch axis, and whether it was a single pose."""
    single = isinstance(posture, Posture)
    if not single and not isinstance(posture, PostureBatch):
        raise StaticsError(f"posture must be a Posture or a PostureBatch; got {type(posture).__name__}")

    def arr(name):
        value = np.asarray(getattr(posture, name), dtype=float)
        return value[None] if single else value

    return single, arr


def _wheel_values(name: str, value, n: int) -> np.ndarray:
    """``value`` broadcast to (n, 6) finite per-wheel values (a scalar, 6 values in wheel order, or (n, 6))."""
    arr = validation.real_array(value, name, error=StaticsError)
    try:
        return np.broadcast_to(arr, (n, 6))
    except ValueError:
        raise StaticsError(f"{name} must be a scalar, 6 values (wheel order) or (N, 6); got shape "
                           f"{np.shape(value)}") from None


def _per_wheel(name: str, value, n: int) -> np.ndarray:
    arr = _wheel_values(name, value, n)
    if np.any(arr <= 0.0):
        raise StaticsError(f"{name} must be finite and > 0 for every wheel; got {np.asarray(value)!r}")
    return arr


def _wrench(name: str, value, n: int) -> np.ndarray:
    if value is None:
        return np.zeros((n, 6))
    arr = validation.real_array(value, name, error=StaticsError)
    try:
        return np.broadcast_to(arr, (n, 6))
    except ValueError:
        raise StaticsError(f"{name} must be 6 numbers (Fx, Fy, Fz, Mx, My, Mz) in the map frame about the body "
                           f"centre, N and N m, or (N, 6); got shape {np.shape(value)}") from None


def _frames(arr):
    yaw = arr("yaw_rad")
    rot = arr("rotation")
    xpp = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)
    ypp = rot[..., :, 1]
    zpp = np.cross(xpp, ypp)
    return xpp, ypp, zpp


def side_loads(geometry: RoverGeometry, posture, *, wrench=None,
               gravity_m_s2: float = EARTH_GRAVITY_M_S2) -> SideLoads:
    """Input wrench, transverse forces and the body balance (thesis 3.2) for a posture.

    Parameters
    ----------
    geometry : RoverGeometry
    posture : Posture or PostureBatch
    wrench : array_like (6,) or (N, 6), optional
        External wrench on the rover (Fx, Fy, Fz, Mx, My, Mz), map frame, about the body centre, N and N m.
    gravity_m_s2 : float
        Gravity, m/s^2 (Earth by default; ``rover_model.stability.MARS_GRAVITY_M_S2`` for Mars).

    Returns
    -------
    SideLoads
        With a leading batch axis even for a single posture.
    """
    _, arr = _posture_arrays(posture)
    n = arr("body_position_m").shape[0]
    return _side_loads(geometry, arr, _wrench("wrench", wrench, n), gravity_m_s2)


def _side_loads(geometry: RoverGeometry, arr, ext, gravity_m_s2) -> SideLoads:
    g = validation.positive(gravity_m_s2, "gravity_m_s2", error=StaticsError, unit="m/s^2")
    body = arr("body_position_m")
    n = body.shape[0]
    rot = arr("rotation")
    wheels = arr("wheel_centers_m")
    pivots = arr("pivot_positions_m")
    cp = arr("contact_points_m")
    com = rover_center_of_mass(geometry.mass, body, rot, wheels, pivots)
    xpp, ypp, zpp = _frames(arr)
    weight = np.zeros((n, 3))
    weight[:, 2] = -geometry.total_mass_kg * g
    force = weight + ext[:, :3]
    moment = np.cross(com - body, weight) + ext[:, 3:]
    basis = np.stack([xpp, ypp, zpp], 1)                                 # (N, 3 axes, 3)
    f_i = np.einsum("nij,nj->ni", basis, force)
    m_i = np.einsum("nij,nj->ni", basis, moment)
    # In-plane coordinates of the contacts and pivots.
    a = np.einsum("nj,nkj->nk", xpp, cp)
    b = np.einsum("nj,nkj->nk", zpp, cp)
    o_a = np.einsum("nj,nj->n", xpp, body)
    piv_a = np.einsum("nj,nkj->nk", xpp, pivots)
    piv_b = np.einsum("nj,nkj->nk", zpp, pivots)
    # Transverse forces: f_k = Y + X (x_k - x_rear,side), with x_k from the body centre; sum f = -F_y, sum x f = 0.
    x = a - o_a[:, None]
    dx = x - np.repeat(x[:, [0, 3]], 3, axis=1)
    m11, m12 = np.full(n, 6.0), dx.sum(1)
    m21, m22 = x.sum(1), (x * dx).sum(1)
    det = m11 * m22 - m12 * m21
    scale = (np.abs(x).max(1) + 1e-300) ** 2
    if np.any(np.abs(det) <= 1e-9 * scale * 6):
        raise StaticsError("the transverse compliance model (3-8, 3-9) is singular: the contacts are not spread "
                           "along x''")
    rhs1 = -f_i[:, 1]
    y0 = (rhs1 * m22) / det
    xi = (-rhs1 * m21) / det
    lateral = y0[:, None] + xi[:, None] * dx
    # Moments about x'' at each rocker pivot of the lateral forces (3-13, 3-14): m_x = sum (b_k - b_P) f_k.
    mx = np.stack([((b[:, :3] - piv_b[:, [0]]) * lateral[:, :3]).sum(1),
                   ((b[:, 3:] - piv_b[:, [2]]) * lateral[:, 3:]).sum(1)], -1)
    w = geometry.track_width_m
    fx = np.stack([f_i[:, 0] / 2 + m_i[:, 2] / w, f_i[:, 0] / 2 - m_i[:, 2] / w], -1)
    share = (m_i[:, 0] - mx.sum(1)) / w
    fz = np.stack([f_i[:, 2] / 2 - share, f_i[:, 2] / 2 + share], -1)
    my = np.stack([m_i[:, 1] / 2, m_i[:, 1] / 2], -1)
    # The planar problems of both sides.
    pts = np.stack([a, b], -1).reshape(n, 2, 3, 2)
    angles = arr("contact_angles_rad").reshape(n, 2, 3)
    bogie = np.stack([piv_a[:, [1, 3]], piv_b[:, [1, 3]]], -1)
    rocker = np.stack([piv_a[:, [0, 2]], piv_b[:, [0, 2]]], -1)
    sides = PlanarSide(contact_points_m=pts, contact_angles_rad=angles, bogie_pivot_m=bogie,
                       rocker_pivot_m=rocker, wheel_radius_m=geometry.wheel_radius_m)
    return SideLoads(force_x_n=fx, force_z_n=fz, moment_y_nm=my, lateral_forces_n=lateral, input_force_n=f_i,
                     input_moment_nm=m_i, center_of_mass_m=com, sides=sides)


def _check_posture(terrain, posture) -> None:
    if terrain is not None and posture.terrain_fingerprint != terrain.fingerprint:
        raise StaticsError(
            f"the posture was solved on terrain {posture.terrain_fingerprint}, not on this terrain "
            f"({terrain.fingerprint}); solve the posture on the terrain you analyse")


def _single(value):
    return value[0] if isinstance(value, np.ndarray) and value.ndim >= 1 else value


def solve_statics(terrain, geometry: RoverGeometry, posture, *, mu=0.6, objective: str = "power", wrench=None,
                  gravity_m_s2: float = EARTH_GRAVITY_M_S2, motors=None,
                  max_wheel_torque_nm: float | None = None) -> StaticsResult:
    """Static equilibrium of the rover in a posture, with the best wheel torque distribution (thesis 3.2-3.5).

    Parameters
    ----------
    terrain : Terrain
        The terrain the posture was solved on (checked against the posture's fingerprint).
    geometry : RoverGeometry
    posture : Posture or PostureBatch
        A batch gives batched results (rows not solved give NaN and ``feasible`` False).
    mu : float or array_like (6,) or (N, 6)
        Friction coefficient under each wheel (> 0).
    objective : {"power", "traction", "thesis"}
        Torque distribution objective (:func:`rover_model.distribution.torque_distribution`).
    wrench : array_like (6,) or (N, 6), optional
        External wrench (Fx, Fy, Fz, Mx, My, Mz), map frame, about the body centre, N and N m.
    gravity_m_s2 : float
        Gravity, m/s^2.
    motors : sequence of 6 MotorParams, optional
        Wheel motors (wheel order) for the power of 3-41; the lab rover's (:data:`rover_model.motor.FSRL_MOTORS`)
        by default.
    max_wheel_torque_nm : float, optional
        Motor saturation torque at the wheel, N m; ``geometry.max_wheel_torque_nm`` by default.

    Returns
    -------
    StaticsResult

    Raises
    ------
    StaticsError
        For a posture from another terrain, non-positive or non-finite friction, an unknown objective, a bad
        wrench or gravity.
    """
    _check_posture(terrain, posture)
    single, arr = _posture_arrays(posture)
    n = arr("roll_rad").shape[0]
    ok = np.ones(1, dtype=bool) if single else np.asarray(posture.status) == 0
    mu = _per_wheel("mu", mu, n)
    tau_sat = validation.positive(geometry.max_wheel_torque_nm if max_wheel_torque_nm is None else
                                  max_wheel_torque_nm, "max_wheel_torque_nm", error=StaticsError, unit="N m")
    motors = FSRL_MOTORS if motors is None else tuple(motors)
    if len(motors) != 6 or not all(isinstance(m, MotorParams) for m in motors):
        raise StaticsError("motors must be six MotorParams in wheel order")
    weights = motor_power_weights(np.array([m.resistance_ohm for m in motors]),
                                  np.array([m.gear_ratio for m in motors]),
                                  np.array([m.torque_constant_nm_per_a for m in motors]))
    # Unsolved rows of a batch are analysed on a placeholder (the first solved pose) and blanked afterwards.
    idx = np.nonzero(ok)[0]
    if idx.size == 0:
        raise StaticsError("no solved posture in the batch to analyse")
    fill = np.where(ok, np.arange(n), idx[0])
    def arr_ok(name):
        return arr(name)[fill]

    ext = _wrench("wrench", wrench, n)[fill]
    loads = _side_loads(geometry, arr_ok, ext, gravity_m_s2)
    dist = torque_distribution(loads.sides, loads.force_x_n, loads.force_z_n, loads.moment_y_nm,
                               mu=mu[fill].reshape(n, 2, 3), tau_sat_nm=tau_sat, objective=objective,
                               power_weights_w_per_nm2=weights.reshape(2, 3))
    feasible = dist.feasible.all(-1) & ok
    singular = dist.singular.any(-1) & ok
    t = dist.traction_forces_n.reshape(n, 6)
    nn = dist.normal_forces_n.reshape(n, 6)
    lateral = loads.lateral_forces_n
    r = geometry.wheel_radius_m
    xpp, ypp, zpp = _frames(arr_ok)
    alpha = arr_ok("contact_angles_rad")
    tangent = np.cos(alpha)[..., None] * xpp[:, None] + np.sin(alpha)[..., None] * zpp[:, None]
    normal = -np.sin(alpha)[..., None] * xpp[:, None] + np.cos(alpha)[..., None] * zpp[:, None]
    contact = t[..., None] * tangent + nn[..., None] * normal + lateral[..., None] * ypp[:, None]
    body = arr_ok("body_position_m")
    com = loads.center_of_mass_m
    weight = np.zeros((n, 3))
    weight[:, 2] = -geometry.total_mass_kg * float(gravity_m_s2)
    res_f = contact.sum(1) + weight + ext[:, :3]
    res_m = (np.cross(arr_ok("contact_points_m") - body[:, None], contact).sum(1) + np.cross(com - body, weight)
             + ext[:, 3:])
    # A wheel whose normal and traction forces are both at rounding level (an unloaded wheel) has slip ratio 0,
    # as in the distribution's own max_slip_ratio.
    tiny = 1e-9 * geometry.total_mass_kg * float(gravity_m_s2)
    t_clean = np.where(np.abs(np.nan_to_num(t)) <= tiny, 0.0, np.nan_to_num(t))
    n_clean = np.where(np.nan_to_num(nn) <= tiny, 0.0, np.nan_to_num(nn))
    with np.errstate(invalid="ignore", divide="ignore"):
        slips = slip_ratio(t_clean, n_clean, mu[fill])
    slips = np.where(np.isfinite(t), slips, np.nan)
    torques = t * r
    ratios = np.where(np.isfinite(torques), torque_saturation_ratio(np.nan_to_num(torques), tau_sat), np.nan)
    values = dict(
        feasible=feasible, singular=singular, normal_forces_n=nn, traction_forces_n=t,
        lateral_forces_n=np.where(feasible[:, None], lateral, np.nan), wheel_torques_nm=torques,
        contact_forces_n=contact, power_w=np.where(feasible, dist.power_value.sum(-1), np.nan),
        slip_ratios=slips, torque_ratios=ratios,
        max_slip_ratio=np.where(feasible, np.max(dist.max_slip_ratio, -1), np.nan),
        active_constraints=dist.active_constraints & ok[:, None, None],
        conflicting_constraints=dist.conflicting_constraints & ok[:, None, None],
        residual_force_n=res_f, residual_moment_nm=res_m)
    bad = ~feasible
    for key in ("normal_forces_n", "traction_forces_n", "wheel_torques_nm", "contact_forces_n", "slip_ratios",
                "torque_ratios", "residual_force_n", "residual_moment_nm"):
        v = values[key].copy()
        v[bad] = np.nan
        values[key] = v
    if single:
        values = {k: _single(v) for k, v in values.items()}
    return StaticsResult(loads=loads, objective=objective, **values)


def planar_response(geometry: RoverGeometry, posture, torques_nm, *, mu_static=0.6, mu_dynamic=0.5,
                    wrench=None, gravity_m_s2: float = EARTH_GRAVITY_M_S2,
                    wheel_inertia_kgm2=None) -> RoverResponse:
    """Quasi-static response of the rover to given wheel torques (thesis 4.2, both sides, exact slip solution).

    The body load of each side (z'' force and y'' moment) comes from the 3-D analysis of 3.2 (:func:`side_loads`);
    each side is then solved by :func:`rover_model.planar.planar_response`: its normal forces, the x'' force the
    body must supply, and which wheels stick, slip (traction exactly ``mu_dynamic N``) or lose contact.

    Parameters
    ----------
    geometry : RoverGeometry
    posture : Posture or PostureBatch
    torques_nm : array_like (6,) or (N, 6)
        Wheel torques, wheel order, N m (positive drives forward).
    mu_static, mu_dynamic : float or array_like (6,) or (N, 6)
        Static and dynamic friction, ``0 <= mu_dynamic <= mu_static``.
    wrench, gravity_m_s2
        As in :func:`solve_statics`.
    wheel_inertia_kgm2 : float or array_like (6,), optional
        Wheel inertias, kg m^2, for the spin-up of slipping and lifted wheels (4-5).

    Returns
    -------
    RoverResponse
    """
    single, arr = _posture_arrays(posture)
    n = arr("roll_rad").shape[0]
    tau = _wheel_values("torques_nm", torques_nm, n)
    loads = side_loads(geometry, posture, wrench=wrench, gravity_m_s2=gravity_m_s2)

    def per_side(name, value):
        return _wheel_values(name, value, n).reshape(n, 2, 3)

    inertia = None if wheel_inertia_kgm2 is None else per_side("wheel_inertia_kgm2", wheel_inertia_kgm2)
    mu_s, mu_d = per_side("mu_static", mu_static), per_side("mu_dynamic", mu_dynamic)
    if single and compiled_side_response() is not None:
        resp = _one_posture_response(loads, tau.reshape(2, 3), mu_s[0], mu_d[0], None if inertia is None else
                                     inertia[0])
    else:
        resp = _planar_response(loads.sides, tau.reshape(n, 2, 3), loads.force_z_n, loads.moment_y_nm,
                                mu_static=mu_s, mu_dynamic=mu_d, wheel_inertia_kgm2=inertia)
    net = loads.input_force_n[:, 0] - resp.body_force_x_n.sum(-1)
    values = dict(
        normal_forces_n=resp.normal_forces_n.reshape(n, 6), traction_forces_n=resp.traction_forces_n.reshape(n, 6),
        wheel_states=resp.wheel_states.reshape(n, 6),
        wheel_angular_acceleration_rad_s2=None if resp.wheel_angular_acceleration_rad_s2 is None else
        resp.wheel_angular_acceleration_rad_s2.reshape(n, 6),
        side_force_x_n=resp.body_force_x_n, net_force_x_n=net, acceleration_m_s2=net / geometry.total_mass_kg,
        consistent=resp.consistent.all(-1))
    if single:
        values = {k: (_single(v) if v is not None else None) for k, v in values.items()}
    return RoverResponse(loads=loads, **values)


def _one_posture_response(loads: SideLoads, tau, mu_s, mu_d, inertia) -> PlanarResponse:
    """:func:`rover_model.planar.planar_response` of the two sides of one posture (batch shape (1, 2)) by
    :func:`rover_model.planar.planar_response_one` (the compiled side search, the same answers), without the
    batch path's array overhead."""
    sides = loads.sides
    radius = np.broadcast_to(sides.wheel_radius_m, (1, 2))
    out = [planar_response_one(sides.contact_points_m[0, s], sides.contact_angles_rad[0, s],
                               sides.bogie_pivot_m[0, s], sides.rocker_pivot_m[0, s], radius[0, s], tau[s],
                               loads.force_z_n[0, s], loads.moment_y_nm[0, s], mu_s[s], mu_d[s],
                               None if inertia is None else inertia[s]) for s in range(2)]
    return PlanarResponse(
        normal_forces_n=np.array([[o.normal_forces_n for o in out]]),
        traction_forces_n=np.array([[o.traction_forces_n for o in out]]),
        wheel_states=np.array([[o.wheel_states for o in out]], dtype=np.int8),
        wheel_angular_acceleration_rad_s2=None if inertia is None else np.array(
            [[o.wheel_angular_acceleration_rad_s2 for o in out]]),
        body_force_x_n=np.array([[o.body_force_x_n for o in out]]),
        unbalanced_moment_nm=np.array([[o.unbalanced_moment_nm for o in out]]),
        consistent=np.array([[o.consistent for o in out]]), n_consistent=None)


def path_energy(postures: PostureBatch, statics: StaticsResult, speed_m_s: float) -> tuple[float, float]:
    """Distance travelled by the body centre along a sequence of poses and the energy spent (3.5.4).

    The quasi-static torques of each pose are held while the rover moves to the next one at ``speed_m_s``; the
    energy is the power (3-41) integrated over that time (trapezoidal rule over the path).

    Returns
    -------
    (distance_m, energy_j) : tuple of float
    """
    v = validation.positive(speed_m_s, "speed_m_s", error=StaticsError, unit="m/s")
    if not np.all(statics.feasible):
        bad = int(np.argmin(statics.feasible))
        raise StaticsError(f"pose {bad} of the path has no static equilibrium; the energy is not defined")
    steps = np.linalg.norm(np.diff(postures.body_position_m, axis=0), axis=1)
    power = statics.power_w
    energy = float(np.sum((power[1:] + power[:-1]) / 2.0 * steps / v))
    return float(steps.sum()), energy
