"""Rover geometry (Appendix A), mass distribution (3.2.2.1), presets and ROS 2 parameter files."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from rover_model.errors import GeometryError
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry, preset
from rover_model.mass import Manipulator, MassDistribution, PointMass, rover_center_of_mass


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_build_and_reproduce_their_layout(name):
    g = preset(name)
    nom = g.nominal
    # The flat-ground configuration puts the three axles on one horizontal line, rear < middle < front.
    assert nom.rear_axle_m[1] == 0.0 and nom.front_axle_m[1] == 0.0
    assert nom.rear_axle_m[0] < 0.0 < nom.front_axle_m[0]
    # Re-deriving the Appendix A parameters from the nominal layout gives them back.
    again = RoverGeometry.from_layout(
        rear_spacing_m=-nom.rear_axle_m[0], front_spacing_m=nom.front_axle_m[0], bogie_pivot_m=nom.bogie_pivot_m,
        rocker_pivot_m=nom.rocker_pivot_m, track_width_m=g.track_width_m, wheel_radius_m=g.wheel_radius_m,
        wheel_width_m=g.wheel_width_m, mass=g.mass)
    for key in ("l1_m", "l2_m", "l3_m", "l4_m", "alpha_rad", "beta_rad"):
        assert_allclose(getattr(again, key), getattr(g, key), rtol=1e-12)
    assert_allclose(g.gamma_rad, nom.theta1_rad)


def test_fsrl_published_figures():
    g = preset("fsrl")
    inch = 0.0254
    # 14 in footprint (axle to axle plus a wheel diameter), 13 in wide (track plus a wheel width).
    assert_allclose(g.wheelbase_m + 2 * g.wheel_radius_m, 14 * inch, rtol=1e-3)
    assert_allclose(g.track_width_m + g.wheel_width_m, 13 * inch, rtol=1e-3)
    # Centre of mass above the rocker pivot: the thesis's 60/30/10 split (4.3.1) follows from the pivot layout:
    # the rocker carries W (x_b - x_c)/(x_b - x_rear) at the rear, the bogie the rest split by its lever arms.
    nom = g.nominal
    xr, xb, x1, x3 = nom.rocker_pivot_m[0], nom.bogie_pivot_m[0], nom.rear_axle_m[0], nom.front_axle_m[0]
    n1 = (xb - xr) / (xb - x1)
    n3 = (1 - n1) * xb / x3
    assert_allclose([n1, 1 - n1 - n3, n3], [0.6, 0.3, 0.1], atol=1e-9)


def test_lsr1_published_figures():
    g = preset("lsr1")
    assert_allclose(g.total_mass_kg, 7.0, rtol=1e-12)
    assert_allclose(g.wheel_radius_m * 2, 0.20)
    assert_allclose(g.wheelbase_m + 2 * g.wheel_radius_m, 0.97, rtol=1e-9)
    assert_allclose(g.track_width_m + g.wheel_width_m, 0.70, rtol=1e-9)
    arm = g.mass.manipulator
    assert arm is not None
    assert_allclose(arm.mass_kg, 1.0)
    assert_allclose(arm.upper_arm_length_m + arm.forearm_length_m, 0.7)


@pytest.mark.parametrize("field, value, match", [
    ("l1_m", -0.1, "l1_m"), ("l3_m", 0.0, "l3_m"), ("wheel_radius_m", math.nan, "wheel_radius_m"),
    ("alpha_rad", 3.5, "alpha_rad"), ("beta_rad", 0.0, "beta_rad"), ("track_width_m", 0.01, "overlap"),
])
def test_invalid_parameters_rejected(field, value, match):
    g = preset("fsrl")
    kwargs = {k: getattr(g, k) for k in ("l1_m", "l2_m", "l3_m", "l4_m", "alpha_rad", "beta_rad", "track_width_m",
                                         "wheel_radius_m", "wheel_width_m")}
    kwargs[field] = value
    with pytest.raises(GeometryError, match=match):
        RoverGeometry(mass=g.mass, **kwargs)


def test_rover_that_cannot_stand_is_rejected():
    g = preset("fsrl")
    base = dict(rear_spacing_m=0.13, front_spacing_m=0.13, track_width_m=0.29, wheel_radius_m=0.05,
                wheel_width_m=0.04)
    # Centre of mass ahead of the bogie pivot: the rear wheel would need a negative load.
    heavy_nose = replace(g.mass, body_com_m=(0.25, 0.0, 0.0))
    with pytest.raises(GeometryError, match="cannot stand"):
        RoverGeometry.from_layout(bogie_pivot_m=(0.03, 0.06), rocker_pivot_m=(-0.06, 0.14), mass=heavy_nose, **base)
    # Wheels overlapping.
    with pytest.raises(GeometryError, match="overlap"):
        RoverGeometry.from_layout(**{**base, "rear_spacing_m": 0.08}, bogie_pivot_m=(0.03, 0.06),
                                  rocker_pivot_m=(-0.04, 0.14), mass=g.mass)
    # Pivots below the axles.
    with pytest.raises(GeometryError, match="above the wheel axles"):
        RoverGeometry.from_layout(bogie_pivot_m=(0.03, -0.02), rocker_pivot_m=(-0.06, 0.14), mass=g.mass, **base)
    # Centre of mass beside the track.
    with pytest.raises(GeometryError, match="to the side"):
        RoverGeometry.from_layout(bogie_pivot_m=(0.03, 0.06), rocker_pivot_m=(-0.06, 0.14),
                                  mass=replace(g.mass, body_com_m=(0.0, 0.5, 0.0)), **base)


def test_unknown_preset():
    with pytest.raises(GeometryError, match="unknown geometry preset"):
        preset("curiosity")


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_yaml_round_trip_in_ros2_parameter_format(tmp_path, name):
    g = preset(name)
    g = g.with_mass(replace(g.mass, samples=(PointMass(0.2, (0.05, -0.02, 0.03)), PointMass(0.1, (0, 0, 0)))))
    path = tmp_path / "geometry.yaml"
    g.save_yaml(path, node_name="/sim")
    doc = yaml.safe_load(path.read_text())
    assert doc["/sim"]["ros__parameters"]["geometry"]["l1_m"] == g.l1_m
    back = RoverGeometry.load_yaml(path)
    assert back == g
    # Dotted keys, as ros2 param dump may write them, load as well.
    flat = {"/**": {"ros__parameters": g.to_parameters()}}
    path.write_text(yaml.safe_dump(flat))
    assert RoverGeometry.load_yaml(path) == g


def test_yaml_errors(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("just: text\n")
    with pytest.raises(GeometryError, match="ros__parameters"):
        RoverGeometry.load_yaml(path)
    params = preset("fsrl").to_parameters()
    del params["geometry.l2_m"]
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    with pytest.raises(GeometryError, match="l2_m"):
        RoverGeometry.load_yaml(path)
    with pytest.raises(GeometryError, match="cannot read"):
        RoverGeometry.load_yaml(tmp_path / "missing.yaml")


def test_center_of_mass_by_hand():
    mass = MassDistribution(body_mass_kg=2.0, body_com_m=(0.1, 0.0, 0.0), wheel_mass_kg=0.5)
    wheels = np.zeros((6, 3))
    wheels[:, 0] = [-1, 0, 1, -1, 0, 1]
    wheels[3:, 1] = 1.0
    pivots = np.zeros((4, 3))
    com = rover_center_of_mass(mass, [0.0, 0.5, 1.0], np.eye(3), wheels, pivots)
    # body 2 kg at (0.1, 0.5, 1.0); wheels 3 kg centred at (0, 0.5, 0).
    assert_allclose(com, [0.2 / 5.0, 0.5, 2.0 / 5.0])
    # A rotated body carries its own centre of mass with it.
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    com = rover_center_of_mass(mass, [0.0, 0.5, 1.0], rot, wheels, pivots)
    assert_allclose(com, [0.0, (2.0 * 0.6 + 1.5) / 5.0, 0.4])


def test_manipulator_configuration_moves_the_center_of_mass():
    arm = Manipulator(base_position_m=(0.2, 0.0, 0.1), upper_arm_length_m=0.3, forearm_length_m=0.3,
                      upper_arm_mass_kg=0.4, forearm_mass_kg=0.4, tool_mass_kg=0.2, held_sample_mass_kg=0.1)
    # Straight out forward: rods' midpoints at 0.15 and 0.45 m, tool and sample at the 0.6 m tip.
    assert_allclose(arm.center_of_mass_m(), [0.2 + (0.4 * 0.15 + 0.4 * 0.45 + 0.3 * 0.6) / 1.1, 0.0, 0.1])
    up = arm.with_joint_angles((0.0, math.pi / 2, 0.0))
    assert_allclose(up.center_of_mass_m(), [0.2, 0.0, 0.1 + (0.4 * 0.15 + 0.4 * 0.45 + 0.3 * 0.6) / 1.1],
                    atol=1e-12)
    side = arm.with_joint_angles((math.pi / 2, 0.0, 0.0))
    assert_allclose(side.center_of_mass_m()[:2], [0.2, (0.4 * 0.15 + 0.4 * 0.45 + 0.3 * 0.6) / 1.1], atol=1e-12)
    folded = arm.with_joint_angles((0.0, 0.0, math.pi))
    assert_allclose(folded.link_points_m()[2], [0.2, 0.0, 0.1], atol=1e-12)
    with pytest.raises(GeometryError):
        Manipulator(base_position_m=(0, 0), upper_arm_length_m=0.3, forearm_length_m=0.3, upper_arm_mass_kg=0.4,
                    forearm_mass_kg=0.4)
    with pytest.raises(GeometryError):
        MassDistribution(body_mass_kg=-1.0)
    with pytest.raises(GeometryError):
        PointMass(math.inf, (0, 0, 0))


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_shipped_parameter_files_match_the_presets(name):
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "rover_model" / "config" / f"geometry_{name}.yaml"
    assert RoverGeometry.load_yaml(path) == preset(name)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_load_geometry_takes_a_preset_or_a_parameter_file(tmp_path, monkeypatch, name):
    assert load_geometry(name) == preset(name)
    g = preset(name).with_mass(replace(preset(name).mass, body_mass_kg=preset(name).mass.body_mass_kg + 0.5))
    g.save_yaml(tmp_path / "rover.yaml")
    assert load_geometry(str(tmp_path / "rover.yaml")) == g
    # Relative to the working directory, and with ``~`` expanded.
    monkeypatch.chdir(tmp_path)
    assert load_geometry("rover.yaml") == g
    monkeypatch.setenv("HOME", str(tmp_path))
    assert load_geometry("~/rover.yaml") == g


def test_load_geometry_refusals_name_the_presets(tmp_path):
    params = preset("fsrl").to_parameters()
    params["geometry.mass.body_com_m"] = 3   # a number where a position is needed
    (tmp_path / "bad_com.yaml").write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    (tmp_path / "list.yaml").write_text("- a\n- b\n")
    cases = [("moon", "'moon' is neither a preset"), ("", "must be a preset"), ("   ", "must be a preset"),
             (None, "must be a preset"), (str(tmp_path), "nor an existing geometry parameter file"),
             (str(tmp_path / "none.yaml"), "nor an existing geometry parameter file"),
             (str(tmp_path / "bad_com.yaml"), "does not describe a rover"),
             (str(tmp_path / "list.yaml"), "not a ROS 2 parameter file")]
    for source, words in cases:
        with pytest.raises(GeometryError, match=words) as info:
            load_geometry(source)
        if words != "not a ROS 2 parameter file":
            assert "fsrl, lsr1" in str(info.value), source

