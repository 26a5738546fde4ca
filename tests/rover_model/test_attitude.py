"""rover_model.attitude: yaw-roll-pitch of an orientation, gravity tilt, and the accelerometer low-pass filter."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.attitude import GravityFilter, gravity_tilt_rad, rotation_from_quaternion, yaw_roll_pitch_rad
from rover_model.errors import RoverModelError
from rover_model.kinematics import quaternion_xyzw, rotation_matrix
from rover_model.units import STANDARD_GRAVITY_M_S2 as G

ANGLES = [(0.0, 0.0, 0.0), (0.7, 0.3, -0.4), (-2.5, -0.6, 0.9), (3.0, 0.05, 1.4), (1.0, 1.2, -2.0)]


@pytest.mark.parametrize("yaw, roll, pitch", ANGLES)
def test_yaw_roll_pitch_inverts_the_kinematics_rotation(yaw, roll, pitch):
    r = rotation_matrix(yaw, roll, pitch)
    q = quaternion_xyzw(r)
    assert_allclose(rotation_from_quaternion(q), r, atol=1e-15)
    assert_allclose(yaw_roll_pitch_rad(q), (yaw, roll, pitch), atol=1e-14)


def test_yaw_roll_pitch_batches():
    yaw, roll, pitch = (np.array(v) for v in zip(*ANGLES))
    q = quaternion_xyzw(rotation_matrix(yaw, roll, pitch))
    out = yaw_roll_pitch_rad(q)
    assert all(v.shape == (len(ANGLES),) for v in out)
    assert_allclose(out, (yaw, roll, pitch), atol=1e-14)


@pytest.mark.parametrize("yaw, roll, pitch", ANGLES)
def test_gravity_tilt_of_a_body_at_rest(yaw, roll, pitch):
    # At rest the accelerometer reads +g along the map's up axis, expressed in the body frame.
    f = rotation_matrix(yaw, roll, pitch).T @ [0.0, 0.0, G]
    got_roll, got_pitch = gravity_tilt_rad(f)
    if abs(pitch) <= math.pi / 2:
        assert_allclose((got_roll, got_pitch), (roll, pitch), atol=1e-14)
    else:   # beyond 90 deg pitch the body is upside down: the same gravity direction as (roll, pitch) folded
        assert_allclose(rotation_matrix(0.0, got_roll, got_pitch).T @ [0, 0, G], f, atol=1e-12)


def test_gravity_tilt_signs_rep103():
    # Level: (0, 0, +g).  Nose down (positive pitch): gravity's reaction tilts towards -x in the body.
    assert_allclose(gravity_tilt_rad([0.0, 0.0, G]), (0.0, 0.0), atol=0)
    assert_allclose(gravity_tilt_rad([-G * math.sin(0.2), 0.0, G * math.cos(0.2)]), (0.0, 0.2), atol=1e-15)
    # Left side up (positive roll): the reaction has a +y body component.
    assert_allclose(gravity_tilt_rad([0.0, G * math.sin(0.1), G * math.cos(0.1)]), (0.1, 0.0), atol=1e-15)
    # Only the direction counts (Mars gravity, batch shape kept).
    out = gravity_tilt_rad(np.array([[0.0, 0.0, 3.71], [0.0, 0.0, 20.0]]))
    assert out[0].shape == (2,) and np.all(out[0] == 0.0)


def test_yaw_roll_pitch_order_differs_from_yaw_pitch_roll():
    # With both roll and pitch the kinematics' order (roll, then pitch about the rolled y axis) matters:
    # the common yaw-pitch-roll formula atan2(f_y, f_z) gives another roll.
    roll, pitch = 0.3, 0.5
    f = rotation_matrix(0.0, roll, pitch).T @ [0, 0, G]
    assert_allclose(gravity_tilt_rad(f), (roll, pitch), atol=1e-15)
    assert abs(math.atan2(f[1], f[2]) - roll) > 0.03


@pytest.mark.parametrize("bad", [[0, 0], [0, 0, math.nan], [0.0, 0.0, 0.0], "up"])
def test_gravity_tilt_refuses(bad):
    with pytest.raises(RoverModelError):
        gravity_tilt_rad(bad)


@pytest.mark.parametrize("bad", [[0, 0, 0, 0.5], [0, 0, 1], [math.nan, 0, 0, 1]])
def test_quaternion_refused(bad):
    with pytest.raises(RoverModelError):
        yaw_roll_pitch_rad(bad)


def test_gravity_filter_first_order_response():
    f = GravityFilter(time_constant_s=0.5)
    assert f.tilt() is None
    level, tilted = np.array([0.0, 0.0, G]), np.array([-G * math.sin(0.2), 0.0, G * math.cos(0.2)])
    assert_allclose(f.update(level, 10.0), level)   # the first sample starts the filter
    out = f.update(tilted, 10.5)                      # one time constant later: 1 - 1/e of the way
    assert_allclose(out, level + (1.0 - math.exp(-1.0)) * (tilted - level), rtol=0, atol=1e-12)
    assert_allclose(f.update(tilted, 10.5), out, atol=0)   # same time: ignored
    for k in range(1, 41):
        f.update(tilted, 10.5 + 0.1 * k)            # 4 s more: 8 time constants
    tilt = f.tilt()
    assert_allclose(tilt.pitch_rad, 0.2, atol=0.2 * math.exp(-8.0) * 1.01)
    assert tilt.samples == 42 and tilt.quasi_static
    assert_allclose(tilt.magnitude_error_m_s2, 0.0, atol=1e-3)


def test_gravity_filter_restart_unfiltered_and_quasi_static():
    f = GravityFilter(time_constant_s=0.0, static_tolerance_m_s2=0.5)
    f.update([0.0, 0.0, G], 1.0)
    assert_allclose(f.update([0.0, 0.0, G + 2.0], 1.1), [0.0, 0.0, G + 2.0])   # no filtering
    assert not f.tilt().quasi_static and f.tilt().magnitude_error_m_s2 == pytest.approx(2.0)
    f.update([0.0, 0.0, G + 0.4], 0.5)              # an older stamp restarts at the sample
    assert f.tilt().samples == 1 and f.tilt().quasi_static
    f.reset()
    assert f.tilt() is None


@pytest.mark.parametrize("kwargs", [dict(time_constant_s=-1.0), dict(gravity_m_s2=0.0),
                                    dict(static_tolerance_m_s2=math.nan)])
def test_gravity_filter_refuses_parameters(kwargs):
    with pytest.raises(RoverModelError):
        GravityFilter(**kwargs)


def test_gravity_filter_refuses_samples_and_keeps_its_state():
    f = GravityFilter()
    f.update([0.0, 0.0, G], 0.0)
    for sample, t in [([0.0, math.nan, G], 1.0), ([0.0, G], 1.0), ([[0.0, 0.0, G]], 1.0), ([0.0, 0.0, G], math.inf)]:
        with pytest.raises(RoverModelError):
            f.update(sample, t)
    assert f.tilt().samples == 1
