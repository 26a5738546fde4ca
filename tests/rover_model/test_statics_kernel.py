"""The compiled torque distribution (rover_model.statics_kernel) against the numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import statics_kernel
from rover_model import terrain as terrain_mod
from rover_model.distribution import torque_distribution
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture_batch
from rover_model.planar import PlanarSide
from rover_model.statics import side_loads, solve_statics

FLOAT_FIELDS = ("traction_forces_n", "normal_forces_n", "wheel_torques_nm", "objective_value", "power_value",
                "max_slip_ratio")
FLAG_FIELDS = ("feasible", "singular", "active_constraints", "conflicting_constraints")


def _rough_batch(seed: int, n: int):
    """The lab rover and n postures on rough ground (random poses and headings)."""
    g = preset("fsrl")
    t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=0.1, seed=seed, length_m=3.0, width_m=3.0,
                                 spacing_m=g.wheel_radius_m / 2)
    rng = np.random.default_rng(seed)
    return g, t, solve_posture_batch(t, g, rng.uniform(0.5, 2.5, n), rng.uniform(0.5, 2.5, n),
                                     rng.uniform(-math.pi, math.pi, n))


@pytest.fixture(scope="module")
def rover_sides():
    """The sides of 1,500 postures on rough ground, with extra loads and friction from slippery to grippy (about a
    tenth infeasible), and three singular sides (the rear normal force through the bogie pivot, B-8)."""
    n = 1500
    g, _, batch = _rough_batch(8, n)
    rng = np.random.default_rng(80)
    ok = np.flatnonzero(batch.ok)
    loads = side_loads(g, batch, wrench=np.concatenate([rng.normal(0.0, 3.0, (n, 3)), rng.normal(0.0, 0.3, (n, 3))],
                                                     axis=1))
    s = loads.sides
    pts, angles = s.contact_points_m[ok].copy(), s.contact_angles_rad[ok].copy()
    bogie, rocker = s.bogie_pivot_m[ok].copy(), s.rocker_pivot_m[ok].copy()
    fx, fz, my = loads.force_x_n[ok].copy(), loads.force_z_n[ok].copy(), loads.moment_y_nm[ok].copy()
    for k in range(3):      # rear normal (vertical) through the bogie pivot
        pts[k, 0, 0, 0] = bogie[k, 0, 0]
        angles[k, 0, 0] = 0.0
    side = PlanarSide(contact_points_m=pts, contact_angles_rad=angles, bogie_pivot_m=bogie, rocker_pivot_m=rocker,
                      wheel_radius_m=g.wheel_radius_m)
    mu = rng.uniform(0.05, 0.8, pts.shape[:2] + (3,))
    return side, fx, fz, my, mu, g.max_wheel_torque_nm


@pytest.mark.parametrize("objective", sorted(statics_kernel.OBJECTIVE_CODES))
def test_compiled_distribution_equals_the_reference(rover_sides, objective, monkeypatch):
    side, fx, fz, my, mu, tau = rover_sides
    weights = np.array([1.0, 2.0, 0.5])
    assert statics_kernel.compiled() is not None
    fast = torque_distribution(side, fx, fz, my, mu=mu, tau_sat_nm=tau, objective=objective,
                               power_weights_w_per_nm2=weights)
    with monkeypatch.context() as m:
        m.setattr(statics_kernel, "compiled", lambda: None)
        ref = torque_distribution(side, fx, fz, my, mu=mu, tau_sat_nm=tau, objective=objective,
                                  power_weights_w_per_nm2=weights)
    assert ref.singular.sum() >= 3 and 0.03 < (~ref.feasible).mean() < 0.5, (ref.singular.sum(), ref.feasible.mean())
    assert ref.conflicting_constraints.any(axis=-1).sum() > 50
    for name in FLAG_FIELDS:
        assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
    for name in FLOAT_FIELDS:
        a, b = getattr(fast, name), getattr(ref, name)
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        assert_allclose(a, b, rtol=1e-12, atol=1e-12, equal_nan=True, err_msg=name)


def test_compiled_statics_of_a_posture_batch_equal_the_reference(monkeypatch):
    g, t, batch = _rough_batch(9, 300)
    fast = solve_statics(t, g, batch, mu=0.1, objective="traction")
    with monkeypatch.context() as m:
        m.setattr(statics_kernel, "compiled", lambda: None)
        ref = solve_statics(t, g, batch, mu=0.1, objective="traction")
    assert np.array_equal(fast.feasible, ref.feasible) and 0.5 < ref.feasible.mean() < 1.0
    for name in ("normal_forces_n", "traction_forces_n", "lateral_forces_n", "contact_forces_n", "slip_ratios",
                 "power_w", "max_slip_ratio"):
        assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-12, atol=1e-12, equal_nan=True,
                        err_msg=name)


@pytest.mark.parametrize("inertia", [None, 2e-4])
def test_one_posture_response_is_the_batch_row(inertia):
    """planar_response of one posture goes through the compiled side search: the batch's answers, bit for bit."""
    from rover_model.statics import planar_response

    g, _, batch = _rough_batch(3, 120)
    rng = np.random.default_rng(30)
    tau = rng.uniform(-0.5, 0.8, (120, 6))
    kw = dict(mu_static=rng.uniform(0.3, 0.8, 6), mu_dynamic=0.25, wheel_inertia_kgm2=inertia)
    rows = planar_response(g, batch, tau, **kw)
    states = set()
    for i in np.flatnonzero(batch.ok):
        one = planar_response(g, batch.posture(int(i)), tau[i], **kw)
        for name in ("normal_forces_n", "traction_forces_n", "wheel_states", "side_force_x_n", "net_force_x_n",
                     "acceleration_m_s2", "consistent", "wheel_angular_acceleration_rad_s2"):
            value = getattr(one, name)
            if name == "wheel_angular_acceleration_rad_s2" and inertia is None:
                assert value is None
                continue
            assert np.array_equal(value, getattr(rows, name)[i]), name
        states.update(one.wheel_states.tolist())
    assert len(states) >= 3                      # sticking, slipping and lifted wheels among them
