"""Tests of the geared wheel motor model (thesis eq. 5-1, tables 5-1 and 5-2)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import motor
from rover_model.errors import RoverModelError
from rover_model.motor import FSRL_MOTORS, MotorParams

OZ_IN = 7.0615518142260e-3  # N m, hand value (0.028349523125 kg * 9.80665 m/s^2 * 0.0254 m)
RPM = 2.0 * math.pi / 60.0  # rad/s

# Tables 5-1 and 5-2 as printed (b of front right and of the left wheels printed in oz-in/V).
TABLE = [
    ("rear_right", 781.0, 6.7, 3.61),
    ("middle_right", 932.0, 8.5, 1.41),
    ("front_right", 1022.0, 17.2, 2.97),
    ("rear_left", 920.0, 4.2, 1.16),
    ("middle_left", 822.0, 7.9, 1.26),
    ("front_left", 1096.0, 11.0, 1.77),
]

SIMPLE = MotorParams(
    torque_constant_nm_per_a=0.01,
    gear_ratio=500.0,
    viscous_friction_nm_s_per_rad=0.2,
    coulomb_friction_nm=0.05,
    max_output_speed_rad_s=1.0,
    max_output_torque_nm=0.7,
    resistance_ohm=10.0,
)  # r k = 5 N m/A


@pytest.mark.parametrize(("index", "row"), list(enumerate(TABLE)))
def test_presets_follow_tables_in_si(index: int, row: tuple) -> None:
    wheel, k_oz_in_per_a, tau_c_oz_in, b_oz_in_per_rpm = row
    params = FSRL_MOTORS[index]
    assert params.wheel == wheel == motor.FSRL_WHEEL_NAMES[index]
    assert params.gear_ratio == 501.0
    assert_allclose(params.output_torque_constant_nm_per_a, k_oz_in_per_a * OZ_IN, rtol=1e-12)
    assert_allclose(params.torque_constant_nm_per_a, k_oz_in_per_a * OZ_IN / 501.0, rtol=1e-12)
    assert_allclose(params.coulomb_friction_nm, tau_c_oz_in * OZ_IN, rtol=1e-12)
    assert_allclose(params.viscous_friction_nm_s_per_rad, b_oz_in_per_rpm * OZ_IN / RPM, rtol=1e-12)
    assert_allclose(params.max_output_torque_nm, 100.0 * OZ_IN, rtol=1e-12)
    assert_allclose(params.max_output_speed_rad_s, 8.0 * RPM, rtol=1e-12)


def test_rear_right_preset_hand_values() -> None:
    params = FSRL_MOTORS[0]
    # 781 oz-in/A = 5.51507197 N m/A at the output, 11.0081 mN m/A at the motor shaft.
    assert_allclose(params.output_torque_constant_nm_per_a, 5.5150719669105, rtol=1e-12)
    assert_allclose(params.torque_constant_nm_per_a, 0.011008127678464, rtol=1e-12)
    # 6.7 oz-in = 0.0473124 N m; 3.61 oz-in/rpm = 0.243433 N m s/rad.
    assert_allclose(params.coulomb_friction_nm, 0.047312397155314, rtol=1e-12)
    assert_allclose(params.viscous_friction_nm_s_per_rad, 0.24343259798714, rtol=1e-12)


@pytest.mark.parametrize("params", FSRL_MOTORS, ids=motor.FSRL_WHEEL_NAMES)
def test_output_side_reading_of_k_needs_a_tenth_of_an_ampere(params: MotorParams) -> None:
    # Rated torque at stall, beating stiction: about 0.1 A, an amplifier-sized current.
    stall_current = motor.current_for_torque_a(params, params.max_output_torque_nm, 0.0)
    assert 0.09 < stall_current < 0.15
    assert_allclose(
        motor.output_torque_nm(params, stall_current, 0.0), params.max_output_torque_nm, rtol=1e-12
    )


@pytest.mark.parametrize(
    ("current_a", "omega_rad_s", "expected_nm"),
    [
        (0.1, 0.5, 5.0 * 0.1 - 0.2 * 0.5 - 0.05),
        (0.1, -0.5, 5.0 * 0.1 + 0.2 * 0.5 + 0.05),
        (-0.05, 0.25, -0.25 - 0.05 - 0.05),
        (0.0, 2.0, -0.4 - 0.05),
    ],
)
def test_turning_motor_follows_eq_5_1(current_a: float, omega_rad_s: float, expected_nm: float) -> None:
    assert_allclose(motor.output_torque_nm(SIMPLE, current_a, omega_rad_s), expected_nm, atol=1e-15)


@pytest.mark.parametrize(
    ("current_a", "expected_nm"),
    [
        (0.0, 0.0),
        (0.009, 0.0),  # drive 0.045 N m < tau_c: held by stiction
        (-0.01, 0.0),  # drive exactly -tau_c
        (0.03, 0.15 - 0.05),  # eq. D-2: r k i - tau_c
        (-0.1, -0.5 + 0.05),
    ],
)
def test_motor_at_rest_has_a_stiction_dead_zone(current_a: float, expected_nm: float) -> None:
    assert_allclose(motor.output_torque_nm(SIMPLE, current_a, 0.0), expected_nm, atol=1e-15)


@pytest.mark.parametrize("params", FSRL_MOTORS, ids=motor.FSRL_WHEEL_NAMES)
def test_no_load_steady_speed_of_eq_d_3(params: MotorParams) -> None:
    current = 0.08
    speed = (params.output_torque_constant_nm_per_a * current - params.coulomb_friction_nm) / (
        params.viscous_friction_nm_s_per_rad
    )
    assert speed > 0.0
    assert_allclose(motor.output_torque_nm(params, current, speed), 0.0, atol=1e-14)


def test_rest_band_treats_slow_speeds_as_rest() -> None:
    slow = 1e-4
    assert_allclose(motor.output_torque_nm(SIMPLE, 0.005, slow, rest_band_rad_s=1e-3), 0.0, atol=1e-15)
    assert_allclose(
        motor.output_torque_nm(SIMPLE, 0.005, slow), 0.025 - 0.2 * slow - 0.05, atol=1e-15
    )


def test_six_motors_vectorise_with_batch_dimensions() -> None:
    rng = np.random.default_rng(7)
    currents = rng.uniform(-0.2, 0.2, size=(4, 6))
    speeds = rng.uniform(-1.0, 1.0, size=(4, 6))
    speeds[0, :3] = 0.0
    torques = motor.output_torque_nm(FSRL_MOTORS, currents, speeds)
    assert torques.shape == (4, 6)
    for row in range(4):
        for wheel, params in enumerate(FSRL_MOTORS):
            assert_allclose(
                torques[row, wheel], motor.output_torque_nm(params, currents[row, wheel], speeds[row, wheel]),
                atol=1e-15,
            )


def test_inverse_round_trip_within_limits() -> None:
    rng = np.random.default_rng(11)
    limits = np.array([m.max_output_torque_nm for m in FSRL_MOTORS])
    speed_limits = np.array([m.max_output_speed_rad_s for m in FSRL_MOTORS])
    torques = rng.uniform(-1.0, 1.0, size=(200, 6)) * limits
    speeds = rng.uniform(-1.0, 1.0, size=(200, 6)) * speed_limits
    speeds[::4] = 0.0  # a quarter of the samples at rest
    currents = motor.current_for_torque_a(FSRL_MOTORS, torques, speeds)
    assert_allclose(motor.output_torque_nm(FSRL_MOTORS, currents, speeds), torques, atol=1e-12)


def test_inverse_of_zero_torque_at_rest_is_zero_current() -> None:
    assert motor.current_for_torque_a(SIMPLE, 0.0, 0.0) == 0.0


def test_inverse_saturates_torque_then_current() -> None:
    # Above the rated torque the request is clipped: same current as for the rated torque.
    assert_allclose(
        motor.current_for_torque_a(SIMPLE, 5.0, 0.5), motor.current_for_torque_a(SIMPLE, 0.7, 0.5), rtol=1e-15
    )
    # max_current_a = (0.7 + 0.05 + 0.2 * 1.0) / 5 = 0.19 A; beyond the rated speed it binds.
    assert_allclose(SIMPLE.max_current_a, 0.19, rtol=1e-14)
    assert_allclose(motor.current_for_torque_a(SIMPLE, 0.7, 3.0), 0.19, rtol=1e-14)
    assert_allclose(motor.current_for_torque_a(SIMPLE, -0.7, -3.0), -0.19, rtol=1e-14)


def test_saturation_helpers() -> None:
    assert_allclose(motor.saturate_torque_nm(SIMPLE, [-2.0, 0.3, 2.0]), [-0.7, 0.3, 0.7], atol=0.0)
    assert_allclose(motor.saturate_current_a(SIMPLE, [-1.0, 0.1, 1.0]), [-0.19, 0.1, 0.19], atol=1e-15)
    assert_allclose(motor.saturate_speed_rad_s(SIMPLE, [-3.0, 0.2, 3.0]), [-1.0, 0.2, 1.0], atol=0.0)
    limits = np.array([m.max_output_torque_nm for m in FSRL_MOTORS])
    assert_allclose(motor.saturate_torque_nm(FSRL_MOTORS, np.full(6, 9.0)), limits, atol=0.0)


def test_power_of_eqs_3_38_to_3_40() -> None:
    assert_allclose(motor.resistive_power_w(SIMPLE, 0.1), 10.0 * 0.01, rtol=1e-15)
    # tau = 0.5 N m needs i = 0.5 / (r k) = 0.1 A without friction: P = R i^2 = 0.1 W.
    assert_allclose(motor.power_for_output_torques_w(SIMPLE, 0.5), 0.1, rtol=1e-14)
    frictionless = [
        dataclasses.replace(m, coulomb_friction_nm=0.0, viscous_friction_nm_s_per_rad=0.0) for m in FSRL_MOTORS
    ]
    torques = np.array([0.3, -0.2, 0.1, 0.5, 0.0, -0.6])
    currents = motor.current_for_torque_a(frictionless, torques, 0.0)
    assert_allclose(
        motor.power_for_output_torques_w(FSRL_MOTORS, torques), motor.resistive_power_w(FSRL_MOTORS, currents),
        rtol=1e-13,
    )
    # Eq. 3-41 with equal motors: P = R / (r k)^2 * sum tau^2.
    same = [SIMPLE] * 6
    assert_allclose(
        np.sum(motor.power_for_output_torques_w(same, torques)), 10.0 / 25.0 * np.sum(torques**2), rtol=1e-14
    )


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"torque_constant_nm_per_a": 0.0}, "torque_constant_nm_per_a must be > 0"),
        ({"gear_ratio": 0.5}, "gear_ratio must be >= 1"),
        ({"viscous_friction_nm_s_per_rad": -0.1}, "viscous_friction_nm_s_per_rad must be >= 0"),
        ({"coulomb_friction_nm": 0.7}, "coulomb_friction_nm must be below"),
        ({"resistance_ohm": math.nan}, "resistance_ohm must be finite"),
        ({"max_output_torque_nm": True}, "must be a real number"),
    ],
)
def test_invalid_parameters_are_rejected(changes: dict, match: str) -> None:
    with pytest.raises(RoverModelError, match=match):
        dataclasses.replace(SIMPLE, **changes)


def test_params_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        SIMPLE.gear_ratio = 10.0  # type: ignore[misc]


@pytest.mark.parametrize("bad_params", [[], "motor", [SIMPLE, 3.0]])
def test_bad_params_argument(bad_params) -> None:
    with pytest.raises(RoverModelError, match="MotorParams"):
        motor.output_torque_nm(bad_params, 0.1, 0.0)


def test_non_finite_inputs_are_rejected() -> None:
    with pytest.raises(RoverModelError, match="current_a must be finite"):
        motor.output_torque_nm(SIMPLE, math.nan, 0.0)
    with pytest.raises(RoverModelError, match="omega_rad_s must be finite"):
        motor.current_for_torque_a(SIMPLE, 0.1, math.inf)
    with pytest.raises(RoverModelError, match="rest_band_rad_s"):
        motor.output_torque_nm(SIMPLE, 0.1, 0.0, rest_band_rad_s=-1.0)
