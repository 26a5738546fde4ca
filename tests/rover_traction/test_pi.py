"""Tests of the wheel speed PI controller: step response, anti-windup, bumpless reset."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from rover_traction.controller import ControllerError, WheelMeasurements
from rover_traction.pi import ANTI_WINDUP_MODES, PIController, PIParams

# First-order wheel plant T d(omega)/dt = g tau - omega, integrated exactly over each period (zero-order hold).
PLANT_TIME_S = 0.5
PLANT_GAIN = 2.0  # rad/s per N m
DESIRED = 0.5  # rad/s


def simulate(params: PIParams, dt_s: float, duration_s: float, blocked_until_s: float = 0.0):
    """Closed loop on six identical wheels; the wheels are held at rest until ``blocked_until_s``."""
    controller = PIController(params)
    decay = math.exp(-dt_s / PLANT_TIME_S)
    omega = np.zeros(6)
    steps = int(round(duration_s / dt_s))
    speeds, torques, integrals = np.empty((steps, 6)), np.empty((steps, 6)), np.empty((steps, 6))
    for k in range(steps):
        if k * dt_s < blocked_until_s:
            omega = np.zeros(6)
        tau = controller.step(WheelMeasurements(omega, np.full(6, DESIRED), time_s=k * dt_s), dt_s)
        speeds[k], torques[k], integrals[k] = omega, tau, controller.integral_nm
        omega = omega * decay + PLANT_GAIN * tau * (1.0 - decay)
    return np.arange(steps) * dt_s, speeds, torques, integrals


@pytest.mark.parametrize(("kp", "ki"), [(0.3, 0.8), (0.1, 2.0), (0.6, 0.3)])
def test_step_response_matches_continuous_closed_loop(kp: float, ki: float) -> None:
    params = PIParams(kp_nm_s_per_rad=kp, ki_nm_per_rad=ki)
    errors = []
    for dt in (2e-3, 1e-3):
        t, speeds, torques, _ = simulate(params, dt, 3.0)
        assert np.max(np.abs(torques)) < params.max_torque_nm  # never saturated
        closed_loop = scipy.signal.lti(
            [PLANT_GAIN * kp, PLANT_GAIN * ki], [PLANT_TIME_S, 1.0 + PLANT_GAIN * kp, PLANT_GAIN * ki]
        )
        _, reference = scipy.signal.step(closed_loop, T=t)
        errors.append(np.max(np.abs(speeds - DESIRED * reference[:, None])))
    assert errors[1] < 1e-3 * DESIRED * 2.0
    # First-order convergence to the continuous response: halving dt halves the error.
    assert_allclose(errors[1] / errors[0], 0.5, atol=0.05)


def test_pole_zero_cancellation_gives_first_order_response() -> None:
    # Kp = Ki T cancels the plant pole: omega = w_d (1 - exp(-a t)), tau = Kp w_d e^(-a t) + Ki w_d (1 - e^(-a t)) / a.
    ki = 0.8
    kp = ki * PLANT_TIME_S
    a = PLANT_GAIN * ki
    t, speeds, torques, _ = simulate(PIParams(kp_nm_s_per_rad=kp, ki_nm_per_rad=ki), 5e-4, 3.0)
    assert_allclose(speeds[:, 2], DESIRED * (1.0 - np.exp(-a * t)), atol=5e-4)
    expected_tau = kp * DESIRED * np.exp(-a * t) + ki * DESIRED * (1.0 - np.exp(-a * t)) / a
    assert_allclose(torques[:, 2], expected_tau, atol=5e-4)
    assert_allclose(torques[-1], DESIRED / PLANT_GAIN, atol=1e-3)  # steady state tau = w_d / g


def test_modes_agree_while_unsaturated() -> None:
    results = [
        simulate(PIParams(kp_nm_s_per_rad=0.3, ki_nm_per_rad=0.8, anti_windup=mode), 1e-3, 1.0)[2]
        for mode in ANTI_WINDUP_MODES
    ]
    for other in results[1:]:
        assert_allclose(other, results[0], atol=0.0)


def test_windup_recovery_against_plain_pi() -> None:
    kp, ki, blocked = 0.3, 0.8, 2.0
    dt = 2e-3
    runs = {
        mode: simulate(PIParams(kp_nm_s_per_rad=kp, ki_nm_per_rad=ki, anti_windup=mode), dt, 6.0, blocked)
        for mode in ANTI_WINDUP_MODES
    }
    limit = PIParams().max_torque_nm
    release = int(round(blocked / dt))
    # Blocked wheel: the plain integral grows to Ki w_d t_block exactly (rectangle rule, constant error).
    assert_allclose(runs["none"][3][release - 1], ki * DESIRED * blocked, rtol=1e-12)
    # Conditional integration stops integrating within one step of the limit.
    conditional_integral = runs["conditional"][3][release - 1]
    assert np.all(np.abs(conditional_integral - (limit - kp * DESIRED)) <= ki * DESIRED * dt + 1e-12)
    for mode, (_, _, torques, _) in runs.items():
        assert np.max(np.abs(torques)) <= limit + 1e-15, mode
    overshoot = {mode: np.max(run[1][release:, 0]) - DESIRED for mode, run in runs.items()}
    assert overshoot["none"] > 1.5 * overshoot["conditional"]
    assert overshoot["none"] > 1.2 * overshoot["back_calculation"]
    # Time after release spent at the torque limit: anti-windup leaves saturation sooner.
    saturated = {mode: np.sum(np.abs(run[2][release:, 0]) >= limit - 1e-12) * dt for mode, run in runs.items()}
    assert saturated["conditional"] < 0.5 * saturated["none"]
    assert saturated["back_calculation"] < 0.5 * saturated["none"]


def test_bumpless_reset_first_output_equals_given_torques() -> None:
    params = PIParams(kp_nm_s_per_rad=0.3, ki_nm_per_rad=0.8)
    controller = PIController(params)
    measured = np.array([0.4, 0.5, 0.1, -0.2, 0.0, 0.6])
    desired = np.full(6, 0.5)
    for _ in range(20):  # build up some state first
        controller.step(WheelMeasurements(measured, desired), 0.05)
    initial = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.6])
    controller.reset(initial)
    first = controller.step(WheelMeasurements(measured, desired), 0.05)
    assert_allclose(first, initial, atol=0.0)
    error = desired - measured
    assert_allclose(controller.integral_nm, initial - 0.3 * error, atol=1e-15)
    # The next step continues from there: the change is Kp (e2 - e1) + Ki e2 dt.
    measured_2 = measured + 0.01
    second = controller.step(WheelMeasurements(measured_2, desired), 0.05)
    error_2 = desired - measured_2
    assert_allclose(second - first, 0.3 * (error_2 - error) + 0.8 * error_2 * 0.05, atol=1e-14)


def test_reset_clips_to_the_torque_limit() -> None:
    controller = PIController(PIParams(max_torque_nm=0.5))
    controller.reset([1.0, -1.0, 0.2, 0.0, 0.0, 0.0])
    out = controller.step(WheelMeasurements(np.zeros(6), np.zeros(6)), 0.1)
    assert_allclose(out, [0.5, -0.5, 0.2, 0.0, 0.0, 0.0], atol=0.0)


def test_large_errors_saturate_each_wheel() -> None:
    controller = PIController(PIParams(kp_nm_s_per_rad=5.0, ki_nm_per_rad=1.0, max_torque_nm=0.7))
    out = controller.step(WheelMeasurements(np.array([0, 0, 0, 2, 2, 0.5]), np.array([1, -1, 0.5, 0, 0, 0.5])), 0.1)
    assert_allclose(out, [0.7, -0.7, 0.7, -0.7, -0.7, 0.0], atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kp_nm_s_per_rad": -1.0}, "gains must be >= 0"),
        ({"kp_nm_s_per_rad": 0.0, "ki_nm_per_rad": 0.0}, "cannot both be 0"),
        ({"max_torque_nm": 0.0}, "max_torque_nm must be > 0"),
        ({"ki_nm_per_rad": math.inf}, "must be finite"),
        ({"anti_windup": "clamp"}, "anti_windup must be one of"),
        ({"tracking_time_s": -1.0}, "tracking_time_s"),
    ],
)
def test_invalid_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        PIParams(**kwargs)


def test_default_tracking_time_is_integral_time() -> None:
    assert_allclose(PIParams(kp_nm_s_per_rad=0.3, ki_nm_per_rad=0.6).effective_tracking_time_s, 0.5, rtol=1e-15)
    assert PIParams(kp_nm_s_per_rad=0.3, ki_nm_per_rad=0.6, tracking_time_s=2.0).effective_tracking_time_s == 2.0


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, "0.1"])
def test_invalid_period(dt) -> None:
    with pytest.raises(ControllerError, match="dt_s"):
        PIController().step(WheelMeasurements(np.zeros(6), np.zeros(6)), dt)


# ----------------------------------------------------------------------------------------------
# Per-rover and per-wheel parameters


def test_per_wheel_gains_equal_single_rovers_with_the_wheels_gains() -> None:
    # The wheels of a PI controller are independent: wheel j of a controller with per-wheel gains equals wheel j
    # of a controller whose scalar gains are wheel j's.  Blocked wheels for a while so that the limits act.
    kp = np.array([0.3, 0.1, 0.6, 0.0, 0.5, 0.2])
    ki = np.array([0.8, 2.0, 0.3, 1.0, 0.0, 0.5])
    limit = np.array([0.1, 0.15, 0.2, 0.25, 0.2, 0.1])
    for mode in ANTI_WINDUP_MODES:
        per_wheel = simulate(PIParams(kp_nm_s_per_rad=kp, ki_nm_per_rad=ki, max_torque_nm=limit, anti_windup=mode),
                             0.01, 2.0, blocked_until_s=0.8)
        assert np.sum(np.any(np.abs(per_wheel[2]) >= limit, axis=0)) >= 4  # most wheels reach their limits
        for j in range(6):
            single = simulate(PIParams(kp_nm_s_per_rad=kp[j], ki_nm_per_rad=ki[j], max_torque_nm=limit[j],
                                       anti_windup=mode), 0.01, 2.0, blocked_until_s=0.8)
            assert_allclose(per_wheel[2][:, j], single[2][:, j], rtol=0.0, atol=0.0)
            assert_allclose(per_wheel[3][:, j], single[3][:, j], rtol=0.0, atol=0.0)


def test_batch_of_rovers_with_their_own_gains_in_the_linear_range() -> None:
    # Two hundred rovers of six identical first-order wheels, each rover with its own Kp; one step from rest:
    # tau = Kp e + Ki e dt, e = DESIRED.
    kp = np.linspace(0.05, 0.5, 200)[:, None]
    controller = PIController(PIParams(kp_nm_s_per_rad=kp, ki_nm_per_rad=0.8))
    tau = controller.step(WheelMeasurements(np.zeros((200, 6)), np.full((200, 6), DESIRED)), 0.01)
    assert tau.shape == (200, 6)
    assert_allclose(tau, np.broadcast_to(kp * DESIRED + 0.8 * DESIRED * 0.01, (200, 6)), rtol=1e-15)


def test_effective_tracking_time_per_rover() -> None:
    params = PIParams(kp_nm_s_per_rad=np.array([[0.3], [0.0], [0.4]]), ki_nm_per_rad=np.array([[0.6], [1.0], [0.0]]))
    assert_allclose(params.effective_tracking_time_s, [[0.5], [1.0], [1.0]], rtol=1e-15)
    given = PIParams(kp_nm_s_per_rad=np.full((3, 1), 0.3), tracking_time_s=np.array([[1.0], [2.0], [3.0]]))
    assert_allclose(given.effective_tracking_time_s, [[1.0], [2.0], [3.0]], atol=0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kp_nm_s_per_rad": np.array([[0.1], [-0.2]])}, r"PI gains must be >= 0, got Kp=an array of shape \(2, 1\)"),
        ({"kp_nm_s_per_rad": np.array([0.0, 0.1]).reshape(2, 1), "ki_nm_per_rad": np.array([[0.0], [1.0]])},
         "cannot both be 0"),
        ({"kp_nm_s_per_rad": np.zeros(6), "ki_nm_per_rad": np.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0])},
         "cannot both be 0"),
        ({"max_torque_nm": np.array([[0.5], [0.0]])}, "max_torque_nm must be > 0"),
        ({"tracking_time_s": np.array([[1.0], [-1.0]])}, "tracking_time_s must be > 0 s or None"),
        ({"tracking_time_s": "1"}, "tracking_time_s must be a real number or an array"),
        ({"ki_nm_per_rad": np.ones((2, 3))}, r"ki_nm_per_rad must be a real number or an array of shape \(\.\.\., 1\)"),
        ({"kp_nm_s_per_rad": np.ones((2, 1)), "ki_nm_per_rad": np.ones((3, 6))}, "must broadcast together"),
    ],
)
def test_invalid_array_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        PIParams(**kwargs)
