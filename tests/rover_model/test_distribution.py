"""Tests of the wheel torque distribution (thesis 3.4, table 3-1) and the measures of 3.5.

Oracles: scipy's SLSQP (power) and HiGHS linear programs (feasibility, the min-max slip ratio), all written
on the six forces ``[T1 T2 T3 N1 N2 N3]`` with the equilibrium as equality constraints, so that they share
nothing with the (T1, T2) parametrisation under test.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import linprog, minimize

from rover_model.distribution import (CONSTRAINT_NAMES, OBJECTIVES, constraint_label, motor_power_weights,
                                      power_w, slip_ratio, torque_distribution, torque_saturation_ratio)
from rover_model.errors import StaticsError
from rover_model.planar import PlanarSide, equilibrium_matrices


def random_problems(seed, n):
    """Random sides (rough ground, scattered pivots), loads, friction and saturation; about 85 % feasible."""
    rng = np.random.default_rng(seed)
    x = np.array([-0.4, 0.0, 0.3]) + rng.uniform(-0.05, 0.05, (n, 3))
    z = rng.uniform(-0.08, 0.08, (n, 3))
    q = np.stack([rng.uniform(0.08, 0.22, n), rng.uniform(0.1, 0.2, n) + z[:, 1:].mean(1)], -1)
    pr = np.stack([rng.uniform(-0.2, 0.1, n), rng.uniform(0.2, 0.3, n) + z.mean(1)], -1)
    r = rng.uniform(0.05, 0.15, n)
    side = PlanarSide(np.stack([x, z], -1), rng.uniform(-0.5, 0.5, (n, 3)), q, pr, r)
    fz = rng.uniform(-150, -20, n)
    fx = rng.uniform(-0.4, 0.4, n) * -fz
    my = rng.uniform(-0.05, 0.05, n) * -fz
    mu = rng.uniform(0.2, 1.0, (n, 3))
    tau = rng.uniform(0.2, 1.0, (n, 3)) * (-fz * r * 0.5)[:, None]
    return side, fx, fz, my, mu, tau


def inequalities(side, k, mu, tau, rows=range(15)):
    """Table 3-1 as ``G [T1 T2 T3 N1 N2 N3] <= h`` for problem ``k`` (only the listed rows)."""
    r = float(side.wheel_radius_m[k])
    g, h = [], []
    for i in range(3):
        e = np.zeros(6)
        e[i] = r
        g += [e, -e]
        h += [tau[k, i], tau[k, i]]
    for i in range(3):
        for sign in (1.0, -1.0):
            e = np.zeros(6)
            e[i] = sign
            e[3 + i] = -mu[k, i]
            g.append(e)
            h.append(0.0)
    for i in range(3):
        e = np.zeros(6)
        e[3 + i] = -1.0
        g.append(e)
        h.append(0.0)
    rows = list(rows)
    return np.array(g)[rows], np.array(h)[rows]


def lp_feasible(a_eq, b_eq, g, h):
    res = linprog(np.zeros(6), A_ub=g if len(h) else None, b_ub=h if len(h) else None, A_eq=a_eq, b_eq=b_eq,
                  bounds=[(None, None)] * 6, method="highs")
    assert res.status in (0, 2), res.message
    return res


def lp_ratio_slack(a_eq, b_eq, g, h, mu_k, t):
    """min s subject to s_i T_i - t mu_i N_i <= s and table 3-1: the slack of the level-t ratio constraints."""
    rows, rhs = [], []
    for i in range(3):
        for sign in (1.0, -1.0):
            e = np.zeros(7)
            e[i] = sign
            e[3 + i] = -t * mu_k[i]
            e[6] = -1.0
            rows.append(e)
            rhs.append(0.0)
    a_ub = np.vstack([np.array(rows), np.hstack([g, np.zeros((len(h), 1))])])
    b_ub = np.concatenate([rhs, h])
    res = linprog(np.r_[np.zeros(6), 1.0], A_ub=a_ub, b_ub=b_ub, A_eq=np.hstack([a_eq, np.zeros((4, 1))]),
                  b_eq=b_eq, bounds=[(None, None)] * 7, method="highs")
    assert res.status == 0, res.message
    return res.fun, res.x


# ---------------------------------------------------------------------------------------------------- oracle
N_ORACLE = 1000


@pytest.fixture(scope="module")
def oracle_cases():
    side, fx, fz, my, mu, tau = random_problems(3, N_ORACLE)
    power = torque_distribution(side, fx, fz, my, mu=mu, tau_sat_nm=tau, objective="power")
    traction = torque_distribution(side, fx, fz, my, mu=mu, tau_sat_nm=tau, objective="traction")
    return side, fx, fz, my, mu, tau, power, traction


def test_optima_match_scipy_on_random_configurations(oracle_cases):
    side, fx, fz, my, mu, tau, power, traction = oracle_cases
    a_all, b_all = equilibrium_matrices(side, fx, fz, my)
    assert not power.singular.any()
    n_feasible = 0
    for k in range(N_ORACLE):
        g, h = inequalities(side, k, mu, tau)
        lp = lp_feasible(a_all[k], b_all[k], g, h)
        assert power.feasible[k] == (lp.status == 0), k
        assert traction.feasible[k] == power.feasible[k]
        if lp.status != 0:
            assert np.isnan(power.traction_forces_n[k]).all() and power.conflicting_constraints[k].any()
            continue
        n_feasible += 1
        r2 = float(side.wheel_radius_m[k]) ** 2
        res = minimize(lambda x: r2 * np.sum(x[:3] ** 2), lp.x,
                       jac=lambda x: np.concatenate([2 * r2 * x[:3], np.zeros(3)]),
                       constraints=[{"type": "eq", "fun": lambda x: a_all[k] @ x - b_all[k], "jac": lambda x: a_all[k]},
                                    {"type": "ineq", "fun": lambda x: h - g @ x, "jac": lambda x: -g}],
                       method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
        assert res.success, res.message
        # SLSQP never beats the exact optimum, and converges onto it.
        assert power.objective_value[k] <= res.fun * (1 + 1e-9) + 1e-12
        assert_allclose(power.objective_value[k], res.fun, rtol=1e-6, atol=1e-9)
        # Min-max slip ratio: no distribution keeps every ratio below t* (LP slack >= 0 at t*).
        t_star = traction.max_slip_ratio[k]
        assert 0.0 <= t_star <= 1.0 + 1e-9
        slack, _ = lp_ratio_slack(a_all[k], b_all[k], g, h, mu[k], t_star)
        assert slack >= -1e-8 * abs(fz[k]), (k, slack)
    assert 700 <= n_feasible < N_ORACLE


def test_min_max_slip_ratio_matches_a_bisection_oracle(oracle_cases):
    side, fx, fz, my, mu, tau, power, traction = oracle_cases
    a_all, b_all = equilibrium_matrices(side, fx, fz, my)
    cases = np.flatnonzero(traction.feasible)[:25]
    for k in cases:
        g, h = inequalities(side, k, mu, tau)
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if lp_ratio_slack(a_all[k], b_all[k], g, h, mu[k], mid)[0] <= 0.0:
                hi = mid
            else:
                lo = mid
        assert_allclose(traction.max_slip_ratio[k], hi, atol=2e-9)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_distributions_balance_the_side_and_meet_the_constraints(oracle_cases, objective):
    side, fx, fz, my, mu, tau, _, _ = oracle_cases
    res = torque_distribution(side, fx, fz, my, mu=mu, tau_sat_nm=tau, objective=objective)
    made = np.isfinite(res.traction_forces_n).all(axis=1)
    assert made.sum() > 600
    a, b = equilibrium_matrices(side, fx, fz, my)
    x = np.concatenate([res.traction_forces_n, res.normal_forces_n], axis=1)[made]
    resid = np.einsum("bij,bj->bi", a[made], x) - b[made]
    scale = np.abs(a[made]).max(axis=(1, 2)) * np.abs(x).max(axis=1) + np.abs(b[made]).max(axis=1)
    assert np.all(np.abs(resid).max(axis=1) <= 1e-9 * scale)
    assert_allclose(res.wheel_torques_nm[made], res.traction_forces_n[made] * side.wheel_radius_m[made, None],
                    rtol=1e-15)
    # Constraint values in the six forces, recomputed here; active flags where they vanish.
    tol = 1e-8 * np.abs(fz)
    for k in np.flatnonzero(made)[:300]:
        g, h = inequalities(side, k, mu, tau)
        value = g @ np.concatenate([res.traction_forces_n[k], res.normal_forces_n[k]]) - h
        if res.feasible[k]:
            assert np.all(value <= tol[k])
        assert np.all(np.abs(value[res.active_constraints[k]]) <= 10 * tol[k] * np.maximum(1, np.abs(g).max()))
    if objective != "thesis":
        assert np.array_equal(made, res.feasible)


def test_conflicting_constraints_are_minimal_infeasible_subsets(oracle_cases):
    side, fx, fz, my, mu, tau, power, _ = oracle_cases
    a_all, b_all = equilibrium_matrices(side, fx, fz, my)
    infeasible = np.flatnonzero(~power.feasible)
    assert infeasible.size >= 50
    sizes = []
    for k in infeasible:
        rows = np.flatnonzero(power.conflicting_constraints[k])
        sizes.append(rows.size)
        assert 1 <= rows.size <= 3
        g, h = inequalities(side, k, mu, tau, rows)
        assert lp_feasible(a_all[k], b_all[k], g, h).status == 2
        for m in range(rows.size):
            for subset in itertools.combinations(rows, m):
                g, h = inequalities(side, k, mu, tau, subset)
                assert lp_feasible(a_all[k], b_all[k], g, h).status == 0, (k, rows, subset)
        assert power.conflicts(k) == tuple(constraint_label(i) for i in rows)
    assert set(sizes) >= {2, 3}


# ---------------------------------------------------------------------------------------------------- staged search
# The power optimum and the conflicting sets are found in stages (unconstrained minimiser, line minimisers of
# violated rows, Farkas certificates via a linear program, vertices with non-negative multipliers). Oracles:
# the enumeration of every candidate (``_power_optimum``) and of every certificate (below, written out on the
# stacked normals), on random sides and on sides made degenerate on purpose.
def internal_sides(side, fx, fz, my, mu, tau, weights=None, rtol=1e-9):
    """The constraint rows of the problems as ``torque_distribution`` builds them (tolerance ``rtol |Fz|``)."""
    from rover_model.distribution import _Side
    from rover_model.planar import affine_solution
    aff = affine_solution(side, fx, fz, my, raise_on_singular=False)
    r = side.wheel_radius_m
    w = (np.ones_like(tau) if weights is None else weights) * r[:, None] ** 2
    return _Side(aff.matrix, aff.offset, mu, tau / r[:, None], w, rtol * np.abs(fz))


def forces_at(s, x):
    """Traction and normal forces (n, 3) of the internal sides ``s`` at ``x = (T1, T2)`` (n, 2)."""
    t, n = s.forces(x[:, None, :])
    return t[:, 0], n[:, 0]


def enumerated_conflicts(s):
    """Least certificates of every singleton, opposite pair and spanning triple, and the set reported."""
    a, c, line, tol = s.a, s.c, s.line, s.tol
    pairs = np.array(list(itertools.combinations(range(15), 2)))
    triples = np.array(list(itertools.combinations(range(15), 3)))

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    v1 = np.where(line, np.inf, c)
    aj, ak = a[:, pairs[:, 0]], a[:, pairs[:, 1]]
    opposite = (np.abs(cross(aj, ak)) <= 1e-12) & (np.sum(aj * ak, axis=-1) < 0.0)
    v2 = np.where(opposite, 0.5 * (c[:, pairs[:, 0]] + c[:, pairs[:, 1]]), np.inf)
    t0, t1, t2 = triples.T
    lam = np.stack([cross(a[:, t1], a[:, t2]), cross(a[:, t2], a[:, t0]), cross(a[:, t0], a[:, t1])], axis=-1)
    lam = np.where(np.sum(lam, axis=-1, keepdims=True) < 0.0, -lam, lam)
    spans = np.all(lam > 1e-12, axis=-1)
    value = np.sum(lam * np.stack([c[:, t0], c[:, t1], c[:, t2]], axis=-1), axis=-1) / np.where(
        spans, np.sum(lam, axis=-1), 1.0)
    v3 = np.where(spans, value, np.inf)
    out = np.zeros((s.b, 15), dtype=bool)
    for k in range(s.b):
        best = [(v.min(), sets[np.argmin(v)]) for v, sets in
                ((v1[k], np.arange(15)[:, None]), (v2[k], pairs), (v3[k], triples))]
        below = [m < -tol[k] for m, _ in best]
        size = below.index(True) if any(below) else int(np.argmin([m for m, _ in best]))
        out[k, best[size][1]] = True
    return out


@functools.lru_cache(maxsize=None)
def push_limits(seed, n):
    """Factors of the push ``Fx`` of ``random_problems(seed, n)`` bracketing the feasibility limit (bisection
    between 0 and 4, to 4 * 2^-48)."""
    from rover_model.distribution import _power_optimum_fast
    side, fx, fz, my, mu, tau = random_problems(seed, n)
    lo, hi = np.zeros(n), np.full(n, 4.0)
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        ok = _power_optimum_fast(internal_sides(side, fx * mid, fz, my, mu, tau), conflicts=True)[1]
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return lo, hi


def degenerate_problems(kind, seed, n):
    """Random problems made degenerate: ``kind`` names the construction (see the cases below)."""
    from rover_model.distribution import _power_optimum, _quadratic_form, _unconstrained
    side, fx, fz, my, mu, tau = random_problems(seed, n)
    rng = np.random.default_rng(seed + 100)
    rows = np.arange(n)
    weights, rtol = None, 1e-9
    s = internal_sides(side, fx, fz, my, mu, tau)
    if kind in ("unconstrained on a friction line", "unconstrained on a saturation line"):
        # The unconstrained minimiser exactly on a constraint line of a random wheel.
        t, nrm = forces_at(s, _unconstrained(*_quadratic_form(s)))
        i = rng.integers(0, 3, n)
        ti, ni = np.abs(t[rows, i]), nrm[rows, i]
        if kind == "unconstrained on a friction line":
            mu = mu.copy()
            ok = (ni > 0.0) & (ti > 0.0)
            mu[rows[ok], i[ok]] = ti[ok] / ni[ok]
        else:
            tau = tau.copy()
            ok = ti > 0.0
            tau[rows[ok], i[ok]] = ti[ok] * side.wheel_radius_m[ok]
    elif kind == "zero multiplier":
        # Where one constraint is active at the optimum, the friction line of another wheel through it.
        x, found, _ = _power_optimum(s, s.a, s.c, s.line)
        active = np.abs(_slack_at(s, x)) <= s.tol[:, None]
        free = found & (active.sum(axis=1) == 1)
        t, nrm = forces_at(s, x)
        mu = mu.copy()
        for i in range(3):
            own = active[:, [2 * i, 2 * i + 1, 6 + 2 * i, 7 + 2 * i, 12 + i]].any(axis=1)     # wheel i's rows
            pick = free & ~own & (nrm[:, i] > 0.0) & (t[:, i] != 0.0)
            mu[pick, i] = np.abs(t[pick, i]) / nrm[pick, i]
            free &= ~pick
    elif kind.startswith("push at the limit"):
        # The push on the body scaled to the feasibility limit, just inside or just outside.
        lo, hi = push_limits(seed, n)
        fx = fx * (lo if kind.endswith("inside") else hi)
        rtol = 0.0 if kind.endswith("no tolerance, inside") else rtol
    elif kind == "motor weights, wide tolerance":
        weights, rtol = rng.uniform(0.2, 5.0, (n, 3)), 1e-6
    elif kind == "tolerance of 5 %":
        rtol = 0.05             # the enumeration often takes a cheaper candidate outside the polygon
    return internal_sides(side, fx, fz, my, mu, tau, weights, rtol)


def _slack_at(s, x):
    """``a_k . x - c_k`` (n, 15): above the tolerance where row ``k`` is violated."""
    return x[:, 0, None] * s.ax + x[:, 1, None] * s.ay - s.c


STAGED_CASES = ["random", "unconstrained on a friction line", "unconstrained on a saturation line",
                "zero multiplier", "push at the limit, inside", "push at the limit, outside",
                "push at the limit, no tolerance, inside", "motor weights, wide tolerance", "tolerance of 5 %"]


def case_seed(kind):
    return 30 if kind.startswith("push at the limit") else 11 + STAGED_CASES.index(kind)


@pytest.mark.parametrize("kind", STAGED_CASES)
def test_staged_power_search_equals_the_full_enumeration(kind):
    from rover_model.distribution import _power_optimum, _power_optimum_fast
    s = degenerate_problems(kind, case_seed(kind), 1000 if kind.startswith("push at the limit") else 2000)
    x, found, conflicting = _power_optimum_fast(s, conflicts=True)
    x_ref, found_ref, _ = _power_optimum(s, s.a, s.c, s.line)
    assert np.array_equal(found, found_ref)
    assert 0 < found.sum() < s.b or kind == "push at the limit, inside"
    # The same candidate, to the last bit, and the same conflicting sets.
    assert np.array_equal(x[found], x_ref[found])
    missing = np.flatnonzero(~found)
    assert np.array_equal(conflicting[missing], enumerated_conflicts(s.take(missing)))
    assert not conflicting[found].any()
    # The point is a least-cost candidate meeting every row within the tolerance.
    assert np.all(_slack_at(s, x)[found] <= s.tol[found, None] * (1 + 1e-12) + 1e-12)


def test_degenerate_cases_are_degenerate():
    # The constructions above do put more rows through the optimum than define it.
    from rover_model.distribution import _power_optimum, _quadratic_form, _unconstrained

    def solve(kind):                    # "random": the problems that "zero multiplier" modifies
        s = degenerate_problems(kind, case_seed("zero multiplier" if kind == "random" else kind), 2000)
        x, found, _ = _power_optimum(s, s.a, s.c, s.line)
        return s, x, found, ((np.abs(_slack_at(s, x)) <= s.tol[:, None]) & found[:, None]).sum(axis=1)

    s, x, found, count = solve("unconstrained on a friction line")
    unconstrained = np.all(x == _unconstrained(*_quadratic_form(s)), axis=1) & found
    assert np.sum(unconstrained & (count >= 1)) >= 200
    _, x0, found0, count0 = solve("random")
    _, x1, found1, count1 = solve("zero multiplier")
    assert np.sum(found0 & found1 & np.all(x0 == x1, axis=1) & (count1 == count0 + 1) & (count0 == 1)) >= 200
    s = degenerate_problems("push at the limit, inside", case_seed("push at the limit, inside"), 1000)
    x, found, _ = _power_optimum(s, s.a, s.c, s.line)
    count = ((np.abs(_slack_at(s, x)) <= s.tol[:, None]) & found[:, None]).sum(axis=1)
    assert np.mean(count[found] >= 2) > 0.6          # the rest never reach a limit below 4 times the push
    # With a wide tolerance the enumeration takes points outside the polygon.
    s, x, found, _ = solve("tolerance of 5 %")
    assert np.sum(found & np.any(_slack_at(s, x) > 1e-3 * s.tol[:, None], axis=1)) >= 20


@pytest.mark.parametrize("path", ["vertex stage skipped", "linear program skipped", "no exact triple"])
def test_fallbacks_of_the_staged_search_give_the_same_result(monkeypatch, path):
    import rover_model.distribution as distribution
    s = degenerate_problems("random", 4, 1500)
    x_ref, found_ref, conf_ref = distribution._power_optimum_fast(s, conflicts=True)
    if path == "vertex stage skipped":            # every vertex fails the multiplier test: full enumeration
        monkeypatch.setattr(distribution, "_KKT_RTOL", -np.inf)
    elif path == "linear program skipped":        # no LP point: certificates at y = 0, all triples enumerated
        monkeypatch.setattr(distribution, "_LP_ITERATIONS", 0)
    else:
        real = distribution._exact_least_triples
        monkeypatch.setattr(distribution, "_exact_least_triples",
                            lambda side, cert: real(side, cert)[:2] + (np.zeros(side.b, dtype=bool),))
    x, found, conf = distribution._power_optimum_fast(s, conflicts=True)
    assert np.array_equal(found, found_ref) and 0 < found.sum() < s.b
    assert np.array_equal(x[found], x_ref[found])
    assert np.array_equal(conf, conf_ref)


def test_least_triple_from_the_linear_program_is_exact_where_certified():
    from rover_model.distribution import (_certificates, _exact_least_triples, _least_triples_full, _lp_optimum,
                                          _power_optimum)
    s = degenerate_problems("random", 6, 3000)
    s = s.take(np.flatnonzero(~_power_optimum(s, s.a, s.c, s.line)[1]))             # the infeasible sides
    cert = _certificates(s, _lp_optimum(s.ax, s.ay, s.c))
    m3, best3, exact = _exact_least_triples(s, cert)
    m3_ref, best3_ref, _ = _least_triples_full(s.ax, s.ay, s.c)
    # Exact almost everywhere the triple matters (elsewhere a singleton or an opposite pair decides).
    decided = (cert["m1"] < -s.tol) | (cert["m2"] < -s.tol)
    assert s.b > 300 and exact.mean() > 0.8 and np.mean(exact | decided) > 0.99
    assert np.array_equal(m3[exact], m3_ref[exact]) and np.array_equal(best3[exact], best3_ref[exact])
    least = np.minimum(np.minimum(cert["m1"], cert["m2"]), m3_ref)
    assert cert["proved"].mean() > 0.9 and np.all(least[cert["proved"]] < -s.tol[cert["proved"]])


def test_public_results_equal_those_of_the_full_enumeration(monkeypatch):
    import rover_model.distribution as distribution
    from rover_model import statics_kernel
    monkeypatch.setattr(statics_kernel, "compiled", lambda: None)     # the numpy path's stages
    side, fx, fz, my, mu, tau = random_problems(9, 1500)
    kw = dict(mu=mu, tau_sat_nm=tau, power_weights_w_per_nm2=np.random.default_rng(9).uniform(0.5, 2.0, (1500, 3)))
    fast = {obj: torque_distribution(side, fx, fz, my, objective=obj, **kw) for obj in ("power", "thesis")}

    def enumeration(s, conflicts=False):
        x, found, _ = distribution._power_optimum(s, s.a, s.c, s.line)
        return x, found, enumerated_conflicts(s) & ~found[:, None]

    monkeypatch.setattr(distribution, "_power_optimum_fast", enumeration)
    for obj, res in fast.items():
        ref = torque_distribution(side, fx, fz, my, objective=obj, **kw)
        for name in ("feasible", "traction_forces_n", "normal_forces_n", "objective_value", "max_slip_ratio",
                     "active_constraints", "conflicting_constraints"):
            assert np.array_equal(getattr(res, name), getattr(ref, name), equal_nan=True), (obj, name)
    assert 0.7 < fast["power"].feasible.mean() < 0.95


def test_lp_point_maximises_the_least_slack():
    # Oracle: HiGHS on max s subject to a_k . y + s <= c_k.
    from rover_model.distribution import _lp_point
    s = degenerate_problems("random", 5, 200)
    cmax = np.max(np.abs(s.c), axis=1)
    y, ok = _lp_point(s.ax, s.ay, s.c, cmax)
    assert ok.all()
    least = np.min(-_slack_at(s, y), axis=1)
    for k in range(s.b):
        res = linprog([0.0, 0.0, -1.0], A_ub=np.column_stack([s.ax[k], s.ay[k], np.ones(15)]), b_ub=s.c[k],
                      bounds=[(None, None)] * 3, method="highs")
        assert res.status == 0
        assert_allclose(-least[k], res.fun, atol=1e-9 * cmax[k])


# ---------------------------------------------------------------------------------------------------- cases
def flat_side(angles=(0.0, 0.0, 0.0)):
    return PlanarSide(np.array([[-0.4, 0.0], [0.0, 0.0], [0.3, 0.0]]), np.array(angles), np.array([0.15, 0.15]),
                      np.array([-0.05, 0.25]), 0.1)


@pytest.mark.parametrize("fx", [0.0, 12.0, -30.0])
def test_flat_ground_power_optimum_shares_the_traction_equally(fx):
    # Flat ground: sum T = -Fx; the least sum of squares is T_i = -Fx / 3 (thesis 3.3's example).
    res = torque_distribution(flat_side(), fx, -100.0, 0.0, mu=0.8, tau_sat_nm=5.0)
    assert res.feasible
    assert_allclose(res.traction_forces_n, np.full(3, -fx / 3), atol=1e-12)
    assert_allclose(res.objective_value, 3 * (0.1 * fx / 3) ** 2, rtol=1e-12, atol=1e-20)
    assert res.active_constraints.shape == (15,) and not res.active_constraints.any()


def test_weights_move_the_traction_to_the_cheaper_wheels():
    weights = np.array([1.0, 1.0, 4.0])
    res = torque_distribution(flat_side(), 30.0, -100.0, 0.0, mu=0.8, tau_sat_nm=5.0,
                              power_weights_w_per_nm2=weights)
    # Minimise sum w T^2 subject to sum T = -Fx: T_i proportional to 1 / w_i.
    expect = -30.0 * (1 / weights) / np.sum(1 / weights)
    assert_allclose(res.traction_forces_n, expect, atol=1e-12)


def test_saturation_puts_the_optimum_on_table_3_1_lines():
    res = torque_distribution(flat_side(), -30.0, -100.0, 0.0, mu=2.0, tau_sat_nm=[0.75, 0.75, 5.0])
    # Unconstrained: T_i = 10 N, tau = 1 N m above the 0.75 N m of the rear and middle motors: the optimum
    # sits on saturation lines 1 and 3 and the front wheel takes the rest.
    assert res.feasible
    assert res.active() == ("1: r*T1<=tau_sat", "3: r*T2<=tau_sat")
    assert_allclose(res.wheel_torques_nm, [0.75, 0.75, 1.5], atol=1e-12)


def test_traction_objective_equalises_the_slip_ratios_when_free():
    res = torque_distribution(flat_side((0.1, -0.2, 0.3)), 10.0, -100.0, 0.0, mu=0.5, tau_sat_nm=2.0,
                              objective="traction")
    ratios = np.abs(res.traction_forces_n) / (0.5 * res.normal_forces_n)
    assert_allclose(ratios, np.full(3, res.max_slip_ratio), rtol=1e-8)         # within the feasibility tolerance
    assert_allclose(res.objective_value, res.max_slip_ratio, rtol=0)
    power = torque_distribution(flat_side((0.1, -0.2, 0.3)), 10.0, -100.0, 0.0, mu=0.5, tau_sat_nm=2.0)
    assert res.max_slip_ratio < power.max_slip_ratio and res.power_value > power.power_value


def test_isolated_optimum_detection():
    from rover_model.distribution import _isolated
    tol = np.array([1e-12])
    corner = np.array([[1.0, 1.0]])
    square = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]])     # |x| <= 1, |y| <= 1
    assert not _isolated(square, np.ones((1, 4)), np.ones((1, 4), dtype=bool), tol, corner)
    # x = 1 (two opposite rows), y <= 1 and x + y >= 2: only the corner (1, 1) is left.
    rows = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [-1.0 / np.sqrt(2.0), -1.0 / np.sqrt(2.0)]]])
    c = np.array([[1.0, -1.0, 1.0, -np.sqrt(2.0)]])
    assert _isolated(rows, c, np.ones((1, 4), dtype=bool), tol, corner)
    # Without x + y >= 2 the segment x = 1, y <= 1 remains.
    assert not _isolated(rows[:, :3], c[:, :3], np.ones((1, 3), dtype=bool), tol, corner)


def test_power_tie_break_among_least_ratio_distributions(monkeypatch, oracle_cases):
    # Force the refinement on every side: t* must not change (beyond the tolerance) and power cannot rise.
    import rover_model.distribution as distribution
    from rover_model import statics_kernel
    monkeypatch.setattr(statics_kernel, "compiled", lambda: None)     # the numpy path's refinement
    side, fx, fz, my, mu, tau, _, traction = oracle_cases
    sub = np.arange(200)
    monkeypatch.setattr(distribution, "_isolated", lambda a, c, line, tol, x: np.zeros(x.shape[0], dtype=bool))
    refined = torque_distribution(side.select(sub), fx[sub], fz[sub], my[sub], mu=mu[sub], tau_sat_nm=tau[sub],
                                  objective="traction")
    ok = traction.feasible[sub]
    assert np.array_equal(refined.feasible, ok)
    assert_allclose(refined.max_slip_ratio[ok], traction.max_slip_ratio[sub][ok], rtol=1e-7, atol=1e-9)
    assert np.all(refined.power_value[ok] <= traction.power_value[sub][ok] * (1 + 1e-6) + 1e-12)


def test_thesis_heuristic_is_exact_when_unconstrained_and_can_be_suboptimal():
    free = torque_distribution(flat_side(), 12.0, -100.0, 0.0, mu=0.8, tau_sat_nm=5.0, objective="thesis")
    assert free.feasible
    assert_allclose(free.traction_forces_n, np.full(3, -4.0), atol=1e-12)
    # One violated constraint: the Euclidean projection in (T1, T2) is not the power optimum.
    args = (flat_side(), -30.0, -100.0, 0.0)
    kw = dict(mu=2.0, tau_sat_nm=np.array([0.75, 5.0, 5.0]))
    thesis = torque_distribution(*args, objective="thesis", **kw)
    best = torque_distribution(*args, objective="power", **kw)
    assert thesis.feasible and best.feasible
    assert thesis.active() == ("1: r*T1<=tau_sat",)
    # Projection of (10, 10) onto T1 = 7.5 keeps T2 = 10 (T3 = 12.5); the optimum splits the rest equally.
    assert_allclose(thesis.traction_forces_n, [7.5, 10.0, 12.5], atol=1e-12)
    assert_allclose(best.traction_forces_n, [7.5, 11.25, 11.25], atol=1e-12)
    assert_allclose(thesis.power_value / best.power_value, 3.125 / 3.09375, rtol=1e-12)


def test_singular_and_scalar_calls():
    p = np.array([[-0.4, 0.0], [0.0, 0.0], [0.3, 0.0]])
    q = np.array([0.15, 0.15])
    a1 = np.arctan(-(q - p[0])[0] / (q - p[0])[1])
    side = PlanarSide(p, np.array([a1, 0.0, 0.0]), q, np.array([-0.05, 0.25]), 0.1)
    res = torque_distribution(side, 0.0, -100.0, 0.0, mu=0.5, tau_sat_nm=2.0)     # flags, never raises
    assert res.singular and not res.feasible and np.isnan(res.traction_forces_n).all()
    assert not res.conflicting_constraints.any()
    res = torque_distribution(flat_side(), 0.0, -100.0, 0.0, mu=0.5, tau_sat_nm=2.0)
    assert res.feasible.shape == () and res.traction_forces_n.shape == (3,) and res.objective == "power"


def test_infeasible_single_case_reports_the_thesis_numbers():
    # A push the wheels cannot resist: |sum T| = 80 N > sum mu N = 0.3 * 100 N.
    res = torque_distribution(flat_side(), 80.0, -100.0, 0.0, mu=0.3, tau_sat_nm=20.0)
    assert not res.feasible
    labels = res.conflicts()
    assert 1 <= len(labels) <= 3
    assert all(label.split(": ")[1] in CONSTRAINT_NAMES for label in labels)
    assert set(labels) <= {"8: T1>=-mu1*N1", "10: T2>=-mu2*N2", "12: T3>=-mu3*N3"}


@pytest.mark.parametrize("kwargs, message", [
    (dict(objective="speed"), "objective"),
    (dict(mu=0.0), "mu must be > 0"),
    (dict(tau_sat_nm=-1.0), "tau_sat_nm must be > 0"),
    (dict(tau_sat_nm=np.inf), "finite"),
    (dict(power_weights_w_per_nm2=[1.0, 0.0, 1.0]), "weights"),
    (dict(rtol=-1.0), "rtol"),
])
def test_distribution_rejects_bad_arguments(kwargs, message):
    args = dict(mu=0.5, tau_sat_nm=2.0)
    args.update(kwargs)
    with pytest.raises(StaticsError, match=message):
        torque_distribution(flat_side(), 0.0, -100.0, 0.0, **args)


# ---------------------------------------------------------------------------------------------------- 3.5 measures
def test_torque_saturation_ratio():
    assert_allclose(torque_saturation_ratio([-1.0, 0.5, 2.0], 2.0), [0.5, 0.25, 1.0], rtol=0)
    with pytest.raises(StaticsError):
        torque_saturation_ratio([1.0], 0.0)


def test_slip_ratio_including_unloaded_wheels():
    s = slip_ratio([3.0, -3.0, 0.0, 2.0, -2.0], [10.0, 10.0, 0.0, 0.0, 0.0], 0.5)
    assert_allclose(s[:3], [0.6, -0.6, 0.0], rtol=1e-15)
    assert s[3] == np.inf and s[4] == -np.inf
    with pytest.raises(StaticsError, match="normal_forces_n must be >= 0"):
        slip_ratio([1.0], [-1.0], 0.5)
    with pytest.raises(StaticsError, match="mu must be > 0"):
        slip_ratio([1.0], [1.0], 0.0)


def test_power_and_weights_follow_3_38_to_3_41():
    # R = 8 ohm, n = 501, k = 0.011 N m / A: tau = 0.7 N m needs i = 0.7 / (501 * 0.011) A.
    current = 0.7 / (501 * 0.011)
    assert_allclose(power_w([0.7, 0.0, -0.7], 8.0, 501.0, 0.011), 2 * 8.0 * current ** 2, rtol=1e-14)
    w = motor_power_weights([8.0, 8.0, 4.0], 501.0, [0.011, 0.011, 0.022])
    assert_allclose(w, 8.0 / (501 * 0.011) ** 2 * np.array([1.0, 1.0, 0.125]), rtol=1e-14)
    torques = np.array([[0.3, -0.2, 0.1], [0.0, 0.5, 0.5]])
    assert_allclose(power_w(torques, [8.0, 8.0, 4.0], 501.0, [0.011, 0.011, 0.022]),
                    np.sum(w * torques ** 2, axis=1), rtol=1e-14)
    with pytest.raises(StaticsError):
        power_w(1.0, 8.0, 501.0, 0.011)
    with pytest.raises(StaticsError):
        motor_power_weights(8.0, 0.0, 0.011)


@pytest.mark.bench
def test_bench_distribution_reports_consistent_figures(repo_root):
    import importlib.util
    spec = importlib.util.spec_from_file_location("bench_distribution", repo_root / "bench" / "bench_distribution.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.run(n_sides=400, seed=2, n_response=300, repeat=1, target_sides=600)
    assert out["sides"] == 400 and out["response_sides"] == 300 and out["target_sides"] == 600
    assert 0.5 < out["target_feasible_fraction"] < 1.0
    assert_allclose(out["power_target_ratio"],
                    out["time_power_target_s"] * (bench.TARGET_SIDES / 600) / bench.TARGET_TIME_S, rtol=1e-12)
    assert 0.5 < out["feasible_fraction"] < 1.0
    assert out["thesis_never_better"]
    # Step 3 of the heuristic always finds a vertex of the polygon when there is one.
    assert out["thesis_wrongly_infeasible_fraction"] == 0.0
    assert 0.0 < out["thesis_suboptimal_fraction"] < 1.0
    assert 0.0 < out["thesis_median_excess"] <= out["thesis_max_excess"]
    assert out["response_consistent_fraction"] > 0.99
