"""The MuJoCo plant against hand calculations and the project's statics: forces at rest, totals and creep on
slopes, no explosion on the courses, the friction law, determinism, and the interface of RoverSimulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.geometry import preset
from rover_model.kinematics import solve_posture
from rover_model.statics import solve_statics
from rover_traction.mujoco_model import MujocoSettings
from rover_traction.mujoco_plant import MujocoPlant
from rover_traction.simulation import Randomisation
from rover_traction.tasks import make_task

QUIET = Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0, sensor_noise=False)
G = 9.80665


def _at_rest(task, settings=MujocoSettings(), seconds=0.5, **kwargs):
    """A plant left at rest (its holding torques commanded) for ``seconds`` after its settling."""
    plant = MujocoPlant(task, randomisation=QUIET, settings=settings, **kwargs)
    for _ in range(round(seconds / plant.dt_s)):
        plant.advance(plant.initial_torques_nm)
    return plant


def hand_normal_forces(geometry) -> np.ndarray:
    """Normal forces (rear, middle, front) of one side on flat ground, N, every mass where it is.

    Each side carries half of the body (its weight where its centre of mass is: the differential shares the body's
    pitching moment equally between the rockers); the bogie turns freely about its pivot and the rocker about
    the body's, each loaded by its own weight at the centroid of its three joints and by the wheels' weights at
    their axles; no traction on flat ground at rest. Unknowns: the three normal forces and the bogie pivot's load.
    """
    nom, m = geometry.nominal, geometry.mass
    body_kg, body_com = m.body_fixed_mass()
    x_p, x_r, x_b, x_f = nom.rocker_pivot_m[0], nom.rear_axle_m[0], nom.bogie_pivot_m[0], nom.front_axle_m[0]
    x_body = x_p + body_com[0]
    wheel, rocker, bogie, body = (G * v for v in (m.wheel_mass_kg, m.rocker_mass_kg, m.bogie_mass_kg, body_kg))
    rocker_c, bogie_c = (x_p + x_r + x_b) / 3.0, (x_b + 0.0 + x_f) / 3.0
    a = np.array([[0.0, -x_b, x_f - x_b, 0.0],                 # bogie: moments about its pivot
                  [0.0, 1.0, 1.0, -1.0],                        # bogie: vertical forces (pivot load F down)
                  [x_r - x_p, 0.0, 0.0, x_b - x_p],             # rocker: moments about the body pivot
                  [1.0, 1.0, 1.0, 0.0]])                        # the side: vertical forces
    b = np.array([bogie * (bogie_c - x_b) + wheel * (-x_b + x_f - x_b),
                  bogie + 2.0 * wheel,
                  wheel * (x_r - x_p) + rocker * (rocker_c - x_p) + body / 2.0 * (x_body - x_p),
                  body / 2.0 + rocker + bogie + 3.0 * wheel])
    return np.linalg.solve(a, b)[:3]


def test_hand_calculation_reproduces_the_feasibility_study():
    """The oracle's own check: the study's figures for the lab rover (6.65 / 12.71 / 6.63 N)."""
    assert_allclose(hand_normal_forces(preset("fsrl")), [6.65, 12.71, 6.63], atol=0.005)


@pytest.mark.parametrize("geometry", ["fsrl", "lsr1"])
def test_flat_ground_at_rest_masses_where_they_are(geometry):
    g = preset(geometry)
    plant = _at_rest(make_task("flat", geometry=g))
    expected = np.tile(hand_normal_forces(g), 2)
    assert_allclose(plant.normal[0], expected, atol=0.05)
    assert math.isclose(plant.normal[0].sum(), g.total_mass_kg * G, rel_tol=1e-4)
    assert np.abs(plant.traction[0]).max() < 0.05 and np.abs(plant.lateral[0]).max() < 0.05 * g.total_mass_kg


@pytest.mark.parametrize("geometry", ["fsrl", "lsr1"])
def test_flat_ground_at_rest_weight_at_the_centre_of_mass_is_the_statics(geometry):
    """With the weight lumped at the centre of mass MuJoCo gives the project's statics (thesis 3.2 routes every
    weight through the centre of mass), which differ from the forces with every mass where it is."""
    g = preset(geometry)
    task = make_task("flat", geometry=g)
    plant = _at_rest(task, MujocoSettings(weight_at="centre_of_mass"))
    pose = solve_posture(task.terrain, g, task.start_x_m, task.start_y_m, task.heading_rad)
    statics = solve_statics(task.terrain, g, pose, mu=task.mu_static, objective="traction", motors=task.motors)
    assert_allclose(plant.normal[0], statics.normal_forces_n, atol=0.05)
    assert np.abs(statics.normal_forces_n - np.tile(hand_normal_forces(g), 2)).max() > 1.0
