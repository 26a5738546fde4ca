"""Tests of rover_model.units against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import units
from rover_model.errors import RoverModelError

# Hand values: 1 ozf = 0.028349523125 kg * 9.80665 m/s^2 = 0.27801385095378 N,
# 1 oz-in = 0.27801385095378 N * 0.0254 m = 7.0615518142260e-3 N m,
# 1 rpm = 2 pi / 60 rad/s = 0.10471975511966 rad/s,
# 1 oz-in/rpm = 7.0615518142260e-3 / 0.10471975511966 = 0.067432852628017 N m s/rad.


@pytest.mark.parametrize(
    ("constant", "expected"),
    [
        ("OZF_TO_N", 0.27801385095378),
        ("INCH_TO_M", 0.0254),
        ("OZ_IN_TO_NM", 7.0615518142260e-3),
        ("RPM_TO_RAD_S", 0.10471975511966),
        ("OZ_IN_PER_RPM_TO_NM_S_PER_RAD", 0.067432852628017),
    ],
)
def test_constants_match_hand_values(constant: str, expected: float) -> None:
    assert_allclose(getattr(units, constant), expected, rtol=1e-12)


@pytest.mark.parametrize(
    ("function", "value", "expected"),
    [
        (units.oz_in_to_nm, 100.0, 0.70615518142260),  # rated output torque of the FSRL motors
        (units.oz_in_to_nm, 781.0, 5.5150719669105),  # table 5-1, k of the rear right motor
        (units.rpm_to_rad_s, 8.0, 0.83775804095728),  # rated output speed
        (units.inch_to_m, 14.0, 0.3556),  # rover footprint length
        (units.inch_to_m, 6.0, 0.1524),  # ground clearance
        (units.ozf_to_n, 16.0, 4.4482216152605),  # 16 ozf = 1 lbf
        (units.oz_in_per_rpm_to_nm_s_per_rad, 3.61, 0.24343259798714),  # table 5-2, b of rear right
    ],
)
def test_conversions_match_hand_values(function, value: float, expected: float) -> None:
    result = function(value)
    assert isinstance(result, float)
    assert_allclose(result, expected, rtol=1e-12)


@pytest.mark.parametrize(
    ("forward", "backward"),
    [
        (units.ozf_to_n, units.n_to_ozf),
        (units.inch_to_m, units.m_to_inch),
        (units.oz_in_to_nm, units.nm_to_oz_in),
        (units.rpm_to_rad_s, units.rad_s_to_rpm),
        (units.oz_in_per_rpm_to_nm_s_per_rad, units.nm_s_per_rad_to_oz_in_per_rpm),
    ],
)
def test_round_trips_on_arrays(forward, backward) -> None:
    values = np.array([[-3.5, 0.0, 1.0], [2.0, 1e-6, 1e6]])
    converted = forward(values)
    assert isinstance(converted, np.ndarray)
    assert converted.shape == values.shape
    assert_allclose(backward(converted), values, rtol=1e-14, atol=0.0)


def test_pound_force_inch_is_sixteen_oz_in() -> None:
    # 1 lbf in = 0.45359237 kg * 9.80665 * 0.0254 = 0.112984829027617 N m (exact definitions).
    assert_allclose(units.oz_in_to_nm(16.0), 0.45359237 * 9.80665 * 0.0254, rtol=1e-14)
    assert_allclose(units.oz_in_to_nm(16.0), 0.112984829027617, rtol=1e-13)


def test_rad_s_to_rpm_of_one_revolution_per_second() -> None:
    assert_allclose(units.rad_s_to_rpm(2.0 * math.pi), 60.0, rtol=1e-14)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, [1.0, math.nan]])
@pytest.mark.parametrize("function", [units.oz_in_to_nm, units.rpm_to_rad_s, units.inch_to_m, units.nm_to_oz_in])
def test_non_finite_inputs_are_rejected(function, bad) -> None:
    with pytest.raises(RoverModelError, match="non-finite"):
        function(bad)
