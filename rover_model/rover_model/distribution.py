r"""Wheel torque distribution of one rocker-bogie side (thesis 3.4) and the evaluation measures of 3.5.

With the body load of a side known (thesis 3.2), the side's four balances leave two traction forces free:
:func:`rover_model.planar.affine_solution` gives ``T3, N1, N2, N3`` as affine functions of ``x = (T1, T2)``
(3-34). The physical constraints of table 3-1 are then 15 half-planes of the ``(T1, T2)`` plane, numbered as in
the thesis:

====  ===================  ====  ===================  ====  ===========
 1    ``r*T1<=tau_sat``     2    ``r*T1>=-tau_sat``    13   ``N1>=0``
 3    ``r*T2<=tau_sat``     4    ``r*T2>=-tau_sat``    14   ``N2>=0``
 5    ``r*T3<=tau_sat``     6    ``r*T3>=-tau_sat``    15   ``N3>=0``
 7    ``T1<=mu1*N1``        8    ``T1>=-mu1*N1``
 9    ``T2<=mu2*N2``       10    ``T2>=-mu2*N2``
11    ``T3<=mu3*N3``       12    ``T3>=-mu3*N3``
====  ===================  ====  ===================  ====  ===========

(the saturation torque and the friction coefficient may differ from wheel to wheel). Their intersection, the
feasible polygon, is bounded (by 1 to 4). :func:`torque_distribution` picks a point of it by one of three
objectives, every one vectorised over leading batch dimensions:

``power``
    Minimise ``sum_i w_i tau_i^2`` (the winding power 3-41 when ``w_i = R_i / (n_i k_i)^2``; equal weights by
    default). The objective is a strictly convex quadratic of ``x`` (its Hessian contains ``diag(w1, w2)``), so
    its minimiser over the polygon is unique and some set of at most two independent constraints is active
    there: none (the unconstrained minimiser), one (the minimiser on that constraint's line) or two (their
    intersection). The minimiser is therefore one of the ``1 + 15 + 105`` candidates "unconstrained minimiser,
    minimiser on each line, each pairwise vertex", and any feasible candidate costs at least as much; the
    feasible candidate of least cost is the exact optimum. They are searched in stages, each on the sides
    the previous ones left: the unconstrained minimiser ``x_u``; the line minimisers of the constraints
    ``x_u`` violates (a single active constraint at the optimum is one of them, and a feasible one is the
    optimum, since the ellipse of lower cost touches its line on the side of ``x_u``); sides with provably
    no solution (below); the vertices of a violated constraint and another with non-negative KKT
    multipliers. The few candidates that could be taken instead of the point found (those coinciding with
    it at a degenerate optimum and, with a wide tolerance, cheaper ones just outside the polygon) are
    compared as in the enumeration, and a side left over gets the full enumeration, so the result is that
    of the enumeration, whatever the tolerance.
``traction``
    Minimise the largest slip ratio ``max_i |T_i| / (mu_i N_i)`` (Iagnemma and Dubowsky's rough-terrain
    criterion). Each ratio is linear-fractional, so the objective is quasi-convex: the optimal set ``X*`` at the
    optimum ``t*`` is the polygon cut by the six half-planes ``+-T_i <= t* mu_i N_i`` (linear at fixed ``t``).
    An extreme point of ``X*`` is the intersection of two of its lines, which (an argument on each case) is
    either a vertex of the polygon without the friction constraints 7 to 12 (those are the ratio constraints at
    ``t = 1``), or a point of one polygon line where two ratios are equal (a quadratic along the line), or a point
    where three ratios of different wheels are equal (the three lines ``s_i T_i - t mu_i N_i = 0`` concurrent: a
    cubic in ``t``), or the point ``T_i = N_i = 0`` common to the ratio lines of wheel ``i``. Enumerating these
    candidates (roots of the cubics on ``[0, 1]`` to machine precision) and keeping the feasible one of least
    ratio gives ``t*`` exactly. When ``X*`` is more than that point (its active constraints there do not
    positively span the plane), the distribution of least power in ``X*`` is returned (the exact ``power``
    enumeration on ``X*``). A wheel with ``N_i = T_i = 0`` counts as ratio 0.
``thesis``
    The heuristic of 3.4.2 as written, kept for comparison: the unconstrained power minimiser if feasible;
    if it violates exactly one constraint, the point of that constraint's line closest to it (Euclidean in
    ``(T1, T2)``; possibly violating others, then ``feasible`` is False); if it violates several, the
    feasible intersection of a violated line with any other line of least power; none: it reports no solution.

Infeasibility.  By Helly's theorem in the plane, an empty intersection of half-planes contains an empty
intersection of at most three of them. The result reports a minimal one (every proper subset is feasible),
found through Farkas certificates: non-negative weights ``l`` with ``sum l_k a_k = 0`` and ``sum l_k c_k < 0``
for the rows ``a_k . x <= c_k``. The least certificate of three rows (weights summing to 1) is the value of a
linear program whose dual is ``max_y min_k (c_k - a_k . y)``; it is solved by the simplex method, and the
triples near its optimum are checked against a rounding bound, so that the set reported is the one an
enumeration of all triples gives (which is run where the bound is not met).

Tolerances.  Rows are scaled to unit normals, so a row's slack is a distance in newtons in the ``(T1, T2)``
plane; a constraint is met when its slack is at most ``rtol`` times the side's force scale (the largest of the
loads, ``|My|`` over the side's size, the forces at ``T1 = T2 = 0`` and ``tau_sat / r``).

Singular configurations (B-8, B-9) cannot be parametrised by ``(T1, T2)``; they are flagged ``singular`` and
left unsolved (NaN forces, ``feasible`` False).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import partial

import numpy as np

from rover_model import statics_kernel, validation
from rover_model.errors import StaticsError
from rover_model.planar import SINGULAR_RTOL, PlanarSide, affine_solution

__all__ = [
    "CONSTRAINT_NAMES",
    "OBJECTIVES",
    "TorqueDistribution",
    "torque_distribution",
    "constraint_label",
    "torque_saturation_ratio",
    "slip_ratio",
    "power_w",
    "motor_power_weights",
]

#: Names of the constraints of table 3-1; the thesis's number of ``CONSTRAINT_NAMES[k]`` is ``k + 1``.
CONSTRAINT_NAMES = (
    "r*T1<=tau_sat", "r*T1>=-tau_sat", "r*T2<=tau_sat", "r*T2>=-tau_sat", "r*T3<=tau_sat", "r*T3>=-tau_sat",
    "T1<=mu1*N1", "T1>=-mu1*N1", "T2<=mu2*N2", "T2>=-mu2*N2", "T3<=mu3*N3", "T3>=-mu3*N3",
    "N1>=0", "N2>=0", "N3>=0",
)
#: Objectives of :func:`torque_distribution`.
OBJECTIVES = ("power", "traction", "thesis")
#: Default relative feasibility tolerance.
FEASIBILITY_RTOL = 1e-9

_NC = len(CONSTRAINT_NAMES)
_CHUNK = 512                     # sides per vectorised block (bounds the memory of the candidate arrays)
_POWER_CHUNK = 16384             # the same for the power and thesis objectives (their searches need little)
_PARALLEL = 1e-12                # |sin| of the angle between unit normals below which lines are parallel
_NO_LINE = 1e-12                 # a row whose normal is shorter than this is a constant constraint
_TRACTION_LINES = np.array([0, 1, 2, 3, 4, 5, 12, 13, 14])   # table 3-1 without the friction rows 7..12
_PIECES = tuple((i, s) for i in range(3) for s in (1.0, -1.0))  # ratio pieces s T_i / (mu_i N_i)
_PIECE_PAIRS = tuple(itertools.combinations(range(6), 2))
_SIGNS3 = tuple(itertools.product((1.0, -1.0), repeat=3))
# det(U - t V) = sum over row picks (U or V per row) of (-t)^(number of V rows) s^(U rows) det(picked rows).
_MIXED_FACTORS = {pick: np.array([(-1.0) ** sum(pick) * np.prod([sg[i] for i in range(3) if pick[i] == 0])
                                  for sg in _SIGNS3]) for pick in itertools.product((0, 1), repeat=3)}
_TRIPLES = np.array(list(itertools.combinations(range(_NC), 3)))
_PAIRS = np.array(list(itertools.combinations(range(_NC), 2)))


def constraint_label(index: int) -> str:
    """``"<thesis number>: <name>"`` of constraint ``index`` (0-based) of table 3-1, e.g. ``"13: N1>=0"``."""
    return f"{index + 1}: {CONSTRAINT_NAMES[index]}"


@dataclass(frozen=True, eq=False)
class TorqueDistribution:
    """Chosen wheel torques of one side and the forces they give (thesis 3.4).

    Attributes
    ----------
    objective : str
        One of :data:`OBJECTIVES`.
    feasible : ndarray of bool (...)
        The returned forces meet every constraint of table 3-1 (for ``power`` and ``traction``: the feasible
        polygon is not empty).
    singular : ndarray of bool (...)
        The configuration is singular (B-8 or B-9) and was not solved.
    traction_forces_n, normal_forces_n : ndarray (..., 3)
        ``T_i`` and ``N_i``, N; NaN where no distribution was produced (singular, infeasible, or the ``thesis``
        heuristic found none).
    wheel_torques_nm : ndarray (..., 3)
        ``tau_i = r T_i``, N m; NaN as above.
    objective_value : ndarray (...)
        The minimised quantity: ``power_value`` for ``power`` and ``thesis``, ``max_slip_ratio`` for
        ``traction``; NaN as above.
    power_value : ndarray (...)
        ``sum_i w_i tau_i^2``: W with motor weights (:func:`motor_power_weights`), (N m)^2 with the default
        unit weights.
    max_slip_ratio : ndarray (...)
        ``max_i |T_i| / (mu_i N_i)`` (a wheel with ``T_i = N_i = 0`` counts as 0).
    active_constraints : ndarray of bool (..., 15)
        Constraints met with equality (within tolerance) by the returned distribution.
    conflicting_constraints : ndarray of bool (..., 15)
        Where the polygon is empty: a minimal set of at most three constraints that cannot hold together;
        all False elsewhere.
    """

    objective: str
    feasible: np.ndarray
    singular: np.ndarray
    traction_forces_n: np.ndarray
    normal_forces_n: np.ndarray
    wheel_torques_nm: np.ndarray
    objective_value: np.ndarray
    power_value: np.ndarray
    max_slip_ratio: np.ndarray
    active_constraints: np.ndarray
    conflicting_constraints: np.ndarray

    def conflicts(self, index=()) -> tuple[str, ...]:
        """Labels (:func:`constraint_label`) of the conflicting constraints of batch entry ``index``."""
        return tuple(constraint_label(k) for k in np.flatnonzero(self.conflicting_constraints[index]))

    def active(self, index=()) -> tuple[str, ...]:
        """Labels (:func:`constraint_label`) of the active constraints of batch entry ``index``."""
        return tuple(constraint_label(k) for k in np.flatnonzero(self.active_constraints[index]))


# ---------------------------------------------------------------------------------------------------- helpers
_real_array = partial(validation.real_array, error=StaticsError)     # the argument check, raising StaticsError


def _per_wheel(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = _real_array(value, name)
    try:
        return np.broadcast_to(arr, shape + (3,))
    except ValueError as exc:
        raise StaticsError(f"{name} of shape {arr.shape} does not broadcast to (..., 3) with the batch shape "
                           f"{shape}") from exc


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _quadratic_roots(a2, a1, a0):
    """Real roots of ``a2 s^2 + a1 s + a0`` (degree may drop), shape (..., 2), NaN where absent."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = a1 * a1 - 4.0 * a2 * a0
        sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        q = -0.5 * (a1 + np.where(a1 >= 0.0, sq, -sq))
        r1 = q / a2
        r2 = a0 / q
        lin = -a0 / a1                       # a2 == 0: one root
        r1 = np.where(a2 == 0.0, lin, r1)
        r2 = np.where(a2 == 0.0, np.nan, r2)
    roots = np.stack([r1, r2], axis=-1)
    return np.where(np.isfinite(roots), roots, np.nan)


def _cubic_roots_unit(d0, d1, d2, d3, hi: float = 1.0, iterations: int = 12):
    """Real roots in ``[0, hi]`` of ``d0 + d1 t + d2 t^2 + d3 t^3`` (any degree), shape (..., 5), NaN where absent.

    The critical points split ``[0, hi]`` into at most three monotone pieces; a sign change on a piece is
    refined by Newton steps safeguarded by bisection. The critical points themselves are returned too when the
    polynomial nearly vanishes there (double roots).
    """
    crit = _quadratic_roots(3.0 * d3, 2.0 * d2, d1)
    crit = np.where((crit > 0.0) & (crit < hi), crit, hi)
    crit = np.sort(crit, axis=-1)
    zero = np.zeros_like(d0)
    lo = np.stack([zero, crit[..., 0], crit[..., 1]], axis=-1)
    up = np.stack([crit[..., 0], crit[..., 1], zero + hi], axis=-1)
    c0, c1, c2, c3 = (c[..., None] for c in (d0, d1, d2, d3))
    flo = ((c3 * lo + c2) * lo + c1) * lo + c0
    fup = ((c3 * up + c2) * up + c1) * up + c0
    has = (flo * fup <= 0.0) & (up >= lo)
    x = 0.5 * (lo + up)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(iterations):
            fx = ((c3 * x + c2) * x + c1) * x + c0
            same = np.sign(fx) == np.sign(flo)
            lo = np.where(same, x, lo)
            flo = np.where(same, fx, flo)
            up = np.where(same, up, x)
            step = x - fx / ((3.0 * c3 * x + 2.0 * c2) * x + c1)
            inside = (step >= lo) & (step <= up)
            x = np.where(inside, step, 0.5 * (lo + up))
    roots = np.where(has, x, np.nan)
    size = np.abs(d0) + np.abs(d1) + np.abs(d2) + np.abs(d3)
    at_crit = ((c3 * crit + c2) * crit + c1) * crit + c0
    double = np.where((np.abs(at_crit) <= 1e-12 * size[..., None]) & (crit < hi), crit, np.nan)
    return np.concatenate([roots, double], axis=-1)


class _Side:
    """Constraint rows and affine maps of a block of ``b`` sides (batch first)."""

    def __init__(self, matrix, offset, mu, tau_lim_n, w_t, tol):
        b = offset.shape[0]
        self.b = b
        self.mu, self.w, self.tol = mu, w_t, tol
        e_t = np.zeros((b, 3, 2))
        e_t[:, 0, 0] = 1.0
        e_t[:, 1, 1] = 1.0
        e_t[:, 2] = matrix[:, 0]
        f_t = np.zeros((b, 3))
        f_t[:, 2] = offset[:, 0]
        self.e_t, self.f_t = e_t, f_t
        self.e_n, self.f_n = matrix[:, 1:], offset[:, 1:]
        # Rows in the order of table 3-1, one (b, 15) array per normal component.
        ax, ay, c = np.empty((b, _NC)), np.empty((b, _NC)), np.empty((b, _NC))
        for arr, t_part, n_part in ((ax, e_t[..., 0], self.e_n[..., 0]), (ay, e_t[..., 1], self.e_n[..., 1])):
            mu_n = mu * n_part
            arr[:, 0:6:2] = t_part
            arr[:, 1:6:2] = -t_part
            arr[:, 6:12:2] = t_part - mu_n
            arr[:, 7:12:2] = -t_part - mu_n
            arr[:, 12:] = -n_part
        mu_f = mu * self.f_n
        c[:, 0:6:2] = tau_lim_n - f_t
        c[:, 1:6:2] = tau_lim_n + f_t
        c[:, 6:12:2] = mu_f - f_t
        c[:, 7:12:2] = mu_f + f_t
        c[:, 12:] = self.f_n
        # Unit normals (see _normalise).
        norm = np.sqrt(ax * ax + ay * ay)
        line = norm > _NO_LINE
        norm[~line] = 1.0
        ax /= norm
        ay /= norm
        c /= norm
        ax[~line] = 0.0
        ay[~line] = 0.0
        self.ax, self.ay, self.c, self.line = ax, ay, c, line

    @property
    def a(self):
        """Unit normals (b, 15, 2) of the rows (stacked on first use)."""
        if "_a" not in self.__dict__:
            self._a = np.stack([self.ax, self.ay], axis=-1)
        return self._a

    def take(self, idx) -> "_Side":
        """The sides ``idx`` of the block."""
        out = object.__new__(_Side)
        out.__dict__.update({k: (v[idx] if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()})
        out.b = len(np.arange(self.b)[idx])
        return out

    def forces(self, x):
        """Traction and normal forces (..., K, 3) at points ``x`` (b, K, 2)."""
        x0, x1 = x[..., 0, None], x[..., 1, None]
        t = x0 * self.e_t[:, None, :, 0] + x1 * self.e_t[:, None, :, 1] + self.f_t[:, None, :]
        n = x0 * self.e_n[:, None, :, 0] + x1 * self.e_n[:, None, :, 1] + self.f_n[:, None, :]
        return t, n

    def power(self, x):
        """``sum_i w_i T_i^2`` at points ``x`` (b, K, 2): (b, K)."""
        x0, x1 = x[..., 0], x[..., 1]
        t3 = x0 * self.e_t[:, 2, 0, None] + x1 * self.e_t[:, 2, 1, None] + self.f_t[:, 2, None]
        return self.w[:, 0, None] * x0 * x0 + self.w[:, 1, None] * x1 * x1 + self.w[:, 2, None] * t3 * t3

    def ratio(self, x):
        """Largest slip ratio at ``x`` (b, K, 2): (b, K) (see :func:`_ratio`)."""
        x0, x1 = x[..., 0], x[..., 1]
        tol = self.tol[:, None]
        out = np.zeros(x0.shape)
        for i in range(3):
            t = np.abs(x0 * self.e_t[:, i, 0, None] + x1 * self.e_t[:, i, 1, None] + self.f_t[:, i, None])
            n = x0 * self.e_n[:, i, 0, None] + x1 * self.e_n[:, i, 1, None] + self.f_n[:, i, None]
            np.maximum(out, _ratio(t, n, self.mu[:, i, None], tol), out=out)
        return out


def _ratio(t_abs, n, mu, tol):
    """``|T| / (mu N)``; an unloaded wheel (``N <= tol``) counts 0 if ``|T| <= (1 + mu) tol`` (all that the
    feasibility tolerance allows there), inf otherwise."""
    loaded = n > tol
    r = np.divide(t_abs, mu * n, out=np.zeros(np.broadcast_shapes(t_abs.shape, n.shape)), where=loaded)
    r[~loaded & (t_abs > (1.0 + mu) * tol)] = np.inf
    return r


def _normalise(a, c):
    norm = np.sqrt(np.sum(a * a, axis=-1))
    line = norm > _NO_LINE
    safe = np.where(line, norm, 1.0)
    a = np.where(line[..., None], a / safe[..., None], 0.0)
    c = c / safe
    return a, c, line


def _slack(a, c, x):
    """``a_k . x - c_k`` for rows (b, R, 2), (b, R) and points (b, K, 2): (b, K, R)."""
    return x[..., 0, None] * a[:, None, :, 0] + x[..., 1, None] * a[:, None, :, 1] - c[:, None, :]


def _feasible_points(a, c, tol, x, valid):
    """Points (b, K, 2) meeting every row (b, R, 2), (b, R) within ``tol`` (b,), and ``valid`` (b, K)."""
    x0, x1 = x[..., 0], x[..., 1]
    ok = valid & np.isfinite(x0) & np.isfinite(x1)
    bound = c + tol[:, None]
    with np.errstate(invalid="ignore"):
        for r in range(a.shape[1]):
            ok &= x0 * a[:, r, 0, None] + x1 * a[:, r, 1, None] <= bound[:, r, None]
    return ok


def _vertices(a, c, line, pairs):
    """Intersections of the row pairs ``pairs`` (P, 2): points (b, P, 2) and validity (b, P)."""
    aj, ak = a[:, pairs[:, 0]], a[:, pairs[:, 1]]
    cj, ck = c[:, pairs[:, 0]], c[:, pairs[:, 1]]
    det = _cross(aj, ak)
    valid = line[:, pairs[:, 0]] & line[:, pairs[:, 1]] & (np.abs(det) > _PARALLEL)
    safe = np.where(valid, det, 1.0)
    x = np.stack([(cj * ak[..., 1] - ck * aj[..., 1]) / safe, (aj[..., 0] * ck - ak[..., 0] * cj) / safe], axis=-1)
    return x, valid


def _quadratic_form(side: _Side):
    """``Q`` (b, 2, 2) and ``p`` (b, 2) of ``sum w T^2 = x'Qx + 2 p.x + const``."""
    q = np.einsum("bi,bid,bie->bde", side.w, side.e_t, side.e_t)
    p = np.einsum("bi,bi,bid->bd", side.w, side.f_t, side.e_t)
    return q, p


def _unconstrained(q, p):
    det = q[:, 0, 0] * q[:, 1, 1] - q[:, 0, 1] * q[:, 1, 0]
    return -np.stack([q[:, 1, 1] * p[:, 0] - q[:, 0, 1] * p[:, 1], q[:, 0, 0] * p[:, 1] - q[:, 1, 0] * p[:, 0]],
                     axis=-1) / det[:, None]


def _power_candidates(side: _Side, a, c, line):
    """Unconstrained minimiser, minimiser on each line and every vertex of the rows (a, c): (b, K, 2), (b, K)."""
    q, p = _quadratic_form(side)
    xu = _unconstrained(q, p)[:, None, :]
    x0 = c[..., None] * a
    d = np.stack([-a[..., 1], a[..., 0]], axis=-1)
    qd = np.einsum("bde,bre->brd", q, d)
    qx = np.einsum("bde,bre->brd", q, x0) + p[:, None, :]
    den = np.sum(d * qd, axis=-1)
    s = -np.sum(d * qx, axis=-1) / np.where(line, den, 1.0)
    xl = x0 + s[..., None] * d
    pairs = np.array(list(itertools.combinations(range(a.shape[1]), 2)))
    xv, vv = _vertices(a, c, line, pairs)
    x = np.concatenate([xu, xl, xv], axis=1)
    valid = np.concatenate([np.ones((side.b, 1), dtype=bool), line, vv], axis=1)
    return x, valid


def _best(x, valid_feasible, cost):
    """The feasible candidate of least cost: point (b, 2), found (b,), cost (b,)."""
    cost = np.where(valid_feasible, cost, np.inf)
    k = np.argmin(cost, axis=1)
    rows = np.arange(x.shape[0])
    return x[rows, k], np.isfinite(cost[rows, k]), cost[rows, k]


def _power_optimum(side: _Side, a, c, line):
    x, valid = _power_candidates(side, a, c, line)
    feas = _feasible_points(a, c, side.tol, x, valid)
    return _best(x, feas, side.power(x))


def _piece_rows(side: _Side, t):
    """Rows ``s T_i - t mu_i N_i <= 0`` of the six ratio pieces at level ``t`` (b,): (b, 6, 2), (b, 6)."""
    a = np.empty((side.b, 6, 2))
    c = np.empty((side.b, 6))
    for j, (i, s) in enumerate(_PIECES):
        m = (t * side.mu[:, i])
        a[:, j] = s * side.e_t[:, i] - m[:, None] * side.e_n[:, i]
        c[:, j] = -(s * side.f_t[:, i] - m * side.f_n[:, i])
    return a, c


def _traction_candidates(side: _Side):
    """Candidate points of the min-max slip ratio (module docstring): (b, K, 2), (b, K)."""
    a, c, line = side.a[:, _TRACTION_LINES], side.c[:, _TRACTION_LINES], side.line[:, _TRACTION_LINES]
    pts, oks = [], []
    # Vertices of the polygon without the friction rows.
    pairs = np.array(list(itertools.combinations(range(len(_TRACTION_LINES)), 2)))
    xv, vv = _vertices(a, c, line, pairs)
    pts.append(xv)
    oks.append(vv)
    # Along each polygon line, points where two pieces are equal.
    x0 = c[..., None] * a                                              # (b, L, 2)
    d = np.stack([-a[..., 1], a[..., 0]], axis=-1)
    num_g = np.stack([s * side.e_t[:, i] for i, s in _PIECES], axis=1)   # (b, 6, 2)
    num_c = np.stack([s * side.f_t[:, i] for i, s in _PIECES], axis=1)   # (b, 6)
    den_g = np.stack([side.mu[:, i, None] * side.e_n[:, i] for i, _ in _PIECES], axis=1)
    den_c = np.stack([side.mu[:, i] * side.f_n[:, i] for i, _ in _PIECES], axis=1)
    def dot(p, g):                                                     # (b, L, 2) . (b, 6, 2) -> (b, L, 6)
        return p[..., 0, None] * g[:, None, :, 0] + p[..., 1, None] * g[:, None, :, 1]

    alpha = dot(x0, num_g) + num_c[:, None, :]                        # (b, L, 6)
    beta = dot(d, num_g)
    gamma = dot(x0, den_g) + den_c[:, None, :]
    delta = dot(d, den_g)
    j, l = np.array(_PIECE_PAIRS).T
    a2 = beta[..., j] * delta[..., l] - beta[..., l] * delta[..., j]
    a1 = alpha[..., j] * delta[..., l] + beta[..., j] * gamma[..., l] - alpha[..., l] * delta[..., j] \
        - beta[..., l] * gamma[..., j]
    a0 = alpha[..., j] * gamma[..., l] - alpha[..., l] * gamma[..., j]
    s = _quadratic_roots(a2, a1, a0)                                    # (b, L, 15, 2)
    xs = x0[:, :, None, None, :] + s[..., None] * d[:, :, None, None, :]
    pts.append(xs.reshape(side.b, -1, 2))
    oks.append((np.isfinite(s) & line[:, :, None, None]).reshape(side.b, -1))
    # Three pieces of different wheels equal: det(U - t V) = 0 for the rows U_i = s_i (e_t, f_t), V_i = mu_i (e_n, f_n).
    u = np.concatenate([side.e_t, side.f_t[..., None]], axis=-1)        # (b, 3, 3)
    v = side.mu[..., None] * np.concatenate([side.e_n, side.f_n[..., None]], axis=-1)

    def det3(r0, r1, r2):
        return np.sum(r0 * np.cross(r1, r2), axis=-1)

    coef = np.zeros((4, side.b, len(_SIGNS3)))                      # cubic coefficients per sign choice
    for pick in itertools.product((0, 1), repeat=3):                    # 0: U row, 1: V row
        value = det3(*(u[:, i] if pick[i] == 0 else v[:, i] for i in range(3)))
        coef[sum(pick)] += value[:, None] * _MIXED_FACTORS[pick][None, :]
    roots = _cubic_roots_unit(coef[0], coef[1], coef[2], coef[3], hi=1.0 + 1e-9)           # (b, 8, 5)
    sg = np.array(_SIGNS3)[None, :, None, :, None]                                          # (1, 8, 1, 3, 1)
    nrm = sg * u[:, None, None, :, :2] - roots[..., None, None] * v[:, None, None, :, :2]   # (b, 8, 5, 3, 2)
    cst = sg[..., 0] * u[:, None, None, :, 2] - roots[..., None] * v[:, None, None, :, 2]   # (b, 8, 5, 3)
    # The common point of the three (concurrent) lines, by least squares on their unit normals.
    nn = np.sqrt(np.sum(nrm * nrm, axis=-1))
    safe = np.where(nn > 0.0, nn, 1.0)
    un, uc = nrm / safe[..., None], cst / safe
    g00 = np.sum(un[..., 0] ** 2, axis=-1)
    g01 = np.sum(un[..., 0] * un[..., 1], axis=-1)
    g11 = np.sum(un[..., 1] ** 2, axis=-1)
    r0 = -np.sum(un[..., 0] * uc, axis=-1)
    r1 = -np.sum(un[..., 1] * uc, axis=-1)
    det = g00 * g11 - g01 * g01
    good = det > _PARALLEL
    det = np.where(good, det, 1.0)
    pts.append(np.stack([(g11 * r0 - g01 * r1) / det, (g00 * r1 - g01 * r0) / det], axis=-1).reshape(side.b, -1, 2))
    oks.append((np.isfinite(roots) & good).reshape(side.b, -1))
    # The common point T_i = N_i = 0 of the ratio lines of wheel i.
    for i in range(3):
        aa = np.stack([side.e_t[:, i], side.e_n[:, i]], axis=1)
        cc = np.stack([-side.f_t[:, i], -side.f_n[:, i]], axis=1)
        aa, cc, ll = _normalise(aa, cc)
        xp, vp = _vertices(aa, cc, ll, np.array([[0, 1]]))
        pts.append(xp)
        oks.append(vp)
    return np.concatenate(pts, axis=1), np.concatenate(oks, axis=1)


def _isolated(a, c, line, tol, x):
    """Whether ``x`` (b, 2) is the only point of the rows (a, c): its active normals positively span the plane."""
    slack = _slack(a, c, x[:, None, :])[:, 0]
    active = line & (np.abs(slack) <= tol[:, None])
    angle = np.where(active, np.arctan2(a[..., 1], a[..., 0]), np.inf)
    angle = np.sort(angle, axis=1)
    count = active.sum(axis=1)
    rows = np.arange(x.shape[0])
    first = angle[:, 0]
    last = angle[rows, np.maximum(count - 1, 0)]
    with np.errstate(invalid="ignore"):
        gaps = np.where(np.isfinite(angle[:, 1:]), np.diff(angle, axis=1), -np.inf)
        widest = np.maximum(np.max(gaps, axis=1, initial=-np.inf), first + 2.0 * np.pi - last)
    return (count >= 3) & (widest < np.pi - 1e-9)


def _traction_optimum(side: _Side, x_power, found_power):
    x, valid = _traction_candidates(side)
    x = np.concatenate([x, x_power[:, None, :]], axis=1)
    valid = np.concatenate([valid, found_power[:, None]], axis=1)
    feas = _feasible_points(side.a, side.c, side.tol, x, valid)
    xt, found, t_best = _best(x, feas, side.ratio(x))
    # Least power among the distributions of least ratio: the power optimum over the polygon cut at t*,
    # computed where the optimal set is more than the point found.
    level = np.where(found, t_best, 1.0)
    pa, pc = _piece_rows(side, level)
    pa, pc, pl = _normalise(pa, pc)
    a = np.concatenate([side.a, pa], axis=1)
    c = np.concatenate([side.c, pc], axis=1)
    line = np.concatenate([side.line, pl], axis=1)
    todo = np.flatnonzero(found & ~_isolated(a, c, line, side.tol, np.where(found[:, None], xt, 0.0)))
    if todo.size:
        sub = side.take(todo)
        pa, pc = _piece_rows(sub, level[todo] * (1.0 + 1e-9) + 1e-12)
        pa, pc, pl = _normalise(pa, pc)
        xr, found_r, _ = _power_optimum(sub, np.concatenate([sub.a, pa], axis=1),
                                        np.concatenate([sub.c, pc], axis=1), np.concatenate([sub.line, pl], axis=1))
        xt = xt.copy()
        xt[todo[found_r]] = xr[found_r]
    return xt, found


def _thesis_heuristic(side: _Side):
    """Thesis 3.4.2: returns the point (b, 2) and whether the heuristic produced one (b,)."""
    ax, ay, c, line, tol = side.ax, side.ay, side.c, side.line, side.tol
    q00, q01, q10, q11, p0, p1 = _quadratic_terms(side)
    det = q00 * q11 - q01 * q10
    xu0 = -(q11 * p0 - q01 * p1) / det
    xu1 = -(q00 * p1 - q10 * p0) / det
    slack = xu0[:, None] * ax + xu1[:, None] * ay - c                    # (b, 15)
    violated = slack > tol[:, None]
    nviol = violated.sum(axis=1)
    x = np.stack([xu0, xu1], axis=-1)
    # One violated constraint: closest point of its line (Euclidean).
    one = np.flatnonzero(nviol == 1)
    k1 = np.argmax(violated[one], axis=1)
    s1 = slack[one, k1]
    x[one, 0], x[one, 1] = xu0[one] - s1 * ax[one, k1], xu1[one] - s1 * ay[one, k1]
    produced = nviol == 0
    produced[one] = line[one, k1]
    # Several: intersections of a violated line with any other line; the feasible one of least power.
    many = np.flatnonzero(nviol >= 2)
    viol, lines = violated[many], line[many]
    i, m = np.nonzero((viol[:, _PAIRS[:, 0]] | viol[:, _PAIRS[:, 1]]) & lines[:, _PAIRS[:, 0]] & lines[:, _PAIRS[:, 1]])
    rows = many[i]
    v0, v1, valid, _ = _vertex_points(ax, ay, c, rows, _PAIRS[m, 0], _PAIRS[m, 1])
    ok = valid & _meets_rows(ax, ay, c + tol[:, None], rows, v0, v1)
    pick = _least_per_side(many.size, i[ok], _power_at(side, rows[ok], v0[ok], v1[ok]))
    got = pick >= 0
    sel = np.flatnonzero(ok)[pick[got]]
    x[many[got], 0], x[many[got], 1] = v0[sel], v1[sel]
    produced[many[got]] = True
    return x, produced


_EPS = np.finfo(float).eps
_CONFLICT_CHUNK = 256            # sides per block of the full triple enumeration (keeps (b, 455) arrays in cache)
# Pair numbers (in _PAIRS) of the cross products a_t1 x a_t2, a_t0 x a_t2 and a_t0 x a_t1 of each triple.
_PAIR_NUMBER = {tuple(pair): n for n, pair in enumerate(_PAIRS.tolist())}
_TRIPLE_PAIRS = np.array([[_PAIR_NUMBER[(t1, t2)], _PAIR_NUMBER[(t0, t2)], _PAIR_NUMBER[(t0, t1)]]
                          for t0, t1, t2 in _TRIPLES.tolist()], dtype=np.intp)
_TRIPLE_NUMBER = np.full((_NC, _NC, _NC), -1, dtype=np.intp)     # number in _TRIPLES of rows t0 < t1 < t2
_TRIPLE_NUMBER[_TRIPLES[:, 0], _TRIPLES[:, 1], _TRIPLES[:, 2]] = np.arange(len(_TRIPLES))
_LP_ITERATIONS = 30              # simplex pivots before a side is left to the full enumeration
_OBLIQUE = 1e-3                  # least |normal component| of the row that starts the simplex
_NEAR = 6                        # rows of least slack at the LP optimum whose triples are evaluated
_NEAR_TRIPLES = np.array(list(itertools.combinations(range(_NEAR), 3)), dtype=np.intp)
_NEAR_PARALLEL = 1e-3            # pairs with _PARALLEL < |a_j x a_k| below this have all their triples evaluated


def _triple_values(x0, y0, c0, x1, y1, c1, x2, y2, c2):
    """Certificates of triples of rows (normals ``(x_m, y_m)``, offsets ``c_m``, listed in increasing row
    order; arrays of one shape), computed as in the enumeration of :func:`_least_triples_full`, inf where the
    normals do not positively span the plane; and the weight sums ``sum l``."""
    l0 = x1 * y2 - y1 * x2
    l1 = -(x0 * y2 - y0 * x2)
    l2 = x0 * y1 - y0 * x1
    total = l0 + l1 + l2
    spans = ((np.minimum(np.minimum(l0, l1), l2) > _PARALLEL)
             | (np.maximum(np.maximum(l0, l1), l2) < -_PARALLEL))
    num = l0 * c0 + l1 * c1 + l2 * c2
    return np.divide(num, total, out=np.full(num.shape, np.inf), where=spans), total


def _least_triples_full(ax, ay, c):
    """Least triple certificate of every side by enumerating the 455 triples: value, triple number and
    ``|sum l|`` (b,).

    The weights of rows ``t0 < t1 < t2`` are ``(a_t1 x a_t2, a_t2 x a_t0, a_t0 x a_t1)``, all negated if their
    sum is negative; the normals positively span when every (negated) weight exceeds ``_PARALLEL``; the
    certificate is ``sum l c / sum l`` (the negation cancels). Ties go to the first triple of ``_TRIPLES``.
    """
    b = c.shape[0]
    m3, best3, total3 = np.empty(b), np.empty(b, dtype=np.intp), np.empty(b)
    pj, pk = _PAIRS[:, 0], _PAIRS[:, 1]
    t0, t1, t2 = _TRIPLES[:, 0], _TRIPLES[:, 1], _TRIPLES[:, 2]
    for start in range(0, b, _CONFLICT_CHUNK):
        sl = slice(start, min(start + _CONFLICT_CHUNK, b))
        r = np.arange(sl.stop - sl.start)
        cross = ax[sl, pj] * ay[sl, pk] - ay[sl, pj] * ax[sl, pk]            # (n, 105) a_j x a_k
        l0 = cross[:, _TRIPLE_PAIRS[:, 0]]
        l1 = -cross[:, _TRIPLE_PAIRS[:, 1]]
        l2 = cross[:, _TRIPLE_PAIRS[:, 2]]
        total = l0 + l1 + l2
        spans = ((np.minimum(np.minimum(l0, l1), l2) > _PARALLEL)
                 | (np.maximum(np.maximum(l0, l1), l2) < -_PARALLEL))
        ct = c[sl]
        num = l0 * ct[:, t0] + l1 * ct[:, t1] + l2 * ct[:, t2]
        v3 = np.divide(num, total, out=np.full(num.shape, np.inf), where=spans)
        best3[sl] = np.argmin(v3, axis=1)
        m3[sl] = v3[r, best3[sl]]
        total3[sl] = np.abs(total[r, best3[sl]])
    return m3, best3, total3


def _lp_point(ax, ay, c, cmax):
    """A maximiser ``y`` (b, 2) of ``min_k (c_k - a_k . y)`` over rows that include the box rows 1 to 4, and
    whether it was found (b,).

    This is the dual of the least certificate ``min sum l_k c_k`` subject to ``sum l_k a_k = 0``,
    ``sum l_k = 1``, ``l >= 0``, solved by the simplex method on ``l``: a basis is three rows, the start is
    the oblique row (both normal components above ``_OBLIQUE``) most violated at ``y = 0`` and the two box
    rows that positively span the plane with it; the entering row is the one of most
    negative reduced cost ``c_k - a_k . y - s``, the leaving one follows from the ratio test. Sides that have
    not converged after ``_LP_ITERATIONS`` pivots, or have no oblique row, are not found.
    """
    b = c.shape[0]
    rows = np.arange(b)
    y = np.zeros((b, 2))
    ok = np.zeros(b, dtype=bool)
    oblique = np.minimum(np.abs(ax[:, 4:]), np.abs(ay[:, 4:])) > _OBLIQUE
    k = 4 + np.argmin(np.where(oblique, c[:, 4:], np.inf), axis=1)         # the most violated at y = 0
    basis = np.stack([np.where(ax[rows, k] > 0.0, 1, 0), np.where(ay[rows, k] > 0.0, 3, 2), k], axis=1)
    act = np.flatnonzero(oblique[rows, k - 4])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(_LP_ITERATIONS):
            if act.size == 0:
                break
            t = basis[act]
            n = np.arange(act.size)
            x0, x1, x2 = ax[act, t[:, 0]], ax[act, t[:, 1]], ax[act, t[:, 2]]
            y0, y1, y2 = ay[act, t[:, 0]], ay[act, t[:, 1]], ay[act, t[:, 2]]
            c0, c1, c2 = c[act, t[:, 0]], c[act, t[:, 1]], c[act, t[:, 2]]
            l0, l1, l2 = x1 * y2 - y1 * x2, x2 * y0 - y2 * x0, x0 * y1 - y0 * x1
            total = l0 + l1 + l2                                            # det of the basis
            # The point where the three rows have equal slack s.
            d0, d1 = c0 - c2, c1 - c2
            px = (d0 * (y1 - y2) - d1 * (y0 - y2)) / total
            py = ((x0 - x2) * d1 - (x1 - x2) * d0) / total
            s = (l0 * c0 + l1 * c1 + l2 * c2) / total
            reduced = c[act] - px[:, None] * ax[act] - py[:, None] * ay[act] - s[:, None]
            reduced[n[:, None], t] = np.inf
            e = np.argmin(reduced, axis=1)
            done = reduced[n, e] >= -8.0 * _EPS * (cmax[act] + np.abs(px) + np.abs(py))
            y[act, 0], y[act, 1] = px, py
            ok[act[done]] = True
            # Ratio test: beta = B^-1 (a_e, 1); the leaving row minimises l_m / beta_m over beta_m > 0.
            ex, ey = ax[act, e], ay[act, e]
            beta = np.stack([l0 + (x2 * ey - y2 * ex) + (ex * y1 - ey * x1),
                             l1 + (x0 * ey - y0 * ex) + (ex * y2 - ey * x2),
                             l2 + (x1 * ey - y1 * ex) + (ex * y0 - ey * x0)], axis=1) / total[:, None]
            weight = np.maximum(np.stack([l0, l1, l2], axis=1) / total[:, None], 0.0)
            ratio = np.where(beta > _PARALLEL, weight / beta, np.inf)
            leave = np.argmin(ratio, axis=1)
            move = ~done & np.isfinite(ratio[n, leave])
            basis[act[move], leave[move]] = e[move]
            act = act[move]
    ok &= np.isfinite(y).all(axis=1)
    return np.where(ok[:, None], y, 0.0), ok


def _lp_optimum(ax, ay, c) -> dict:
    """:func:`_lp_point` (``y`` is 0 where not found) with the slacks ``sigma`` (b, R) there and ``cmax``."""
    cmax = np.max(np.abs(c), axis=1)
    y, ok = _lp_point(ax, ay, c, cmax)
    return dict(y=y, ok=ok, cmax=cmax, sigma=c - y[:, 0, None] * ax - y[:, 1, None] * ay)


def _certificates(side: _Side, lp: dict) -> dict:
    """Least Farkas certificates of each size (see :func:`_conflicts`), with ``lp`` = :func:`_lp_optimum`.

    Returns a dict of (b,) arrays: ``m1, best1`` (constant rows), ``m2, best2`` (pair number), ``m3, best3,
    total3`` (triple number and ``|sum l|`` of the least certificate among the triples of the ``_NEAR`` rows
    of least slack at the LP point; :func:`_conflict_sets` makes it the least of all triples) and
    ``proved``: a certificate is below ``-tol`` by more than its rounding error, which includes the residual
    ``|sum l_k a_k|`` times a bound of ``|x|`` from the saturation rows 1 to 4, so no point meets every row
    within ``tol``. The LP data are kept for :func:`_conflict_sets`.
    """
    ax, ay, c, line, tol = side.ax, side.ay, side.c, side.line, side.tol
    rows = np.arange(side.b)
    pj, pk = _PAIRS[:, 0], _PAIRS[:, 1]
    # Singletons: constant rows 0 <= c with c < 0.
    v1 = np.where(line, np.inf, c)
    best1 = np.argmin(v1, axis=1)
    m1 = v1[rows, best1]
    # Pairs of opposite parallel rows, certificate (c_j + c_k) / 2 (non-lines have zero normals: never
    # opposite, never spanning).
    abs_cross = np.abs(ax[:, pj] * ay[:, pk] - ay[:, pj] * ax[:, pk])            # |a_j x a_k| (b, 105)
    s2, n2 = np.nonzero(abs_cross <= _PARALLEL)
    j2, k2 = pj[n2], pk[n2]
    opposite = ax[s2, j2] * ax[s2, k2] + ay[s2, j2] * ay[s2, k2] < 0.0
    s2, n2, j2, k2 = s2[opposite], n2[opposite], j2[opposite], k2[opposite]
    v2 = 0.5 * (c[s2, j2] + c[s2, k2])
    pick = _least_per_side(side.b, s2, v2)
    m2 = np.where(pick >= 0, v2[pick], np.inf)
    best2 = np.where(pick >= 0, n2[pick], 0)
    # Triples of the rows of least slack at the LP point (local triples come in the order of their numbers).
    sigma = lp["sigma"]
    least = np.min(sigma, axis=1)
    order = np.argpartition(sigma, _NEAR, axis=1)
    near = np.sort(order[:, :_NEAR], axis=1)
    next_gap = sigma[rows, order[:, _NEAR]] - least
    nx, ny, nc = (np.take_along_axis(v, near, axis=1) for v in (ax, ay, c))
    p, q, r = _NEAR_TRIPLES[:, 0], _NEAR_TRIPLES[:, 1], _NEAR_TRIPLES[:, 2]
    v3, total = _triple_values(nx[:, p], ny[:, p], nc[:, p], nx[:, q], ny[:, q], nc[:, q],
                               nx[:, r], ny[:, r], nc[:, r])
    j = np.argmin(v3, axis=1)
    m3 = v3[rows, j]
    best3 = _TRIPLE_NUMBER[near[rows, p[j]], near[rows, q[j]], near[rows, r[j]]]
    total3 = np.abs(total[rows, j])
    # Proofs.
    reach = np.hypot(np.maximum(c[:, 0], c[:, 1]), np.maximum(c[:, 2], c[:, 3])) + 2.0 * tol
    size = lp["cmax"] + reach
    j2, k2 = pj[best2], pk[best2]
    gap2 = np.hypot(ax[rows, j2] + ax[rows, k2], ay[rows, j2] + ay[rows, k2])       # |a_j + a_k|
    with np.errstate(invalid="ignore"):
        proved = ((m1 < -tol)
                  | (m2 + tol + 0.5 * gap2 * reach + 16.0 * _EPS * size < 0.0)
                  | (m3 + tol + 16.0 * _EPS * (size + reach / np.where(total3 > 0.0, total3, np.inf)) < 0.0))
    return dict(m1=m1, best1=best1, m2=m2, best2=best2, m3=m3, best3=best3, total3=total3, proved=proved,
                abs_cross=abs_cross, least=least, next_gap=next_gap, y=lp["y"], ok=lp["ok"], cmax=lp["cmax"])


def _exact_least_triples(side: _Side, cert: dict):
    """The least triple certificate (value, triple number) of :func:`_least_triples_full`, from
    :func:`_certificates` where provably equal, by the full enumeration elsewhere.

    At any point ``y``, with ``sigma_k = c_k - a_k . y``, a triple's certificate is ``sum w_k sigma_k +
    (sum w_k a_k) . y`` with the weights ``w = l / sum l``; the second term is a rounding residual below
    ``10 eps |y| / sum l``. A triple that passes the span test and has no pair with ``|a_j x a_k| <
    _NEAR_PARALLEL`` has every weight at least ``_NEAR_PARALLEL / 3``, so at the LP point (slacks at least
    ``least``) its certificate exceeds ``least + w_k (sigma_k - least)`` minus that residual for each of its
    rows. Hence, once the triples of the nearly parallel pairs are added, no triple with a row outside the
    ``_NEAR`` rows of least slack can reach the least value ``m3`` found when the next row's slack gap
    exceeds the bound below; there the result is exact.
    """
    ax, ay, c = side.ax, side.ay, side.c
    m3, best3 = cert["m3"].copy(), cert["best3"].copy()
    abs_cross = cert["abs_cross"]
    side_p, pair_p = np.nonzero((abs_cross > _PARALLEL) & (abs_cross < _NEAR_PARALLEL))
    if side_p.size:
        tj, tk = _PAIRS[pair_p, 0, None], _PAIRS[pair_p, 1, None]
        third = np.arange(_NC)[None, :]
        tri = np.sort(np.stack(np.broadcast_arrays(tj, tk, third), axis=-1), axis=-1)   # (m, 15, 3)
        r = side_p[:, None]
        vp, _ = _triple_values(*(v[r, tri[..., i]] for i in range(3) for v in (ax, ay, c)))
        vp = np.where((third != tj) & (third != tk), vp, np.inf).ravel()
        nump = _TRIPLE_NUMBER[tri[..., 0], tri[..., 1], tri[..., 2]].ravel()
        sp = np.repeat(side_p, _NC)
        order = np.lexsort((nump, vp, sp))                  # by side, then value, then triple number
        first = order[np.r_[True, sp[order][1:] != sp[order][:-1]]]
        s1, v1, n1 = sp[first], vp[first], nump[first]
        better = (v1 < m3[s1]) | ((v1 == m3[s1]) & (n1 < best3[s1]))
        m3[s1[better]], best3[s1[better]] = v1[better], n1[better]
    ynorm = np.abs(cert["y"][:, 0]) + np.abs(cert["y"][:, 1])     # at least |y|
    slack_err = 8.0 * _EPS * (cert["cmax"] + ynorm)                # error of a computed slack
    value_err = 8.0 * _EPS * cert["cmax"]                          # error of a computed certificate
    with np.errstate(invalid="ignore"):
        excess = np.maximum(m3 + value_err + slack_err - cert["least"], 0.0)
        bound = (3.001 / _NEAR_PARALLEL) * (excess + 3.4 * _EPS * ynorm / _NEAR_PARALLEL) + 2.0 * slack_err
        exact = cert["ok"] & np.isfinite(m3) & (cert["next_gap"] > bound)
    return m3, best3, exact


def _conflict_sets(side: _Side, cert: dict) -> np.ndarray:
    """The minimal infeasible subsets (b, 15) of :func:`_conflicts` from :func:`_certificates`."""
    tol = side.tol
    m1, m2 = cert["m1"], cert["m2"]
    use1 = m1 < -tol
    use2 = ~use1 & (m2 < -tol)
    m3, best3 = cert["m3"], cert["best3"]
    need = ~use1 & ~use2                          # the triple matters unless a singleton or a pair decides
    if need.any():
        m3, best3, exact = _exact_least_triples(side, cert)
        redo = np.flatnonzero(need & ~exact)
        if redo.size:
            m3[redo], best3[redo], _ = _least_triples_full(side.ax[redo], side.ay[redo], side.c[redo])
    use3 = ~use1 & ~use2 & (m3 < -tol)
    rest = ~(use1 | use2 | use3)                 # borderline: the most negative certificate of any size
    pick = np.argmin(np.stack([m1, m2, m3], axis=1), axis=1)
    use1 |= rest & (pick == 0)
    use2 |= rest & (pick == 1)
    use3 |= rest & (pick == 2)
    rows = np.arange(side.b)
    out = np.zeros((side.b, _NC), dtype=bool)
    out[rows[use1], cert["best1"][use1]] = True
    for col in range(2):
        out[rows[use2], _PAIRS[cert["best2"][use2], col]] = True
    for col in range(3):
        out[rows[use3], _TRIPLES[best3[use3], col]] = True
    return out


def _conflicts(side: _Side) -> np.ndarray:
    """A minimal infeasible subset (b, 15) of each side's rows (Farkas certificates).

    Singletons are constant rows ``0 <= c`` with ``c < 0``; pairs are opposite parallel rows, certificate
    ``(c_j + c_k) / 2``; triples are rows whose normals positively span the plane, with weights proportional
    to the opposite cross products, certificate ``sum l c / sum l``. The set of the least certificate below
    ``-tol`` is reported, singletons before pairs before triples (the first in :data:`_PAIRS` or
    :data:`_TRIPLES` on ties); where none is below ``-tol`` (borderline), the least of all.
    """
    return _conflict_sets(side, _certificates(side, _lp_optimum(side.ax, side.ay, side.c)))


_KKT_RTOL = 1e-9                 # vertex multipliers above -_KKT_RTOL |gradient| count as non-negative


def _quadratic_terms(side: _Side):
    """The entries ``q00, q01, q10, q11, p0, p1`` (b,) of :func:`_quadratic_form`, rounded the same way."""
    m0, m1 = side.e_t[:, 2, 0], side.e_t[:, 2, 1]
    w0, w1, w2 = side.w[:, 0], side.w[:, 1], side.w[:, 2]
    f2 = side.f_t[:, 2]
    return w0 + w2 * m0 * m0, w2 * m0 * m1, w2 * m1 * m0, w1 + w2 * m1 * m1, w2 * f2 * m0, w2 * f2 * m1


def _line_points(terms, ax, ay, c, line, rows, k):
    """Power minimisers on the lines ``k`` of the sides ``rows`` (candidate lists (K,)), computed as in
    :func:`_power_candidates`."""
    q00, q01, q10, q11, p0, p1 = (v[rows] for v in terms)
    ck, a0, a1 = c[rows, k], ax[rows, k], ay[rows, k]
    x00, x01 = ck * a0, ck * a1
    d0, d1 = -a1, a0
    den = d0 * (q00 * d0 + q01 * d1) + d1 * (q10 * d0 + q11 * d1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s = -(d0 * ((q00 * x00 + q01 * x01) + p0) + d1 * ((q10 * x00 + q11 * x01) + p1)) \
            / np.where(line[rows, k], den, 1.0)
        return x00 + s * d0, x01 + s * d1


def _vertex_points(ax, ay, c, rows, j, k):
    """Intersections of the lines ``j`` and ``k`` of the sides ``rows`` (candidate lists (K,)), computed as
    in :func:`_vertices`, and whether they exist (not parallel)."""
    aj0, aj1, ak0, ak1 = ax[rows, j], ay[rows, j], ax[rows, k], ay[rows, k]
    cj, ck = c[rows, j], c[rows, k]
    det = aj0 * ak1 - aj1 * ak0
    valid = np.abs(det) > _PARALLEL
    safe = np.where(valid, det, 1.0)
    return (cj * ak1 - ck * aj1) / safe, (aj0 * ck - ak0 * cj) / safe, valid, det


def _power_at(side: _Side, rows, x0, x1):
    """``sum_i w_i T_i^2`` of the sides ``rows`` at the points ``(x0, x1)`` (all (K,)), as :meth:`_Side.power`."""
    t3 = x0 * side.e_t[rows, 2, 0] + x1 * side.e_t[rows, 2, 1] + side.f_t[rows, 2]
    w = side.w[rows]
    return w[:, 0] * x0 * x0 + w[:, 1] * x1 * x1 + w[:, 2] * t3 * t3


def _meets_rows(ax, ay, bound, rows, x0, x1):
    """Whether the points ``(x0, x1)`` (K,) meet every row ``a . x <= bound`` of their sides ``rows``, as
    :func:`_feasible_points` (NaN never does)."""
    ok = np.isfinite(x0) & np.isfinite(x1)
    with np.errstate(invalid="ignore"):
        ok &= np.all(x0[:, None] * ax[rows] + x1[:, None] * ay[rows] <= bound[rows], axis=1)
    return ok


def _least_per_side(n: int, owner, cost):
    """Per side ``0..n-1``: the candidate (index into the lists ``owner, cost``) of least cost, the first one
    on ties, -1 where the side has none. ``owner`` must be non-decreasing (candidates grouped by side, in
    their order of preference)."""
    pick = np.full(n, -1, dtype=np.intp)
    if owner.size:
        starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        group = np.repeat(np.arange(starts.size), np.diff(np.r_[starts, owner.size]))
        least = np.flatnonzero(cost == np.minimum.reduceat(cost, starts)[group])
        first = least[np.r_[True, group[least][1:] != group[least][:-1]]]
        pick[owner[first]] = first
    return pick


def _power_optimum_fast(side: _Side, conflicts: bool = False):
    """The result of :func:`_power_optimum` on the side's rows (table 3-1), found in stages.

    With ``f`` strictly convex, ``x_u`` its unconstrained minimiser and ``x*`` the optimum:

    1. ``x* = x_u`` where ``x_u`` meets every row.
    2. Elsewhere ``x*`` is on the boundary. If one row ``k`` is active, ``x*`` is the minimiser on line ``k``,
       KKT gives ``grad f(x*) = -l a_k`` with ``l > 0``, and convexity along the segment to ``x_u`` gives
       ``grad f(x*) . (x_u - x*) < 0``: ``a_k . x_u > c_k``, row ``k`` is violated at ``x_u``. Conversely the
       line minimiser ``x_k`` of a violated row, if feasible, is ``x*``: ``{f < f(x_k)}`` is an ellipse
       tangent to line ``k`` at ``x_k`` on the side of ``x_u``, outside the polygon. So the line minimisers
       of the violated rows are tried, and the feasible one of least cost is taken.
    3. With ``conflicts``: where the polygon widened by the tolerance is provably empty
       (:func:`_certificates`, tried where the LP point of :func:`_lp_optimum` does not meet every row within
       the tolerance), there is no optimum.
    4. Otherwise ``x*`` is the vertex of two active rows ``j, k`` with multipliers ``l_j, l_k >= 0`` (not both
       0), and the same argument gives ``l_j (a_j . x_u - c_j) + l_k (a_k . x_u - c_k) > 0``: one of the two
       is violated at ``x_u``. Only such pairs are formed, only those whose multipliers are non-negative
       (within ``_KKT_RTOL``) are tested for feasibility, and the feasible one of least cost is taken.
    5. A candidate of :func:`_power_candidates` that passes the feasibility test at no more cost than the
       point found (a tie, or a point outside the polygon within the tolerance) lies within a small
       ellipse around it (:func:`_reach`); where lines other than those defining the point cross it, or
       the point is a vertex, the candidates of those lines there are compared as :func:`_power_optimum`
       does (least cost, then candidate order).
    6. The sides still without a point get the full enumeration of :func:`_power_optimum`.

    Every candidate is computed with the floating-point operations of :func:`_power_candidates` and tested
    as in :func:`_power_optimum`, so the point returned is one of its candidates and passes its test.

    Parameters
    ----------
    side : _Side
    conflicts : bool
        Also return :func:`_conflicts` of the sides without an optimum.

    Returns
    -------
    x : ndarray (b, 2)
        The optimum; ``x_u`` where there is none.
    found : ndarray of bool (b,)
    conflicting : ndarray of bool (b, 15) or None
        With ``conflicts``: :func:`_conflicts` where not found, False elsewhere.
    """
    ax, ay, c, line, tol = side.ax, side.ay, side.c, side.line, side.tol
    b = side.b
    bound = c + tol[:, None]
    cmax = np.max(np.abs(c), axis=1)
    terms = _quadratic_terms(side)
    q00, q01, q10, q11, p0, p1 = terms
    det = q00 * q11 - q01 * q10
    xu0 = -(q11 * p0 - q01 * p1) / det
    xu1 = -(q00 * p1 - q10 * p0) / det
    x = np.stack([xu0, xu1], axis=-1)
    conflicting = np.zeros((b, _NC), dtype=bool) if conflicts else None
    checked, cert = np.empty(0, dtype=np.intp), None
    pj, pk = _PAIRS[:, 0], _PAIRS[:, 1]
    # 1. Unconstrained minimiser.
    dot = xu0[:, None] * ax + xu1[:, None] * ay
    found = np.all(dot <= bound, axis=1) & np.isfinite(xu0) & np.isfinite(xu1)
    defining = np.zeros(b, dtype=np.int8)             # rows that define the point found (0, 1 or 2)
    number = np.zeros(b, dtype=np.intp)               # its candidate number in _power_candidates
    rest = np.flatnonzero(~found)
    violated = (dot[rest] > c[rest]) & line[rest]
    # 2. Line minimisers of the rows violated at x_u.
    i, k = np.nonzero(violated)
    rows = rest[i]
    px, py = _line_points(terms, ax, ay, c, line, rows, k)
    ok = _meets_rows(ax, ay, bound, rows, px, py)
    pick = _least_per_side(rest.size, i[ok], _power_at(side, rows[ok], px[ok], py[ok]))
    got = pick >= 0
    sel = np.flatnonzero(ok)[pick[got]]
    x[rest[got], 0], x[rest[got], 1] = px[sel], py[sel]
    found[rest[got]] = True
    defining[rest[got]] = 1
    number[rest[got]] = 1 + k[sel]
    violated, rest = violated[~got], rest[~got]
    # 3. Provably empty polygons.
    if conflicts and rest.size:
        lp = _lp_optimum(ax[rest], ay[rest], c[rest])
        least = np.min(lp["sigma"], axis=1)
        ynorm = np.abs(lp["y"][:, 0]) + np.abs(lp["y"][:, 1])
        maybe = np.flatnonzero(least - 8.0 * _EPS * (lp["cmax"] + ynorm) <= -tol[rest])
        checked = rest[maybe]
        cert = _certificates(side.take(checked), {key: v[maybe] for key, v in lp.items()})
        proved = np.zeros(rest.size, dtype=bool)
        proved[maybe] = cert["proved"]
        violated, rest = violated[~proved], rest[~proved]
    # 4. Vertices of a violated row and another row, with non-negative multipliers.
    lines = line[rest]
    i, m = np.nonzero((violated[:, pj] | violated[:, pk]) & lines[:, pj] & lines[:, pk])
    rows = rest[i]
    v0, v1, valid, vdet = _vertex_points(ax, ay, c, rows, pj[m], pk[m])
    with np.errstate(invalid="ignore", over="ignore"):
        gx = q00[rows] * v0 + q01[rows] * v1 + p0[rows]              # half the gradient of f at the vertex
        gy = q10[rows] * v0 + q11[rows] * v1 + p1[rows]
        sign = np.sign(vdet)
        slack_g = _KKT_RTOL * (np.abs(gx) + np.abs(gy))
        aj0, aj1, ak0, ak1 = ax[rows, pj[m]], ay[rows, pj[m]], ax[rows, pk[m]], ay[rows, pk[m]]
        keep = np.flatnonzero(valid & ((gy * ak0 - gx * ak1) * sign >= -slack_g)
                              & ((gx * aj1 - gy * aj0) * sign >= -slack_g))
    i, m, rows, v0, v1 = i[keep], m[keep], rows[keep], v0[keep], v1[keep]
    ok = _meets_rows(ax, ay, bound, rows, v0, v1)
    pick = _least_per_side(rest.size, i[ok], _power_at(side, rows[ok], v0[ok], v1[ok]))
    got = pick >= 0
    sel = np.flatnonzero(ok)[pick[got]]
    x[rest[got], 0], x[rest[got], 1] = v0[sel], v1[sel]
    found[rest[got]] = True
    defining[rest[got]] = 2
    number[rest[got]] = 1 + _NC + m[sel]
    rest = rest[~got]
    # 5. Candidates that may be taken instead of the point found (ties, points outside within the tolerance)
    # are within (y - x)' Q (y - x) <= rho2 of it: on lines within Q-distance rho of it, that is at most
    # rho sqrt(a_k' Q^-1 a_k) <= rho sqrt(trace Q / det Q) away.
    rho2, slack_err, cost_err = _reach(side, terms, x, defining, number, cmax)
    with np.errstate(invalid="ignore", over="ignore"):
        radius = slack_err + np.sqrt(rho2 * (q00 + q11) / det * (1.0 + 1e-9))
        near_u = found & (defining == 0) & np.any(np.abs(dot - c) <= radius[:, None], axis=1)
        done = np.flatnonzero(near_u | (defining > 0))
        xd = x[done]
        close = line[done] & (np.abs(xd[:, 0, None] * ax[done] + xd[:, 1, None] * ay[done] - c[done])
                              <= radius[done, None])
    redo = close.sum(axis=1) > defining[done]
    # At a vertex, the minimisers on its two lines: f(x) - f(x_j) is their Q-distance squared (both costs
    # within cost_err where it matters, in the box).
    two = np.flatnonzero(defining[done] == 2)
    sides2 = done[two]
    pair = number[sides2] - 1 - _NC
    cost2 = _power_at(side, sides2, xd[two, 0], xd[two, 1])
    for col in range(2):
        lx, ly = _line_points(terms, ax, ay, c, line, sides2, _PAIRS[pair, col])
        with np.errstate(invalid="ignore"):
            gap = cost2 - _power_at(side, sides2, lx, ly)
            redo[two] |= gap <= (rho2[sides2] + 2.0 * cost_err[sides2]) * (1.0 + 1e-6)
    if redo.any():
        # The minimisers on violated lines were all tested in step 2 (where not found, x_u was too).
        done = done[redo]
        tested = (dot[done] > c[done]) & (defining[done] > 0)[:, None]
        _least_candidates(side, terms, bound, done, close[redo], tested, number[done], rho2[done], x)
    # 6. Full enumeration.
    if rest.size:
        sub = side.take(rest)
        xf, ff, _ = _power_optimum(sub, sub.a, sub.c, sub.line)
        x[rest[ff]] = xf[ff]
        found[rest] = ff
    if conflicts:
        lost = np.flatnonzero(~found)
        pos = np.searchsorted(checked, lost)
        known = pos < checked.size
        known[known] = checked[pos[known]] == lost[known]
        if np.any(known):
            conflicting[lost[known]] = _conflict_sets(side.take(lost[known]),
                                                      {key: v[pos[known]] for key, v in cert.items()})
        if np.any(~known):
            conflicting[lost[~known]] = _conflicts(side.take(lost[~known]))
    return x, found, conflicting


def _reach(side: _Side, terms, x, defining, number, cmax):
    """Step 5 of :func:`_power_optimum_fast`: ``rho^2`` (b,) such that every candidate ``y`` that passes the
    feasibility test at a computed cost no more than that of the point ``x`` found has
    ``(y - x)' Q (y - x) <= rho^2``; and bounds (b,) of the rounding errors of a computed slack and of a
    computed cost in the box.

    For the quadratic cost ``f(y) - f(x) = g . (y - x) + (y - x)' Q (y - x)`` with ``g = grad f(x)``. With
    any ``l >= 0`` on the rows defining ``x`` (``number``: its candidate number) and ``r = g + sum l_k a_k``,
    ``g . (y - x) >= -sum l_k (tol + |a_k . x - c_k|) - |r| |y - x|`` for ``y`` meeting every row within
    ``tol``. Both points are in the box of rows 1 to 4 widened by ``tol`` (``|y - x| <= D``, its
    diagonal), where computed costs are within ``E`` of the exact ones, so a computed cost no more than
    that of ``x`` gives ``(y - x)' Q (y - x) <= 2 E + sum l_k (tol + |a_k . x - c_k|) + |r| D``. The
    multipliers are the KKT ones of the defining rows (clipped at 0); rounding is bounded generously.
    ``cmax`` is ``max_k |c_k|`` (b,).
    """
    ax, ay, c, tol = side.ax, side.ay, side.c, side.tol
    q00, q01, q10, q11, p0, p1 = terms
    b = side.b
    x0, x1 = x[:, 0], x[:, 1]
    gx = 2.0 * (q00 * x0 + q01 * x1 + p0)
    gy = 2.0 * (q10 * x0 + q11 * x1 + p1)
    g_err = 8.0 * _EPS * (np.abs(q00 * x0) + np.abs(q01 * x1) + np.abs(p0) + np.abs(q10 * x0) + np.abs(q11 * x1)
                          + np.abs(p1))
    slack_err = 8.0 * _EPS * (np.abs(x0) + np.abs(x1) + cmax)
    b0 = np.maximum(c[:, 0], c[:, 1]) + tol                      # the box |T1| <= b0, |T2| <= b1
    b1 = np.maximum(c[:, 2], c[:, 3]) + tol
    # a_k . y - c_k <= tol + test_err for y in the box passing the test, |a_k . x - c_k| <= |computed| + err.
    margin = tol + 8.0 * _EPS * (b0 + b1 + cmax) + slack_err
    rx, ry, work, lam_sum = gx.copy(), gy.copy(), np.zeros(b), np.zeros(b)
    one = np.flatnonzero(defining == 1)
    k = number[one] - 1
    a0, a1 = ax[one, k], ay[one, k]
    lam = np.maximum(-(gx[one] * a0 + gy[one] * a1), 0.0)
    rx[one] += lam * a0
    ry[one] += lam * a1
    work[one] = lam * (margin[one] + np.abs(x0[one] * a0 + x1[one] * a1 - c[one, k]))
    lam_sum[one] = lam
    two = np.flatnonzero(defining == 2)
    j, k = _PAIRS[number[two] - 1 - _NC, 0], _PAIRS[number[two] - 1 - _NC, 1]
    aj0, aj1, ak0, ak1 = ax[two, j], ay[two, j], ax[two, k], ay[two, k]
    det = aj0 * ak1 - aj1 * ak0
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_j = np.maximum((gy[two] * ak0 - gx[two] * ak1) / det, 0.0)      # l_j a_j + l_k a_k = -g
        lam_k = np.maximum((gx[two] * aj1 - gy[two] * aj0) / det, 0.0)
    lam_j = np.where(np.isfinite(lam_j), lam_j, 0.0)
    lam_k = np.where(np.isfinite(lam_k), lam_k, 0.0)
    rx[two] += lam_j * aj0 + lam_k * ak0
    ry[two] += lam_j * aj1 + lam_k * ak1
    work[two] = (lam_j * (margin[two] + np.abs(x0[two] * aj0 + x1[two] * aj1 - c[two, j]))
                 + lam_k * (margin[two] + np.abs(x0[two] * ak0 + x1[two] * ak1 - c[two, k])))
    lam_sum[two] = lam_j + lam_k
    e0, e1, f2, w = side.e_t[:, 2, 0], side.e_t[:, 2, 1], side.f_t[:, 2], side.w
    b3 = b0 * np.abs(e0) + b1 * np.abs(e1) + np.abs(f2)
    cost_err = 16.0 * _EPS * (w[:, 0] * b0 * b0 + w[:, 1] * b1 * b1 + w[:, 2] * b3 * b3)
    residual = (np.hypot(rx, ry) * (1.0 + 1e-9) + 2.0 * g_err
                + 8.0 * _EPS * (np.abs(gx) + np.abs(gy) + 2.0 * lam_sum))
    rho2 = (2.0 * cost_err + work + residual * 2.0 * np.hypot(b0, b1)) * (1.0 + 1e-9)
    return rho2, slack_err, cost_err


def _least_candidates(side: _Side, terms, bound, rows_t, lines, tested, number, rho2, x):
    """Step 5 of :func:`_power_optimum_fast`: the candidate :func:`_power_optimum` takes (passing the
    feasibility test, least cost, then least candidate number of :func:`_power_candidates`) among the point
    ``x`` found for each side ``rows_t`` (candidate ``number``) and the candidates made of the rows ``lines``
    (n, 15) within ``(y - x)' Q (y - x) <= rho2`` of it (:func:`_reach`): the minimisers on those lines (but
    the ``tested`` ones) and the vertices of their pairs; into ``x``."""
    ax, ay, c, line = side.ax, side.ay, side.c, side.line
    q00, q01, q10, q11 = (v[rows_t] for v in terms[:4])
    pj, pk = _PAIRS[:, 0], _PAIRS[:, 1]
    n = rows_t.size
    li, lk = np.nonzero(lines & ~tested)
    lx, ly = _line_points(terms, ax, ay, c, line, rows_t[li], lk)
    vi, vm = np.nonzero(lines[:, pj] & lines[:, pk])
    vx, vy, valid, _ = _vertex_points(ax, ay, c, rows_t[vi], pj[vm], pk[vm])
    vi, vm = vi[valid], vm[valid]
    owner = np.concatenate([li, vi])
    cx, cy = np.concatenate([lx, vx[valid]]), np.concatenate([ly, vy[valid]])
    dx, dy = cx - x[rows_t[owner], 0], cy - x[rows_t[owner], 1]
    with np.errstate(invalid="ignore", over="ignore"):
        form = q00[owner] * dx * dx + (q01 + q10)[owner] * dx * dy + q11[owner] * dy * dy
        size = q00[owner] * dx * dx + np.abs(q01 + q10)[owner] * np.abs(dx * dy) + q11[owner] * dy * dy
        near = np.flatnonzero(form - 8.0 * _EPS * size <= rho2[owner])
    owner = np.concatenate([np.arange(n), owner[near]])
    key = np.concatenate([number, np.concatenate([1 + lk, 1 + _NC + vm])[near]])
    cx = np.concatenate([x[rows_t, 0], cx[near]])
    cy = np.concatenate([x[rows_t, 1], cy[near]])
    order = np.argsort(owner * (2 + _NC + len(_PAIRS)) + key)           # by side, then candidate number
    owner, cx, cy = owner[order], cx[order], cy[order]
    rows = rows_t[owner]
    # Only candidates costing no more than the point found can be taken; the rest need no feasibility test.
    cost = _power_at(side, rows, cx, cy)
    with np.errstate(invalid="ignore"):
        keep = np.flatnonzero(cost <= _power_at(side, rows_t, x[rows_t, 0], x[rows_t, 1])[owner])
    owner, rows, cx, cy, cost = owner[keep], rows[keep], cx[keep], cy[keep], cost[keep]
    ok = _meets_rows(ax, ay, bound, rows, cx, cy)
    pick = _least_per_side(n, owner[ok], cost[ok])
    got = pick >= 0
    sel = np.flatnonzero(ok)[pick[got]]
    x[rows_t[got], 0], x[rows_t[got], 1] = cx[sel], cy[sel]


# ---------------------------------------------------------------------------------------------------- public
def torque_distribution(side: PlanarSide, force_x_n, force_z_n, moment_y_nm, *, mu, tau_sat_nm,
                        objective: str = "power", power_weights_w_per_nm2=None,
                        rtol: float = FEASIBILITY_RTOL, singular_rtol: float = SINGULAR_RTOL) -> TorqueDistribution:
    """Wheel torques of one side that balance the body load and meet table 3-1 (thesis 3.4).

    Parameters
    ----------
    side : PlanarSide
    force_x_n, force_z_n, moment_y_nm : array_like (...)
        Body load on the rocker (:mod:`rover_model.planar`): force along x'' and z'' (negative under gravity),
        N, and moment about +y'' (nose-down positive), N m.
    mu : array_like, broadcastable to (..., 3)
        Friction coefficient under each wheel (> 0).
    tau_sat_nm : array_like, broadcastable to (..., 3)
        Saturation torque of each wheel motor at the wheel, N m (finite, > 0).
    objective : {'power', 'traction', 'thesis'}, optional
        See the module docstring.
    power_weights_w_per_nm2 : array_like, broadcastable to (..., 3), optional
        Weights ``w_i`` of ``sum_i w_i tau_i^2`` (> 0), W/(N m)^2; :func:`motor_power_weights` gives the
        winding-power weights of 3-41. Default: 1 for every wheel.
    rtol : float, optional
        Feasibility tolerance relative to the side's force scale.
    singular_rtol : float, optional
        Singularity tolerance of :func:`rover_model.planar.affine_solution`.

    Returns
    -------
    TorqueDistribution

    Raises
    ------
    StaticsError
        For an unknown objective, non-finite or non-broadcasting inputs, non-positive ``mu``, ``tau_sat_nm`` or
        weights, or bad tolerances.
    """
    if objective not in OBJECTIVES:
        raise StaticsError(f"objective must be one of {OBJECTIVES}; got {objective!r}")
    rtol = validation.non_negative(rtol, "rtol", error=StaticsError)
    aff = affine_solution(side, force_x_n, force_z_n, moment_y_nm, singular_rtol=singular_rtol,
                          raise_on_singular=False)
    shape = aff.singular.shape
    fx, fz, my = (np.broadcast_to(_real_array(v, n), shape) for n, v in
                  (("force_x_n", force_x_n), ("force_z_n", force_z_n), ("moment_y_nm", moment_y_nm)))
    mu_a = _per_wheel("mu", mu, shape)
    tau_a = _per_wheel("tau_sat_nm", tau_sat_nm, shape)
    if np.any(mu_a <= 0.0):
        raise StaticsError("mu must be > 0 under every wheel")
    if np.any(tau_a <= 0.0):
        raise StaticsError("tau_sat_nm must be > 0 for every wheel")
    if power_weights_w_per_nm2 is None:
        w_a = np.ones(shape + (3,))
    else:
        w_a = _per_wheel("power_weights_w_per_nm2", power_weights_w_per_nm2, shape)
        if np.any(w_a <= 0.0):
            raise StaticsError("power_weights_w_per_nm2 must be > 0 for every wheel")
    bsize = int(np.prod(shape, dtype=int))

    def flat(arr, tail=()):
        return np.ascontiguousarray(np.broadcast_to(arr, shape + tail), dtype=float).reshape((bsize,) + tail)

    singular = aff.singular.reshape(bsize)
    matrix = np.where(singular[:, None, None], 0.0, aff.matrix.reshape(bsize, 4, 2))
    offset = np.where(singular[:, None], 0.0, aff.offset.reshape(bsize, 4))
    radius = flat(side.wheel_radius_m)
    length = flat(side.length_scale_m)
    fx, fz, my = flat(fx), flat(fz), flat(my)
    mu_f, tau_f, w_f = flat(mu_a, (3,)), flat(tau_a, (3,)), flat(w_a, (3,))
    tau_lim = tau_f / radius[:, None]
    scale = np.maximum.reduce([np.abs(fx), np.abs(fz), np.abs(my) / np.maximum(length, 1e-300),
                               np.max(np.abs(offset), axis=1), np.min(tau_lim, axis=1)])
    tol = rtol * np.where(scale > 0.0, scale, 1.0)
    w_t = w_f * radius[:, None] ** 2                  # weights of T^2

    x_out = np.full((bsize, 2), np.nan)
    feasible = np.zeros(bsize, dtype=bool)
    produced = np.zeros(bsize, dtype=bool)
    active = np.zeros((bsize, _NC), dtype=bool)
    conflicting = np.zeros((bsize, _NC), dtype=bool)
    kernel = statics_kernel.compiled() if objective in statics_kernel.OBJECTIVE_CODES else None
    if kernel is not None:
        kernel(statics_kernel.OBJECTIVE_CODES[objective], *(np.require(a, requirements=("C", "W")) for a in (
            matrix, offset, mu_f, tau_lim, w_t, tol, singular)), x_out, produced, feasible, active, conflicting)
    chunk = _CHUNK if objective == "traction" else _POWER_CHUNK
    for start in range(0, bsize if kernel is None else 0, chunk):
        sl = slice(start, min(start + chunk, bsize))
        blk = _Side(matrix[sl], offset[sl], mu_f[sl], tau_lim[sl], w_t[sl], tol[sl])
        xp, found, conf = _power_optimum_fast(blk, conflicts=True)
        found &= ~singular[sl]
        if objective == "power":
            x, made = xp, found
        elif objective == "traction":
            x, made = _traction_optimum(blk, xp, found)
            made &= found
        else:
            x, made = _thesis_heuristic(blk)
            made &= ~singular[sl]
        x_out[sl] = np.where(made[:, None], x, np.nan)
        produced[sl] = made
        conflicting[sl] = conf & ~found[:, None] & ~singular[sl, None]
        xs = np.where(made[:, None], x, 0.0)
        slack = xs[:, 0, None] * blk.ax + xs[:, 1, None] * blk.ay - blk.c
        feasible[sl] = made & np.all(slack <= blk.tol[:, None], axis=1)
        active[sl] = made[:, None] & (np.abs(slack) <= blk.tol[:, None])

    # Forces and measures at the chosen points.
    y = np.einsum("bij,bj->bi", matrix, np.where(produced[:, None], x_out, 0.0)) + offset
    traction = np.concatenate([x_out, y[:, :1]], axis=1)
    normal = y[:, 1:]
    traction = np.where(produced[:, None], traction, np.nan)
    normal = np.where(produced[:, None], normal, np.nan)
    torques = traction * radius[:, None]
    power = np.sum(w_f * torques ** 2, axis=1)
    with np.errstate(invalid="ignore"):
        ratio = _ratio(np.abs(np.where(produced[:, None], traction, 0.0)), np.where(produced[:, None], normal, 1.0),
                       mu_f, tol[:, None])
    max_ratio = np.where(produced, np.max(ratio, axis=1), np.nan)
    value = power if objective != "traction" else max_ratio
    value = np.where(produced, value, np.nan)
    power = np.where(produced, power, np.nan)

    def shaped(arr, tail=()):
        return arr.reshape(shape + tail)

    return TorqueDistribution(
        objective=objective,
        feasible=shaped(feasible),
        singular=shaped(singular),
        traction_forces_n=shaped(traction, (3,)),
        normal_forces_n=shaped(normal, (3,)),
        wheel_torques_nm=shaped(torques, (3,)),
        objective_value=shaped(value),
        power_value=shaped(power),
        max_slip_ratio=shaped(max_ratio),
        active_constraints=shaped(active, (_NC,)),
        conflicting_constraints=shaped(conflicting, (_NC,)),
    )


# ---------------------------------------------------------------------------------------------------- measures
def torque_saturation_ratio(torques_nm, tau_sat_nm) -> np.ndarray:
    """Torque saturation ratio ``|tau_i| / tau_sat`` (thesis 3-47).

    Parameters
    ----------
    torques_nm : array_like (...)
        Wheel torques, N m.
    tau_sat_nm : array_like, broadcastable with ``torques_nm``
        Saturation torques, N m (finite, > 0).

    Returns
    -------
    ndarray
        Dimensionless; above 1 the motor cannot deliver the torque.
    """
    tau = _real_array(torques_nm, "torques_nm")
    sat = _real_array(tau_sat_nm, "tau_sat_nm")
    if np.any(sat <= 0.0):
        raise StaticsError("tau_sat_nm must be > 0")
    return np.abs(tau) / sat


def slip_ratio(traction_forces_n, normal_forces_n, mu) -> np.ndarray:
    """Slip ratio ``S_i = (T_i / N_i) / mu_i`` (thesis 3-48), signed like ``T_i``.

    ``|S_i| <= 1`` means the wheel can hold its traction; ``|S_i| = 1`` is the slip limit. An unloaded wheel
    (``N_i = 0``) has ``S_i = 0`` if it carries no traction and ``+-inf`` (the sign of ``T_i``) otherwise.

    Parameters
    ----------
    traction_forces_n, normal_forces_n : array_like (broadcastable)
        ``T_i`` and ``N_i``, N (``N_i >= 0``).
    mu : array_like (broadcastable)
        Friction coefficients (> 0).

    Returns
    -------
    ndarray

    Raises
    ------
    StaticsError
        For non-finite inputs, a negative normal force (the ground cannot pull) or ``mu <= 0``.
    """
    t = _real_array(traction_forces_n, "traction_forces_n")
    n = _real_array(normal_forces_n, "normal_forces_n")
    m = _real_array(mu, "mu")
    if np.any(n < 0.0):
        raise StaticsError("normal_forces_n must be >= 0 (a negative normal force would pull the wheel down)")
    if np.any(m <= 0.0):
        raise StaticsError("mu must be > 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        s = t / (m * n)
    return np.where(n > 0.0, s, np.where(t == 0.0, 0.0, np.copysign(np.inf, t)))


def motor_power_weights(resistance_ohm, gear_ratio, torque_constant_nm_per_a) -> np.ndarray:
    """Weights ``w_i = R_i / (n_i k_i)^2`` such that ``sum_i w_i tau_i^2`` is the winding power (3-38 to 3-41).

    Parameters
    ----------
    resistance_ohm, gear_ratio, torque_constant_nm_per_a : array_like (broadcastable)
        Winding resistance ``R`` (ohm), gear ratio ``n`` (motor turns per wheel turn) and motor torque constant
        ``k`` at the motor shaft (N m/A), all > 0.

    Returns
    -------
    ndarray
        W/(N m)^2. (3-41 prints ``R / (r k^2)``; with 3-39 and 3-40 the gear ratio enters squared.)
    """
    r = _real_array(resistance_ohm, "resistance_ohm")
    n = _real_array(gear_ratio, "gear_ratio")
    k = _real_array(torque_constant_nm_per_a, "torque_constant_nm_per_a")
    if np.any(r <= 0.0) or np.any(n <= 0.0) or np.any(k <= 0.0):
        raise StaticsError("resistance_ohm, gear_ratio and torque_constant_nm_per_a must be > 0")
    return r / (n * k) ** 2


def power_w(torques_nm, resistance_ohm, gear_ratio, torque_constant_nm_per_a) -> np.ndarray:
    """Winding power of the wheel motors, ``sum_i R_i (tau_i / (n_i k_i))^2`` (thesis 3-38 to 3-41).

    Parameters
    ----------
    torques_nm : array_like (..., W)
        Wheel (gearhead output) torques, N m; summed over the last axis.
    resistance_ohm, gear_ratio, torque_constant_nm_per_a : array_like, broadcastable to (..., W)
        Per-wheel motor constants (see :func:`motor_power_weights`).

    Returns
    -------
    ndarray (...)
        W.
    """
    tau = _real_array(torques_nm, "torques_nm")
    if tau.ndim == 0:
        raise StaticsError("torques_nm must have a wheel axis (shape (..., W))")
    return np.sum(motor_power_weights(resistance_ohm, gear_ratio, torque_constant_nm_per_a) * tau ** 2, axis=-1)
