"""rover_model.pose_tracking: the posture of each new body pose, solved once, as solve_posture_at_body solves it."""

import numpy as np
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.body_pose import solve_posture_at_body
from rover_model.geometry import preset
from rover_model.kinematics import quaternion_xyzw, rotation_matrix, solve_posture
from rover_model.pose_tracking import PoseTracker


def test_tracks_the_body_pose_and_solves_only_what_changed():
    g = preset("fsrl")
    slope = terrain_mod.slope(np.radians(18.0), length_m=1.5, width_m=1.2, spacing_m=0.05)
    truth = solve_posture(slope, g, 0.6, 0.5, 0.3)
    tracker = PoseTracker(g)
    assert tracker.posture is None and tracker.fault == ""
    assert tracker.update(slope, truth.body_position_m, truth.quaternion_xyzw)
    expected = solve_posture_at_body(slope, g, *truth.body_position_m[:2], 0.3).posture
    assert_allclose(tracker.posture.wheel_centers_m, expected.wheel_centers_m, rtol=0, atol=1e-12)
    assert_allclose(tracker.posture.wheel_centers_m, truth.wheel_centers_m, atol=1e-9)
    assert not tracker.update(slope, truth.body_position_m, truth.quaternion_xyzw)   # the same pose: no solve
    assert tracker.solves == 1
    assert tracker.update(slope, truth.body_position_m, truth.quaternion_xyzw, "plane")   # a new contact model
    assert tracker.solves == 2 and tracker.posture is not None
    assert tracker.update(slope, [5.0, 0.5, 0.0], quaternion_xyzw(rotation_matrix(0.3, 0.0, 0.0)))
    assert tracker.posture is None and tracker.fault.startswith("posture off the map: ")
