"""Body attitude: the yaw-roll-pitch angles of an orientation and the tilt an accelerometer measures.

Conventions are those of :mod:`rover_model.kinematics` (REP 103): the body-to-map rotation is
``R = Rz(yaw) Rx(roll) Ry(pitch)``, the thesis's Euler order (yaw, then roll about the yawed x axis, then pitch
about the rolled y axis); positive roll lifts the left side, positive pitch lowers the nose.

An accelerometer measures the specific force ``f = R^T (a - g_vec)`` in the body frame, with ``g_vec = (0, 0, -g)``
in the map: a body at rest reads ``+g`` along the map's up direction, so ``(0, 0, +g)`` when level. At rest,
``f = g (-sin(pitch) cos(roll), sin(roll), cos(pitch) cos(roll))``, whence (:func:`gravity_tilt_rad`)::

    roll  = atan2(f_y, hypot(f_x, f_z))
    pitch = atan2(-f_x, f_z)

These are exact for the yaw-roll-pitch order of the kinematics (with |roll| < 90 deg); they differ from the more
common yaw-pitch-roll formulas once roll and pitch are both non-zero.  The tilt is that of gravity only when the
body does not accelerate: :class:`GravityFilter` low-passes the specific force (a first-order filter on the
sample times) so that vibration and short accelerations average out, and tells whether the filtered magnitude is
close enough to ``g`` for the tilt to be trusted.  A sustained acceleration (a steady climb that speeds up) still
biases the tilt by about ``atan(a / g)``; the filter cannot tell it from a slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rover_model import validation
from rover_model.errors import RoverModelError
from rover_model.units import STANDARD_GRAVITY_M_S2

__all__ = ["rotation_from_quaternion", "yaw_roll_pitch_rad", "gravity_tilt_rad", "GravityFilter", "Tilt",
           "QUATERNION_NORM_TOLERANCE"]

#: A quaternion is accepted when its norm is within this of 1 (it is then normalised).
QUATERNION_NORM_TOLERANCE = 1e-3


def rotation_from_quaternion(quaternion_xyzw: ArrayLike) -> np.ndarray:
    """The rotation matrix of a unit quaternion.

    Parameters
    ----------
    quaternion_xyzw : array_like, shape (..., 4)
        (x, y, z, w); finite, norm within :data:`QUATERNION_NORM_TOLERANCE` of 1 (normalised before use).

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Body-to-map rotation (columns: the body axes in the map frame).

    Raises
    ------
    RoverModelError
        For a wrong shape, non-finite values or a norm not close to 1.
    """
    q = validation.real_array(quaternion_xyzw, "a quaternion (x, y, z, w)", tail=(4,))
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE):
        raise RoverModelError(
            f"a unit quaternion is required (norm within {QUATERNION_NORM_TOLERANCE} of 1); got norm(s) "
            f"{np.squeeze(norm)!r}.")
    x, y, z, w = np.moveaxis(q / norm, -1, 0)
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[..., 0, 1] = 2.0 * (x * y - z * w)
    r[..., 0, 2] = 2.0 * (x * z + y * w)
    r[..., 1, 0] = 2.0 * (x * y + z * w)
    r[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[..., 1, 2] = 2.0 * (y * z - x * w)
    r[..., 2, 0] = 2.0 * (x * z - y * w)
    r[..., 2, 1] = 2.0 * (y * z + x * w)
    r[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return r


def yaw_roll_pitch_rad(quaternion_xyzw: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Yaw, roll and pitch of an orientation, the inverse of :func:`rover_model.kinematics.rotation_matrix`.

    The yaw and the roll are read from the body's y axis (the rocker pivot axis, ``Rz(yaw) Rx(roll) e_y`` whatever
    the pitch): ``yaw = atan2(-R[0, 1], R[1, 1])``, ``roll = asin(R[2, 1])``; then ``pitch = atan2(-R[2, 0],
    R[2, 2])``.

    Parameters
    ----------
    quaternion_xyzw : array_like, shape (..., 4)
        Body orientation (x, y, z, w), as in :func:`rotation_from_quaternion`.

    Returns
    -------
    yaw_rad, roll_rad, pitch_rad : numpy.ndarray, shape (...)
        ``yaw`` in (-pi, pi], ``roll`` in [-pi/2, pi/2], ``pitch`` in (-pi, pi]; REP 103 signs.
    """
    r = rotation_from_quaternion(quaternion_xyzw)
    yaw = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    roll = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    pitch = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return yaw, roll, pitch


def gravity_tilt_rad(acceleration_m_s2: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch of a body at rest from the specific force its accelerometer measures.

    Parameters
    ----------
    acceleration_m_s2 : array_like, shape (..., 3)
        Specific force in the body frame, m/s^2 (REP 103: ``(0, 0, +g)`` at rest on level ground); finite and
        non-zero.  Only its direction is used.

    Returns
    -------
    roll_rad, pitch_rad : numpy.ndarray, shape (...)
        In the yaw-roll-pitch convention of :mod:`rover_model.kinematics` (see the module docstring):
        ``roll = atan2(f_y, hypot(f_x, f_z))`` in [-pi/2, pi/2], ``pitch = atan2(-f_x, f_z)`` (positive nose down).

    Raises
    ------
    RoverModelError
        For a wrong shape, non-finite values or a zero vector (no direction).
    """
    f = validation.real_array(acceleration_m_s2, "the specific force", tail=(3,), unit="m/s^2")
    fx, fy, fz = np.moveaxis(f, -1, 0)
    if np.any(np.hypot(np.hypot(fx, fy), fz) == 0.0):
        raise RoverModelError("the specific force is zero (free fall); it has no direction to give a tilt.")
    return np.arctan2(fy, np.hypot(fx, fz)), np.arctan2(-fx, fz)


@dataclass(frozen=True)
class Tilt:
    """The tilt a :class:`GravityFilter` reads from its filtered specific force.

    Attributes
    ----------
    roll_rad, pitch_rad : float
        :func:`gravity_tilt_rad` of the filtered specific force.
    acceleration_m_s2 : numpy.ndarray, shape (3,)
        Filtered specific force, body frame, m/s^2.
    magnitude_error_m_s2 : float
        ``|f| - g``, m/s^2: how far the filtered magnitude is from gravity's.
    quasi_static : bool
        Whether ``|magnitude_error_m_s2|`` is within the filter's tolerance: only then is the tilt that of gravity.
    samples : int
        Samples filtered since the last reset.
    """

    roll_rad: float
    pitch_rad: float
    acceleration_m_s2: np.ndarray
    magnitude_error_m_s2: float
    quasi_static: bool
    samples: int


class GravityFilter:
    """First-order low-pass filter of accelerometer samples, giving the tilt of gravity.

    Each sample at time ``t`` moves the filtered value towards it by ``1 - exp(-(t - t_prev) / tau)``; the first
    sample (and any sample older than the previous one, e.g. after a clock reset) restarts the filter at that
    sample.  A sample at the same time as the previous one is ignored.

    Parameters
    ----------
    time_constant_s : float, optional
        ``tau``, s, >= 0 (0: no filtering, the newest sample).  Default 0.5 s.
    gravity_m_s2 : float, optional
        Magnitude of gravity, m/s^2, > 0.  Default standard gravity 9.80665.
    static_tolerance_m_s2 : float, optional
        The tilt counts as that of gravity while ``| |f| - g |`` is at most this, m/s^2, >= 0.  Default 0.5.
    """

    def __init__(self, time_constant_s: float = 0.5, gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
                 static_tolerance_m_s2: float = 0.5) -> None:
        self.time_constant_s = validation.non_negative(time_constant_s, "GravityFilter time_constant_s", unit="s")
        self.gravity_m_s2 = validation.positive(gravity_m_s2, "GravityFilter gravity_m_s2", unit="m/s^2")
        self.static_tolerance_m_s2 = validation.non_negative(static_tolerance_m_s2,
                                                             "GravityFilter static_tolerance_m_s2", unit="m/s^2")
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._value: np.ndarray | None = None
        self._time_s = -math.inf
        self._samples = 0

    def update(self, acceleration_m_s2: ArrayLike, time_s: float) -> np.ndarray:
        """Filter one sample; return the filtered specific force (m/s^2, shape (3,)).

        Parameters
        ----------
        acceleration_m_s2 : array_like, shape (3,)
            Specific force, body frame, m/s^2; finite.
        time_s : float
            Sample time, s; finite.

        Raises
        ------
        RoverModelError
            For a wrong shape or non-finite values (the filter is left unchanged).
        """
        sample = validation.real_vector(acceleration_m_s2, "the specific force", 3, unit="m/s^2")
        t = validation.real(time_s, "the sample time", unit="s")
        if self._value is None or t < self._time_s:
            self._value, self._samples = sample.copy(), 1
        elif t > self._time_s:
            tau = self.time_constant_s
            gain = 1.0 if tau == 0.0 else -math.expm1(-(t - self._time_s) / tau)
            self._value = self._value + gain * (sample - self._value)
            self._samples += 1
        else:
            return self._value.copy()
        self._time_s = t
        return self._value.copy()

    def tilt(self) -> Tilt | None:
        """The tilt of the filtered specific force; None before the first sample or when it is zero."""
        if self._value is None or not np.any(self._value):
            return None
        roll, pitch = gravity_tilt_rad(self._value)
        error = float(np.linalg.norm(self._value)) - self.gravity_m_s2
        return Tilt(roll_rad=float(roll), pitch_rad=float(pitch), acceleration_m_s2=self._value.copy(),
                    magnitude_error_m_s2=error, quasi_static=abs(error) <= self.static_tolerance_m_s2,
                    samples=self._samples)
