"""Conversions between the thesis's customary units and SI.

The thesis quotes motor data in ounce-force inches (oz-in), revolutions per
minute (rpm) and inches.  The rest of the code base is SI only; these
conversions are applied once, where published numbers enter the code (motor
presets, geometry presets, plots for comparison with the thesis).

Every factor is built from exact definitions:

* avoirdupois ounce: 0.028349523125 kg (international yard and pound, 1959);
* standard gravity: 9.80665 m/s^2 (CGPM 1901), so 1 ozf = 0.27801385095378 N;
* inch: 0.0254 m;
* revolution: 2 pi rad, minute: 60 s.

Hence 1 oz-in = 0.028349523125 * 9.80665 * 0.0254 N m = 7.0615518142e-3 N m.

Every function accepts a float or an array (any shape) and returns the same
kind: a Python float for a scalar input, a new ``float64`` array otherwise.
Non-finite inputs are rejected with :class:`~rover_model.errors.RoverModelError`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from rover_model import validation

__all__ = [
    "OUNCE_MASS_KG",
    "STANDARD_GRAVITY_M_S2",
    "OZF_TO_N",
    "INCH_TO_M",
    "OZ_IN_TO_NM",
    "RPM_TO_RAD_S",
    "OZ_IN_PER_RPM_TO_NM_S_PER_RAD",
    "ozf_to_n",
    "n_to_ozf",
    "inch_to_m",
    "m_to_inch",
    "oz_in_to_nm",
    "nm_to_oz_in",
    "rpm_to_rad_s",
    "rad_s_to_rpm",
    "oz_in_per_rpm_to_nm_s_per_rad",
    "nm_s_per_rad_to_oz_in_per_rpm",
]

#: Mass of one avoirdupois ounce, kg (exact).
OUNCE_MASS_KG: float = 0.028349523125
#: Standard acceleration of gravity, m/s^2 (exact).
STANDARD_GRAVITY_M_S2: float = 9.80665
#: One ounce-force in newtons.
OZF_TO_N: float = OUNCE_MASS_KG * STANDARD_GRAVITY_M_S2
#: One inch in metres (exact).
INCH_TO_M: float = 0.0254
#: One ounce-force inch in newton metres.
OZ_IN_TO_NM: float = OZF_TO_N * INCH_TO_M
#: One revolution per minute in radians per second.
RPM_TO_RAD_S: float = 2.0 * math.pi / 60.0
#: One oz-in per rpm (a viscous friction coefficient) in N m s/rad.
OZ_IN_PER_RPM_TO_NM_S_PER_RAD: float = OZ_IN_TO_NM / RPM_TO_RAD_S


def _scaled(value: ArrayLike, factor: float, what: str) -> float | np.ndarray:
    """Return ``value * factor`` after checking that ``value`` is finite."""
    result = validation.real_array(value, what) * factor
    if result.ndim == 0:
        return float(result)
    return result


def ozf_to_n(force_ozf: ArrayLike) -> float | np.ndarray:
    """Convert ounce-force to newtons.

    Parameters
    ----------
    force_ozf : float or array_like, any shape
        Force in ozf.

    Returns
    -------
    float or numpy.ndarray
        Force in N, same shape.
    """
    return _scaled(force_ozf, OZF_TO_N, "force in ozf")


def n_to_ozf(force_n: ArrayLike) -> float | np.ndarray:
    """Convert newtons to ounce-force (inverse of :func:`ozf_to_n`)."""
    return _scaled(force_n, 1.0 / OZF_TO_N, "force in N")


def inch_to_m(length_in: ArrayLike) -> float | np.ndarray:
    """Convert inches to metres.

    Parameters
    ----------
    length_in : float or array_like, any shape
        Length in inches.

    Returns
    -------
    float or numpy.ndarray
        Length in m, same shape.
    """
    return _scaled(length_in, INCH_TO_M, "length in inches")


def m_to_inch(length_m: ArrayLike) -> float | np.ndarray:
    """Convert metres to inches (inverse of :func:`inch_to_m`)."""
    return _scaled(length_m, 1.0 / INCH_TO_M, "length in m")


def oz_in_to_nm(torque_oz_in: ArrayLike) -> float | np.ndarray:
    """Convert a torque from ounce-force inches to newton metres.

    Also converts a torque constant from oz-in/A to N m/A (the ampere is common).

    Parameters
    ----------
    torque_oz_in : float or array_like, any shape
        Torque in oz-in.

    Returns
    -------
    float or numpy.ndarray
        Torque in N m, same shape.
    """
    return _scaled(torque_oz_in, OZ_IN_TO_NM, "torque in oz-in")


def nm_to_oz_in(torque_nm: ArrayLike) -> float | np.ndarray:
    """Convert a torque from newton metres to ounce-force inches (inverse of :func:`oz_in_to_nm`)."""
    return _scaled(torque_nm, 1.0 / OZ_IN_TO_NM, "torque in N m")


def rpm_to_rad_s(speed_rpm: ArrayLike) -> float | np.ndarray:
    """Convert an angular speed from revolutions per minute to rad/s.

    Parameters
    ----------
    speed_rpm : float or array_like, any shape
        Angular speed in rpm.

    Returns
    -------
    float or numpy.ndarray
        Angular speed in rad/s, same shape.
    """
    return _scaled(speed_rpm, RPM_TO_RAD_S, "speed in rpm")


def rad_s_to_rpm(speed_rad_s: ArrayLike) -> float | np.ndarray:
    """Convert an angular speed from rad/s to rpm (inverse of :func:`rpm_to_rad_s`)."""
    return _scaled(speed_rad_s, 1.0 / RPM_TO_RAD_S, "speed in rad/s")


def oz_in_per_rpm_to_nm_s_per_rad(damping_oz_in_per_rpm: ArrayLike) -> float | np.ndarray:
    """Convert a viscous friction coefficient from oz-in/rpm to N m s/rad.

    Parameters
    ----------
    damping_oz_in_per_rpm : float or array_like, any shape
        Viscous coefficient in oz-in per rpm.

    Returns
    -------
    float or numpy.ndarray
        Viscous coefficient in N m per (rad/s), same shape.
    """
    return _scaled(damping_oz_in_per_rpm, OZ_IN_PER_RPM_TO_NM_S_PER_RAD, "viscous coefficient in oz-in/rpm")


def nm_s_per_rad_to_oz_in_per_rpm(damping_nm_s_per_rad: ArrayLike) -> float | np.ndarray:
    """Convert a viscous friction coefficient from N m s/rad to oz-in/rpm."""
    return _scaled(
        damping_nm_s_per_rad, 1.0 / OZ_IN_PER_RPM_TO_NM_S_PER_RAD, "viscous coefficient in N m s/rad"
    )
