"""Tests of the common controller interface, the "off" controller and the factory."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rover_traction.registry as registry_module
from rover_model.errors import RoverModelError
from rover_traction.controller import (
    WHEEL_NAMES,
    ControllerError,
    TractionController,
    WheelMeasurements,
    ZeroController,
    as_parameter,
    as_wheel_array,
    as_wheel_vector,
    check_period_s,
    parameter_shape,
)
from rover_traction.fuzzy import FuzzyParams, FuzzyTractionController, infer_torque_changes
from rover_traction.pi import PIController, PIParams
from rover_traction.registry import CONTROLLER_NAMES, make_controller


def test_wheel_order() -> None:
    assert WHEEL_NAMES == ("rear_right", "middle_right", "front_right", "rear_left", "middle_left", "front_left")
    assert CONTROLLER_NAMES == ("fuzzy", "pi", "off")
    assert issubclass(ControllerError, RoverModelError)


def test_measurements_are_read_only_float_copies() -> None:
    speeds = [1, 2, 3, 4, 5, 6]
    desired = np.arange(6.0)
    m = WheelMeasurements(speeds, desired, time_s=3, suspension_angles_rad=[0.1, -0.1, 0.0, 0.2])
    assert m.wheel_speeds_rad_s.dtype == np.float64
    assert m.time_s == 3.0 and isinstance(m.time_s, float)
    assert_allclose(m.speed_errors_rad_s, np.ones(6), atol=0.0)
    desired[0] = 100.0
    assert m.desired_speeds_rad_s[0] == 0.0
    with pytest.raises(ValueError):
        m.wheel_speeds_rad_s[0] = 9.0
    assert m.suspension_angles_rad is not None and not m.suspension_angles_rad.flags.writeable
    assert WheelMeasurements(np.zeros(6), np.zeros(6)).suspension_angles_rad is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wheel_speeds_rad_s": np.zeros(5)}, r"wheel_speeds_rad_s must have shape \(6,\)"),
        ({"desired_speeds_rad_s": np.zeros((2, 6))}, r"desired_speeds_rad_s must have shape \(6,\)"),
        ({"wheel_speeds_rad_s": [0, 0, 0, 0, 0, math.inf]}, "must be finite"),
        ({"desired_speeds_rad_s": ["a"] * 6}, "must be 6 real numbers"),
        ({"time_s": math.nan}, "time_s must be finite"),
        ({"time_s": None}, "time_s must be a real number"),
        ({"suspension_angles_rad": np.zeros(6)}, r"suspension_angles_rad must have shape \(4,\)"),
    ],
)
def test_invalid_measurements(kwargs: dict, match: str) -> None:
    arguments = {"wheel_speeds_rad_s": np.zeros(6), "desired_speeds_rad_s": np.zeros(6)} | kwargs
    with pytest.raises(ControllerError, match=match):
        WheelMeasurements(**arguments)


def test_helpers_validate() -> None:
    assert_allclose(as_wheel_vector(range(6), "x"), np.arange(6.0), atol=0.0)
    with pytest.raises(ControllerError, match=r"x must have shape \(4,\)"):
        as_wheel_vector(np.zeros(6), "x", size=4)
    assert check_period_s(1) == 1.0
    for bad in (0.0, -1.0, math.inf, True, None):
        with pytest.raises(ControllerError, match="dt_s"):
            check_period_s(bad)


def test_interface_is_abstract() -> None:
    with pytest.raises(TypeError):
        TractionController()  # type: ignore[abstract]

    class Incomplete(TractionController):
        name = "incomplete"

        def reset(self, initial_torques_nm):
            pass

    with pytest.raises(TypeError):
        Incomplete()  # type: ignore[abstract]


def test_zero_controller() -> None:
    controller = ZeroController()
    assert controller.name == "off"
    controller.reset([0.3] * 6)
    out = controller.step(WheelMeasurements(np.ones(6), np.zeros(6)), 0.1)
    assert_allclose(out, np.zeros(6), atol=0.0)
    out[0] = 5.0  # the returned array is a copy
    assert_allclose(controller.torques_nm, np.zeros(6), atol=0.0)
    with pytest.raises(ControllerError, match="takes no parameters"):
        ZeroController(PIParams())  # type: ignore[arg-type]
    with pytest.raises(ControllerError, match="initial_torques_nm"):
        controller.reset([0.0] * 5)


@pytest.mark.parametrize(
    ("name", "params", "controller_type"),
    [
        ("fuzzy", None, FuzzyTractionController),
        ("fuzzy", FuzzyParams(tau_0_nm=0.02), FuzzyTractionController),
        ("pi", None, PIController),
        ("pi", PIParams(kp_nm_s_per_rad=0.1), PIController),
        ("off", None, ZeroController),
    ],
)
def test_factory_builds_each_controller(name: str, params, controller_type: type) -> None:
    controller = make_controller(name, params)
    assert type(controller) is controller_type
    assert controller.name == name
    if params is not None:
        assert controller.params is params
    assert_allclose(controller.torques_nm, np.zeros(6), atol=0.0)


def test_factory_rejects_unknown_names_listing_valid_ones() -> None:
    expected = "unknown traction controller 'PID'; valid names are 'fuzzy', 'pi', 'off'"
    with pytest.raises(ControllerError, match=expected):
        make_controller("PID")


@pytest.mark.parametrize(("name", "params"), [("pi", FuzzyParams()), ("fuzzy", PIParams()), ("off", PIParams())])
def test_factory_rejects_mismatched_params(name: str, params) -> None:
    with pytest.raises(ControllerError, match=f"the '{name}' controller takes"):
        make_controller(name, params)


def test_switching_controllers_while_driving_is_bumpless() -> None:
    # Six first-order wheels, T d(omega)/dt = g tau - omega, the rover switching pi -> fuzzy -> pi -> off.
    fuzzy_params = FuzzyParams(tau_0_nm=0.01, omega_0_rad_s=0.1)
    dt, time_constant, gain = 0.05, 0.3, 2.0
    decay = math.exp(-dt / time_constant)
    desired = np.array([0.5, 0.5, 0.5, 0.4, 0.4, 0.4])
    omega = np.zeros(6)
    controller: TractionController = make_controller("pi")
    outputs, speeds = [], []
    switches = {40: ("fuzzy", fuzzy_params), 80: ("pi", None), 120: ("off", None)}
    for k in range(140):
        if k in switches:
            previous = controller.torques_nm.copy()
            controller = make_controller(*switches[k])
            controller.reset(previous)
        tau = controller.step(WheelMeasurements(omega, desired, time_s=k * dt), dt)
        outputs.append(tau)
        speeds.append(omega.copy())
        omega = omega * decay + gain * tau * (1.0 - decay)
    outputs = np.array(outputs)
    # Into fuzzy: one fuzzy change at most (3 tau_0).
    assert np.all(np.abs(outputs[40] - outputs[39]) <= 3.0 * fuzzy_params.tau_0_nm + 1e-15)
    # Into PI: the first output is exactly the fuzzy controller's last.
    assert_allclose(outputs[80], outputs[79], atol=0.0)
    # Off: zeros from the switch on.
    assert_allclose(outputs[120:], 0.0, atol=0.0)
    # Before switching off, the wheels tracked their targets within omega_0.
    assert np.all(np.abs(speeds[119] - desired) < fuzzy_params.omega_0_rad_s)


# ----------------------------------------------------------------------------------------------
# Batches of rovers


def random_wheel_speeds(rng: np.random.Generator, shape: tuple[int, ...], omega_0: float = 0.1):
    """Desired speeds and measured speeds off them by up to 3 omega_0, half of them on quarter-omega_0 steps."""
    desired = rng.uniform(-0.5, 0.8, shape)
    offsets = np.where(rng.uniform(size=shape) < 0.5, rng.integers(-12, 13, shape) / 4.0, rng.uniform(-3, 3, shape))
    return desired + omega_0 * offsets, desired


BATCH_CASES = [
    ("fuzzy", FuzzyParams(tau_0_nm=0.05, omega_0_rad_s=0.1, max_torque_nm=0.3)),
    ("pi", PIParams(kp_nm_s_per_rad=2.0, ki_nm_per_rad=5.0, max_torque_nm=0.4, anti_windup="conditional")),
    ("pi", PIParams(kp_nm_s_per_rad=2.0, ki_nm_per_rad=5.0, max_torque_nm=0.4, anti_windup="back_calculation")),
    ("pi", PIParams(kp_nm_s_per_rad=2.0, ki_nm_per_rad=5.0, max_torque_nm=0.4, anti_windup="none")),
    ("off", None),
]
BATCH_IDS = ["fuzzy", "pi-conditional", "pi-back_calculation", "pi-none", "off"]


@pytest.mark.parametrize("batch_shape", [(1,), (5,), (2, 3)], ids=str)
@pytest.mark.parametrize(("name", "params"), BATCH_CASES, ids=BATCH_IDS)
def test_batch_steps_equal_row_by_row_single_rover_steps(name: str, params, batch_shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(11)
    rows = list(np.ndindex(batch_shape))
    batch = make_controller(name, params)
    singles = {row: make_controller(name, params) for row in rows}
    saturated = 0
    for k in range(14):
        if k in (5, 10):  # resets in the middle, with a batch of torques (some beyond the limits)
            initial = rng.uniform(-0.6, 0.6, batch_shape + (6,))
            batch.reset(initial)
            for row in rows:
                singles[row].reset(initial[row])
        measured, desired = random_wheel_speeds(rng, batch_shape + (6,))
        dt = float(rng.uniform(0.01, 0.1))
        out = batch.step(WheelMeasurements(measured, desired, time_s=0.1 * k), dt)
        assert out.shape == batch_shape + (6,)
        assert batch.batch_shape == batch_shape
        assert_allclose(batch.torques_nm, out, rtol=0.0, atol=0.0)
        for row in rows:
            single = singles[row].step(WheelMeasurements(measured[row], desired[row], time_s=0.1 * k), dt)
            assert_allclose(out[row], single, rtol=0.0, atol=0.0)
            if name == "pi":
                assert_allclose(batch.integral_nm[row], singles[row].integral_nm, rtol=0.0, atol=0.0)
        if params is not None:
            saturated += int(np.sum(np.abs(out) >= params.max_torque_nm))
    if name != "off":
        assert saturated > 0  # the limits were exercised, not only the linear range


def test_batch_switching_between_controllers_is_bumpless_for_every_rover() -> None:
    # Four rovers of six first-order wheels with different gains and targets, switching pi -> fuzzy -> pi -> off.
    fuzzy_params = FuzzyParams(tau_0_nm=0.01, omega_0_rad_s=0.1)
    dt, time_constant = 0.05, 0.3
    decay = math.exp(-dt / time_constant)
    gains = np.array([[2.0], [1.5], [3.0], [2.5]])
    desired = np.array([[0.5] * 6, [0.4] * 6, [0.3, 0.3, 0.3, 0.6, 0.6, 0.6], [0.2] * 6])
    omega = np.zeros((4, 6))
    controller: TractionController = make_controller("pi")
    outputs, speeds = [], []
    switches = {40: ("fuzzy", fuzzy_params), 80: ("pi", None), 120: ("off", None)}
    for k in range(140):
        if k in switches:
            previous = controller.torques_nm.copy()
            assert previous.shape == (4, 6)
            controller = make_controller(*switches[k])
            controller.reset(previous)
        tau = controller.step(WheelMeasurements(omega, desired, time_s=k * dt), dt)
        outputs.append(tau)
        speeds.append(omega.copy())
        omega = omega * decay + gains * tau * (1.0 - decay)
    outputs = np.array(outputs)
    assert outputs.shape == (140, 4, 6)
    assert np.all(np.abs(outputs[40] - outputs[39]) <= 3.0 * fuzzy_params.tau_0_nm + 1e-15)
    assert_allclose(outputs[80], outputs[79], atol=0.0)
    assert_allclose(outputs[120:], 0.0, atol=0.0)
    assert np.all(np.abs(speeds[119] - desired) < fuzzy_params.omega_0_rad_s)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_first_step_without_reset_starts_from_zeros_of_the_measurements_shape(name: str) -> None:
    rng = np.random.default_rng(5)
    measured, desired = random_wheel_speeds(rng, (3, 6))
    controller = make_controller(name)
    assert controller.batch_shape is None
    out = controller.step(WheelMeasurements(measured, desired), 0.05)
    assert controller.batch_shape == (3,)
    if name == "off":
        expected = np.zeros((3, 6))
    elif name == "pi":
        p = controller.params
        error = desired - measured
        unsaturated = p.kp_nm_s_per_rad * error + p.ki_nm_per_rad * error * 0.05
        expected = np.clip(unsaturated, -p.max_torque_nm, p.max_torque_nm)
    else:
        expected = infer_torque_changes(measured, desired, controller.params).torque_changes_nm
    assert_allclose(out, expected, rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_reset_sets_the_batch_shape_and_may_change_it(name: str) -> None:
    controller = make_controller(name)
    controller.reset(np.full((2, 6), 0.1))
    assert controller.batch_shape == (2,)
    assert controller.step(WheelMeasurements(np.zeros((2, 6)), np.zeros((2, 6))), 0.05).shape == (2, 6)
    controller.reset(np.full((4, 1, 6), 0.1))  # a new batch, of another shape
    assert controller.batch_shape == (4, 1)
    assert controller.step(WheelMeasurements(np.zeros((4, 1, 6)), np.zeros((4, 1, 6))), 0.05).shape == (4, 1, 6)
    controller.reset(np.zeros(6))  # back to one rover
    assert controller.step(WheelMeasurements(np.zeros(6), np.zeros(6)), 0.05).shape == (6,)


@pytest.mark.parametrize("name", ["fuzzy", "pi"])
def test_batch_reset_is_bumpless_for_every_rover(name: str) -> None:
    rng = np.random.default_rng(21)
    controller = make_controller(name)
    for _ in range(5):  # build up some state first
        controller.step(WheelMeasurements(*random_wheel_speeds(rng, (7, 6))), 0.05)
    limit = controller.params.max_torque_nm
    initial = rng.uniform(-1.2 * limit, 1.2 * limit, (7, 6))
    controller.reset(initial)
    clipped = np.clip(initial, -limit, limit)
    assert_allclose(controller.torques_nm, clipped, atol=0.0)
    measured, desired = random_wheel_speeds(rng, (7, 6))
    first = controller.step(WheelMeasurements(measured, desired), 0.05)
    if name == "pi":
        assert_allclose(first, clipped, atol=0.0)
    else:
        change = infer_torque_changes(measured, desired, controller.params).torque_changes_nm
        assert_allclose(first, np.clip(clipped + change, -limit, limit), atol=1e-15)
        assert np.all(np.abs(first - clipped) <= 3.0 * controller.params.tau_0_nm + 1e-15)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_a_step_of_another_batch_shape_than_the_state_is_rejected(name: str) -> None:
    controller = make_controller(name)
    controller.reset(np.zeros((200, 6)))
    with pytest.raises(ControllerError, match=r"shape \(6,\), but the controller's state has shape \(200, 6\)"):
        controller.step(WheelMeasurements(np.zeros(6), np.zeros(6)), 0.05)
    fresh = make_controller(name)
    fresh.step(WheelMeasurements(np.zeros((3, 6)), np.zeros((3, 6))), 0.05)  # the first step fixes the batch
    with pytest.raises(ControllerError, match="call reset with torques of the new shape"):
        fresh.step(WheelMeasurements(np.zeros((4, 6)), np.zeros((4, 6))), 0.05)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
@pytest.mark.parametrize(
    ("torques", "match"),
    [
        (np.zeros((3, 5)), r"initial_torques_nm must have shape \(6,\) or \(\.\.\., 6\) for a batch of rovers"),
        (np.zeros(()), r"initial_torques_nm must have shape \(6,\) or \(\.\.\., 6\)"),
        (np.where(np.arange(12).reshape(2, 6) == 8, math.nan, 0.0), r"1 non-finite values, the first nan at \(1, 2\)"),
        ([[0.0] * 6, [0.0] * 5], "initial_torques_nm must be 6 real numbers"),
    ],
)
def test_invalid_batch_reset_torques(name: str, torques, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        make_controller(name).reset(torques)


def test_batch_measurements() -> None:
    speeds = np.arange(24.0).reshape(2, 2, 6)
    m = WheelMeasurements(speeds, speeds - 1.0, suspension_angles_rad=np.zeros((2, 2, 4)))
    assert m.batch_shape == (2, 2)
    assert m.wheel_speeds_rad_s.shape == (2, 2, 6) and not m.wheel_speeds_rad_s.flags.writeable
    assert m.suspension_angles_rad is not None and m.suspension_angles_rad.shape == (2, 2, 4)
    assert_allclose(m.speed_errors_rad_s, np.ones((2, 2, 6)), atol=0.0)
    speeds[0, 0, 0] = 100.0
    assert m.wheel_speeds_rad_s[0, 0, 0] == 0.0
    assert WheelMeasurements(np.zeros(6), np.zeros(6)).batch_shape == ()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wheel_speeds_rad_s": np.zeros((3, 5))}, r"wheel_speeds_rad_s must have shape \(6,\) or \(\.\.\., 6\)"),
        ({"desired_speeds_rad_s": np.zeros(6)}, r"desired_speeds_rad_s must have shape \(3, 6\) like wheel_speeds"),
        ({"desired_speeds_rad_s": np.zeros((1, 6))}, r"shape \(3, 6\) like wheel_speeds_rad_s, got shape \(1, 6\)"),
        ({"suspension_angles_rad": np.zeros(4)}, r"suspension_angles_rad must have shape \(3, 4\)"),
        ({"wheel_speeds_rad_s": np.full((3, 6), math.inf)}, r"must be finite, got 18 non-finite values, the first inf"),
    ],
)
def test_invalid_batch_measurements(kwargs: dict, match: str) -> None:
    arguments = {"wheel_speeds_rad_s": np.zeros((3, 6)), "desired_speeds_rad_s": np.zeros((3, 6))} | kwargs
    with pytest.raises(ControllerError, match=match):
        WheelMeasurements(**arguments)


def test_as_wheel_array() -> None:
    assert_allclose(as_wheel_array(np.ones((2, 3, 6)), "x"), np.ones((2, 3, 6)), atol=0.0)
    assert as_wheel_array(np.zeros((0, 6)), "x").shape == (0, 6)
    assert_allclose(as_wheel_array([[1, 2, 3, 4]], "x", size=4, batch_shape=(1,)), [[1.0, 2.0, 3.0, 4.0]], atol=0.0)
    with pytest.raises(ControllerError, match=r"x must have shape \(2, 4\) like y, got shape \(4,\)"):
        as_wheel_array(np.zeros(4), "x", size=4, batch_shape=(2,), like="y")
    with pytest.raises(ControllerError, match=r"x must have shape \(6,\), got shape \(2, 6\)"):
        as_wheel_vector(np.zeros((2, 6)), "x")


# ----------------------------------------------------------------------------------------------
# Per-rover parameters


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (2, 2.0),
        (np.float32(0.5), 0.5),
        (np.array(3.0), 3.0),
    ],
)
def test_as_parameter_numbers(value, expected: float) -> None:
    result = as_parameter(value, "p")
    assert isinstance(result, float) and result == expected


def test_as_parameter_arrays_are_read_only_copies() -> None:
    source = np.array([[0.1], [0.2]])
    result = as_parameter(source, "p")
    assert isinstance(result, np.ndarray) and result.shape == (2, 1) and not result.flags.writeable
    source[0, 0] = 9.0
    assert result[0, 0] == 0.1
    assert as_parameter([1, 2, 3, 4, 5, 6], "p").shape == (6,)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.ones((3, 2)), r"p must be a real number or an array of shape \(\.\.\., 1\) \(per rover\) or \(\.\.\., 6\)"),
        (np.ones(4), r"got shape \(4,\)"),
        ([True] * 6, "p must be a real number or an array"),
        (True, "p must be a real number or an array"),
        ("0.1", "p must be a real number or an array"),
        ([[1.0], [2.0, 3.0]], "p must be a real number or an array"),
        (math.nan, "p must be finite"),
        ([[1.0], [math.inf]], r"p must be finite, got 1 non-finite values, the first inf at \(1, 0\)"),
    ],
)
def test_as_parameter_rejects(value, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        as_parameter(value, "p")


def test_parameter_shape() -> None:
    assert parameter_shape(None) == ()
    assert parameter_shape(PIParams()) == ()
    assert parameter_shape(PIParams(kp_nm_s_per_rad=np.full((4, 1), 0.3), max_torque_nm=np.full(6, 0.5))) == (4, 6)
    with pytest.raises(ControllerError, match=r"PIParams array fields must broadcast together, got shapes "
                                              r"kp_nm_s_per_rad \(4, 1\), ki_nm_per_rad \(3, 1\)"):
        PIParams(kp_nm_s_per_rad=np.full((4, 1), 0.3), ki_nm_per_rad=np.full((3, 1), 0.3))


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("pi", PIParams(kp_nm_s_per_rad=np.full((3, 1), 0.4))),
        ("pi", PIParams(max_torque_nm=np.full((2, 3, 6), 0.4))),
        ("fuzzy", FuzzyParams(tau_0_nm=np.full((3, 1), 0.01))),
    ],
)
def test_parameter_arrays_must_fit_the_batch(name: str, params) -> None:
    controller = make_controller(name, params)
    with pytest.raises(ControllerError, match=r"do not fit a batch of wheel arrays of shape \(4, 6\)"):
        controller.reset(np.zeros((4, 6)))
    with pytest.raises(ControllerError, match=r"do not fit a batch of wheel arrays of shape \(6,\)"):
        make_controller(name, params).step(WheelMeasurements(np.zeros(6), np.zeros(6)), 0.05)


@pytest.mark.parametrize("name", ["fuzzy", "pi"])
def test_per_rover_parameters_equal_single_rovers_with_their_own_parameters(name: str) -> None:
    rng = np.random.default_rng(31)
    n = 4
    if name == "pi":
        per_rover = [PIParams(kp_nm_s_per_rad=kp, ki_nm_per_rad=ki, max_torque_nm=0.3, anti_windup="back_calculation")
                     for kp, ki in zip([0.5, 1.0, 2.0, 0.0], [1.0, 0.0, 4.0, 3.0])]
        batch_params = PIParams(
            kp_nm_s_per_rad=np.array([[p.kp_nm_s_per_rad] for p in per_rover]),
            ki_nm_per_rad=np.array([[p.ki_nm_per_rad] for p in per_rover]),
            max_torque_nm=0.3,
            anti_windup="back_calculation",
        )
    else:
        per_rover = [FuzzyParams(tau_0_nm=t, omega_0_rad_s=w, max_torque_nm=m)
                     for t, w, m in zip([0.01, 0.02, 0.05, 0.03], [0.1, 0.05, 0.2, 0.1], [0.3, 0.2, 0.5, 0.7])]
        batch_params = FuzzyParams(
            tau_0_nm=np.array([[p.tau_0_nm] for p in per_rover]),
            omega_0_rad_s=np.array([[p.omega_0_rad_s] for p in per_rover]),
            max_torque_nm=np.array([[p.max_torque_nm] for p in per_rover]),
        )
    batch = make_controller(name, batch_params)
    singles = [make_controller(name, p) for p in per_rover]
    initial = rng.uniform(-0.2, 0.2, (n, 6))
    batch.reset(initial)
    for i in range(n):
        singles[i].reset(initial[i])
    for _ in range(10):
        measured, desired = random_wheel_speeds(rng, (n, 6))
        out = batch.step(WheelMeasurements(measured, desired), 0.05)
        for i in range(n):
            expected = singles[i].step(WheelMeasurements(measured[i], desired[i]), 0.05)
            assert_allclose(out[i], expected, rtol=0.0, atol=0.0)


def test_factory_example_runs() -> None:
    failures, attempted = doctest.testmod(registry_module, verbose=False)
    assert attempted >= 5
    assert failures == 0
