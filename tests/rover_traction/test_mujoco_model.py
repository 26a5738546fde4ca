"""MuJoCo model generation: the height field is the terrain, the tree is the linkage, masses and motors as described."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.errors import RoverModelError
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture
from rover_model.motor import FSRL_MOTORS
from rover_traction.mujoco_model import MujocoSettings, build_model, initial_qpos
from rover_traction.simulation import ROTOR_INERTIA_KGM2
from rover_traction.tasks import make_task


def _ray_heights(rover, x, y):
    """Heights of the model's ground under points (x, y), by casting rays straight down."""
    m = rover.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    top = float(rover.terrain.heights_m.max()) + 1.0
    down = np.array([0.0, 0.0, -1.0])
    return np.array([top - mujoco.mj_rayHfield(m, d, rover.terrain_geom, np.array([xi, yi, top]), down)
                     for xi, yi in zip(x, y)])


@pytest.mark.parametrize("terrain", [
    terrain_mod.random_rough(rms_height_m=0.02, correlation_length_m=0.1, seed=5, length_m=1.0, width_m=0.6,
                             origin_m=(0.3, -0.2)),
    make_task("step_then_slope").terrain,
    terrain_mod.mars_platform(spacing_m=0.05),
], ids=["rough", "step_then_slope", "mars"])
def test_height_field_is_the_terrain_surface(terrain):
    """Rays hit the height field at the terrain's facet heights anywhere, also inside cells on both sides of the
    diagonals (the two split each cell the same way); float32 storage limits the match to micrometres."""
    rover = build_model(preset("fsrl"), terrain)
    rng = np.random.default_rng(0)
    x = rng.uniform(terrain.x_min_m + 1e-3, terrain.x_max_m - 1e-3, 300)
    y = rng.uniform(terrain.y_min_m + 1e-3, terrain.y_max_m - 1e-3, 300)
    span = float(np.ptp(terrain.heights_m))
    assert_allclose(_ray_heights(rover, x, y), terrain.height(x, y), atol=2e-6 + 1e-6 * span)


@pytest.mark.parametrize("geometry", ["fsrl", "lsr1"])
def test_posture_maps_onto_the_tree(geometry):
    """The free joint, suspension joints and wheels reproduce a solved posture's wheel centres and pivots exactly,
    here with the bogies turned onto a slope and the body rolled on a side slope."""
    g = preset(geometry)
    slope = terrain_mod.step_then_slope(step_height_m=0.0, slope_angle_rad=math.radians(18.0), slope_rise_m=0.3,
                                        approach_length_m=1.5, landing_length_m=0.0, plateau_length_m=1.5,
                                        width_m=2.0)
    cross = terrain_mod.slope(math.radians(8.0), azimuth_rad=math.pi / 2, length_m=3.0, width_m=2.0)
    for terrain in (slope, cross):
        rover = build_model(g, terrain)
        p = solve_posture(terrain, g, 1.5, 0.6, 0.1)
        assert np.abs(p.suspension_angles_rad).max() > 0.03 or abs(p.roll_rad) > 0.1
        d = mujoco.MjData(rover.model)
        d.qpos[:] = initial_qpos(rover, p.body_position_m, p.rotation, p.suspension_angles_rad)
        mujoco.mj_kinematics(rover.model, d)
        assert_allclose(d.xpos[rover.wheel_bodies], p.wheel_centers_m, atol=1e-12)
        pivots = d.xpos[[rover.model.body(n).id for n in ("rocker_right", "bogie_right", "rocker_left",
                                                            "bogie_left")]]
        assert_allclose(pivots, p.pivot_positions_m, atol=1e-12)


@pytest.mark.parametrize("geometry", ["fsrl", "lsr1"])
def test_masses_and_centre_of_mass_are_the_distributions(geometry):
    g = preset(geometry)
    terrain = terrain_mod.flat(3.0, 2.0)
    rover = build_model(g, terrain)
    m = rover.model
    assert math.isclose(m.body_subtreemass[rover.chassis_body], g.total_mass_kg, rel_tol=1e-12)
    assert_allclose(m.body_mass[rover.wheel_bodies], g.mass.wheel_mass_kg)
    for name, mass in (("rocker_right", g.mass.rocker_mass_kg), ("bogie_left", g.mass.bogie_mass_kg)):
        assert math.isclose(m.body_mass[m.body(name).id], mass)
    # On flat ground, level, the tree's centre of mass is the geometry's (body centre + flat_ground_com - ...).
    d = mujoco.MjData(m)
    p = solve_posture(terrain, g, 1.0, 0.6, 0.0)
    d.qpos[:] = initial_qpos(rover, p.body_position_m, p.rotation, p.suspension_angles_rad)
    mujoco.mj_forward(m, d)
    expected = p.body_position_m + g.flat_ground_com_m() - g.body_center_nominal_m()
    assert_allclose(d.subtree_com[rover.chassis_body], expected, atol=1e-12)
    assert_allclose(d.site_xpos[rover.com_site], expected, atol=1e-12)
    assert math.isclose(rover.weight_n, g.total_mass_kg * 9.80665)


def test_motors_joints_and_differential():
    g = preset("fsrl")
    rover = build_model(g, terrain_mod.flat(3.0, 2.0))
    m = rover.model
    for j, motor in enumerate(FSRL_MOTORS):
        dof = rover.wheel_dofs[j]
        assert math.isclose(m.dof_damping[dof], motor.viscous_friction_nm_s_per_rad)
        assert math.isclose(m.dof_frictionloss[dof], motor.coulomb_friction_nm)
        assert math.isclose(m.dof_armature[dof], ROTOR_INERTIA_KGM2 * 501.0 ** 2)
        limit = motor.output_torque_constant_nm_per_a * motor.max_current_a
        assert_allclose(m.actuator_ctrlrange[rover.actuators[j]], [-limit, limit])
        assert m.actuator_trnid[rover.actuators[j], 0] == m.dof_jntid[dof]
    assert 0.0376 < m.dof_armature[rover.wheel_dofs[0]] < 0.0377            # the notes' 0.038 kg m^2
    ranges = m.jnt_range[m.dof_jntid[rover.suspension_dofs]]
    assert_allclose(ranges, [[-g.rocker_limit_rad, g.rocker_limit_rad], [-g.bogie_limit_rad, g.bogie_limit_rad]] * 2)
    assert m.neq == 1 and m.eq_type[0] == mujoco.mjtEq.mjEQ_JOINT
    assert (m.eq_obj1id[0], m.eq_obj2id[0]) == (m.dof_jntid[rover.suspension_dofs[2]],
                                                m.dof_jntid[rover.suspension_dofs[0]])
    assert_allclose(m.eq_data[0, :5], [0.0, -1.0, 0.0, 0.0, 0.0])           # left rocker = - right rocker
    assert m.opt.timestep == 0.001 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MULTICCD


def test_weight_at_centre_of_mass_compensates_every_body():
    rover = build_model(preset("fsrl"), terrain_mod.flat(3.0, 2.0), settings=MujocoSettings(weight_at="centre_of_mass"))
    assert_allclose(rover.model.body_gravcomp[1:], 1.0)
    assert_allclose(build_model(preset("fsrl"), terrain_mod.flat(3.0, 2.0)).model.body_gravcomp, 0.0)


@pytest.mark.parametrize("kwargs, words", [
    (dict(integrator="rk4"), "integrator"),
    (dict(weight_at="pivots"), "weight_at"),
    (dict(timestep_s=0.0), "timestep_s"),
    (dict(impratio=0.5), "impratio"),
    (dict(stick_speed_m_s=0.01, slip_speed_m_s=0.004), "stick_speed_m_s"),
    (dict(noslip_iterations=2.5), "noslip_iterations"),
])
def test_settings_are_validated(kwargs, words):
    with pytest.raises(RoverModelError, match=words):
        MujocoSettings(**kwargs)


def test_bad_inputs_are_refused():
    with pytest.raises(RoverModelError, match="six MotorParams"):
        build_model(preset("fsrl"), terrain_mod.flat(3.0, 2.0), motors=FSRL_MOTORS[:5])
    with pytest.raises(RoverModelError, match="mu"):
        build_model(preset("fsrl"), terrain_mod.flat(3.0, 2.0), mu=0.0)
