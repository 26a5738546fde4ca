"""The torque distribution of :mod:`rover_model.distribution` (``power`` and ``traction``) as compiled code (numba).

:func:`rover_model.distribution.torque_distribution` finds, per rocker-bogie side, the point of the (T1, T2) plane
chosen by an objective among the 15 half-planes of table 3-1. For the ``power`` objective this module enumerates the
candidates of the exact optimum (unconstrained minimiser, minimiser on each line, every vertex) in the order of
``distribution._power_candidates`` and keeps the feasible one of least cost (the first on ties): the answer that
``distribution._power_optimum_fast`` reproduces in stages. For ``traction`` it enumerates the candidates of
``distribution._traction_candidates`` (polygon vertices without the friction rows, equal ratios along each line,
three equal ratios from the cubics, the unloaded wheel points) in the same order with the same root finders, keeps
the feasible one of least largest slip ratio, and where that optimum is not an isolated point takes the least
power over the polygon cut at that ratio, as ``distribution._traction_optimum`` does. Where no equilibrium exists
the minimal conflicting set is the least Farkas certificate of a constant row, an opposite parallel pair or a
triple (all enumerated), with the reference's order of preference. The numbers agree with the numpy reference to
rounding (tests compare them on random sides).

Compiled on first use into numba's on-disk cache (``scripts/setup.sh`` does it once); ``ROVER_MODEL_COMPILED=0``
or numba failing to compile selects the reference (:mod:`rover_model.jit`).
"""

from __future__ import annotations

import math

import numpy as np

from rover_model import jit

__all__ = ["compiled", "distribute", "OBJECTIVE_CODES"]

#: Objectives the kernel computes, and their codes.
OBJECTIVE_CODES = {"power": 0, "traction": 1}

# Constants of rover_model.distribution (the same values).
_NC = 15
_PARALLEL = 1e-12
_NO_LINE = 1e-12
_TRACTION_LINES = (0, 1, 2, 3, 4, 5, 12, 13, 14)
_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------------------------------------- rows
def _rows(matrix, offset, mu, tau_lim, e_t, f_t, e_n, f_n, ax, ay, c, line):
    """The unit-normal rows a . x <= c of table 3-1 (``distribution._Side``): e_t, f_t (3, 2), (3,) give T1..T3
    and e_n, f_n give N1..N3 as affine functions of x = (T1, T2)."""
    e_t[0, 0], e_t[0, 1], e_t[1, 0], e_t[1, 1] = 1.0, 0.0, 0.0, 1.0
    e_t[2, 0], e_t[2, 1] = matrix[0, 0], matrix[0, 1]
    f_t[0], f_t[1], f_t[2] = 0.0, 0.0, offset[0]
    for i in range(3):
        e_n[i, 0], e_n[i, 1], f_n[i] = matrix[i + 1, 0], matrix[i + 1, 1], offset[i + 1]
    for i in range(3):
        for comp in range(2):
            arr = ax if comp == 0 else ay
            t_part = e_t[i, comp]
            mu_n = mu[i] * e_n[i, comp]
            arr[2 * i] = t_part
            arr[2 * i + 1] = -t_part
            arr[6 + 2 * i] = t_part - mu_n
            arr[7 + 2 * i] = -t_part - mu_n
            arr[12 + i] = -e_n[i, comp]
        mu_f = mu[i] * f_n[i]
        c[2 * i] = tau_lim[i] - f_t[i]
        c[2 * i + 1] = tau_lim[i] + f_t[i]
        c[6 + 2 * i] = mu_f - f_t[i]
        c[7 + 2 * i] = mu_f + f_t[i]
        c[12 + i] = f_n[i]
    for k in range(_NC):
        norm = math.sqrt(ax[k] * ax[k] + ay[k] * ay[k])
        line[k] = norm > _NO_LINE
        if not line[k]:
            norm = 1.0
        ax[k] /= norm
        ay[k] /= norm
        c[k] /= norm
        if not line[k]:
            ax[k] = 0.0
            ay[k] = 0.0


def _normalise_row(a0, a1, c):
    """``distribution._normalise`` of one row: unit normal (0 where it is not a line), offset, line flag."""
    norm = math.sqrt(a0 * a0 + a1 * a1)
    line = norm > _NO_LINE
    safe = norm if line else 1.0
    if line:
        return a0 / safe, a1 / safe, c / safe, True
    return 0.0, 0.0, c / safe, False


def _feasible(ax, ay, c, n_rows, tol, x0, x1):
    """Whether (x0, x1) meets every row within tol (``distribution._feasible_points``; the friction and normal
    rows, the likeliest to fail, are tried first)."""
    if not (math.isfinite(x0) and math.isfinite(x1)):
        return False
    for j in range(n_rows):
        k = j + 6 if j < n_rows - 6 else j - (n_rows - 6)
        if not x0 * ax[k] + x1 * ay[k] <= c[k] + tol:
            return False
    return True


def _intervals(ax, ay, c, line, n_rows, tol, lo, hi):
    """For each row's line x = c_k a_k + s (-a_k1, a_k0): the range [lo_k, hi_k] of s where every row holds,
    widened well beyond rounding (a filter only: candidates inside still get the exact test); lo > hi where
    the line misses the polygon or is no line."""
    for k in range(n_rows):
        lo[k], hi[k] = -math.inf, math.inf
        if not line[k]:
            lo[k], hi[k] = 1.0, 0.0
            continue
        x00, x01 = c[k] * ax[k], c[k] * ay[k]
        d0, d1 = -ay[k], ax[k]
        for r in range(n_rows):
            g = ax[r] * d0 + ay[r] * d1
            base = ax[r] * x00 + ay[r] * x01
            h = (c[r] + tol) - base
            eta = tol + 1e-9 * (1.0 + abs(c[r]) + abs(base))
            if abs(g) <= 1e-9:
                if h + eta < 0.0:
                    lo[k], hi[k] = 1.0, 0.0
                    break
            elif g > 0.0:
                hi[k] = min(hi[k], (h + eta) / g)
            else:
                lo[k] = max(lo[k], (h + eta) / g)


def _power(w, e_t, f_t, x0, x1):
    """``sum w_i T_i^2`` at (x0, x1) (``_Side.power``)."""
    t3 = x0 * e_t[2, 0] + x1 * e_t[2, 1] + f_t[2]
    return w[0] * x0 * x0 + w[1] * x1 * x1 + w[2] * t3 * t3


def _vertex(ax, ay, c, line, j, k):
    """Intersection of rows j and k (``distribution._vertices``): (x0, x1, valid)."""
    det = ax[j] * ay[k] - ay[j] * ax[k]
    valid = line[j] and line[k] and abs(det) > _PARALLEL
    safe = det if valid else 1.0
    return (c[j] * ay[k] - c[k] * ay[j]) / safe, (ax[j] * c[k] - ax[k] * c[j]) / safe, valid


# ---------------------------------------------------------------------------------------------------- power
def _cheaper(ax, ay, c, n_rows, tol, w, e_t, f_t, x0, x1, valid, best):
    """``best`` (x0, x1, power) or the candidate (x0, x1) instead if it is valid, feasible and cheaper."""
    if valid and _feasible(ax, ay, c, n_rows, tol, x0, x1):
        cost = _power(w, e_t, f_t, x0, x1)
        if cost < best[2]:
            return x0, x1, cost
    return best


def _power_optimum(ax, ay, c, line, n_rows, w, e_t, f_t, tol, lo, hi):
    """The feasible candidate of least power among the unconstrained minimiser, the minimiser on each row's line
    and every vertex, in that order, the first on ties (``distribution._power_optimum``): (x0, x1, found).
    Candidates on a line that misses the polygon (:func:`_intervals`, into lo, hi) are not tried."""
    _intervals(ax, ay, c, line, n_rows, tol, lo, hi)
    q00 = q01 = q10 = q11 = p0 = p1 = 0.0
    for i in range(3):
        q00 += w[i] * e_t[i, 0] * e_t[i, 0]
        q01 += w[i] * e_t[i, 0] * e_t[i, 1]
        q10 += w[i] * e_t[i, 1] * e_t[i, 0]
        q11 += w[i] * e_t[i, 1] * e_t[i, 1]
        p0 += w[i] * f_t[i] * e_t[i, 0]
        p1 += w[i] * f_t[i] * e_t[i, 1]
    det = q00 * q11 - q01 * q10
    xu0 = -(q11 * p0 - q01 * p1) / det
    xu1 = -(q00 * p1 - q10 * p0) / det
    best = (0.0, 0.0, math.inf)
    best = _cheaper(ax, ay, c, n_rows, tol, w, e_t, f_t, xu0, xu1, True, best)
    for k in range(n_rows):
        if not lo[k] <= hi[k]:
            continue
        x00, x01 = c[k] * ax[k], c[k] * ay[k]
        d0, d1 = -ay[k], ax[k]
        qd0, qd1 = q00 * d0 + q01 * d1, q10 * d0 + q11 * d1
        qx0, qx1 = q00 * x00 + q01 * x01 + p0, q10 * x00 + q11 * x01 + p1
        s = -(d0 * qx0 + d1 * qx1) / (d0 * qd0 + d1 * qd1)
        if not (s >= lo[k] and s <= hi[k]):
            continue
        best = _cheaper(ax, ay, c, n_rows, tol, w, e_t, f_t, x00 + s * d0, x01 + s * d1, True, best)
    for j in range(n_rows):
        if not lo[j] <= hi[j]:
            continue
        for k in range(j + 1, n_rows):
            if not lo[k] <= hi[k]:
                continue
            x0, x1, valid = _vertex(ax, ay, c, line, j, k)
            best = _cheaper(ax, ay, c, n_rows, tol, w, e_t, f_t, x0, x1, valid, best)
    if math.isfinite(best[2]):
        return best[0], best[1], True
    return xu0, xu1, False


# ---------------------------------------------------------------------------------------------------- traction
def _ratio_at(mu, e_t, f_t, e_n, f_n, tol, x0, x1):
    """Largest slip ratio at (x0, x1) (``_Side.ratio`` with ``distribution._ratio``)."""
    out = 0.0
    for i in range(3):
        t = abs(x0 * e_t[i, 0] + x1 * e_t[i, 1] + f_t[i])
        n = x0 * e_n[i, 0] + x1 * e_n[i, 1] + f_n[i]
        if n > tol:
            r = t / (mu[i] * n)
        elif t > (1.0 + mu[i]) * tol:
            r = math.inf
        else:
            r = 0.0
        out = max(out, r)
    return out


def _quadratic_roots(a2, a1, a0):
    """Real roots of ``a2 s^2 + a1 s + a0`` (``distribution._quadratic_roots``), NaN where absent."""
    disc = a1 * a1 - 4.0 * a2 * a0
    sq = math.sqrt(disc) if disc >= 0.0 else math.nan
    q = -0.5 * (a1 + (sq if a1 >= 0.0 else -sq))
    if a2 == 0.0:
        r1 = -a0 / a1 if a1 != 0.0 else math.nan
        r2 = math.nan
    else:
        r1 = q / a2
        r2 = a0 / q if q != 0.0 else math.nan
    if not math.isfinite(r1):
        r1 = math.nan
    if not math.isfinite(r2):
        r2 = math.nan
    return r1, r2


def _poly(c0, c1, c2, c3, x):
    return ((c3 * x + c2) * x + c1) * x + c0


def _sign(v):
    return math.nan if v != v else (1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0))


def _cubic_roots_unit(d0, d1, d2, d3, hi, out):
    """Real roots in [0, hi] of ``d0 + d1 t + d2 t^2 + d3 t^3`` into out (5,), NaN where absent
    (``distribution._cubic_roots_unit``: three monotone pieces refined by safeguarded Newton steps, then the
    critical points where the polynomial nearly vanishes)."""
    r1, r2 = _quadratic_roots(3.0 * d3, 2.0 * d2, d1)
    c_a = r1 if (r1 > 0.0 and r1 < hi) else hi
    c_b = r2 if (r2 > 0.0 and r2 < hi) else hi
    crit0, crit1 = min(c_a, c_b), max(c_a, c_b)
    for piece in range(3):
        lo = 0.0 if piece == 0 else (crit0 if piece == 1 else crit1)
        up = crit0 if piece == 0 else (crit1 if piece == 1 else hi)
        flo = _poly(d0, d1, d2, d3, lo)
        fup = _poly(d0, d1, d2, d3, up)
        has = flo * fup <= 0.0 and up >= lo
        x = 0.5 * (lo + up)
        for _ in range(12 if has else 0):         # (the reference iterates where it keeps no root, too)
            fx = _poly(d0, d1, d2, d3, x)
            if _sign(fx) == _sign(flo):
                lo, flo = x, fx
            else:
                up = x
            step = x - fx / ((3.0 * d3 * x + 2.0 * d2) * x + d1)
            x = step if (step >= lo and step <= up) else 0.5 * (lo + up)
        out[piece] = x if has else math.nan
    size = abs(d0) + abs(d1) + abs(d2) + abs(d3)
    for k in range(2):
        crit = crit0 if k == 0 else crit1
        at = _poly(d0, d1, d2, d3, crit)
        out[3 + k] = crit if (abs(at) <= 1e-12 * size and crit < hi) else math.nan


def _consider(ax, ay, c, tol, mu, e_t, f_t, e_n, f_n, x0, x1, valid, best):
    """Offer a traction candidate: kept in best (x0, x1, ratio) if feasible and of least ratio so far."""
    if not valid or not _feasible(ax, ay, c, _NC, tol, x0, x1):
        return
    ratio = _ratio_at(mu, e_t, f_t, e_n, f_n, tol, x0, x1)
    if ratio < best[2]:
        best[0], best[1], best[2] = x0, x1, ratio


def _piece_rows(mu, e_t, f_t, e_n, f_n, level, ax, ay, c, line):
    """The six rows ``s T_i - t mu_i N_i <= 0`` at level t, normalised, after the 15 of table 3-1 (rows 15..20)."""
    for i in range(3):
        m = level * mu[i]
        for s_index in range(2):
            s = 1.0 if s_index == 0 else -1.0
            j = _NC + 2 * i + s_index
            a0 = s * e_t[i, 0] - m * e_n[i, 0]
            a1 = s * e_t[i, 1] - m * e_n[i, 1]
            cc = -(s * f_t[i] - m * f_n[i])
            ax[j], ay[j], c[j], line[j] = _normalise_row(a0, a1, cc)


def _isolated(ax, ay, c, line, n_rows, tol, x0, x1, angles):
    """Whether (x0, x1) is the only point of the rows: its active normals positively span the plane
    (``distribution._isolated``)."""
    count = 0
    for k in range(n_rows):
        slack = x0 * ax[k] + x1 * ay[k] - c[k]
        if line[k] and abs(slack) <= tol:
            angles[count] = math.atan2(ay[k], ax[k])
            count += 1
    if count < 3:
        return False
    sorted_angles = np.sort(angles[:count])
    widest = sorted_angles[0] + _TWO_PI - sorted_angles[count - 1]
    for k in range(1, count):
        widest = max(widest, sorted_angles[k] - sorted_angles[k - 1])
    return widest < math.pi - 1e-9


def _traction_optimum(ax, ay, c, line, w, mu, e_t, f_t, e_n, f_n, tol, xp0, xp1, found_p, work, roots, best, lo,
                      hi):
    """The least largest slip ratio (``distribution._traction_optimum``): (x0, x1, found). Candidates on a line
    that misses the polygon (lo, hi: :func:`_intervals` of the 15 rows) are not tried."""
    best[0], best[1], best[2] = 0.0, 0.0, math.inf
    # Vertices of the polygon without the friction rows.
    for jj in range(9):
        j = _TRACTION_LINES[jj]
        for kk in range(jj + 1, 9):
            k = _TRACTION_LINES[kk]
            if lo[j] <= hi[j] and lo[k] <= hi[k]:
                x0, x1, valid = _vertex(ax, ay, c, line, j, k)
                _consider(ax, ay, c, tol, mu, e_t, f_t, e_n, f_n, x0, x1, valid, best)
    # Along each polygon line, the points where two ratio pieces are equal.
    for ll in range(9):
        k = _TRACTION_LINES[ll]
        if not lo[k] <= hi[k]:
            continue
        x00, x01 = c[k] * ax[k], c[k] * ay[k]
        d0, d1 = -ay[k], ax[k]
        for j in range(6):
            ij, sj = j // 2, (1.0 if j % 2 == 0 else -1.0)
            for l in range(j + 1, 6):
                il, sl = l // 2, (1.0 if l % 2 == 0 else -1.0)
                gj0, gj1, gl0, gl1 = sj * e_t[ij, 0], sj * e_t[ij, 1], sl * e_t[il, 0], sl * e_t[il, 1]
                hj0, hj1 = mu[ij] * e_n[ij, 0], mu[ij] * e_n[ij, 1]
                hl0, hl1 = mu[il] * e_n[il, 0], mu[il] * e_n[il, 1]
                alpha_j = (x00 * gj0 + x01 * gj1) + sj * f_t[ij]
                alpha_l = (x00 * gl0 + x01 * gl1) + sl * f_t[il]
                beta_j, beta_l = d0 * gj0 + d1 * gj1, d0 * gl0 + d1 * gl1
                gamma_j = (x00 * hj0 + x01 * hj1) + mu[ij] * f_n[ij]
                gamma_l = (x00 * hl0 + x01 * hl1) + mu[il] * f_n[il]
                delta_j, delta_l = d0 * hj0 + d1 * hj1, d0 * hl0 + d1 * hl1
                a2 = beta_j * delta_l - beta_l * delta_j
                a1 = alpha_j * delta_l + beta_j * gamma_l - alpha_l * delta_j - beta_l * gamma_j
                a0 = alpha_j * gamma_l - alpha_l * gamma_j
                s1, s2 = _quadratic_roots(a2, a1, a0)
                for root in (s1, s2):
                    if root >= lo[k] and root <= hi[k]:
                        _consider(ax, ay, c, tol, mu, e_t, f_t, e_n, f_n, x00 + root * d0, x01 + root * d1,
                                  math.isfinite(root) and line[k], best)
    # Three pieces of different wheels equal: det(U - t V) = 0, a cubic in t per choice of signs.
    u = work[0]
    v = work[1]
    for i in range(3):
        u[i, 0], u[i, 1], u[i, 2] = e_t[i, 0], e_t[i, 1], f_t[i]
        v[i, 0], v[i, 1], v[i, 2] = mu[i] * e_n[i, 0], mu[i] * e_n[i, 1], mu[i] * f_n[i]
    coef = work[2]
    coef[:, :] = 0.0
    for pick in range(8):
        p_0, p_1, p_2 = (pick >> 2) & 1, (pick >> 1) & 1, pick & 1
        r0 = u[0] if p_0 == 0 else v[0]
        r1 = u[1] if p_1 == 0 else v[1]
        r2 = u[2] if p_2 == 0 else v[2]
        value = (r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) + r0[1] * (r1[2] * r2[0] - r1[0] * r2[2])) \
            + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0])
        order = p_0 + p_1 + p_2
        for sign in range(8):
            sg0 = 1.0 if (sign >> 2) & 1 == 0 else -1.0
            sg1 = 1.0 if (sign >> 1) & 1 == 0 else -1.0
            sg2 = 1.0 if sign & 1 == 0 else -1.0
            factor = -1.0 if order % 2 == 1 else 1.0
            if p_0 == 0:
                factor *= sg0
            if p_1 == 0:
                factor *= sg1
            if p_2 == 0:
                factor *= sg2
            coef[order, sign] += value * factor
    for sign in range(8):
        _cubic_roots_unit(coef[0, sign], coef[1, sign], coef[2, sign], coef[3, sign], 1.0 + 1e-9, roots)
        for m in range(5):
            t = roots[m]
            if not math.isfinite(t):
                continue
            g00 = g01 = g11 = rr0 = rr1 = 0.0
            for i in range(3):
                sg = 1.0 if (sign >> (2 - i)) & 1 == 0 else -1.0
                n0 = sg * u[i, 0] - t * v[i, 0]
                n1 = sg * u[i, 1] - t * v[i, 1]
                cst = sg * u[i, 2] - t * v[i, 2]
                nn = math.sqrt(n0 * n0 + n1 * n1)
                safe = nn if nn > 0.0 else 1.0
                un0, un1, uc = n0 / safe, n1 / safe, cst / safe
                g00 += un0 * un0
                g01 += un0 * un1
                g11 += un1 * un1
                rr0 -= un0 * uc
                rr1 -= un1 * uc
            det = g00 * g11 - g01 * g01
            good = det > _PARALLEL
            det = det if good else 1.0
            _consider(ax, ay, c, tol, mu, e_t, f_t, e_n, f_n, (g11 * rr0 - g01 * rr1) / det,
                      (g00 * rr1 - g01 * rr0) / det, math.isfinite(t) and good, best)
    # The point T_i = N_i = 0 of each wheel.
    for i in range(3):
        a00, a01, c0, l0 = _normalise_row(e_t[i, 0], e_t[i, 1], -f_t[i])
        a10, a11, c1, l1 = _normalise_row(e_n[i, 0], e_n[i, 1], -f_n[i])
        det = a00 * a11 - a01 * a10
        valid = l0 and l1 and abs(det) > _PARALLEL
        safe = det if valid else 1.0
        _consider(ax, ay, c, tol, mu, e_t, f_t, e_n, f_n, (c0 * a11 - c1 * a01) / safe, (a00 * c1 - a10 * c0) / safe,
                  valid, best)
    _consider(ax, ay, c, tol, mu, e_t, f_t, e_n, f_n, xp0, xp1, found_p, best)
    xt0, xt1, t_best = best[0], best[1], best[2]
    found = math.isfinite(t_best)
    if not found:
        return xt0, xt1, False
    # Least power among the distributions of least ratio, where the optimal set is more than that point.
    _piece_rows(mu, e_t, f_t, e_n, f_n, t_best, ax, ay, c, line)
    if not _isolated(ax, ay, c, line, _NC + 6, tol, xt0, xt1, work[3, 0]):
        _piece_rows(mu, e_t, f_t, e_n, f_n, t_best * (1.0 + 1e-9) + 1e-12, ax, ay, c, line)
        xr0, xr1, found_r = _power_optimum(ax, ay, c, line, _NC + 6, w, e_t, f_t, tol, lo, hi)
        if found_r:
            xt0, xt1 = xr0, xr1
    return xt0, xt1, True


# ---------------------------------------------------------------------------------------------------- conflicts
def _conflicts(ax, ay, c, line, tol, out):
    """A minimal infeasible subset of the rows into out (15 bools), as ``distribution._conflicts`` finds it: the
    least certificate of a constant row, an opposite parallel pair and a triple (enumerated, the first on ties);
    the first of those below -tol, else the least of the three."""
    m1, best1 = math.inf, 0
    for k in range(_NC):
        v = math.inf if line[k] else c[k]
        if v < m1:
            m1, best1 = v, k
    m2, best2j, best2k = math.inf, 0, 1
    for j in range(_NC):
        for k in range(j + 1, _NC):
            if abs(ax[j] * ay[k] - ay[j] * ax[k]) <= _PARALLEL and ax[j] * ax[k] + ay[j] * ay[k] < 0.0:
                v = 0.5 * (c[j] + c[k])
                if v < m2:
                    m2, best2j, best2k = v, j, k
    m3, t0_, t1_, t2_ = math.inf, 0, 1, 2
    for t0 in range(_NC):
        for t1 in range(t0 + 1, _NC):
            for t2 in range(t1 + 1, _NC):
                x0, y0, x1, y1, x2, y2 = ax[t0], ay[t0], ax[t1], ay[t1], ax[t2], ay[t2]
                l0 = x1 * y2 - y1 * x2
                l1 = -(x0 * y2 - y0 * x2)
                l2 = x0 * y1 - y0 * x1
                total = l0 + l1 + l2
                spans = (min(min(l0, l1), l2) > _PARALLEL) or (max(max(l0, l1), l2) < -_PARALLEL)
                if not spans:
                    continue
                v = (l0 * c[t0] + l1 * c[t1] + l2 * c[t2]) / total
                if v < m3:
                    m3, t0_, t1_, t2_ = v, t0, t1, t2
    for k in range(_NC):
        out[k] = False
    use1 = m1 < -tol
    use2 = not use1 and m2 < -tol
    use3 = not use1 and not use2 and m3 < -tol
    if not (use1 or use2 or use3):
        pick = 0
        if m2 < m1:
            pick = 1
        if m3 < min(m1, m2):
            pick = 2
        use1, use2, use3 = pick == 0, pick == 1, pick == 2
    if use1:
        out[best1] = True
    elif use2:
        out[best2j] = True
        out[best2k] = True
    else:
        out[t0_] = True
        out[t1_] = True
        out[t2_] = True


# ---------------------------------------------------------------------------------------------------- sides
def distribute(objective, matrix, offset, mu, tau_lim, w_t, tol, singular, out_x, out_made, out_feasible,
               out_active, out_conflicting):
    """The torque distribution of each side (``distribution.torque_distribution``'s per-side work).

    Parameters: objective (OBJECTIVE_CODES), the affine solution matrix (B, 4, 2) and offset (B, 4) (zero where
    singular), mu (B, 3), tau_lim = tau_sat / r (B, 3), the weights of T^2 w_t (B, 3), tol (B,), singular (B,).
    Outputs: x (B, 2) (NaN where none is produced), whether one is produced, feasible, the active rows and the
    conflicting set (B, 15)."""
    e_t = np.empty((3, 2))
    f_t = np.empty(3)
    e_n = np.empty((3, 2))
    f_n = np.empty(3)
    ax = np.empty(_NC + 6)
    ay = np.empty(_NC + 6)
    c = np.empty(_NC + 6)
    line = np.empty(_NC + 6, dtype=np.bool_)
    work = np.empty((4, 4, 8))
    roots = np.empty(5)
    best = np.empty(3)
    lo = np.empty(_NC + 6)
    hi = np.empty(_NC + 6)
    for b in range(matrix.shape[0]):
        _rows(matrix[b], offset[b], mu[b], tau_lim[b], e_t, f_t, e_n, f_n, ax, ay, c, line)
        xp0, xp1, found = _power_optimum(ax, ay, c, line, _NC, w_t[b], e_t, f_t, tol[b], lo, hi)
        found = found and not singular[b]
        if objective == 0:
            x0, x1, made = xp0, xp1, found
        else:
            x0, x1, made = _traction_optimum(ax, ay, c, line, w_t[b], mu[b], e_t, f_t, e_n, f_n, tol[b], xp0, xp1,
                                             found, work, roots, best, lo, hi)
            made = made and found
        if not found and not singular[b]:
            _conflicts(ax, ay, c, line, tol[b], out_conflicting[b])
        else:
            out_conflicting[b, :] = False
        out_made[b] = made
        feasible = made
        for k in range(_NC):
            slack = (x0 * ax[k] + x1 * ay[k] - c[k]) if made else (0.0 * ax[k] + 0.0 * ay[k] - c[k])
            out_active[b, k] = made and abs(slack) <= tol[b]
            if not slack <= tol[b]:
                feasible = False
        out_feasible[b] = feasible
        out_x[b, 0] = x0 if made else math.nan
        out_x[b, 1] = x1 if made else math.nan


# ---------------------------------------------------------------------------------------------------- compiling
_FUNCTIONS = ("_rows", "_normalise_row", "_feasible", "_intervals", "_power", "_vertex", "_cheaper", "_power_optimum",
              "_ratio_at", "_quadratic_roots", "_poly", "_sign", "_cubic_roots_unit", "_consider", "_piece_rows",
              "_isolated", "_traction_optimum", "_conflicts", "distribute")
_state: dict = {}


def compiled():
    """The numba-compiled :func:`distribute`, or None when disabled or when numba is missing or cannot compile it
    (:func:`rover_model.jit.compile_kernel`); compiled or loaded from numba's cache once per process."""
    if "kernel" not in _state:
        # numpy's division semantics (inf and NaN, as the reference's errstate("ignore")).
        _state["kernel"] = jit.compile_kernel(globals(), _FUNCTIONS, "distribute", _warm_up,
                                              "the compiled torque distribution", error_model="numpy")
    return _state["kernel"]


def _warm_up(kernel) -> None:
    """Compile (or load) the kernel for the argument types torque_distribution passes, on one side."""
    matrix = np.zeros((1, 4, 2))
    matrix[0, 1:, :] = 0.5
    one = np.ones((1, 3))
    for objective in OBJECTIVE_CODES.values():
        kernel(objective, matrix, -np.ones((1, 4)), one, one, one, np.full(1, 1e-9), np.zeros(1, dtype=np.bool_),
               np.empty((1, 2)), np.empty(1, dtype=np.bool_), np.empty(1, dtype=np.bool_),
               np.empty((1, _NC), dtype=np.bool_), np.empty((1, _NC), dtype=np.bool_))
