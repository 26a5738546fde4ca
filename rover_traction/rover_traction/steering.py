"""Skid steering: the desired wheel speeds of a body velocity command.

A rocker-bogie rover without steered wheels turns by driving its sides at different speeds.  For a body forward
speed ``v`` and yaw rate ``w`` (REP 103: x forward, y left, positive ``w`` turns left) each wheel of a side rolls
at the speed of that side's track, the body's velocity at ``y = -+ b / 2``: ``v + w b / 2`` on the right (the
outer side of a left turn) and ``v - w b / 2`` on the left, for a track width ``b``; its angular speed is that over
the wheel radius ``r``.  The traction controller node turns ``/cmd_vel`` into its controllers' desired speeds with it.
"""

from __future__ import annotations

import numpy as np

from rover_model.geometry import RoverGeometry
from rover_model.kinematics import WHEEL_NAMES

__all__ = ["RIGHT_WHEELS", "desired_wheel_speeds"]

#: True for the right-side wheels, in wheel order (:data:`rover_model.kinematics.WHEEL_NAMES`).
RIGHT_WHEELS: np.ndarray = np.array([name.endswith("_right") for name in WHEEL_NAMES])
RIGHT_WHEELS.setflags(write=False)


def desired_wheel_speeds(speed_m_s: float, yaw_rate_rad_s: float, geometry: RoverGeometry) -> np.ndarray:
    """Skid-steering wheel speeds for a body velocity (REP 103: x forward, positive yaw rate turns left).

    Parameters
    ----------
    speed_m_s : float
        Forward speed of the body, m/s.
    yaw_rate_rad_s : float
        Yaw rate about +z, rad/s.
    geometry : RoverGeometry
        Gives the track width ``b`` and the wheel radius ``r``, m.

    Returns
    -------
    numpy.ndarray, shape (6,)
        Wheel angular speeds, rad/s, wheel order: ``(v + w b / 2) / r`` on the right wheels,
        ``(v - w b / 2) / r`` on the left wheels.
    """
    half_track_m = 0.5 * geometry.track_width_m
    right = (speed_m_s + yaw_rate_rad_s * half_track_m) / geometry.wheel_radius_m
    left = (speed_m_s - yaw_rate_rad_s * half_track_m) / geometry.wheel_radius_m
    return np.where(RIGHT_WHEELS, right, left)
