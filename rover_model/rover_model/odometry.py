"""The body's pose in the map frame from an odometry pose and the odometry frame's pose in the map.

Wheel odometry gives the pose of ``base_link`` in the continuous ``odom`` frame (REP 105); the posture is solved
in ``map``.  Only the position (x, y) and the heading (yaw, in the kinematics' yaw-roll-pitch order) are carried
over: height, roll, pitch and the suspension follow from the terrain.
"""

from __future__ import annotations

import math

import numpy as np

from rover_model.attitude import yaw_roll_pitch_rad
from rover_model.body_pose import heading_rotation

__all__ = ["map_pose_from_odometry"]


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
