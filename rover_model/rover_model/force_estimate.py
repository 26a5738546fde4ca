"""The wheel-ground forces of a posture for measured wheel torques, and the thesis's measures of them.

For a posture on the terrain and the torques the six motors deliver, :func:`estimate_forces` gives what thesis
3.5 and 4.2 evaluate: the quasi-static response (:func:`rover_model.statics.planar_response`, both sides, static
and dynamic friction: normal forces ``N_i``, traction forces ``T_i``, wheel states), the lateral forces of the
transverse compliance model of 3.2.3 (the response's ``SideLoads``, spread over all six wheels whatever their
state), the slip ratio ``|T_i| / (mu_static N_i)`` (3-48: the share of the static friction the wheel uses; a
slipping wheel carries ``mu_dynamic N_i``, so its state, not its ratio, tells that it slips), the torque
saturation ratio ``|tau_i| / tau_sat`` (3-47, ``tau_sat = geometry.max_wheel_torque_nm``), the force-angle
stability margin with top-heaviness (3-46: 1 on flat ground, 0 at tip-over), the support margin (3-43) and the
winding power of the motors for the torques (3-38 to 3-41).  The force estimator node publishes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rover_model.distribution import slip_ratio, torque_saturation_ratio
from rover_model.errors import StaticsError
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import Posture
from rover_model.motor import FSRL_MOTORS, power_for_output_torques_w
from rover_model.stability import EARTH_GRAVITY_M_S2, stability_margin
from rover_model.statics import planar_response

__all__ = ["SLIP_RATIO_CAP", "ForceEstimate", "estimate_forces", "capped_slip_ratios", "motor_power_w"]

#: Slip ratio reported for a wheel asked to carry traction at no load (the ratio is unbounded there).
SLIP_RATIO_CAP = 1e3


@dataclass(frozen=True)
class ForceEstimate:
    """Forces, ratios, stability and power of the rover for measured wheel torques (arrays in wheel order).

    Attributes
    ----------
    normal_forces_n, traction_forces_n, lateral_forces_n : ndarray (6,)
        N_i, T_i (forward positive) and the lateral force (along y'', left positive), N.
    drive_torques_nm : ndarray (6,)
        The measured wheel torques, N m.
    wheel_states : ndarray of int (6,)
        :class:`rover_model.planar.WheelState` values.
    slip_ratios : ndarray (6,)
        ``|T_i| / (mu_static N_i)`` (3-48); 0 for an unloaded wheel without traction, :data:`SLIP_RATIO_CAP` for
        one with traction.
    torque_ratios : ndarray (6,)
        ``|tau_i| / tau_sat`` (3-47).
    consistent : bool
        Both sides found a consistent contact state (else the least-violation answer is reported).
    net_force_x_n : float
        Net force along x'' on the rover; positive accelerates it forward, N.
    stability_margin : float
        Force-angle margin with top-heaviness (3-46).
    support_margin : float
        Support polygon margin (3-43).
    motor_power_w : ndarray (6,)
        Winding power of each motor, W.
    power_w : float
        Their sum, W.
    """

    normal_forces_n: np.ndarray
    traction_forces_n: np.ndarray
    lateral_forces_n: np.ndarray
    drive_torques_nm: np.ndarray
    wheel_states: np.ndarray
    slip_ratios: np.ndarray
    torque_ratios: np.ndarray
    consistent: bool
    net_force_x_n: float
    stability_margin: float
    support_margin: float
    motor_power_w: np.ndarray
    power_w: float


def capped_slip_ratios(traction_forces_n, normal_forces_n, mu_static: float, zero_force_n: float) -> np.ndarray:
    """Slip ratios ``|T_i| / (mu_static N_i)`` (3-48, :func:`rover_model.distribution.slip_ratio`), capped.

    Forces at or below ``zero_force_n`` count as zero: a wheel with no more normal force is unloaded, and its
    ratio is 0 without traction and :data:`SLIP_RATIO_CAP` with traction; no ratio exceeds the cap.

    Parameters
    ----------
    traction_forces_n, normal_forces_n : array_like, shape (6,)
        ``T_i`` and ``N_i``, N (finite).
    mu_static : float
        Static friction coefficient (> 0).
    zero_force_n : float
        Largest force that counts as zero, N (>= 0).

    Returns
    -------
    ndarray (6,)
        In ``[0, SLIP_RATIO_CAP]``.
    """
    traction = np.asarray(traction_forces_n, dtype=np.float64)
    normal = np.asarray(normal_forces_n, dtype=np.float64)
    loaded = normal > zero_force_n
    ratio = slip_ratio(np.where(loaded | (np.abs(traction) > zero_force_n), traction, 0.0),
                       np.where(loaded, normal, 0.0), mu_static)
    return np.minimum(np.abs(ratio), SLIP_RATIO_CAP)


def motor_power_w(torques_nm, motors=FSRL_MOTORS) -> np.ndarray:
    """Winding power of each wheel motor for its output torque (3-38 to 3-41), W, shape (6,).

    Parameters
    ----------
    torques_nm : array_like, shape (6,)
        Wheel output torques, N m, wheel order.
    motors : sequence of 6 rover_model.motor.MotorParams
        Wheel motors (the lab rover's by default).
    """
    return np.asarray(power_for_output_torques_w(motors, torques_nm), dtype=np.float64)


def estimate_forces(geometry: RoverGeometry, posture: Posture, torques_nm, *, mu_static: float,
                    mu_dynamic: float, margins=None, motors=FSRL_MOTORS) -> ForceEstimate:
    """Quasi-static forces and the thesis's evaluation measures for measured wheel torques (module docstring).

    Parameters
    ----------
    geometry : rover_model.geometry.RoverGeometry
    posture : rover_model.kinematics.Posture
    torques_nm : array_like, shape (6,)
        Measured wheel output torques, N m, wheel order (positive drives forward).
    mu_static, mu_dynamic : float
        Friction coefficients, ``0 <= mu_dynamic <= mu_static``, ``mu_static > 0``.
    margins : rover_model.stability.StabilityMargins, optional
        ``stability_margin(posture, geometry)`` if already computed (it depends on the posture only).
    motors : sequence of 6 rover_model.motor.MotorParams
        Wheel motors for the power (the lab rover's by default).

    Returns
    -------
    ForceEstimate

    Raises
    ------
    rover_model.errors.StaticsError
        For invalid torques or friction, or non-finite forces (a singular configuration).
    """
    tau = np.asarray(torques_nm, dtype=np.float64)
    response = planar_response(geometry, posture, tau, mu_static=mu_static, mu_dynamic=mu_dynamic)
    normal = np.asarray(response.normal_forces_n, dtype=np.float64)
    traction = np.asarray(response.traction_forces_n, dtype=np.float64)
    lateral = np.asarray(response.loads.lateral_forces_n, dtype=np.float64)[0]
    if not (np.all(np.isfinite(normal)) and np.all(np.isfinite(traction)) and np.all(np.isfinite(lateral))):
        raise StaticsError("the quasi-static response has non-finite forces (a singular configuration of the "
                           "rocker-bogie, B-8/B-9); no estimate at this posture")
    # Forces below a billionth of the weight are numerical zeros: such a wheel is unloaded, or carries no traction.
    slip = capped_slip_ratios(traction, normal, mu_static, 1e-9 * geometry.total_mass_kg * EARTH_GRAVITY_M_S2)
    if margins is None:
        margins = stability_margin(posture, geometry)
    power = motor_power_w(tau, motors)
    return ForceEstimate(
        normal_forces_n=normal, traction_forces_n=traction, lateral_forces_n=lateral, drive_torques_nm=tau.copy(),
        wheel_states=np.asarray(response.wheel_states, dtype=int), slip_ratios=slip,
        torque_ratios=torque_saturation_ratio(tau, geometry.max_wheel_torque_nm),
        consistent=bool(response.consistent), net_force_x_n=float(response.net_force_x_n),
        stability_margin=float(margins.force_angle_margin), support_margin=float(margins.support_margin),
        motor_power_w=power, power_w=float(power.sum()))
