"""rover_traction.steering: skid steering of a body velocity, against hand-computed wheel speeds."""

import numpy as np
from numpy.testing import assert_allclose

from rover_model.geometry import preset
from rover_traction.steering import RIGHT_WHEELS, desired_wheel_speeds


def test_right_wheels_are_the_first_three_of_the_wheel_order():
    assert RIGHT_WHEELS.tolist() == [True, True, True, False, False, False]


def test_skid_steering_reference_values():
    g = preset("fsrl")
    r, b = g.wheel_radius_m, g.track_width_m
    assert_allclose(desired_wheel_speeds(0.025, 0.0, g), np.full(6, 0.025 / r), rtol=1e-15)
    # Turning left on the spot at w = 0.1 rad/s (REP 103: counter-clockwise seen from above): the right wheels
    # (at y = -b/2) roll forward at w b / 2 / r, the left wheels (y = +b/2) backward.
    spin = 0.1 * b / 2.0 / r
    assert_allclose(desired_wheel_speeds(0.0, 0.1, g), [spin] * 3 + [-spin] * 3, rtol=1e-15)
    # v = 0.02 m/s, w = -0.05 rad/s (a right turn): right (inner) (v - 0.05 b/2) / r, left (v + 0.05 b/2) / r.
    assert_allclose(desired_wheel_speeds(0.02, -0.05, g),
                    [(0.02 - 0.025 * b) / r] * 3 + [(0.02 + 0.025 * b) / r] * 3, rtol=1e-15)
    # The lab rover: r = 0.05 m, b = 0.2902 m.
    assert_allclose(desired_wheel_speeds(0.02, -0.05, g)[[0, 3]], [0.2549, 0.5451], rtol=1e-12)
    assert_allclose(desired_wheel_speeds(0.025, 0.0, g), 0.5, rtol=1e-12)
