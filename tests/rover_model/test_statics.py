"""3-D quasi-static force analysis (thesis chapter 3): equilibrium, optimality against scipy, thesis statements."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import linprog, minimize

from rover_model import terrain as terrain_mod
from rover_model.distribution import motor_power_weights
from rover_model.errors import StaticsError
from rover_model.geometry import RoverGeometry, preset
from rover_model.kinematics import solve_posture, solve_posture_batch
from rover_model.mass import MassDistribution
from rover_model.motor import FSRL_MOTORS
from rover_model.planar import equilibrium_matrices
from rover_model.stability import MARS_GRAVITY_M_S2
from rover_model.statics import path_energy, planar_response, side_loads, solve_statics

G = 9.80665


@pytest.fixture(scope="module")
def fsrl():
    return preset("fsrl")


@pytest.fixture(scope="module")
def rough(fsrl):
    t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=0.15, seed=21, length_m=3.0, width_m=3.0,
                                 spacing_m=0.025)
    rng = np.random.default_rng(5)
    n = 600
    batch = solve_posture_batch(t, fsrl, rng.uniform(0.6, 2.4, n), rng.uniform(0.6, 2.4, n),
                                rng.uniform(-math.pi, math.pi, n))
    assert batch.ok.all()
    mu = rng.uniform(0.3, 1.0, (n, 6))
    return t, batch, mu


def _weights():
    return motor_power_weights(np.array([m.resistance_ohm for m in FSRL_MOTORS]),
                               np.array([m.gear_ratio for m in FSRL_MOTORS]),
                               np.array([m.torque_constant_nm_per_a for m in FSRL_MOTORS]))


# ------------------------------------------------------------------------------------------------------ equilibrium
@pytest.mark.parametrize("objective", ["power", "traction", "thesis"])
def test_contact_forces_balance_the_weight(fsrl, rough, objective):
    t, batch, mu = rough
    res = solve_statics(t, fsrl, batch, mu=mu, objective=objective)
    ok = res.feasible
    assert ok.mean() > 0.3
    scale = fsrl.total_mass_kg * G
    # Force balance along all three axes to solver precision.
    assert np.abs(res.residual_force_n[ok]).max() < 1e-7 * scale
    # Moment about y'' exact; about x'' and z'' only up to the zero-width rocker-bogie approximation: bounded by
    # the normal forces times half a wheel width.
    ypp = batch.rotation[:, :, 1]
    m_y = np.einsum("ni,ni->n", res.residual_moment_nm, ypp)
    assert np.abs(m_y[ok]).max() < 1e-7 * scale
    bound = np.abs(res.normal_forces_n).sum(1) * fsrl.wheel_width_m / 2 + np.abs(res.traction_forces_n).sum(1) * \
        fsrl.wheel_width_m / 2
    assert np.all(np.linalg.norm(res.residual_moment_nm, axis=1)[ok] <= bound[ok] * 1.0001 + 1e-9)
    # Table 3-1 holds.
    assert np.all(res.normal_forces_n[ok] >= -1e-7 * scale)
    assert np.all(np.abs(res.slip_ratios[ok]) <= 1 + 1e-6)
    assert np.all(res.torque_ratios[ok] <= 1 + 1e-6)
    # Lateral forces balance the weight's component along y'' and make no moment about z'' (3-1, 3-2).
    f_y = res.loads.input_force_n[:, 1]
    assert_allclose(res.lateral_forces_n[ok].sum(1), -f_y[ok], atol=1e-9 * scale)


def test_zero_width_model_is_exact_on_a_plane(fsrl):
    """On a uniform slope every wheel rests on its mid-plane circle, so all six balances hold exactly."""
    t = terrain_mod.slope(math.radians(12.0), azimuth_rad=0.6, length_m=3.0, width_m=3.0)
    p = solve_posture(t, fsrl, 1.5, 1.2, 0.3)
    res = solve_statics(t, fsrl, p, mu=0.7)
    assert res.feasible
    assert np.abs(res.residual_force_n).max() < 1e-9
    assert np.abs(res.residual_moment_nm).max() < 1e-9


# ------------------------------------------------------------------------------------------------------ optimality
def _oracle(side, fx, fz, my, mu, tau_sat, weights, objective):
    """scipy: minimise over the six forces of one side subject to its four balances and table 3-1."""
    a_eq, b_eq = equilibrium_matrices(side, fx, fz, my)
    r = float(side.wheel_radius_m)
    # Inequalities G x <= h for x = (T1, T2, T3, N1, N2, N3).
    rows, h = [], []
    for i in range(3):
        e_t = np.zeros(6)
        e_t[i] = 1.0
        e_n = np.zeros(6)
        e_n[3 + i] = 1.0
        rows += [r * e_t, -r * e_t, e_t - mu[i] * e_n, -e_t - mu[i] * e_n, -e_n]
        h += [tau_sat, tau_sat, 0.0, 0.0, 0.0]
    g_ub, h_ub = np.array(rows), np.array(h)
    lp = linprog(np.zeros(6), A_ub=g_ub, b_ub=h_ub, A_eq=a_eq, b_eq=b_eq, bounds=[(None, None)] * 6,
                 method="highs")
    if lp.status != 0:
        return None
    if objective == "power":
        fun = lambda x: float(np.sum(weights * (r * x[:3]) ** 2))  # noqa: E731
        jac = lambda x: np.concatenate([2 * weights * r * r * x[:3], np.zeros(3)])  # noqa: E731
        out = minimize(fun, lp.x, jac=jac, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda x: a_eq @ x - b_eq, "jac": lambda x: a_eq},
                                    {"type": "ineq", "fun": lambda x: h_ub - g_ub @ x, "jac": lambda x: -g_ub}],
                       options={"ftol": 1e-14, "maxiter": 500})
        return out.fun
    # Traction: the least t with |T_i| <= t mu_i N_i is found by bisection on linear feasibility.
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = (lo + hi) / 2
        extra = []
        for i in range(3):
            e = np.zeros(6)
            e[i] = 1.0
            en = np.zeros(6)
            en[3 + i] = mu[i] * mid
            extra += [e - en, -e - en]
        lp = linprog(np.zeros(6), A_ub=np.vstack([g_ub, extra]), b_ub=np.concatenate([h_ub, np.zeros(6)]),
                     A_eq=a_eq, b_eq=b_eq, bounds=[(None, None)] * 6, method="highs")
        lo, hi = (lo, mid) if lp.status == 0 else (mid, hi)
    return hi


@pytest.mark.parametrize("objective", ["power", "traction"])
def test_optimum_matches_scipy_on_random_rough_terrain_postures(fsrl, rough, objective):
    t, batch, mu = rough
    n_check = 120 if objective == "power" else 40
    res = solve_statics(t, fsrl, batch, mu=mu, objective=objective)
    loads = res.loads
    weights = _weights().reshape(2, 3)
    tau_sat = fsrl.max_wheel_torque_nm
    agree_feasible = 0
    for i in range(n_check):
        for s in range(2):
            side = loads.sides.select((i, s))
            expected = _oracle(side, loads.force_x_n[i, s], loads.force_z_n[i, s], loads.moment_y_nm[i, s],
                               mu[i].reshape(2, 3)[s], tau_sat, weights[s], objective)
            side_feasible = not np.any(np.isnan(res.traction_forces_n[i].reshape(2, 3)[s])) if res.feasible[i] \
                else None
            if expected is None:
                # The oracle finds no equilibrium: neither do we (for the whole rover).
                assert not res.feasible[i]
                continue
            if side_feasible is None:
                # Infeasible on the other side only.
                assert res.conflicting_constraints[i, 1 - s].any()
                continue
            agree_feasible += 1
            if objective == "power":
                tau = res.wheel_torques_nm[i].reshape(2, 3)[s]
                ours = float(np.sum(weights[s] * tau ** 2))
                assert ours <= expected * (1 + 1e-6) + 1e-12
                assert ours >= expected * (1 - 1e-4) - 1e-10
            else:
                slips = np.abs(res.slip_ratios[i].reshape(2, 3)[s])
                assert_allclose(np.nanmax(slips), expected, atol=1e-6)
    assert agree_feasible > n_check // 2


def test_traction_objective_has_least_slip_and_power_least_power(fsrl, rough):
    t, batch, mu = rough
    power = solve_statics(t, fsrl, batch, mu=mu, objective="power")
    traction = solve_statics(t, fsrl, batch, mu=mu, objective="traction")
    thesis = solve_statics(t, fsrl, batch, mu=mu, objective="thesis")
    both = power.feasible & traction.feasible
    assert np.all(traction.max_slip_ratio[both] <= power.max_slip_ratio[both] + 1e-9)
    assert np.all(power.power_w[both] <= traction.power_w[both] * (1 + 1e-9) + 1e-15)
    ok = power.feasible & thesis.feasible
    assert np.all(power.power_w[ok] <= thesis.power_w[ok] * (1 + 1e-9) + 1e-15)
    # The same feasibility for both exact objectives (a property of the polygon, not of the objective).
    assert np.array_equal(power.feasible, traction.feasible)


# ------------------------------------------------------------------------------------------------------ statements
def _geometry_with_com_at(fsrl: RoverGeometry, x_from_middle_m: float) -> RoverGeometry:
    """The fsrl linkage with a single body mass whose centre is x_from_middle_m ahead of the middle axles."""
    nom = fsrl.nominal
    mass = MassDistribution(body_mass_kg=5.0, body_com_m=(x_from_middle_m - nom.rocker_pivot_m[0], 0.0, 0.03))
    return replace(fsrl, mass=mass)


def test_center_of_mass_above_middle_wheel_gives_equal_front_and_rear_loads(fsrl):
    g = _geometry_with_com_at(fsrl, 0.0)
    t = terrain_mod.flat(2.0, 2.0)
    res = solve_statics(t, g, solve_posture(t, g, 1.0, 0.7, 0.4))
    assert res.feasible
    n = res.normal_forces_n
    assert_allclose(n[[0, 3]], n[[2, 5]], rtol=1e-9)
    assert_allclose(n.sum(), 5.0 * G, rtol=1e-12)
    assert_allclose(res.wheel_torques_nm, 0.0, atol=1e-12)


def test_center_of_mass_above_bogie_joint_gives_zero_rear_load(fsrl):
    g = _geometry_with_com_at(fsrl, fsrl.nominal.bogie_pivot_m[0])
    t = terrain_mod.flat(2.0, 2.0)
    res = solve_statics(t, g, solve_posture(t, g, 1.0, 0.7, 0.0))
    assert res.feasible
    assert_allclose(res.normal_forces_n[[0, 3]], 0.0, atol=1e-9)


def test_center_of_mass_on_rocker_pivot_gives_the_thesis_load_shares(fsrl):
    """4.3.1: rear about 60 %, middle 30 %, front 10 % with the centre of mass on the body/rocker joint."""
    g = _geometry_with_com_at(fsrl, fsrl.nominal.rocker_pivot_m[0])
    t = terrain_mod.flat(2.0, 2.0)
    res = solve_statics(t, g, solve_posture(t, g, 1.0, 0.7, 0.0))
    shares = res.normal_forces_n[:3] / res.normal_forces_n[:3].sum()
    assert_allclose(shares, [0.6, 0.3, 0.1], atol=1e-9)


def test_influence_trends_of_wheel_torques(fsrl):
    """4.3.4: the rear torque raises N1 and lowers N2, N3; middle and front torques lower N3, raise N1 and N2."""
    g = _geometry_with_com_at(fsrl, fsrl.nominal.rocker_pivot_m[0])
    t = terrain_mod.flat(2.0, 2.0)
    p = solve_posture(t, g, 1.0, 0.7, 0.0)
    base = planar_response(g, p, np.zeros(6), mu_static=1.0, mu_dynamic=0.9).normal_forces_n
    for wheel, signs in ((0, (+1, -1, -1)), (1, (+1, +1, -1)), (2, (+1, +1, -1))):
        tau = np.zeros(6)
        tau[[wheel, wheel + 3]] = 0.05
        resp = planar_response(g, p, tau, mu_static=1.0, mu_dynamic=0.9)
        assert resp.consistent
        change = resp.normal_forces_n[:3] - base[:3]
        assert np.all(np.sign(change) == np.array(signs)), (wheel, change)
        # The body must hold the rover back by what the wheels push.
        assert_allclose(resp.net_force_x_n, resp.traction_forces_n.sum(), rtol=1e-9)


def test_external_wrench_and_gravity(fsrl):
    t = terrain_mod.flat(2.0, 2.0)
    p = solve_posture(t, fsrl, 1.0, 0.7, 0.0)
    earth = solve_statics(t, fsrl, p)
    mars = solve_statics(t, fsrl, p, gravity_m_s2=MARS_GRAVITY_M_S2)
    assert_allclose(mars.normal_forces_n, earth.normal_forces_n * MARS_GRAVITY_M_S2 / G, rtol=1e-12)
    # A manipulator pressing down on a rock ahead of the rover (an upward reaction on the body) unloads the wheels.
    push = np.array([0.0, 0.0, 10.0, 0.0, -10.0 * 0.1, 0.0])
    pushed = solve_statics(t, fsrl, p, wrench=push)
    assert_allclose(pushed.normal_forces_n.sum(), earth.normal_forces_n.sum() - 10.0, rtol=1e-12)
    assert pushed.normal_forces_n[2] < earth.normal_forces_n[2]


def test_steep_slope_is_reported_infeasible_with_the_conflict(fsrl):
    t = terrain_mod.slope(math.radians(20.0), length_m=3.0, width_m=3.0)
    p = solve_posture(t, fsrl, 1.5, 1.2, 0.0)
    # A rigid vehicle needs mu >= tan(slope) = 0.364 on 20 degrees.
    res = solve_statics(t, fsrl, p, mu=0.3)
    assert not res.feasible
    assert any("mu" in label for label in res.conflicts())
    assert np.isnan(res.normal_forces_n).all()
    assert solve_statics(t, fsrl, p, mu=0.6).feasible


def test_path_energy_on_a_slope(fsrl):
    t = terrain_mod.slope(math.radians(10.0), length_m=3.0, width_m=2.0)
    x = np.linspace(0.8, 1.8, 51)
    batch = solve_posture_batch(t, fsrl, x, np.full_like(x, 0.8), 0.0)
    res = solve_statics(t, fsrl, batch, mu=0.7)
    distance, energy = path_energy(batch, res, speed_m_s=0.03)
    assert_allclose(distance, 1.0 / math.cos(math.radians(10.0)), rtol=1e-6)
    # Uniform slope: constant power, energy = P * time.
    assert_allclose(energy, res.power_w[0] * distance / 0.03, rtol=1e-9)


# ------------------------------------------------------------------------------------------------------ bad inputs
def test_bad_inputs_raise_clear_errors(fsrl):
    t = terrain_mod.flat(2.0, 2.0)
    other = terrain_mod.flat(2.0, 2.0, height_m=0.1)
    p = solve_posture(t, fsrl, 1.0, 0.7, 0.0)
    with pytest.raises(StaticsError, match="another terrain|not on this terrain"):
        solve_statics(other, fsrl, p)
    for mu in (0.0, -0.5, math.nan, [0.5] * 5):
        with pytest.raises(StaticsError, match="mu"):
            solve_statics(t, fsrl, p, mu=mu)
    with pytest.raises(StaticsError, match="objective"):
        solve_statics(t, fsrl, p, objective="fastest")
    with pytest.raises(StaticsError, match="wrench"):
        solve_statics(t, fsrl, p, wrench=[0.0, math.inf, 0, 0, 0, 0])
    with pytest.raises(StaticsError, match="gravity"):
        solve_statics(t, fsrl, p, gravity_m_s2=0.0)
    with pytest.raises(StaticsError, match="torques_nm"):
        planar_response(fsrl, p, [0.1, math.nan, 0, 0, 0, 0])
    with pytest.raises(StaticsError, match="torques_nm"):
        planar_response(fsrl, p, [0.1, 0.1])
    with pytest.raises(StaticsError, match="Posture"):
        side_loads(fsrl, {"x": 1})


def test_unsolved_rows_of_a_batch_are_not_analysed(fsrl):
    t = terrain_mod.flat(1.2, 1.2)
    batch = solve_posture_batch(t, fsrl, [0.5, 1.19], [0.4, 0.4], [0.0, 0.0])
    assert list(batch.ok) == [True, False]
    res = solve_statics(t, fsrl, batch)
    assert list(res.feasible) == [True, False]
    assert np.isnan(res.normal_forces_n[1]).all() and np.isfinite(res.normal_forces_n[0]).all()
