"""rover_model.health: the wheel and rover levels follow the thresholds of the force estimate."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.force_estimate import estimate_forces
from rover_model.geometry import preset
from rover_model.health import (ORIENTATION_WARN_RAD, SLIP_WARN_RATIO, TORQUE_WARN_RATIO, Level,
                                orientation_error_rad, rover_level, wheel_level)
from rover_model.kinematics import quaternion_xyzw, rotation_matrix, solve_posture
from rover_model.planar import WheelState

OK, WARN, ERROR = Level.OK, Level.WARN, Level.ERROR


@pytest.fixture(scope="module")
def flat_case():
    g = preset("fsrl")
    p = solve_posture(terrain_mod.flat(1.5, 1.2, spacing_m=0.05), g, 0.5, 0.4, 0.2)
    return g, p


def test_levels_are_the_diagnostic_status_values_and_thresholds():
    assert (int(OK), int(WARN), int(ERROR)) == (0, 1, 2)
    assert (SLIP_WARN_RATIO, TORQUE_WARN_RATIO, ORIENTATION_WARN_RAD) == (0.8, 0.9, 0.05)


def test_measured_torques_give_one_slipping_and_one_warned_wheel(flat_case):
    g, p = flat_case
    e = estimate_forces(g, p, [0.0, 0.0, 0.65, 0.4, 0.0, 0.0], mu_static=0.6, mu_dynamic=0.5)
    level, message = wheel_level(e, 2)
    assert level == ERROR and "slipping forward" in message and "saturation" in message
    assert wheel_level(e, 3)[0] == WARN
    assert [wheel_level(e, i)[0] for i in (0, 1, 4, 5)] == [OK] * 4


def test_wheel_and_rover_levels_follow_the_thresholds(flat_case):
    g, p = flat_case
    base = estimate_forces(g, p, np.zeros(6), mu_static=0.6, mu_dynamic=0.5)

    def with_(**changes):
        fields = {}
        for key, (i, v) in changes.items():
            arr = np.array(getattr(base, key), dtype=float if key != "wheel_states" else int)
            arr[i] = v
            fields[key] = arr
        return dataclasses.replace(base, **fields)

    cases = [
        (with_(slip_ratios=(0, 0.7999)), OK), (with_(slip_ratios=(0, 0.8)), WARN),
        (with_(slip_ratios=(0, 0.9999)), WARN), (with_(slip_ratios=(0, 1.0)), ERROR),
        (with_(torque_ratios=(0, 0.8999)), OK), (with_(torque_ratios=(0, 0.9)), WARN),
        (with_(wheel_states=(0, int(WheelState.SLIP_BACKWARD))), ERROR),
        (with_(wheel_states=(0, int(WheelState.LIFTED)), normal_forces_n=(0, 0.0)), ERROR),
        (with_(normal_forces_n=(0, 0.0)), ERROR),
    ]
    for estimate, expected in cases:
        assert wheel_level(estimate, 0)[0] == expected
        assert wheel_level(estimate, 1)[0] == OK
    assert "lost contact" in wheel_level(cases[-1][0], 0)[1]
    assert wheel_level(base, 0) == (OK, "holding")

    def rover(margin, **kwargs):
        return rover_level(dataclasses.replace(base, stability_margin=margin, **kwargs), warn_margin=0.3,
                           error_margin=0.1)[0]

    assert [rover(m) for m in (1.0, 0.31, 0.3, 0.11, 0.1, 0.0, math.nan)] == [OK, OK, WARN, WARN, ERROR, ERROR,
                                                                               ERROR]
    assert rover(1.0, consistent=False) == WARN
    assert rover_level(base, warn_margin=0.3, error_margin=0.1, orientation_error_rad=0.051)[0] == WARN
    assert rover_level(base, warn_margin=0.3, error_margin=0.1, orientation_error_rad=0.05)[0] == OK


def test_orientation_error_is_the_angle_between_the_rotations(flat_case):
    _, p = flat_case
    assert_allclose(orientation_error_rad(p.quaternion_xyzw, p), 0.0, atol=1e-7)
    # A pose turned by 0.1 rad about the vertical from the posture's heading (flat ground: no roll, no pitch).
    turned = quaternion_xyzw(rotation_matrix(p.yaw_rad + 0.1, 0.0, 0.0))
    assert_allclose(orientation_error_rad(turned, p), 0.1, atol=1e-9)
