"""rover_model.odometry: the map pose of an odometry pose, given the odom frame's pose in map."""

import math

from numpy.testing import assert_allclose

from rover_model.kinematics import quaternion_xyzw, rotation_matrix
from rover_model.odometry import map_pose_from_odometry


def test_map_pose_from_odometry():
    q = quaternion_xyzw(rotation_matrix(0.3, 0.1, -0.2))
    assert_allclose(map_pose_from_odometry([1.0, 2.0, 0.5], q, [0.0, 0.0, 0.0]), (1.0, 2.0, 0.3), atol=1e-15)
    # odom turned by pi/2 and moved to (1, -1) in map: odom (1, 2) is map (1 - 2, -1 + 1).
    assert_allclose(map_pose_from_odometry([1.0, 2.0, 0.0], q, [1.0, -1.0, math.pi / 2]),
                    (-1.0, 0.0, 0.3 + math.pi / 2), atol=1e-15)
    # The heading wraps to [-pi, pi].
    assert_allclose(map_pose_from_odometry([0.0, 0.0, 0.0], quaternion_xyzw(rotation_matrix(3.0, 0, 0)),
                                           [0.0, 0.0, 1.0])[2], 4.0 - 2 * math.pi, atol=1e-15)
