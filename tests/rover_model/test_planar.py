"""Tests of the planar rocker-bogie statics (thesis 3.3, 4.2, 4.3 and appendix B)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import StaticsError
from rover_model.planar import (PlanarSide, SideResponse, WheelState, affine_solution, equilibrium_matrices,
                                lever_arms_m, planar_response, planar_response_one)

FLAT = dict(p=[[-0.4, 0.0], [0.0, 0.0], [0.3, 0.0]], ang=[0.0, 0.0, 0.0], q=[0.15, 0.15], pr=[-0.05, 0.25])


def make_side(p, ang, q, pr, r=0.1):
    return PlanarSide(np.array(p, float), np.array(ang, float), np.array(q, float), np.array(pr, float), r)


def thesis_side(l1, l2, l3, l4, theta1, theta2, alpha, beta, alphas, rad):
    """A side built from the appendix A/B parameters, with the middle wheel axle at the origin."""
    def e(angle):
        return np.array([math.cos(angle), math.sin(angle)])

    def normal(a):
        return np.array([-math.sin(a), math.cos(a)])

    c2 = np.zeros(2)
    q = c2 + l3 * e(theta2)
    c3 = q - l4 * e(theta2 + beta)
    pr = q + l2 * e(theta1 + alpha)
    c1 = pr - l1 * e(theta1)
    contacts = [c - rad * normal(a) for c, a in zip((c1, c2, c3), alphas)]
    return make_side(contacts, alphas, q, pr, rad)


def random_sides(rng, n, angle=0.4):
    x = np.array([-0.4, 0.0, 0.3]) + rng.uniform(-0.05, 0.05, (n, 3))
    z = rng.uniform(-0.06, 0.06, (n, 3))
    q = np.stack([rng.uniform(0.08, 0.22, n), rng.uniform(0.12, 0.2, n) + z[:, 1:].mean(1)], -1)
    pr = np.stack([rng.uniform(-0.2, 0.05, n), rng.uniform(0.22, 0.3, n) + z.mean(1)], -1)
    return PlanarSide(np.stack([x, z], -1), rng.uniform(-angle, angle, (n, 3)), q, pr, rng.uniform(0.05, 0.15, n))


THESIS_PARAMETERS = [
    # l1, l2, l3, l4, Theta1, Theta2, alpha, beta, (alpha_1, alpha_2, alpha_3), rad
    (0.25, 0.22, 0.12, 0.14, 0.6, 0.9, -1.9, 1.4, (0.0, 0.0, 0.0), 0.05),
    (0.30, 0.20, 0.10, 0.10, 0.5, 1.0, -1.7, 1.6, (0.2, -0.3, 0.5), 0.10),
    (0.40, 0.35, 0.15, 0.18, 0.8, 0.6, -2.2, 1.2, (-0.4, 0.1, 1.2), 0.08),
    (0.20, 0.18, 0.09, 0.11, 0.3, 1.3, -1.5, 1.9, (0.7, 0.6, -0.2), 0.04),
]


# ---------------------------------------------------------------------------------------------------- appendix B
@pytest.mark.parametrize("params", THESIS_PARAMETERS)
def test_vectors_and_matrix_a_are_those_of_appendix_b(params):
    l1, l2, l3, l4, th1, th2, alpha, beta, alphas, rad = params
    side = thesis_side(*params)
    s = [math.sin(a) for a in alphas]
    c = [math.cos(a) for a in alphas]
    # B-3 to B-6 as printed (their y components are our z'').
    u = np.array([-rad * s[0] + l1 * math.cos(th1) - l2 * math.cos(th1 + alpha),
                  rad * c[0] + l1 * math.sin(th1) - l2 * math.sin(th1 + alpha)])
    v = np.array([-rad * s[1] + l3 * math.cos(th2), rad * c[1] + l3 * math.sin(th2)])
    w = np.array([-rad * s[2] + l4 * math.cos(th2 + beta), rad * c[2] + l4 * math.sin(th2 + beta)])
    z = np.array([-l2 * math.cos(th1 + alpha), -l2 * math.sin(th1 + alpha)])
    q = side.bogie_pivot_m
    assert_allclose(q - side.contact_points_m[0], u, atol=1e-14)
    assert_allclose(q - side.contact_points_m[1], v, atol=1e-14)
    assert_allclose(q - side.contact_points_m[2], w, atol=1e-14)
    assert_allclose(q - side.rocker_pivot_m, z, atol=1e-14)

    a_thesis = np.zeros((4, 6))
    a_thesis[0] = [c[0], c[1], c[2], -s[0], -s[1], -s[2]]
    a_thesis[1] = [s[0], s[1], s[2], c[0], c[1], c[2]]
    a_thesis[2] = [c[0] * u[1] - s[0] * u[0], 0, 0, -s[0] * u[1] - c[0] * u[0], 0, 0]
    a_thesis[3] = [0, c[1] * v[1] - s[1] * v[0], c[2] * w[1] - s[2] * w[0], 0,
                   -c[1] * v[0] - s[1] * v[1], -c[2] * w[0] - s[2] * w[1]]
    fx, fz, my = 7.0, -95.0, 3.5
    a, b = equilibrium_matrices(side, fx, fz, my)
    assert_allclose(a, a_thesis, atol=1e-14)
    # B-1 right-hand side with the thesis's inputs (F_x, F_z, M_y) = (fx, -fz, -my).
    fxi, fzi, myi = fx, -fz, -my
    assert_allclose(b, [-fxi, fzi, -myi - fxi * z[1] - fzi * z[0], 0.0], atol=1e-12)

    # det B (B-7) and the two singular factors.
    det_b = np.linalg.det(a[:, 2:])
    b7 = (c[0] * u[0] + s[0] * u[1]) * (s[1] * (v[1] - w[1]) + c[1] * (v[0] - w[0]))
    assert_allclose(det_b, b7, rtol=1e-12, atol=1e-15)
    sol = affine_solution(side, fx, fz, my)
    assert_allclose(sol.determinant_m2, b7, rtol=1e-12, atol=1e-15)
    d1, d2 = lever_arms_m(side)
    assert_allclose(d1 * d2, b7, rtol=1e-12, atol=1e-15)


def test_equilibrium_rows_are_force_and_moment_balances():
    """Independent check: forces and moments summed over free bodies built from the contact forces."""
    rng = np.random.default_rng(11)
    side = random_sides(rng, 50)
    fx, fz, my = rng.normal(0, 10, 50), rng.uniform(-120, -20, 50), rng.normal(0, 3, 50)
    x = rng.normal(0, 20, (50, 6))
    a, b = equilibrium_matrices(side, fx, fz, my)
    lhs = np.einsum("bij,bj->bi", a, x) - b
    t, n = side.tangents, side.normals
    g = x[:, :3, None] * t + x[:, 3:, None] * n                       # ground forces on the wheels
    load = np.stack([fx, fz], -1)
    net = g.sum(1) + load
    rel = side.contact_points_m - side.bogie_pivot_m[:, None, :]
    cross = rel[..., 0] * g[..., 1] - rel[..., 1] * g[..., 0]
    rp = side.rocker_pivot_m - side.bogie_pivot_m
    # Rocker: rear ground force, body force at the pivot and body moment (about +y'', i.e. clockwise here).
    rocker = cross[:, 0] + rp[:, 0] * fz - rp[:, 1] * fx - my
    bogie = cross[:, 1] + cross[:, 2]
    assert_allclose(lhs, np.stack([net[:, 0], net[:, 1], rocker, bogie], -1), atol=1e-10)


def test_affine_solution_satisfies_the_equilibrium():
    rng = np.random.default_rng(2)
    side = random_sides(rng, 200, angle=0.8)
    fx, fz, my = rng.normal(0, 10, 200), rng.uniform(-150, -10, 200), rng.normal(0, 5, 200)
    sol = affine_solution(side, fx, fz, my)
    assert not sol.singular.any()
    t12 = rng.normal(0, 30, (200, 2))
    y = sol.solve(t12[:, 0], t12[:, 1])
    x = np.concatenate([t12, y], axis=1)
    a, b = equilibrium_matrices(side, fx, fz, my)
    resid = np.einsum("bij,bj->bi", a, x) - b
    scale = np.abs(a).max(axis=(1, 2)) * np.abs(x).max(axis=1) + np.abs(b).max(axis=1)
    assert np.all(np.abs(resid).max(axis=1) <= 1e-9 * scale)


def test_affine_solution_broadcasts_loads_over_the_side_batch():
    side = make_side(**FLAT)
    sol = affine_solution(side, np.array([0.0, 5.0, -5.0]), -80.0, 0.0)
    assert sol.matrix.shape == (3, 4, 2) and sol.offset.shape == (3, 4) and sol.singular.shape == (3,)
    # Flat ground: T3 = -Fx - T1 - T2.
    assert_allclose(sol.matrix[:, 0], [[-1.0, -1.0]] * 3, atol=1e-14)
    assert_allclose(sol.offset[:, 0], [0.0, -5.0, 5.0], atol=1e-12)


# ---------------------------------------------------------------------------------------------------- B-8, B-9
def rear_singular_angle(p1, q):
    """Ground angle under the rear wheel whose normal passes through the bogie pivot (B-8)."""
    u = np.asarray(q) - np.asarray(p1)
    return math.atan(-u[0] / u[1])


def middle_singular_angle(p2, p3):
    """Ground angle under the middle wheel whose normal passes through the front contact (B-9)."""
    d = np.asarray(p3) - np.asarray(p2)
    return math.atan(-d[0] / d[1])


def test_singular_configurations_are_flagged_and_named():
    p = [[-0.4, 0.0], [0.0, 0.0], [0.3, 0.1]]
    q = [0.15, 0.15]
    a1 = rear_singular_angle(p[0], q)
    a2 = middle_singular_angle(p[1], p[2])
    u = np.asarray(q) - p[0]
    assert_allclose(math.tan(a1), -u[0] / u[1], rtol=1e-12)                      # B-8 as printed
    rear = make_side(p, [a1, 0.0, 0.0], q, [-0.05, 0.25])
    middle = make_side(p, [0.0, a2, 0.0], q, [-0.05, 0.25])
    with pytest.raises(StaticsError, match="rear normal force passes through the bogie joint"):
        affine_solution(rear, 0.0, -100.0, 0.0)
    with pytest.raises(StaticsError, match="middle normal force passes through the front contact"):
        affine_solution(middle, 0.0, -100.0, 0.0)
    batch = make_side(np.broadcast_to(p, (3, 3, 2)), [[a1, 0, 0], [0, a2, 0], [0, 0, 0]], q, [-0.05, 0.25])
    sol = affine_solution(batch, 0.0, -100.0, 0.0)                   # batch mode: flags, no exception
    assert sol.rear_singular.tolist() == [True, False, False]
    assert sol.middle_singular.tolist() == [False, True, False]
    assert np.isnan(sol.matrix[:2]).all() and np.isnan(sol.offset[:2]).all()
    assert np.isfinite(sol.matrix[2]).all()
    with pytest.raises(StaticsError, match="batch index \\(0,\\)"):
        sol.raise_if_singular()
    # B-9 in the thesis's form: tan(alpha_2) = -(v_x - w_x) / (v_y - w_y).
    v = np.asarray(q) - p[1]
    w = np.asarray(q) - p[2]
    assert_allclose(math.tan(a2), -(v[0] - w[0]) / (v[1] - w[1]), rtol=1e-12)


def test_singular_tolerance_is_relative_to_the_side_size():
    p = np.array([[-0.4, 0.0], [0.0, 0.0], [0.3, 0.0]])
    q = np.array([0.15, 0.15])
    a1 = rear_singular_angle(p[0], q)
    for scale in (1e-3, 1.0, 1e3):
        near = make_side(p * scale, [a1 + 1e-7, 0.0, 0.0], q * scale, np.array([-0.05, 0.25]) * scale)
        sol = affine_solution(near, 0.0, -100.0, 0.0, singular_rtol=1e-9)
        assert not sol.singular                                       # lever arm ~ 1e-7 of the size
        sol = affine_solution(near, 0.0, -100.0, 0.0, singular_rtol=1e-6, raise_on_singular=False)
        assert sol.rear_singular and not sol.middle_singular


# ---------------------------------------------------------------------------------------------------- 4.3.1 statements
@pytest.mark.parametrize("rear_x, front_x, bogie_x, height", [
    (-0.4, 0.4, 0.2, 0.25), (-0.3, 0.3, 0.05, 0.2), (-0.5, 0.5, 0.35, 0.4)])
def test_load_above_the_middle_wheel_gives_equal_front_and_rear_loads(rear_x, front_x, bogie_x, height):
    # Middle wheel midway between rear and front, flat ground, no torques (thesis 4.3.1).
    p = [[rear_x, 0.0], [0.0, 0.0], [front_x, 0.0]]
    fz = -80.0
    for rocker_x in (0.0, -0.1, 0.05):
        # Off the middle wheel, the body moment moves the load line onto it: a force Fz at x_r with the moment
        # My = -(0 - x_r) Fz is the force Fz at x = 0.
        my = -(0.0 - rocker_x) * fz
        side = make_side(p, [0, 0, 0], [bogie_x, 0.15], [rocker_x, height])
        res = planar_response(side, [0.0, 0.0, 0.0], fz, my, mu_static=0.5, mu_dynamic=0.5)
        n = res.normal_forces_n
        assert_allclose(n[0], n[2], rtol=1e-12)
        assert_allclose(n.sum(), 80.0, rtol=1e-12)
        assert res.wheel_states.tolist() == [WheelState.STICK] * 3


@pytest.mark.parametrize("bogie", [(0.15, 0.15), (0.1, 0.2), (0.2, 0.1)])
def test_load_above_the_bogie_joint_unloads_the_rear_wheel(bogie):
    side = make_side(FLAT["p"], [0, 0, 0], bogie, [bogie[0], 0.3])
    res = planar_response(side, [0.0, 0.0, 0.0], -100.0, 0.0, mu_static=0.5, mu_dynamic=0.4)
    assert_allclose(res.normal_forces_n[0], 0.0, atol=1e-12)
    assert_allclose(res.normal_forces_n[1:].sum(), 100.0, rtol=1e-12)


# ---------------------------------------------------------------------------------------------------- 4.3.4 heuristics
HEURISTIC_GEOMETRIES = {
    "flat ground": FLAT,
    "middle wheel on a step": dict(p=[[-0.4, 0.0], [0.0, 0.08], [0.3, 0.0]], ang=[0, 0, 0], q=[0.15, 0.2],
                                   pr=[-0.05, 0.28]),
    "uneven ground": dict(p=[[-0.4, 0.0], [0.0, 0.0], [0.3, 0.05]], ang=[0.2, -0.1, 0.3], q=[0.15, 0.16],
                          pr=[-0.05, 0.26]),
}


@pytest.mark.parametrize("name", sorted(HEURISTIC_GEOMETRIES))
def test_influence_of_each_torque_on_the_normal_forces(name):
    side = make_side(**HEURISTIC_GEOMETRIES[name])
    base = planar_response(side, [0.0, 0.0, 0.0], -100.0, 0.0, mu_static=5.0, mu_dynamic=5.0)
    expected = {0: [1, -1, -1], 1: [1, 1, -1], 2: [1, 1, -1]}      # thesis 4.3.4
    for wheel, signs in expected.items():
        tau = np.zeros(3)
        tau[wheel] = 0.5
        res = planar_response(side, tau, -100.0, 0.0, mu_static=5.0, mu_dynamic=5.0)
        assert res.wheel_states.tolist() == [WheelState.STICK] * 3
        change = res.normal_forces_n - base.normal_forces_n
        assert np.sign(change).tolist() == signs, (wheel, change)
        assert np.all(np.abs(change) > 1e-3)
        # Linear (4.3: "each influence is additive"): twice the torque, twice the change.
        res2 = planar_response(side, 2 * tau, -100.0, 0.0, mu_static=5.0, mu_dynamic=5.0)
        assert_allclose(res2.normal_forces_n - base.normal_forces_n, 2 * change, rtol=1e-9)


def test_rear_torque_influence_reverses_when_the_rear_normal_crosses_the_bogie_joint():
    """Figure 4-7 and B-8: the influence of T1 on N1 changes sign exactly where B is singular."""
    p = [[-0.4, 0.0], [0.0, 0.0], [0.3, 0.0]]
    q = np.array([0.15, 0.15])
    a_star = rear_singular_angle(p[0], q)
    # (1) The parametrisation (body force Fx given, thesis 3.3): dN1/dT1 = -((p1 - q) x t1) / d1.
    signs = []
    for da in (-0.2, -1e-3, 1e-3, 0.2):
        sol = affine_solution(make_side(p, [a_star + da, 0, 0], q, [-0.05, 0.25]), 0.0, -100.0, 0.0)
        assert not sol.singular
        signs.append(np.sign(sol.matrix[1, 0]))
    assert signs == [-1, -1, 1, 1]
    assert affine_solution(make_side(p, [a_star, 0, 0], q, [-0.05, 0.25]), 0.0, -100.0, 0.0,
                           raise_on_singular=False).rear_singular
    # (2) The torque-driven simulation (4.2, Fx unknown) with the rocker pivot level with the bogie pivot
    # (then Fx has no moment about the bogie joint) and the body moment cancelling the load's moment, so
    # that N1 = 0 without torque: a small rear torque loads the rear wheel on the normal side of the switch
    # and only a torque of the opposite sign does beyond it.
    pr = q + np.array([-0.2, 0.0])
    fz = -100.0
    my = (pr - q)[0] * fz
    for da, tau_sign in ((0.05, 1.0), (-0.05, -1.0)):
        side = make_side(p, [a_star + da, 0, 0], q, pr)
        n0 = planar_response(side, [0, 0, 0], fz, my, mu_static=10.0, mu_dynamic=10.0).normal_forces_n
        assert_allclose(n0[0], 0.0, atol=1e-9)
        res = planar_response(side, [0.2 * tau_sign, 0, 0], fz, my, mu_static=10.0, mu_dynamic=10.0)
        assert res.wheel_states[0] == WheelState.STICK
        assert res.normal_forces_n[0] > 1.0
        res_wrong = planar_response(side, [-0.2 * tau_sign, 0, 0], fz, my, mu_static=10.0, mu_dynamic=10.0)
        assert res_wrong.normal_forces_n[0] == 0.0                  # the torque lifts the rocker off: no load


# ---------------------------------------------------------------------------------------------------- 4.2 response
def balances(side, res, fz, my):
    """Residuals of the four balances at a response (A x - b with the returned body force)."""
    a, b = equilibrium_matrices(side, res.body_force_x_n, fz, my)
    x = np.concatenate([res.traction_forces_n, res.normal_forces_n], axis=-1)
    return np.einsum("...ij,...j->...i", a, x) - b


def random_response_case(seed, n, torque_scale=0.4):
    rng = np.random.default_rng(seed)
    side = random_sides(rng, n, angle=0.35)
    fz = rng.uniform(-150, -20, n)
    my = rng.uniform(-0.03, 0.03, n) * -fz
    tau = rng.uniform(-1, 1, (n, 3)) * torque_scale * (-fz)[:, None] * side.wheel_radius_m[:, None] / 3
    return side, tau, fz, my


def test_response_is_exact_on_slipping_wheels_and_balanced():
    side, tau, fz, my = random_response_case(5, 3000)
    mu_s = np.full(3, 0.6)
    mu_d = np.array([0.5, 0.45, 0.6])
    res = planar_response(side, tau, fz, my, mu_static=mu_s, mu_dynamic=mu_d, wheel_inertia_kgm2=0.02)
    st = res.wheel_states
    t, n = res.traction_forces_n, res.normal_forces_n
    r = side.wheel_radius_m[:, None]
    assert res.consistent.mean() > 0.99
    ok = res.consistent
    fwd, bwd = st == WheelState.SLIP_FORWARD, st == WheelState.SLIP_BACKWARD
    stick, lifted = st == WheelState.STICK, st == WheelState.LIFTED
    assert fwd.any() and bwd.any() and lifted.any() and stick.any()
    mu_d_all = np.broadcast_to(mu_d, t.shape)
    assert_allclose(t[fwd], mu_d_all[fwd] * n[fwd], rtol=1e-12, atol=1e-12)
    assert_allclose(t[bwd], -mu_d_all[bwd] * n[bwd], rtol=1e-12, atol=1e-12)
    assert_allclose(t[stick], (tau / r)[stick], rtol=1e-12)
    assert np.all(np.abs(t[stick & ok[:, None]]) <= 0.6 * n[stick & ok[:, None]] + 1e-9 * np.abs(fz).max())
    assert np.all(n[ok] >= -1e-9 * np.abs(fz).max())
    assert np.all(t[lifted] == 0.0) and np.all(n[lifted] == 0.0)
    # Slip goes the torque's way and the wheel accelerates in that direction (4-5); sticking wheels do not.
    acc = res.wheel_angular_acceleration_rad_s2
    assert np.all(tau[fwd & ok[:, None]] > 0) and np.all(tau[bwd & ok[:, None]] < 0)
    assert np.all(acc[fwd & ok[:, None]] >= 0) and np.all(acc[bwd & ok[:, None]] <= 0)
    assert np.all(acc[stick] == 0.0)
    assert_allclose(acc[lifted], (tau / 0.02)[lifted], rtol=1e-12)
    # Balances: all four where every wheel touches; the link balances that are kept otherwise.
    resid = balances(side, res, fz, my)
    scale = np.abs(fz)[:, None]
    touching = ~lifted.any(axis=1) & ok
    assert np.all(np.abs(resid[touching]) <= 1e-9 * scale[touching])
    assert np.all(np.abs(res.unbalanced_moment_nm[touching]) <= 1e-9 * scale[touching])
    assert np.all(np.abs(resid[:, :2]) <= 1e-9 * scale)              # force balances always hold with Fx
    # Dropped moment balances are the reported unbalanced moments (rows 3, 4 count counter-clockwise).
    assert_allclose(-resid[:, 2:], res.unbalanced_moment_nm, atol=1e-9 * np.abs(fz).max())


def test_response_states_satisfy_their_conditions_and_the_preference():
    side, tau, fz, my = random_response_case(6, 400, torque_scale=0.6)
    res = planar_response(side, tau, fz, my, mu_static=0.7, mu_dynamic=0.55, count_consistent=True)
    assert res.n_consistent.shape == (400,)
    assert np.all(res.n_consistent[res.consistent] >= 1) and np.all(res.n_consistent[~res.consistent] == 0)
    # When all-stick is consistent it is the answer (the preferred state).
    t_stick = tau / side.wheel_radius_m[:, None]
    plain = planar_response(side, tau, fz, my, mu_static=100.0, mu_dynamic=100.0)
    stick_ok = np.all(np.abs(t_stick) <= 0.7 * plain.normal_forces_n, axis=1) & np.all(
        plain.wheel_states == WheelState.STICK, axis=1)
    assert stick_ok.any()
    assert np.all(res.wheel_states[stick_ok] == WheelState.STICK)
    assert_allclose(res.normal_forces_n[stick_ok], plain.normal_forces_n[stick_ok], rtol=1e-12)
    # The count and the early-exit search agree on the answer.
    fast = planar_response(side, tau, fz, my, mu_static=0.7, mu_dynamic=0.55)
    assert np.array_equal(fast.wheel_states, res.wheel_states)
    assert_allclose(fast.normal_forces_n, res.normal_forces_n, rtol=0, atol=0)


def thesis_iterative(side, tau, fz, my, mu, step):
    """The algorithm of thesis figure 4-1 as a slow reference (one side, no wheel lifting).

    Tractions start at tau / r; each pass solves 4-1 for (Fx, N) and lowers the traction of every slipping
    wheel by ``step``. Returns None if a normal force turns negative (the thesis would lift the wheel).
    """
    a, b0 = equilibrium_matrices(side, 0.0, fz, my)
    _, b1 = equilibrium_matrices(side, 1.0, fz, my)
    m = np.column_stack([-(b1 - b0), a[:, 3:]])                     # unknowns Fx, N1, N2, N3
    t = np.asarray(tau, float) / float(side.wheel_radius_m)
    slipped = np.zeros(3, dtype=bool)
    for _ in range(200000):
        sol = np.linalg.solve(m, b0 - a[:, :3] @ t)
        n = sol[1:]
        if np.any(n < 0.0):
            return None
        slip = np.abs(t) > mu * n
        if not slip.any():
            return t, n, sol[0], slipped
        slipped |= slip
        t[slip] -= np.sign(t[slip]) * np.minimum(step, np.abs(t[slip]))
    raise AssertionError("the reference did not converge")


def test_response_agrees_with_the_thesis_iterative_algorithm():
    """Same answer within the reference's step, wherever the reference ends in a consistent state.

    The incremental algorithm lowers every slipping wheel together; when two slips are coupled, a wheel can be
    lowered past its limit (its load grows as the other wheel lets go) and ends inside the friction cone with a
    traction that is neither tau / r nor mu N. Those cases are counted, and there the exact answer has each
    slipping wheel exactly at its limit.
    """
    side, tau, fz, my = random_response_case(8, 80, torque_scale=0.7)
    mu = 0.5
    res = planar_response(side, tau, fz, my, mu_static=mu, mu_dynamic=mu)
    compared = slipping = overshoot = 0
    for k in range(80):
        step = 2e-4 * abs(fz[k])
        ref = thesis_iterative(side.select(k), tau[k], fz[k], my[k], mu, step)
        if ref is None:
            continue
        t_ref, n_ref, fx_ref, slipped = ref
        tol = 20 * step
        below_limit = slipped & (np.abs(t_ref) < mu * n_ref - tol)
        if below_limit.any():
            overshoot += 1
            st = res.wheel_states[k]
            on_limit = (st == WheelState.SLIP_FORWARD) | (st == WheelState.SLIP_BACKWARD)
            assert_allclose(np.abs(res.traction_forces_n[k][on_limit]), mu * res.normal_forces_n[k][on_limit],
                            rtol=1e-12)
            continue
        compared += 1
        slipping += slipped.any()
        assert_allclose(res.traction_forces_n[k], t_ref, atol=tol)
        assert_allclose(res.normal_forces_n[k], n_ref, atol=tol)
        assert_allclose(res.body_force_x_n[k], fx_ref, atol=tol)
        expect = np.where(slipped, np.where(tau[k] > 0, WheelState.SLIP_FORWARD, WheelState.SLIP_BACKWARD),
                          WheelState.STICK)
        limit = np.abs(np.abs(t_ref) - mu * n_ref) <= tol            # at the friction limit: either state
        assert np.all((res.wheel_states[k] == expect) | limit)
    assert compared >= 40 and slipping >= 10 and overshoot >= 1


def test_a_wheel_cannot_lift_itself_by_braking():
    """Braking the rear wheel lowers N1 (4.3.4) but its traction vanishes with N1, so it slips, never lifts."""
    side = make_side(**FLAT)
    res = planar_response(side, [-50.0, 0.0, 0.0], -100.0, 0.0, mu_static=0.6, mu_dynamic=0.5)
    assert res.wheel_states.tolist() == [WheelState.SLIP_BACKWARD, WheelState.STICK, WheelState.STICK]
    assert res.normal_forces_n[0] > 0.0
    assert_allclose(res.traction_forces_n[0], -0.5 * res.normal_forces_n[0], rtol=1e-14)


def test_the_middle_wheel_lifts_the_front_wheel():
    """4.2.1: 'the middle wheel can lift up the front wheel'; the bogie is then unbalanced."""
    side = make_side(**FLAT)
    res = planar_response(side, [0.0, 6.0, 0.0], -100.0, 0.0, mu_static=2.0, mu_dynamic=2.0)
    assert res.wheel_states.tolist() == [WheelState.STICK, WheelState.STICK, WheelState.LIFTED]
    assert res.normal_forces_n[2] == 0.0
    # Rear and middle carry the load; the bogie turns nose up (negative moment about +y'').
    assert_allclose(res.normal_forces_n[:2].sum(), 100.0, rtol=1e-12)
    assert res.unbalanced_moment_nm[1] < 0.0
    assert_allclose(res.unbalanced_moment_nm[0], 0.0, atol=1e-10)


def test_response_broadcasting_and_scalar_shapes():
    side = make_side(**FLAT)
    res = planar_response(side, [0.1, 0.2, 0.3], -100.0, 0.0, mu_static=0.6, mu_dynamic=0.5)
    assert res.normal_forces_n.shape == (3,) and res.body_force_x_n.shape == ()
    assert res.wheel_angular_acceleration_rad_s2 is None and res.n_consistent is None
    res = planar_response(side, np.zeros((4, 5, 3)), np.linspace(-100, -50, 5), 0.0, mu_static=0.6,
                          mu_dynamic=[[0.5, 0.5, 0.4]])
    assert res.normal_forces_n.shape == (4, 5, 3) and res.wheel_states.shape == (4, 5, 3)


@pytest.mark.parametrize("kwargs, message", [
    (dict(mu_static=0.5, mu_dynamic=0.6), "mu_dynamic must not exceed mu_static"),
    (dict(mu_static=-0.1, mu_dynamic=-0.2), ">= 0"),
    (dict(mu_static=0.5, mu_dynamic=0.4, wheel_inertia_kgm2=0.0), "inertia"),
    (dict(mu_static=0.5, mu_dynamic=0.4, rtol=np.nan), "rtol"),
])
def test_response_rejects_bad_arguments(kwargs, message):
    with pytest.raises(StaticsError, match=message):
        planar_response(make_side(**FLAT), [0, 0, 0], -100.0, 0.0, **kwargs)


def test_inputs_are_validated():
    with pytest.raises(StaticsError, match="finite"):
        planar_response(make_side(**FLAT), [0, np.nan, 0], -100.0, 0.0, mu_static=0.5, mu_dynamic=0.5)
    with pytest.raises(StaticsError, match="shape"):
        make_side([[0, 0], [1, 0]], [0, 0, 0], [0, 1], [0, 2])
    with pytest.raises(StaticsError, match="wheel_radius_m must be > 0"):
        make_side(FLAT["p"], FLAT["ang"], FLAT["q"], FLAT["pr"], r=0.0)
    with pytest.raises(StaticsError, match="finite"):
        equilibrium_matrices(make_side(**FLAT), np.inf, -100.0, 0.0)
    with pytest.raises(StaticsError, match="broadcast"):
        equilibrium_matrices(make_side(**FLAT), np.zeros(2), np.zeros(3), 0.0)


# ---------------------------------------------------------------------------------------------------- scalar path
def one_side_arguments(side, tau, fz, my, k):
    """The positional arguments of planar_response_one for side ``k`` of a batch, as Python floats."""
    return (side.contact_points_m[k].tolist(), side.contact_angles_rad[k].tolist(), side.bogie_pivot_m[k].tolist(),
            side.rocker_pivot_m[k].tolist(), float(side.wheel_radius_m[k]), tau[k].tolist(), float(fz[k]),
            float(my[k]))


SCALAR_CASES = [
    # seed, sides, torque scale, mu_static, mu_dynamic (per wheel or scalar)
    (21, 2000, 0.4, 0.6, [0.5, 0.45, 0.6]),
    (56, 1500, 1.5, 0.6, 0.5),                  # holds two sides with no consistent combination
    (23, 1500, 1.0, 0.5, 0.5),
    (24, 1000, 0.8, [0.9, 0.3, 0.6], [0.0, 0.3, 0.2]),
]


@pytest.mark.parametrize("seed, n, torque_scale, mu_s, mu_d", SCALAR_CASES)
def test_scalar_path_equals_planar_response(seed, n, torque_scale, mu_s, mu_d):
    side, tau, fz, my = random_response_case(seed, n, torque_scale=torque_scale)
    inertia = [0.02, 0.03, 0.025]
    ref = planar_response(side, tau, fz, my, mu_static=mu_s, mu_dynamic=mu_d, wheel_inertia_kgm2=inertia)
    rng = np.random.default_rng(seed + 1000)
    random_hints = rng.integers(0, 4, (n, 3)).tolist()
    args = [one_side_arguments(side, tau, fz, my, k) for k in range(n)]
    tol = 1e-9 * np.abs(fz).max()
    for hints in ([None] * n, ref.wheel_states.tolist(), random_hints):
        out = [planar_response_one(*a, mu_s, mu_d, inertia, hint=h) for a, h in zip(args, hints)]
        assert all(isinstance(o, SideResponse) for o in out)
        assert np.array_equal([o.wheel_states for o in out], ref.wheel_states)
        assert np.array_equal([o.consistent for o in out], ref.consistent)
        for field, atol in (("normal_forces_n", tol), ("traction_forces_n", tol), ("body_force_x_n", tol),
                            ("unbalanced_moment_nm", tol),
                            ("wheel_angular_acceleration_rad_s2", tol * max(tau.max(), 1.0) / min(inertia))):
            assert_allclose(np.array([getattr(o, field) for o in out]), getattr(ref, field), rtol=1e-9, atol=atol,
                            err_msg=field)
    # The cases cover every state and both kinds of answer.
    st = ref.wheel_states
    for state in WheelState:
        assert np.any(st == state), state
    if seed == 56:
        assert np.sum(~ref.consistent) == 2


def test_scalar_path_without_inertia_and_with_the_tolerance():
    side = make_side(**FLAT)
    args = (FLAT["p"], FLAT["ang"], FLAT["q"], FLAT["pr"], 0.1, [0.0, 6.0, 0.0], -100.0, 0.0)
    out = planar_response_one(*args, 2.0, 2.0)
    ref = planar_response(side, [0.0, 6.0, 0.0], -100.0, 0.0, mu_static=2.0, mu_dynamic=2.0)
    assert out.wheel_angular_acceleration_rad_s2 is None
    assert out.wheel_states == (WheelState.STICK, WheelState.STICK, WheelState.LIFTED)
    assert_allclose(out.normal_forces_n, ref.normal_forces_n, rtol=1e-12, atol=1e-12)
    assert out.unbalanced_moment_nm[1] < 0.0
    # A sticking wheel just beyond its friction limit: consistent only within a wider tolerance.
    n_mid = planar_response(side, [0.0, 0.0, 0.0], -100.0, 0.0, mu_static=1.0, mu_dynamic=1.0).normal_forces_n
    for rtol in (1e-9, 1e-3):
        tau = [0.0, 0.1 * 0.5 * n_mid[1] * (1.0 + 1e-5), 0.0]
        one = planar_response_one(FLAT["p"], FLAT["ang"], FLAT["q"], FLAT["pr"], 0.1, tau, -100.0, 0.0, 0.5, 0.4,
                                  rtol=rtol)
        many = planar_response(side, tau, -100.0, 0.0, mu_static=0.5, mu_dynamic=0.4, rtol=rtol)
        assert list(one.wheel_states) == many.wheel_states.tolist()
    with pytest.raises(AttributeError):
        out.consistent = False                                    # frozen


GOOD = dict(points_m=FLAT["p"], angles_rad=FLAT["ang"], bogie_pivot_m=FLAT["q"], rocker_pivot_m=FLAT["pr"],
            radius_m=0.1, torques_nm=[0.1, 0.2, 0.3], force_z_n=-100.0, moment_y_nm=0.0, mu_static=0.6,
            mu_dynamic=0.5)


@pytest.mark.parametrize("change, message", [
    (dict(points_m=[[0, 0], [1, 0]]), "points_m"),
    (dict(points_m=[[0, 0], [1, 0], [2]]), "points_m"),
    (dict(points_m=[[0, 0], [1, np.nan], [2, 0]]), "finite"),
    (dict(angles_rad=[0.0, 0.0]), "angles_rad"),
    (dict(angles_rad=[0.0, np.inf, 0.0]), "angles_rad must be finite"),
    (dict(bogie_pivot_m=[0.1, 0.2, 0.3]), "bogie_pivot_m"),
    (dict(rocker_pivot_m="ab"), "rocker_pivot_m"),
    (dict(radius_m=0.0), "radius_m must be > 0"),
    (dict(radius_m=[0.1]), "radius_m must be a number"),
    (dict(torques_nm=[0.0, 0.0]), "torques_nm"),
    (dict(force_z_n=np.nan), "force_z_n must be finite"),
    (dict(moment_y_nm=None), "moment_y_nm must be a number"),
    (dict(mu_static=0.5, mu_dynamic=0.6), "mu_dynamic must not exceed mu_static"),
    (dict(mu_static=-0.1, mu_dynamic=-0.2), ">= 0"),
    (dict(mu_static=[0.5, 0.5]), "mu_static"),
    (dict(mu_dynamic=[0.5, np.nan, 0.5]), "finite"),
    (dict(wheel_inertia_kgm2=0.0), "inertia"),
    (dict(wheel_inertia_kgm2=[0.1, np.inf, 0.1]), "inertia"),
    (dict(hint=[0, 1]), "hint"),
    (dict(hint=[0, 4, 0]), "hint"),
    (dict(rtol=-1.0), "rtol"),
])
def test_scalar_path_rejects_bad_arguments(change, message):
    with pytest.raises(StaticsError, match=message):
        planar_response_one(**{**GOOD, **change})


def test_scalar_path_accepts_numpy_inputs_and_per_wheel_friction():
    arrays = {k: np.asarray(v, float) for k, v in GOOD.items()}
    a = planar_response_one(**arrays)
    b = planar_response_one(**{**GOOD, "mu_static": [0.6], "mu_dynamic": [0.5, 0.5, 0.5]})
    c = planar_response_one(**GOOD, hint=(WheelState.LIFTED,) * 3)
    assert a == b == c
    assert all(type(v) is float for v in a.normal_forces_n)


# ---------------------------------------------------------------------------------------------------- compiled kernel
@pytest.mark.parametrize("seed, n, torque_scale, mu_s, mu_d", SCALAR_CASES)
def test_compiled_kernel_equals_planar_response_bit_for_bit(seed, n, torque_scale, mu_s, mu_d):
    from rover_model.planar import CONSISTENCY_RTOL, SIDE_KERNEL_OUTPUTS, compiled_side_response
    kernel = compiled_side_response()
    assert kernel is not None, "numba is a requirement of the project"
    side, tau, fz, my = random_response_case(seed, n, torque_scale=torque_scale)
    inertia = [0.02, 0.03, 0.025]
    ref = planar_response(side, tau, fz, my, mu_static=mu_s, mu_dynamic=mu_d, wheel_inertia_kgm2=inertia)
    ms, md = np.broadcast_to(mu_s, 3).tolist(), np.broadcast_to(mu_d, 3).tolist()
    rng = np.random.default_rng(seed + 2000)
    expected = np.concatenate([ref.normal_forces_n, ref.traction_forces_n, ref.body_force_x_n[:, None],
                               ref.wheel_states.astype(float), ref.wheel_angular_acceleration_rad_s2,
                               ref.unbalanced_moment_nm, ref.consistent[:, None].astype(float)], axis=1)
    assert expected.shape[1] == SIDE_KERNEL_OUTPUTS
    st = ref.wheel_states.astype(int)
    for hints in (np.full(n, -1), 16 * st[:, 0] + 4 * st[:, 1] + st[:, 2], rng.integers(0, 64, n)):
        got = np.array([kernel(*np.concatenate([np.ravel(a) for a in one_side_arguments(side, tau, fz, my, k)]),
                               *ms, *md, *inertia, int(hints[k]), CONSISTENCY_RTOL) for k in range(n)])
        np.testing.assert_array_equal(got, expected)
