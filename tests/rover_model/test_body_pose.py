"""The posture at a body position: the inverse of the kinematics' wheel pose (rover_model.body_pose).

The oracle is :func:`rover_model.kinematics.solve_posture` itself: a posture solved at a right middle wheel
position puts the body somewhere; asked for that body position, :func:`solve_posture_at_body` must give the
posture back.  The course is the ``step_then_slope`` of ``terrain_server`` (a 3 in step, then an 18 degree slope)
for the laboratory rover.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.body_pose import (BODY_ACCEPT_M, BODY_TOLERANCE_M, CONTACT_MODELS, heading_rotation,
                                   solve_posture_at_body)
from rover_model.errors import OffMapError, PostureError
from rover_model.geometry import preset
from rover_model.kinematics import DEFAULT_TOLERANCE_M, solve_posture

ORACLE_TOL = 1e-9   # m and rad: the body matches to BODY_TOLERANCE_M, the posture follows


@pytest.fixture(scope="module")
def course():
    """The laboratory rover and the step-then-slope course (1.16 m wide, 2.5 cm grid)."""
    geometry = preset("fsrl")
    terrain = terrain_mod.step_then_slope(approach_length_m=0.6, width_m=max(1.0, 4 * geometry.track_width_m),
                                          spacing_m=0.025)
    return geometry, terrain


def _assert_same_posture(got, ref):
    assert_allclose([got.x_m, got.y_m], [ref.x_m, ref.y_m], atol=ORACLE_TOL, rtol=0)
    assert_allclose(got.body_position_m, ref.body_position_m, atol=ORACLE_TOL, rtol=0)
    assert_allclose(got.suspension_angles_rad, ref.suspension_angles_rad, atol=ORACLE_TOL, rtol=0)
    assert_allclose([got.roll_rad, got.pitch_rad], [ref.roll_rad, ref.pitch_rad], atol=ORACLE_TOL, rtol=0)


def test_contact_models_are_the_kinematics():
    assert set(CONTACT_MODELS) == set(DEFAULT_TOLERANCE_M)


def test_heading_rotation_turns_forward_into_the_heading():
    assert_allclose(heading_rotation(0.0), np.eye(2), atol=0)
    assert_allclose(heading_rotation(math.pi / 2) @ [1.0, 0.0], [0.0, 1.0], atol=1e-16)
    assert_allclose(heading_rotation(0.3) @ [2.0, 1.0],
                    [2.0 * math.cos(0.3) - math.sin(0.3), 2.0 * math.sin(0.3) + math.cos(0.3)], atol=1e-15)


def test_inverts_solve_posture_along_the_course(course):
    geometry, terrain = course
    offset = None
    for x in (0.30, 0.50, 0.55, 0.60, 0.80, 1.10):
        for yaw in (0.0, 0.05):
            ref = solve_posture(terrain, geometry, x, 0.30, yaw)
            got = solve_posture_at_body(terrain, geometry, *ref.body_position_m[:2], yaw, offset_guess_m=offset)
            offset = got.offset_m
            assert got.body_residual_m <= BODY_TOLERANCE_M
            _assert_same_posture(got.posture, ref)
            # The offset is the body minus the wheel, in the heading frame.
            assert_allclose(heading_rotation(yaw) @ got.offset_m, ref.body_position_m[:2] - [x, 0.30],
                            atol=ORACLE_TOL, rtol=0)


@pytest.mark.parametrize("contact", CONTACT_MODELS)
def test_flat_ground_is_one_solve_at_the_nominal_offset(course, contact):
    geometry, terrain = course
    yaw = 0.7
    got = solve_posture_at_body(terrain, geometry, 0.25, 0.40, yaw, contact=contact)   # on the flat approach
    assert got.solves == 1 and got.body_residual_m < 1e-15
    assert_allclose(got.offset_m, geometry.body_center_nominal_m()[:2], atol=1e-12)
    wheel = np.array([0.25, 0.40]) - heading_rotation(yaw) @ geometry.body_center_nominal_m()[:2]
    assert_allclose([got.posture.x_m, got.posture.y_m], wheel, atol=1e-12, rtol=0)


def test_the_guess_chooses_among_postures_that_share_a_body_position(course):
    # While the front wheels climb the step, the body moves back as the wheels advance (between wheel x 0.412 m
    # and 0.426 m): three wheel positions put the body at the place of the wheel at 0.418 m.
    geometry, terrain = course
    ref = solve_posture(terrain, geometry, 0.418, 0.30, 0.0)
    body = ref.body_position_m[:2]
    ref_offset = body - [0.418, 0.30]
    found = {}
    for name, guess in (("nominal", None), ("reference", ref_offset), ("ahead", (-0.2, 0.1451))):
        got = solve_posture_at_body(terrain, geometry, *body, 0.0, offset_guess_m=guess)
        assert got.body_residual_m <= BODY_TOLERANCE_M, name
        _assert_same_posture(got.posture, solve_posture(terrain, geometry, got.posture.x_m, got.posture.y_m, 0.0))
        found[name] = got.posture.x_m
    assert found["reference"] == pytest.approx(0.418, abs=ORACLE_TOL)
    assert found["nominal"] < 0.412 and found["ahead"] > 0.426, found


def test_the_scan_finds_the_posture_when_the_iterations_run_out(course):
    # With three solves per iteration, neither guess converges where the front wheels are on the step's face:
    # the wheel positions along the heading are solved together and the iteration restarts from a crossing.
    geometry, terrain = course
    ref = solve_posture(terrain, geometry, 0.46, 0.30, 0.0)
    got = solve_posture_at_body(terrain, geometry, *ref.body_position_m[:2], 0.0, max_solves=3)
    scan = 2 * math.ceil(0.5 * geometry.wheelbase_m / (0.1 * geometry.wheel_radius_m)) + 1
    assert got.solves >= scan
    assert got.body_residual_m <= BODY_ACCEPT_M
    assert_allclose([got.posture.x_m, got.posture.y_m], [0.46, 0.30], atol=1e-6, rtol=0)


def test_refusals(course):
    geometry, terrain = course
    with pytest.raises(OffMapError):
        solve_posture_at_body(terrain, geometry, 5.0, 0.40, 0.0)
    for args, name in (((math.nan, 0.4, 0.0), "body_x_m"), ((0.3, math.inf, 0.0), "body_y_m"),
                       ((0.3, 0.4, math.nan), "yaw_rad")):
        with pytest.raises(PostureError, match=f"{name} must be finite"):
            solve_posture_at_body(terrain, geometry, *args)


def test_a_warm_start_follows_the_rover(course):
    """Given the previous posture the solves start from it: the same postures to the closure tolerance."""
    geometry, terrain = course
    previous = None
    for x in np.linspace(0.5, 0.62, 25):       # onto the step
        ref = solve_posture(terrain, geometry, x, 0.30, 0.02)
        got = solve_posture_at_body(terrain, geometry, *ref.body_position_m[:2], 0.02, previous=previous,
                                    offset_guess_m=None if previous is None else got.offset_m)
        assert got.body_residual_m <= BODY_TOLERANCE_M
        assert_allclose(got.posture.wheel_centers_m, ref.wheel_centers_m, atol=2e-8, rtol=0)
        assert_allclose(got.posture.suspension_angles_rad, ref.suspension_angles_rad, atol=2e-7, rtol=0)
        previous = got.posture
