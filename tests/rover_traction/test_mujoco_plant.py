"""The MuJoCo plant against hand calculations and the project's statics: forces at rest, totals and creep on
slopes, no explosion on the courses, the friction law, determinism, and the interface of RoverSimulator."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.errors import RoverModelError
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture
from rover_model.planar import WheelState
from rover_model.stability import EARTH_GRAVITY_M_S2 as G
from rover_model.statics import solve_statics
from rover_traction.controller import WheelMeasurements
from rover_traction.registry import make_controller
from rover_traction.mujoco_model import MujocoSettings
from rover_traction.mujoco_plant import MujocoPlant
from rover_traction.simulation import Outcome, Randomisation, RoverSimulator, SensorParams, simulate
from rover_traction.tasks import Task, make_task

QUIET = Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0, sensor_noise=False)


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
    assert np.abs(plant.traction[0]).max() < 0.05 and np.abs(plant.lateral[0]).max() < 0.05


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


def _slope_task(deg: float, mu: float = 0.8) -> Task:
    """The lab rover parked in the middle of a uniform slope rising along its heading."""
    g = preset("fsrl")
    terrain = terrain_mod.slope(math.radians(deg), length_m=1.5, width_m=1.0)
    return Task(name=f"slope{deg:g}", terrain=terrain, geometry=g, start_x_m=0.75,
                start_y_m=0.5 - g.track_width_m / 2.0 + 0.012, heading_rad=0.0, goal_distance_m=0.5,
                time_limit_s=60.0, mu_static=mu, mu_dynamic=0.9 * mu)


@pytest.mark.parametrize("weight_at", ["parts", "centre_of_mass"])
@pytest.mark.parametrize("deg", [0.0, 5.0, 10.0, 17.0])
def test_uniform_slope_at_rest_totals_and_creep(deg, weight_at):
    """Held by the statics' torques on a slope whose friction exceeds the need, the contact forces add up to the
    weight's components (to 1 % of the weight) and the rover creeps less than 0.1 mm/s."""
    task = _slope_task(deg)
    plant = _at_rest(task, MujocoSettings(weight_at=weight_at), seconds=1.0)
    start = plant.readings().body_position_m[0]
    for _ in range(200):
        plant.advance(plant.initial_torques_nm)
    creep_m_s = np.linalg.norm(plant.readings().body_position_m[0] - start) / 2.0
    weight, angle = plant.rover.weight_n, math.radians(deg)
    assert abs(plant.normal[0].sum() - weight * math.cos(angle)) <= 0.01 * weight
    assert abs(plant.traction[0].sum() - weight * math.sin(angle)) <= 0.01 * weight
    assert abs(plant.lateral[0].sum()) <= 0.01 * weight
    assert creep_m_s < 1e-4
    assert np.all(plant.states[0] == WheelState.STICK)


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", [
    ("slope18", dict(mu_static=0.8, mu_dynamic=0.7)),
    ("step_then_slope", dict(mu_static=0.8, mu_dynamic=0.7)),
    ("mars", {}),
    ("custom", dict(slope_deg=0.0, step_height_m=0.05, mu_static=0.8, mu_dynamic=0.7)),
])
def test_no_explosion_over_steps_and_crests(name, overrides):
    """Driven by the PI controller over every feature of a course (friction raised where the course's own does not
    let it through): no contact force above 10 times the weight, no penetration above 1 mm, and the mechanical
    energy never gains more than the motors' work over any stretch beyond the contacts' elastic energy (10 mJ,
    the work of lifting the rover by 0.2 mm; a thrown rover gains joules). About 6 s each."""
    task = make_task(name, **overrides)
    plants = []

    def build(task, **kwargs):
        plants.append(MujocoPlant(task, **kwargs))
        return plants[-1]

    res = simulate(task, make_controller("pi"), n_trials=1, seed=2, plant=build)
    plant = plants[0]
    assert res.trials.outcome[0] == Outcome.REACHED
    assert plant.max_contact_force_n[0] < 10.0 * plant.rover.weight_n
    assert plant.max_penetration_m[0] < 1e-3
    assert plant.max_energy_rise_j[0] < 0.01
    assert plant.motor_work_j[0] > 5.0


@pytest.mark.slow
@pytest.mark.parametrize("slope_deg, mu, climbs", [(20.0, 0.33, False), (10.0, 0.6, True)])
def test_friction_law(slope_deg, mu, climbs):
    """20 degrees at mu 0.33 (below tan 20 = 0.36) is climbed in no trial, 10 degrees at mu 0.6 in every one
    (PI, 4 randomised trials each; about 25 s for the 10 degree ones)."""
    task = make_task("custom", slope_deg=slope_deg, step_height_m=0.0, mu_static=mu, mu_dynamic=mu * 0.28 / 0.33)
    res = simulate(task, make_controller("pi"), n_trials=4, seed=7, plant=MujocoPlant)
    reached = res.trials.outcome == Outcome.REACHED
    assert np.all(reached) if climbs else not np.any(reached)


def test_slipping_wheels_get_the_dynamic_friction():
    """A wheel driven beyond its grip spins: its contact switches to the dynamic coefficient and slides at exactly
    mu_d N, its state is slipping forward; each wheel's coefficient follows its own slip."""
    task = make_task("flat", mu_static=0.33, mu_dynamic=0.28)
    plant = MujocoPlant(task, randomisation=QUIET, hold_start=False)
    model = plant._models[0]
    wheels = plant.rover.wheel_geoms
    assert_allclose(model.geom_friction[wheels, 0], task.mu_static)
    assert not plant.slipping.any()
    for _ in range(50):
        plant.advance([0.0, 0.7, 0.0, 0.0, 0.0, 0.0])                # the middle right wheel only
    slipping = plant.slipping[0]
    assert slipping[1] and plant.states[0, 1] == WheelState.SLIP_FORWARD
    assert plant.omega[0, 1] * task.geometry.wheel_radius_m - plant.v[0] > 0.01
    assert_allclose(plant.traction[0, 1] / plant.normal[0, 1], task.mu_dynamic, rtol=1e-3)
    assert_allclose(model.geom_friction[wheels, 0], np.where(slipping, task.mu_dynamic, task.mu_static))
    assert not slipping.all()
    assert np.all(plant.slip_speed_m_s[0][~slipping] < plant.settings.slip_speed_m_s)


def test_same_seed_same_trial_bit_for_bit():
    """Two plants of one seed, and one plant reset, step the same trials to the same bits (contact-rich course)."""
    task = make_task("step_then_slope", mu_static=0.8, mu_dynamic=0.7)

    def run(plant):
        controller = make_controller("pi")
        controller.reset(plant.initial_torques_nm)
        desired = np.full((plant.n_trials, 6), task.desired_wheel_speed_rad_s)
        for _ in range(120):
            held = plant.sample_tachometers()
            plant.advance(controller.step(WheelMeasurements(held, desired, time_s=plant.time_s), plant.dt_s))
        return (np.stack([d.qpos.copy() for d in plant._datas]), plant.normal, plant.readings().acceleration_m_s2,
                plant.results().energy_j)

    first = MujocoPlant(task, n_trials=2, seed=11)
    a = run(first)
    b = run(MujocoPlant(task, n_trials=2, seed=11))
    first.reset()
    c = run(first)
    for x, y, z in zip(a, b, c):
        assert np.array_equal(x, y) and np.array_equal(x, z)
    assert not np.array_equal(a[0][0], a[0][1])                     # the two trials differ


def test_interface_of_the_quasi_static_plant():
    """The same randomisation from the same seed as RoverSimulator, its readings and columns, and simulate()
    drives it: on flat ground PI rolls at the asked speed without slip."""
    task = make_task("flat", goal_distance_m=0.15, time_limit_s=20.0)
    quasi = RoverSimulator(task, n_trials=3, seed=5)
    plant = MujocoPlant(task, n_trials=3, seed=5)
    for name in ("mu_static", "mu_dynamic", "start_offset_m", "initial_torques_nm", "dt_s"):
        assert_allclose(getattr(plant, name), getattr(quasi, name), rtol=0, atol=0)
    assert_allclose(plant._k_out, quasi._k_out, rtol=0, atol=0)
    readings = plant.readings()
    for name in ("wheel_speeds_rad_s", "suspension_angles_rad", "acceleration_m_s2", "body_position_m",
                 "body_quaternion_xyzw", "distance_m"):
        assert getattr(readings, name).shape == getattr(quasi.readings(), name).shape
    assert_allclose(readings.distance_m, 0.0, atol=1e-5)
    assert_allclose(readings.acceleration_m_s2[:, 2], G, atol=0.1)          # the accelerometer reads 1 g up
    assert_allclose(readings.body_quaternion_xyzw, quasi.readings().body_quaternion_xyzw, atol=1e-4)
    res = simulate(task, make_controller("pi"), n_trials=2, seed=3, plant=MujocoPlant, randomisation=QUIET,
                   sensors=SensorParams(tach_noise_sd_rad_s=0.0, tach_resolution_rad_s=0.0), trace=True)
    assert np.all(res.trials.outcome == Outcome.REACHED)
    late = res.trace.time_s > 3.0
    r = task.geometry.wheel_radius_m
    assert_allclose(res.trace.wheel_speeds_rad_s[late], task.desired_wheel_speed_rad_s, atol=0.03)
    assert_allclose(res.trace.speed_m_s[late], task.desired_wheel_speed_rad_s * r, rtol=0.05)
    assert res.trials.mean_slip.max() < 0.02
    expected = 0.15 / (task.desired_wheel_speed_rad_s * r)
    assert expected < res.trials.time_s[0] < expected + 2.0


def test_bad_arguments_are_refused():
    task = make_task("flat")
    with pytest.raises(RoverModelError, match="whole number of physics steps"):
        MujocoPlant(task, control_rate_hz=300.0)
    with pytest.raises(RoverModelError, match="n_trials"):
        MujocoPlant(task, n_trials=0)
    plant = MujocoPlant(task, n_trials=2)
    with pytest.raises(RoverModelError, match="shape"):
        plant.advance(np.zeros((3, 6)))
    with pytest.raises(RoverModelError, match="finite"):
        plant.advance(np.full(6, np.nan))


def test_side_slope_beyond_the_tip_over_angle_tips():
    """Parked across a slope steeper than its tip-over angle (centre of mass 0.19 m up, half track 0.145 m: about
    37 degrees), with friction enough not to slide, the rover rolls over: TIPPED, and its stability margin,
    about 1 on flat ground, is negative on the way."""
    g = preset("fsrl")
    flat = _at_rest(make_task("flat"), seconds=0.1)
    assert_allclose(flat.stability_margin, 1.0, atol=0.01)
    terrain = terrain_mod.slope(math.radians(45.0), azimuth_rad=math.pi / 2, length_m=1.5, width_m=1.5)
    task = Task(name="side45", terrain=terrain, geometry=g, start_x_m=0.7, start_y_m=0.6, heading_rad=0.0,
                goal_distance_m=0.5, time_limit_s=10.0, mu_static=1.5, mu_dynamic=1.4)
    plant = MujocoPlant(task, randomisation=QUIET, hold_start=False, settings=MujocoSettings(settle_s=0.0))
    margins = []
    while not plant.finished:
        plant.advance(np.zeros(6))
        margins.append(plant.stability_margin[0])
    assert plant.outcome[0] == Outcome.TIPPED and plant.time_s < 3.0
    assert min(margins) < 0.0


@pytest.mark.slow
@pytest.mark.bench
def test_bench_mujoco_reports_both_plants(repo_root):
    """bench_mujoco's runner in miniature (two slope18 trials in this process: about 10 s)."""
    spec = importlib.util.spec_from_file_location("bench_mujoco", repo_root / "bench" / "bench_mujoco.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    lines = []
    figures = bench.run(trial_s=0.5, trials=2, jobs=1, out=lines.append)
    for name in ("fuzzy", "pi"):
        assert figures[f"loop_mujoco_{name}_s"] > 0 and figures[f"loop_quasi_static_{name}_s"] > 0
        assert figures[f"loop_ratio_{name}"] == pytest.approx(
            figures[f"loop_mujoco_{name}_s"] / figures[f"loop_quasi_static_{name}_s"])
    assert figures["batch_mujoco_reached"] == figures["batch_quasi_static_reached"] == 0      # slope18, mu 0.33
    assert any("mujoco / quasi_static" in line for line in lines)
