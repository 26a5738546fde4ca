"""Tests of the common controller interface, the "off" controller and the factory."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import RoverModelError
from rover_traction.controller import (
    CONTROLLER_NAMES,
    WHEEL_NAMES,
    ControllerError,
    TractionController,
    WheelMeasurements,
    ZeroController,
    as_wheel_vector,
    check_period_s,
    make_controller,
)
from rover_traction.fuzzy import FuzzyParams, FuzzyTractionController
from rover_traction.pi import PIController, PIParams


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
