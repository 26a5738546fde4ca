"""rover_traction.registry: one entry per controller; gain fields from the parameter dataclasses; no import circle."""

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import rover_traction
from rover_model.units import OZ_IN_TO_NM
from rover_traction.controller import (ControllerError, ModelContext, TractionController, WheelMeasurements,
                                       ZeroController)
from rover_traction.fuzzy import FuzzyParams, FuzzyTractionController
from rover_traction.pi import PIController, PIParams
from rover_traction.registry import (CONTROLLER_NAMES, CONTROLLERS, controller_entry, gain_fields, make_controller,
                                     params_from_gains)

PACKAGE = Path(rover_traction.__file__).resolve().parent


def test_one_entry_per_controller():
    assert CONTROLLER_NAMES == tuple(e.name for e in CONTROLLERS) and len(set(CONTROLLER_NAMES)) == len(CONTROLLERS)
    assert {n: (controller_entry(n).controller_type, controller_entry(n).params_type) for n in ("fuzzy", "pi", "off")
            } == {"fuzzy": (FuzzyTractionController, FuzzyParams), "pi": (PIController, PIParams),
                  "off": (ZeroController, None)}
    for entry in CONTROLLERS:
        controller = make_controller(entry.name)
        assert isinstance(controller, entry.controller_type) and controller.name == entry.name
        assert isinstance(controller, TractionController)
    with pytest.raises(ControllerError, match="unknown traction controller 'bangbang'; valid names are 'fuzzy'"):
        controller_entry("bangbang")
    with pytest.raises(ControllerError, match="takes a PIParams or None"):
        make_controller("pi", FuzzyParams())


def test_gain_fields_are_every_field_of_the_parameter_dataclasses_with_units_and_ranges():
    fields = gain_fields()
    assert [g.name for g in fields] == [f"{e.name}.{f.name}" for e in CONTROLLERS if e.params_type
                                        for f in dataclasses.fields(e.params_type)]
    by_name = {g.name: g for g in fields}
    assert (by_name["pi.kp_nm_s_per_rad"].default, by_name["pi.kp_nm_s_per_rad"].unit,
            by_name["pi.kp_nm_s_per_rad"].range) == (0.5, "N m s/rad", (0.0, 100.0))
    assert by_name["pi.ki_nm_per_rad"].range == (0.0, 1000.0)
    assert by_name["pi.max_torque_nm"].default == 100.0 * OZ_IN_TO_NM == 0.7061551814226043
    assert (by_name["pi.anti_windup"].default, by_name["pi.anti_windup"].range) == ("conditional", None)
    assert (by_name["pi.tracking_time_s"].default, by_name["pi.tracking_time_s"].none_value) == (0.0, 0.0)
    assert [(g.field, g.default, g.unit) for g in gain_fields("fuzzy")] == [
        ("tau_0_nm", 0.01, "N m"), ("omega_0_rad_s", 0.1, "rad/s"), ("max_torque_nm", 0.7061551814226043, "N m")]
    assert gain_fields("off") == ()
    assert all(g.description for g in fields)


def test_params_from_gains():
    assert params_from_gains("pi", {}) == PIParams()
    assert params_from_gains("pi", {"pi.tracking_time_s": 0.0}).tracking_time_s is None
    assert params_from_gains("pi", {"pi.tracking_time_s": 2.0, "pi.kp_nm_s_per_rad": 0.8}) == PIParams(
        kp_nm_s_per_rad=0.8, tracking_time_s=2.0)
    assert params_from_gains("fuzzy", {"fuzzy.omega_0_rad_s": 0.2, "pi.kp_nm_s_per_rad": 9.0}) == FuzzyParams(
        omega_0_rad_s=0.2)
    assert params_from_gains("off", {}) is None
    with pytest.raises(ControllerError, match="FuzzyParams.tau_0_nm"):
        params_from_gains("fuzzy", {"fuzzy.tau_0_nm": 1.0})


def test_the_package_exports_its_public_names():
    for name in rover_traction.__all__:
        assert getattr(rover_traction, name) is not None, name
    assert rover_traction.make_controller is make_controller
    assert rover_traction.CONTROLLER_NAMES is CONTROLLER_NAMES


def _imports(path):
    tree = ast.parse(path.read_text())
    return {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | {
        a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}


def test_no_import_circle_between_the_base_and_the_controllers():
    base = _imports(PACKAGE / "controller.py")
    assert not base & {"rover_traction.fuzzy", "rover_traction.pi", "rover_traction.registry", "rover_traction"}
    for module in ("fuzzy.py", "pi.py"):
        assert "rover_traction.registry" not in _imports(PACKAGE / module), module


def test_measurements_carry_an_optional_model_context():
    from rover_model.geometry import preset

    context = ModelContext(geometry=preset("fsrl"), mu_static=0.6, normal_forces_n=np.full(6, 2.0))
    m = WheelMeasurements(np.zeros(6), np.ones(6), context=context)
    assert m.context is context and not m.context.normal_forces_n.flags.writeable
    assert WheelMeasurements(np.zeros(6), np.ones(6)).context is None
    with pytest.raises(ControllerError, match="mu_static"):
        ModelContext(mu_static=float("nan"))
    with pytest.raises(ControllerError, match="normal_forces_n"):
        ModelContext(normal_forces_n=[1.0, 2.0])
    with pytest.raises(ControllerError, match="posture must be a Posture"):
        ModelContext(posture="flat")
    with pytest.raises(ControllerError, match="context must be a ModelContext"):
        WheelMeasurements(np.zeros(6), np.ones(6), context={"mu_static": 0.6})
