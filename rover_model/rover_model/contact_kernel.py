"""The exact-contact posture solve of :mod:`rover_model.kinematics` as compiled code (numba), batch and scalar.

``solve_posture_batch(..., contact="exact")`` spends its time in numpy calls on small arrays: the terrain sections
under each circle, the first contact of each lowering and sweep, the closure iteration. This module does the same
per pose in scalar code that numba compiles: the same windows of grid cells, the same sections and contact
candidates (earliest angle, highest centre, the same tie-breaks), the same Broyden iteration with the same
Jacobian resets and step limits, and the same assembly of the posture and of its statuses, so the postures agree
with the numpy reference to rounding (tests compare them on random poses). Only candidates that cannot win are
skipped: segments outside the region a circle sweeps, and sweep candidates ordered after the best one by a cheap
monotone function of their angle (within a margin far above rounding, the exact angle decides).

A warm start (:func:`solve`'s ``init``: the closure unknowns, sweep angles and Jacobian estimate of a nearby
solution, ``Posture.closure_state``) starts the iteration there and searches the first contacts about the previous
angles at once, as the reference does from its second iteration on. Each contact search keeps the facets near its
region for the next iterations while the region moves less than ``_LIST_MARGIN``.

The kernel is compiled on first use into numba's on-disk cache (``__pycache__`` beside this file);
``scripts/setup.sh`` does it once. ``ROVER_MODEL_COMPILED=0`` in the environment, or numba failing to compile,
selects the numpy reference instead (:func:`compiled` returns None; :mod:`rover_model.jit`).
"""

from __future__ import annotations

import collections
import math
import weakref

import numpy as np

from rover_model import jit

__all__ = ["compiled", "geometry_vector", "terrain_vector", "solve", "solve_batch", "fields", "posture_values",
           "N_STATE", "STATUS_COLUMN"]

# Constants of rover_model.kinematics (the same values; kinematics checks them against its own at import).
_SWEEP_HALF = math.radians(75.0)
_NARROW = 0.05
_EPS = 1e-12
_TIE = 1e-12
_TWO_PI = 2.0 * math.pi
_PSEUDO_MARGIN = 1e-9          # sweep candidates this far (pseudo-angle) behind the best get their exact angle
_BOX_MARGIN = 1e-9             # segments this far outside a search's region are skipped

# Geometry vector (geometry_vector).
_G_R, _G_HALF, _G_L2, _G_L3, _G_ALPHA, _G_BOGIE_LEN, _G_BOGIE_PHI0, _G_ROCKER_LEN, _G_ROCKER_PHI0, _G_T1NOM, \
    _G_T2NOM, _G_TRACK, _G_REAR_A, _G_FRONT_A, _G_ROCKER_LIM, _G_BOGIE_LIM = range(16)
# Terrain vector (terrain_vector).
_T_X0, _T_Y0, _T_H, _T_ZLO, _T_ZHI, _T_XMAX, _T_YMAX = range(7)
#: Closure state of a solution: roll, right plane offset, left middle wheel abscissa, the front and rear sweep
#: angles of each side (right, left) and the closure's last Jacobian estimate (3 x 3, row-major).
N_STATE = 16

_OK, _OFF_MAP, _NO_CONTACT, _BLOCKED, _JOINT_LIMIT, _NOT_CONVERGED = 0, 1, 2, 3, 4, 5


def geometry_vector(sg, geometry) -> np.ndarray:
    """The side geometry (``kinematics._SideGeometry``) and limits of a geometry as the kernel's float vector."""
    nom = geometry.nominal
    return np.array([sg.r, sg.offsets[2], sg.l2, sg.l3, sg.alpha, sg.bogie_len, sg.bogie_phi0, sg.rocker_len,
                     sg.rocker_phi0, sg.theta1_nom, sg.theta2_nom, sg.track, nom.rear_axle_m[0], nom.front_axle_m[0],
                     geometry.rocker_limit_rad, geometry.bogie_limit_rad], dtype=np.float64)


def terrain_vector(terrain) -> np.ndarray:
    """Origin, spacing, height range (as the reference's, 1e-9 m wider) and far corner of a terrain."""
    heights = terrain.heights_m
    return np.array([terrain.origin_m[0], terrain.origin_m[1], terrain.spacing_m, float(heights.min()) - 1e-9,
                     float(heights.max()) + 1e-9, terrain.x_max_m, terrain.y_max_m], dtype=np.float64)


# ---------------------------------------------------------------------------------------------------- terrain
def _height(hm, tp, x, y):
    """Terrain height at a map point on the map, as ``Terrain.height`` (array path)."""
    n_rows, n_cols = hm.shape
    h = tp[_T_H]
    last_c = float(n_cols - 1)
    last_r = float(n_rows - 1)
    u = min((x - tp[_T_X0]) / h, last_c)
    v = min((y - tp[_T_Y0]) / h, last_r)
    c = min(math.floor(u), last_c - 1.0)
    r = min(math.floor(v), last_r - 1.0)
    u -= c
    v -= r
    ci, ri = int(c), int(r)
    if u + v > 1.0:
        z11 = hm[ri + 1, ci + 1]
        sx = z11 - hm[ri + 1, ci]
        sy = z11 - hm[ri, ci + 1]
        return (z11 - sx - sy) + u * sx + v * sy
    z00 = hm[ri, ci]
    return z00 + u * (hm[ri, ci + 1] - z00) + v * (hm[ri + 1, ci] - z00)


def _inside(tp, x, y):
    return x >= tp[_T_X0] and x <= tp[_T_XMAX] and y >= tp[_T_Y0] and y <= tp[_T_YMAX]


def _clip(v, lo, hi):
    """``np.clip`` of a float."""
    return min(max(v, lo), hi)


def _facet_normal(hm, tp, x, y, out, at):
    """Upward unit normal of the facet under (x, y) into ``out[at:at + 3]``, as ``kinematics._facet_normals``."""
    n_rows, n_cols = hm.shape
    h = tp[_T_H]
    u = _clip((x - tp[_T_X0]) / h, 0.0, n_cols - 1.0)
    v = _clip((y - tp[_T_Y0]) / h, 0.0, n_rows - 1.0)
    c = min(int(u), n_cols - 2)
    r = min(int(v), n_rows - 2)
    if (u - c) + (v - r) > 1.0:
        gx = (hm[r + 1, c + 1] - hm[r + 1, c]) / h
        gy = (hm[r + 1, c + 1] - hm[r, c + 1]) / h
    else:
        gx = (hm[r, c + 1] - hm[r, c]) / h
        gy = (hm[r + 1, c] - hm[r, c]) / h
    inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
    out[at] = -gx * inv
    out[at + 1] = -gy * inv
    out[at + 2] = inv


# ---------------------------------------------------------------------------------------------------- windows
def _window(hm, tp, cy, sy, a_lo, a_hi, eta_lo, eta_hi):
    """Grid-aligned block of cells (r0, c0, nr, nc) covering [a_lo, a_hi] x [eta_lo, eta_hi], as
    ``kinematics._window_cells`` for one pose and side."""
    n_rows, n_cols = hm.shape
    h = tp[_T_H]
    x0, y0 = tp[_T_X0], tp[_T_Y0]
    u_lo = v_lo = math.inf
    u_hi = v_hi = -math.inf
    for corner in range(4):
        a = a_lo if corner < 2 else a_hi
        eta = eta_lo if corner % 2 == 0 else eta_hi
        u = (a * cy - eta * sy - x0) / h
        v = (a * sy + eta * cy - y0) / h
        u_lo, u_hi = min(u_lo, u), max(u_hi, u)
        v_lo, v_hi = min(v_lo, v), max(v_hi, v)
    if not (math.isfinite(u_lo) and math.isfinite(u_hi) and math.isfinite(v_lo) and math.isfinite(v_hi)):
        return 0, 0, n_rows - 1, n_cols - 1
    # Clamp far beyond the map (the block is clipped to it anyway) before converting to integers.
    big = 4.0 * (n_rows + n_cols)
    u_lo, u_hi = _clip(u_lo, -big, big), _clip(u_hi, -big, big)
    v_lo, v_hi = _clip(v_lo, -big, big), _clip(v_hi, -big, big)
    c0 = int(math.floor(u_lo))
    r0 = int(math.floor(v_lo))
    nc = min(max(1, int(math.floor(u_hi)) - c0 + 1), n_cols - 1)
    nr = min(max(1, int(math.floor(v_hi)) - r0 + 1), n_rows - 1)
    c0 = min(max(c0, 0), n_cols - 1 - nc)
    r0 = min(max(r0, 0), n_rows - 1 - nr)
    return r0, c0, nr, nc


def _eta_range(tp, d_side, half, cr, sr):
    """Lateral range of the three circle planes over the terrain's height range (``_SideSolver._exact``)."""
    lo = math.inf
    hi = -math.inf
    for s in (-1.0, 1.0):
        for z in (tp[_T_ZLO], tp[_T_ZHI]):
            e = (d_side + s * half - z * sr) / cr
            lo, hi = min(lo, e), max(hi, e)
    return lo, hi


def _arc_range(oa, length, phi_a, phi_b, r):
    """Range of abscissae covered by circles of radius r whose centres run on an arc about ``oa`` between two
    angles (``kinematics._arc_a_range``)."""
    lo_phi = min(phi_a, phi_b)
    hi_phi = max(phi_a, phi_b)
    c_lo, c_hi = math.cos(lo_phi), math.cos(hi_phi)
    cmin = min(c_lo, c_hi)
    cmax = max(c_lo, c_hi)
    # cos reaches +1 at 2 pi k and -1 at pi + 2 pi k.
    if math.ceil(lo_phi / _TWO_PI) * _TWO_PI <= hi_phi:
        cmax = 1.0
    if math.ceil((lo_phi - math.pi) / _TWO_PI) * _TWO_PI + math.pi <= hi_phi:
        cmin = -1.0
    return oa + length * cmin - r, oa + length * cmax + r


# ---------------------------------------------------------------------------------------------------- sections
def _row_values(hm, tp, row, c0, nc, xpp0, xpp1, ypp0, ypp1, ypp2, zpp0, zpp1, zpp2, vd, ta, tb):
    """In-plane coordinates (vd = y''.p, ta = x''.p, tb = z''.p) of the grid vertices of one row of a block."""
    h = tp[_T_H]
    y = tp[_T_Y0] + row * h
    for j in range(nc + 1):
        col = c0 + j
        x = tp[_T_X0] + col * h
        z = hm[row, col]
        vd[j] = x * ypp0 + y * ypp1 + z * ypp2
        ta[j] = x * xpp0 + y * xpp1
        tb[j] = x * zpp0 + y * zpp1 + z * zpp2


def _crossing(sa, sb, aa, ab, ba, bb):
    """Point where the edge from vertex a to vertex b (signed distances s, in-plane a, b) crosses the plane, as
    ``kinematics._sections`` interpolates it."""
    t = sa / (sa - sb)
    return aa + t * (ab - aa), ba + t * (bb - ba)


def _flush(pend, count, p_best, t_min, key_min, best):
    """Exact angles of the pending sweep candidates within _PSEUDO_MARGIN of the best pseudo-angle: the least
    angle and the least angle-plus-tie (its candidate, the first on ties, into ``best``: a, b, plane)."""
    for j in range(count):
        if pend[j, 0] > p_best + _PSEUDO_MARGIN:
            continue
        t = math.atan2(pend[j, 1], pend[j, 2])
        if t < 0.0:
            t += _TWO_PI
        t_min = min(t_min, t)
        key = t + pend[j, 6]
        if key < key_min:
            key_min = key
            best[0], best[1], best[2] = pend[j, 3], pend[j, 4], pend[j, 5]
    return t_min, key_min


# A scan's list of facets (cache), kept per query slot (side x lowering, front sweep, rear sweep) for the next
# iterations: the facets within _LIST_MARGIN of the region searched; valid while the region, seen from the
# terrain, moves by less than that (:func:`_list_valid`).
_LIST_MARGIN = 2e-3
_LIST_CAP = 160
_BLOCK = 512                   # facets gathered per round of a scan
_C_N, _C_MODE, _C_SPAN, _C_THETA, _C_P, _C_B, _C_ALO, _C_AHI, _C_MA = range(9)
_C_WIDTH = 9


def _vertex(hm, tp, row, col, fr):
    """(v, a, b) of a grid vertex in the frame (as :func:`_row_values`)."""
    cy, sy, cr, sr = fr[0], fr[1], fr[2], fr[3]
    h = tp[_T_H]
    x = tp[_T_X0] + col * h
    y = tp[_T_Y0] + row * h
    z = hm[row, col]
    return (x * (-sy * cr) + y * (cy * cr) + z * sr, x * cy + y * sy, x * (sy * sr) + y * (-cy * sr) + z * cr)


def _region(mode, tp, half, sr, cr, pmid, m_b, reach2):
    """Centre b and radius in the (v, b) plane of the region a scan's facet tests keep (see _list_valid): the
    sweep's reach about the arc's middle, or the lowering's strip over the terrain's height range."""
    if mode == 1:
        return m_b, math.sqrt(half * half + reach2)
    z_mid = 0.5 * (tp[_T_ZLO] + tp[_T_ZHI])
    z_half = 0.5 * (tp[_T_ZHI] - tp[_T_ZLO])
    b_half = (z_half + half * abs(sr)) / cr
    return (z_mid - pmid * sr) / cr, math.sqrt(half * half + b_half * b_half)


def _list_valid(mode, span, theta, pmid, b_c, radius, box_lo, box_hi, m_a, c):
    """Whether a slot's facet list (c: its record) still holds every facet the scan's tests keep: the region,
    carried into the frame of the record (a rotation by the change of roll about x''), moved by at most
    _LIST_MARGIN."""
    if c[_C_N] < 0.0 or c[_C_MODE] != mode or c[_C_SPAN] != span:
        return False
    dt = theta - c[_C_THETA]
    cd, sd = math.cos(dt), math.sin(dt)
    shift = math.hypot(cd * pmid - sd * b_c - c[_C_P], sd * pmid + cd * b_c - c[_C_B])
    shift += abs(dt) * radius
    shift += max(max(abs(box_lo - c[_C_ALO]), abs(box_hi - c[_C_AHI])), abs(m_a - c[_C_MA]))
    return shift <= _LIST_MARGIN


def _scan(mode, hm, tp, g, fr, theta, d_side, a_lo, a_hi, oa, ob, length, up, direction, span, rows, tv, pend,
          best, slot, lists, rec):
    """The sections of the three circle planes of one side through the window over [a_lo, a_hi] (eta over the
    terrain's height range), searched by a lowering (``mode`` 0: circle at abscissa ``oa``, as
    ``kinematics._lower_onto``) or a sweep (``mode`` 1: circle turning about (oa, ob) at ``length`` from angle
    ``up`` by up to ``span`` in ``direction``, as ``kinematics._sweep_onto``).

    Only what cannot win is skipped: facets no plane crosses; facets and segments outside the lowering's strip
    or lower than the highest centre found less a radius, or farther than a radius from the sweep's arc; vertex
    candidates counted by the neighbouring facet (each grid edge's crossing is tried once); and sweep
    candidates whose pseudo-angle trails the best by more than _PSEUDO_MARGIN (the rest get their exact angle).
    The facets near the region are listed in ``lists[slot]`` (record ``rec[slot]``); while the region moves by
    less than _LIST_MARGIN the next scans of the slot go through that list instead of the window.

    Returns (value, found, blocked) with the contact (a, b, plane) in ``best``: for a lowering the centre's b
    (-inf where nothing is under the circle), for a sweep the angle reached.
    """
    cy, sy, cr, sr = fr[0], fr[1], fr[2], fr[3]
    r = g[_G_R]
    half = g[_G_HALF]
    sweep = mode == 1
    plo, pmid, phi = d_side + (-half), d_side, d_side + half
    box_lo, box_hi = a_lo - _BOX_MARGIN, a_hi + _BOX_MARGIN
    # Sweep: the centres run on an arc within `reach` less a radius of its middle point and at `length` from O.
    cu, su = math.cos(up), math.sin(up)
    mid = up + direction * (0.5 * span)
    m_a, m_b = oa + length * math.cos(mid), ob + length * math.sin(mid)
    reach = r + 2.0 * length * math.sin(min(0.5 * span, math.pi) * 0.5) * 1.000001 + _BOX_MARGIN
    reach2 = reach * reach
    ring_lo = max(length - r, 0.0) * (1.0 - 1e-9) - _BOX_MARGIN
    ring_hi = (length + r) * (1.0 + 1e-9) + _BOX_MARGIN
    ring_lo2, ring_hi2 = ring_lo * ring_lo, ring_hi * ring_hi
    start_a, start_b = oa + length * cu, ob + length * su
    clear = r - 1e-12
    clear2 = clear * clear * (1.0 + 1e-9)
    centre_lo, centre_hi = a_lo + r - _BOX_MARGIN, a_hi - r + _BOX_MARGIN   # abscissae of the arc's centres
    low_best = low_key = -math.inf
    blocked = False
    p_best = t_min = key_min = math.inf
    count = 0
    n_cols = hm.shape[1]
    b_c, radius = _region(mode, tp, half, sr, cr, pmid, m_b, reach2)
    c = rec[slot]
    m = _LIST_MARGIN
    use_list = _list_valid(mode, span, theta, pmid, b_c, radius, box_lo, box_hi, m_a, c)
    if use_list:
        n_list = int(c[_C_N])
        r0 = c0 = nr = nc = 0
    else:
        # The window over the region widened by the list margin; its facets near the region are listed.
        eta_lo, eta_hi = _eta_range(tp, d_side, half + m, cr, sr)
        r0, c0, nr, nc = _window(hm, tp, cy, sy, a_lo - m, a_hi + m, eta_lo, eta_hi)
        n_list = 0
    l_plo, l_phi = plo - m, phi + m
    l_alo, l_ahi = box_lo - m, box_hi + m
    l_reach2 = (reach + m) * (reach + m)
    xpp0, xpp1 = cy, sy
    ypp0, ypp1, ypp2 = -sy * cr, cy * cr, sr
    zpp0, zpp1, zpp2 = sy * sr, -cy * sr, cr
    vd0, ta0, tb0 = rows[0], rows[1], rows[2]
    vd1, ta1, tb1 = rows[3], rows[4], rows[5]
    cap = tv.shape[0]
    # Phase 1 fills tv with facets (vertex values and owned edges) near the region, phase 2 searches them; the
    # window is gone through in as many rounds as tv needs.
    next_item = 0                  # list entry, or window cell row and column, to take next
    i_next = 0
    j_next = 0
    more = True
    while more:
        n = 0
        if use_list:
            while next_item < n_list and n < cap:
                code = lists[slot, next_item]
                next_item += 1
                cell = code >> 4
                row, col = cell // n_cols, cell % n_cols
                if (code & 8) == 0:        # lower-left (00, 01, 10)
                    tv[n, 0], tv[n, 1], tv[n, 2] = _vertex(hm, tp, row, col, fr)
                    tv[n, 3], tv[n, 4], tv[n, 5] = _vertex(hm, tp, row, col + 1, fr)
                    tv[n, 6], tv[n, 7], tv[n, 8] = _vertex(hm, tp, row + 1, col, fr)
                else:                      # upper-right (11, 10, 01)
                    tv[n, 0], tv[n, 1], tv[n, 2] = _vertex(hm, tp, row + 1, col + 1, fr)
                    tv[n, 3], tv[n, 4], tv[n, 5] = _vertex(hm, tp, row + 1, col, fr)
                    tv[n, 6], tv[n, 7], tv[n, 8] = _vertex(hm, tp, row, col + 1, fr)
                tv[n, 9] = float(code & 7)
                n += 1
            more = next_item < n_list
        else:
            while i_next < nr and n + 2 * nc <= cap:
                i = i_next
                if j_next == 0:
                    if i == 0:
                        _row_values(hm, tp, r0, c0, nc, xpp0, xpp1, ypp0, ypp1, ypp2, zpp0, zpp1, zpp2, vd1, ta1,
                                    tb1)
                    # A new row of cells: its lower vertex row is the previous upper one.
                    vd0, vd1 = vd1, vd0
                    ta0, ta1 = ta1, ta0
                    tb0, tb1 = tb1, tb0
                    _row_values(hm, tp, r0 + i + 1, c0, nc, xpp0, xpp1, ypp0, ypp1, ypp2, zpp0, zpp1, zpp2, vd1,
                                ta1, tb1)
                for j in range(nc):
                    for tri in range(2):
                        if tri == 0:       # lower-left (00, 01, 10): its three edges are its own
                            v0, a0, b0 = vd0[j], ta0[j], tb0[j]
                            v1, a1, b1 = vd0[j + 1], ta0[j + 1], tb0[j + 1]
                            v2, a2, b2 = vd1[j], ta1[j], tb1[j]
                            own = 7
                        else:              # upper-right (11, 10, 01): top and right edges at the block's border
                            v0, a0, b0 = vd1[j + 1], ta1[j + 1], tb1[j + 1]
                            v1, a1, b1 = vd1[j], ta1[j], tb1[j]
                            v2, a2, b2 = vd0[j + 1], ta0[j + 1], tb0[j + 1]
                            own = (1 if i == nr - 1 else 0) | (4 if j == nc - 1 else 0)
                        if max(v0, max(v1, v2)) < l_plo or min(v0, min(v1, v2)) >= l_phi:
                            continue
                        t_alo, t_ahi = min(a0, min(a1, a2)), max(a0, max(a1, a2))
                        if t_ahi < l_alo or t_alo > l_ahi:
                            continue
                        if sweep:
                            ex = max(max(t_alo - m_a, m_a - t_ahi), 0.0)
                            ey = max(max(min(b0, min(b1, b2)) - m_b, m_b - max(b0, max(b1, b2))), 0.0)
                            if ex * ex + ey * ey > l_reach2:
                                continue
                        if n_list >= 0:
                            if n_list < lists.shape[1]:
                                lists[slot, n_list] = (((r0 + i) * n_cols + c0 + j) << 4) | (tri << 3) | own
                                n_list += 1
                            else:
                                n_list = -1
                        tv[n, 0], tv[n, 1], tv[n, 2] = v0, a0, b0
                        tv[n, 3], tv[n, 4], tv[n, 5] = v1, a1, b1
                        tv[n, 6], tv[n, 7], tv[n, 8] = v2, a2, b2
                        tv[n, 9] = float(own)
                        n += 1
                i_next += 1
            more = i_next < nr
        # Facets under the circle's centre first (their candidates are the likeliest to win and prune the rest).
        for item in range(2 * n):
            if item < n:
                pick = item
                if not (tv[item, 1] <= m_a or tv[item, 4] <= m_a or tv[item, 7] <= m_a):
                    continue
                if not (tv[item, 1] >= m_a or tv[item, 4] >= m_a or tv[item, 7] >= m_a):
                    continue
                tv[item, 9] += 8.0                  # done
            else:
                pick = item - n
                if tv[pick, 9] >= 8.0:
                    continue
            item = pick
            v0, a0, b0 = tv[item, 0], tv[item, 1], tv[item, 2]
            v1, a1, b1 = tv[item, 3], tv[item, 4], tv[item, 5]
            v2, a2, b2 = tv[item, 6], tv[item, 7], tv[item, 8]
            own = int(tv[item, 9]) & 7
            t_vmax, t_vmin = max(v0, max(v1, v2)), min(v0, min(v1, v2))
            if t_vmax < plo or t_vmin >= phi:
                continue
            t_alo, t_ahi = min(a0, min(a1, a2)), max(a0, max(a1, a2))
            if t_ahi < box_lo or t_alo > box_hi:
                continue
            if sweep:
                ex = max(max(t_alo - m_a, m_a - t_ahi), 0.0)
                ey = max(max(min(b0, min(b1, b2)) - m_b, m_b - max(b0, max(b1, b2))), 0.0)
                if ex * ex + ey * ey > reach2:
                    continue
            elif max(b0, max(b1, b2)) + r < low_best - 1e-9:
                continue
            own0, own1, own2 = (own & 1) != 0, (own & 2) != 0, (own & 4) != 0
            for k in range(3):
                plane = plo if k == 0 else (pmid if k == 1 else phi)
                if not (t_vmax >= plane and t_vmin < plane):
                    continue
                s0, s1, s2 = v0 - plane, v1 - plane, v2 - plane
                c0_, c1_, c2_ = (s0 >= 0.0) != (s1 >= 0.0), (s1 >= 0.0) != (s2 >= 0.0), (s2 >= 0.0) != (s0 >= 0.0)
                # End points: p on edge 0 (else 1), q on edge 2 (else 1), then ordered along a.
                if c0_:
                    pa, pb = _crossing(s0, s1, a0, a1, b0, b1)
                    p_own = own0
                else:
                    pa, pb = _crossing(s1, s2, a1, a2, b1, b2)
                    p_own = own1
                if c2_:
                    qa, qb = _crossing(s2, s0, a2, a0, b2, b0)
                    q_own = own2
                else:
                    qa, qb = _crossing(s1, s2, a1, a2, b1, b2)
                    q_own = own1
                if qa < pa:
                    pa, pb, qa, qb = qa, qb, pa, pb
                    p_own, q_own = q_own, p_own
                if qa < box_lo or pa > box_hi:
                    continue
                da, db = qa - pa, qb - pb
                l2 = da * da + db * db
                seg_len = math.sqrt(l2)
                inv = 1.0 / (seg_len if seg_len > _EPS else 1.0)
                na, nb = -db * inv, da * inv
                tie = 0.0 if k == 1 else _TIE
                if not sweep:
                    if max(pb, qb) + r < low_best - 1e-9:
                        continue
                    # Highest centre of a circle at abscissa oa resting on the segment: face, then vertices.
                    A = oa
                    ta_ = A - r * na
                    sb = -math.inf
                    if nb > _EPS and ta_ >= pa and ta_ <= qa:
                        sb = pb + (r - na * (A - pa)) / nb
                    sa, sbb = ta_, sb - r * nb
                    for e in range(2):
                        if not (p_own if e == 0 else q_own):
                            continue
                        ea, eb = (pa, pb) if e == 0 else (qa, qb)
                        dx = ea - A
                        if abs(dx) <= r:
                            cand = eb + math.sqrt(max(r * r - dx * dx, 0.0))
                            if cand > sb:
                                sb, sa, sbb = cand, ea, eb
                    low_best = max(low_best, sb)
                    key = sb - tie
                    if key > low_key:
                        low_key = key
                        best[0], best[1], best[2] = sa, sbb, float(k)
                    continue
                # Sweep: the segment must come within reach of the arc's middle and cross the ring about the pivot.
                w_a, w_b = m_a - pa, m_b - pb
                tt = _clip((w_a * da + w_b * db) / max(l2, _EPS * _EPS), 0.0, 1.0)
                ga, gb = w_a - tt * da, w_b - tt * db
                if ga * ga + gb * gb > reach2:
                    continue
                po_a, po_b, qo_a, qo_b = pa - oa, pb - ob, qa - oa, qb - ob
                if max(po_a * po_a + po_b * po_b, qo_a * qo_a + qo_b * qo_b) < ring_lo2:
                    continue
                if not blocked:
                    # The circle at the start of the sweep overlaps the segment.
                    ga = max(max(min(pa, qa) - start_a, start_a - max(pa, qa)), 0.0)
                    gb = max(max(min(pb, qb) - start_b, start_b - max(pb, qb)), 0.0)
                    if ga * ga + gb * gb < clear2:
                        va, vb = start_a - pa, start_b - pb
                        tt = _clip((va * da + vb * db) / max(l2, _EPS * _EPS), 0.0, 1.0)
                        ga, gb = start_a - pa - tt * da, start_b - pb - tt * db
                        if math.sqrt(ga * ga + gb * gb) < clear:
                            blocked = True
                for e in range(3):
                    if e == 0:
                        # Tangency with the segment's line, the tangency point within the segment (and within the
                        # tangency points of the arc's centres).
                        if not seg_len > _EPS:
                            continue
                        shift = r * na
                        if centre_hi - shift < pa - 2e-12 or centre_lo - shift > qa + 2e-12:
                            continue
                        ratio = (r - (na * (oa - pa) + nb * (ob - pb))) / length
                        if not abs(ratio) <= 1.0:
                            continue
                        root = math.sqrt(max(1.0 - ratio * ratio, 0.0))
                        ux = ratio * na - direction * root * nb
                        uy = ratio * nb + direction * root * na
                        ca = oa + length * ux - r * na
                        if not (ca >= pa - 1e-12 and ca <= qa + 1e-12):
                            continue
                        cb = ob + length * uy - r * nb
                    else:
                        if not (p_own if e == 1 else q_own):
                            continue
                        ca, cb = (pa, pb) if e == 1 else (qa, qb)
                        if (ca - m_a) * (ca - m_a) + (cb - m_b) * (cb - m_b) > reach2:
                            continue
                        dxa, dxb = ca - oa, cb - ob
                        rho2 = dxa * dxa + dxb * dxb
                        if rho2 < ring_lo2 or rho2 > ring_hi2:
                            continue
                        rho = math.sqrt(rho2)
                        cosv = (length * length + rho * rho - r * r) / max(2.0 * length * rho, _EPS)
                        if not (abs(cosv) <= 1.0 and rho > 0.0):
                            continue
                        root = math.sqrt(max(1.0 - cosv * cosv, 0.0))
                        inv_rho = 1.0 / rho
                        ex, ey = dxa * inv_rho, dxb * inv_rho
                        ux = ex * cosv + direction * root * ey
                        uy = ey * cosv - direction * root * ex
                    dot = cu * ux + su * uy
                    cross = direction * (cu * uy - su * ux)
                    denom = abs(dot) + abs(cross)
                    p = cross / denom if denom > 0.0 else 0.0
                    if dot >= 0.0:
                        if cross < 0.0:
                            p = 4.0 + p
                    else:
                        p = 2.0 - p
                    if p > p_best + _PSEUDO_MARGIN:
                        continue
                    p_best = min(p_best, p)
                    if count == pend.shape[0]:
                        t_min, key_min = _flush(pend, count, p_best, t_min, key_min, best)
                        count = 0
                    pend[count, 0], pend[count, 1], pend[count, 2] = p, cross, dot
                    pend[count, 3], pend[count, 4], pend[count, 5], pend[count, 6] = ca, cb, float(k), tie
                    count += 1
    if not use_list:
        c[_C_N], c[_C_MODE], c[_C_SPAN], c[_C_THETA] = float(n_list), float(mode), span, theta
        c[_C_P], c[_C_B], c[_C_ALO], c[_C_AHI], c[_C_MA] = d_side, b_c, box_lo, box_hi, m_a
    if not sweep:
        return low_best, False, False
    t_min, key_min = _flush(pend, count, p_best, t_min, key_min, best)
    found = t_min <= span
    angle = up + direction * (t_min if found else 0.0)
    return angle, found and not blocked, blocked


# ---------------------------------------------------------------------------------------------------- sides
# Per-side solution (sol[side, ...]), as kinematics._SideSolution.
_S_MA, _S_MB, _S_PHIF, _S_PHIR, _S_T1, _S_T2, _S_BA, _S_BB, _S_PA, _S_PB, _S_FA, _S_FB, _S_RA, _S_RB, \
    _S_RCA, _S_RCB, _S_RPL, _S_MCA, _S_MCB, _S_MPL, _S_FCA, _S_FCB, _S_FPL, _S_STATUS = range(24)
_S_WIDTH = 24


def _sweep_pair(hm, tp, g, fr, theta, d_sides, sol, col_a, col_b, length, phi_up, direction, col_phi, use_prev,
                work, out):
    """Both sides' sweeps about (sol[s, col_a], sol[s, col_b]) into ``out[s]`` (angle, found, blocked, contact a,
    b, plane) as ``_SideSolver._sweep``: narrow about the previous angles sol[s, col_phi] when ``use_prev``, both
    sides again over the full range when either narrow search fails."""
    r = g[_G_R]
    span = 2.0 * _SWEEP_HALF
    slot0 = 1 if col_phi == _S_PHIF else 2        # the front or rear sweep's facet list of each side
    retry = True
    if use_prev:
        retry = False
        for s in range(2):
            prev = sol[s, col_phi]
            n_up = prev - direction * _NARROW
            oa, ob = sol[s, col_a], sol[s, col_b]
            lo, hi = _arc_range(oa, length, n_up, prev + direction * _NARROW, r)
            res = _scan(1, hm, tp, g, fr, theta, d_sides[s], lo, hi, oa, ob, length, n_up, direction,
                        2.0 * _NARROW, work.rows, work.tv, work.pend, out[s, 3:], slot0 + 3 * s, work.lists,
                        work.rec)
            out[s, 0], out[s, 1], out[s, 2] = res[0], 1.0 if res[1] else 0.0, 1.0 if res[2] else 0.0
            if not res[1]:
                retry = True
                break
    if retry:
        for s in range(2):
            oa, ob = sol[s, col_a], sol[s, col_b]
            lo, hi = _arc_range(oa, length, phi_up, phi_up + direction * span, r)
            res = _scan(1, hm, tp, g, fr, theta, d_sides[s], lo, hi, oa, ob, length, phi_up, direction, span,
                        work.rows, work.tv, work.pend, out[s, 3:], slot0 + 3 * s, work.lists, work.rec)
            out[s, 0], out[s, 1], out[s, 2] = res[0], 1.0 if res[1] else 0.0, 1.0 if res[2] else 0.0


def _take_sweep(sol, s, sweep, col_phi, col_contact):
    """Side s's sweep result into its solution: the angle and contact, and BLOCKED or NO_CONTACT where the sweep
    started in the ground or found none (unless the side failed before). Returns the angle."""
    if sol[s, _S_STATUS] == _OK:
        if sweep[s, 2] != 0.0:
            sol[s, _S_STATUS] = float(_BLOCKED)
        elif sweep[s, 1] == 0.0:
            sol[s, _S_STATUS] = float(_NO_CONTACT)
    sol[s, col_phi] = sweep[s, 0]
    sol[s, col_contact], sol[s, col_contact + 1], sol[s, col_contact + 2] = sweep[s, 3], sweep[s, 4], sweep[s, 5]
    return sweep[s, 0]


def _solve_sides(hm, tp, g, fr, theta, d, a_right, a_left, use_prev, work, sol, sweep):
    """Planar linkage solution of both sides for a roll (in ``fr``) and right plane offset ``d``, as
    ``_SideSolver.solve``; ``use_prev``: narrow sweeps about the angles already in ``sol``."""
    r = g[_G_R]
    d_sides = (d, d + g[_G_TRACK])
    for s in range(2):
        a_mid = a_right if s == 0 else a_left
        res = _scan(0, hm, tp, g, fr, theta, d_sides[s], a_mid - r, a_mid + r, a_mid, 0.0, 0.0, 0.0, 0.0, 0.0,
                    work.rows, work.tv, work.pend, sweep[s, 3:], 3 * s, work.lists, work.rec)
        mb = res[0]
        status = _OK
        if not math.isfinite(mb):
            status = _NO_CONTACT
            mb = 0.0
        sol[s, _S_MA], sol[s, _S_MB] = a_mid, mb
        sol[s, _S_MCA], sol[s, _S_MCB], sol[s, _S_MPL] = sweep[s, 3], sweep[s, 4], sweep[s, 5]
        sol[s, _S_STATUS] = float(status)
    # Front wheel: the bogie turned about the middle wheel (2-10).
    up_f = (g[_G_T2NOM] + g[_G_BOGIE_PHI0]) + _SWEEP_HALF
    _sweep_pair(hm, tp, g, fr, theta, d_sides, sol, _S_MA, _S_MB, g[_G_BOGIE_LEN], up_f, -1.0, _S_PHIF, use_prev,
                work, sweep)
    for s in range(2):
        phi_f = _take_sweep(sol, s, sweep, _S_PHIF, _S_FCA)
        theta2 = phi_f - g[_G_BOGIE_PHI0]
        sol[s, _S_T2] = theta2
        sol[s, _S_BA] = sol[s, _S_MA] + g[_G_L3] * math.cos(theta2)
        sol[s, _S_BB] = sol[s, _S_MB] + g[_G_L3] * math.sin(theta2)
    # Rear wheel: the rocker turned about the bogie pivot (2-11).
    up_r = (g[_G_T1NOM] + g[_G_ROCKER_PHI0]) - _SWEEP_HALF
    _sweep_pair(hm, tp, g, fr, theta, d_sides, sol, _S_BA, _S_BB, g[_G_ROCKER_LEN], up_r, 1.0, _S_PHIR, use_prev,
                work, sweep)
    for s in range(2):
        phi_r = _take_sweep(sol, s, sweep, _S_PHIR, _S_RCA)
        theta1 = phi_r - g[_G_ROCKER_PHI0]
        sol[s, _S_T1] = theta1
        ba, bb = sol[s, _S_BA], sol[s, _S_BB]
        sol[s, _S_PA] = ba + g[_G_L2] * math.cos(theta1 + g[_G_ALPHA])
        sol[s, _S_PB] = bb + g[_G_L2] * math.sin(theta1 + g[_G_ALPHA])
        sol[s, _S_FA] = sol[s, _S_MA] + g[_G_BOGIE_LEN] * math.cos(sol[s, _S_PHIF])
        sol[s, _S_FB] = sol[s, _S_MB] + g[_G_BOGIE_LEN] * math.sin(sol[s, _S_PHIF])
        sol[s, _S_RA] = ba + g[_G_ROCKER_LEN] * math.cos(phi_r)
        sol[s, _S_RB] = bb + g[_G_ROCKER_LEN] * math.sin(phi_r)


# ---------------------------------------------------------------------------------------------------- closure
#: Scratch arrays of a kernel call: the vertex rows of a window, the facets a scan searches, pending sweep
#: candidates, and the facet lists of the six query slots with their records.
_Work = collections.namedtuple("_Work", "rows tv pend lists rec")


def _solve3(m, f, out):
    """m x = f for one 3 x 3 system by Cramer's rule (``kinematics._solve3``) into ``out``; returns det."""
    a, b, c = m[0, 0], m[0, 1], m[0, 2]
    d, e, g = m[1, 0], m[1, 1], m[1, 2]
    h, i, k = m[2, 0], m[2, 1], m[2, 2]
    co0 = e * k - g * i
    co1 = g * h - d * k
    co2 = d * i - e * h
    det = a * co0 + b * co1 + c * co2
    inv = 1.0 / (det if det != 0.0 else 1.0)
    f0, f1, f2 = f[0], f[1], f[2]
    out[0] = (co0 * f0 + (c * i - b * k) * f1 + (b * g - c * e) * f2) * inv
    out[1] = (co1 * f0 + (a * k - c * h) * f1 + (c * d - a * g) * f2) * inv
    out[2] = (co2 * f0 + (b * h - a * i) * f1 + (a * e - b * d) * f2) * inv
    return det


def _frames(yaw, roll, fr):
    fr[0], fr[1], fr[2], fr[3] = math.cos(yaw), math.sin(yaw), math.cos(roll), math.sin(roll)


def _footprint_inside(tp, g, x, y, yaw):
    """Whether the flat-ground footprint of every wheel lies on the map (``kinematics._nominal_footprint_inside``)."""
    r, half, track = g[_G_R], g[_G_HALF], g[_G_TRACK]
    hx, hy = math.cos(yaw), math.sin(yaw)
    lx, ly = -math.sin(yaw), math.cos(yaw)
    for ia in range(4):
        a = (g[_G_REAR_A] - r, g[_G_FRONT_A] + r, -r, r)[ia]
        for il in range(4):
            lateral = (-half, half, track - half, track + half)[il]
            px = (x + a * hx) + lateral * lx
            py = (y + a * hy) + lateral * ly
            if not _inside(tp, px, py):
                return False
    return True


# Float outputs of one pose (out_f[i, ...]) and integer ones (out_i[i, ...]).
_O_BODY, _O_ROLL, _O_PITCH, _O_JOINT, _O_SUSP, _O_PIVOTS, _O_CENTERS, _O_CONTACTS, _O_CNORMALS, _O_GNORMALS, \
    _O_CANGLES, _O_ROT, _O_RESIDUAL, _O_STATE = 0, 3, 4, 5, 9, 13, 25, 43, 61, 79, 97, 103, 112, 113
N_FLOAT = 129
_I_CIRCLE, _I_ITER, _I_STATUS = 0, 6, 7
N_INT = 8
#: Column of the pose's PostureStatus in the integer block of :func:`solve`.
STATUS_COLUMN = _I_STATUS


def _point(of, at, a, b, dd, fr):
    """a x'' + dd y'' + b z'' into of[at:at + 3] (``kinematics._assemble_values``' ``point``)."""
    cy, sy, cr, sr = fr[0], fr[1], fr[2], fr[3]
    of[at] = a * cy + dd * (-sy * cr) + b * (sy * sr)
    of[at + 1] = a * sy + dd * (cy * cr) + b * (-cy * sr)
    of[at + 2] = a * 0.0 + dd * sr + b * cr


def _assemble(hm, tp, g, yaw, theta, d, sol, status, residual, iterations, fr, of, oi):
    """The posture of one pose from its side solutions, as ``kinematics._assemble_values``."""
    _frames(yaw, theta, fr)
    cy, sy, cr, sr = fr[0], fr[1], fr[2], fr[3]
    r, half, track = g[_G_R], g[_G_HALF], g[_G_TRACK]
    t1nom, t2nom = g[_G_T1NOM], g[_G_T2NOM]
    pitch = t1nom - (sol[0, _S_T1] + sol[1, _S_T1]) / 2.0
    limit = False
    for s in range(2):
        of[_O_JOINT + 2 * s] = sol[s, _S_T1]
        of[_O_JOINT + 2 * s + 1] = sol[s, _S_T2]
        rocker_rel = (sol[s, _S_T1] - t1nom) + pitch
        bogie_rel = (sol[s, _S_T2] - t2nom) - (sol[s, _S_T1] - t1nom)
        of[_O_SUSP + 2 * s] = rocker_rel
        of[_O_SUSP + 2 * s + 1] = bogie_rel
        if abs(rocker_rel) > g[_G_ROCKER_LIM] or abs(bogie_rel) > g[_G_BOGIE_LIM]:
            limit = True
    if status == _OK and limit:
        status = _JOINT_LIMIT
    inside = True
    for s in range(2):
        dd = d if s == 0 else d + track
        _point(of, _O_PIVOTS + 6 * s, sol[s, _S_PA], sol[s, _S_PB], dd, fr)
        _point(of, _O_PIVOTS + 6 * s + 3, sol[s, _S_BA], sol[s, _S_BB], dd, fr)
        for pos in range(3):
            k = 3 * s + pos
            wa, wb = (sol[s, _S_RA], sol[s, _S_RB]) if pos == 0 else (
                (sol[s, _S_MA], sol[s, _S_MB]) if pos == 1 else (sol[s, _S_FA], sol[s, _S_FB]))
            base = _S_RCA if pos == 0 else (_S_MCA if pos == 1 else _S_FCA)
            ca, cb, plane = sol[s, base], sol[s, base + 1], int(sol[s, base + 2])
            _point(of, _O_CENTERS + 3 * k, wa, wb, dd, fr)
            off = -half if plane == 0 else (0.0 if plane == 1 else half)
            _point(of, _O_CONTACTS + 3 * k, ca, cb, dd + off, fr)
            na, nb = wa - ca, wb - cb
            norm = math.hypot(na, nb)
            if not norm > _EPS:
                norm = 1.0
            na, nb = na / norm, nb / norm
            of[_O_CNORMALS + 3 * k] = na * cy + nb * (sy * sr)
            of[_O_CNORMALS + 3 * k + 1] = na * sy + nb * (-cy * sr)
            of[_O_CNORMALS + 3 * k + 2] = na * 0.0 + nb * cr
            of[_O_CANGLES + k] = math.atan2(-na, nb)
            oi[_I_CIRCLE + k] = plane
            if not _inside(tp, of[_O_CONTACTS + 3 * k], of[_O_CONTACTS + 3 * k + 1]):
                inside = False
            # The circles' extreme points along x'' must lie on the map.
            for e in range(2):
                da = -r if e == 0 else r
                for q in range(3):
                    lateral = -half if q == 0 else (0.0 if q == 1 else half)
                    px = (of[_O_CENTERS + 3 * k] + da * cy) + lateral * (-sy * cr)
                    py = (of[_O_CENTERS + 3 * k + 1] + da * sy) + lateral * (cy * cr)
                    if not _inside(tp, px, py):
                        inside = False
    if status == _OK and not inside:
        status = _OFF_MAP
    ok = status == _OK
    for k in range(6):
        if ok:
            _facet_normal(hm, tp, of[_O_CONTACTS + 3 * k], of[_O_CONTACTS + 3 * k + 1], of, _O_GNORMALS + 3 * k)
        else:
            _facet_normal(hm, tp, tp[_T_X0], tp[_T_Y0], of, _O_GNORMALS + 3 * k)
    # Rotation Rz(yaw) Rx(roll) Ry(pitch) (kinematics.rotation_matrix).
    cp, sp = math.cos(pitch), math.sin(pitch)
    xpp = (cy, sy, 0.0)
    ypp = (-sy * cr, cy * cr, sr)
    zpp = (sy * sr, -cy * sr, cr)
    for i in range(3):
        of[_O_ROT + 3 * i] = cp * xpp[i] - sp * zpp[i]
        of[_O_ROT + 3 * i + 1] = ypp[i]
        of[_O_ROT + 3 * i + 2] = sp * xpp[i] + cp * zpp[i]
    for c in range(3):
        of[_O_BODY + c] = (of[_O_PIVOTS + c] + of[_O_PIVOTS + 6 + c]) / 2.0
    of[_O_ROLL] = theta
    of[_O_PITCH] = pitch
    of[_O_RESIDUAL] = residual
    oi[_I_ITER] = iterations
    oi[_I_STATUS] = status
    if not ok:
        for c in range(_O_STATE):
            of[c] = math.nan


def _solve_pose(hm, tp, g, x, y, yaw, tol, max_iter, init, of, oi, work, sol, sweep, fr, jac, jac_now, u_prev,
                f_prev, f_now, u_now, step):
    """One pose, as ``kinematics._solve_chunk`` does for each of its poses; ``init`` (N_STATE,) holds a warm start
    (NaN: not given)."""
    r, w = g[_G_R], g[_G_TRACK]
    inside = _inside(tp, x, y)
    status = _OK if inside else _OFF_MAP
    xs = x if inside else tp[_T_X0]
    ys = y if inside else tp[_T_Y0]
    cy, sy = math.cos(yaw), math.sin(yaw)
    # Roll estimate (2-17) from the ground under the flat-ground footprint of each side's three wheels.
    z_r = 0.0
    sum_r = sum_l = 0.0
    for k in range(3):
        along = g[_G_REAR_A] if k == 0 else (0.0 if k == 1 else g[_G_FRONT_A])
        fx, fy = xs + along * cy, ys + along * sy
        zr = _height(hm, tp, _clip(fx, tp[_T_X0], tp[_T_XMAX]), _clip(fy, tp[_T_Y0], tp[_T_YMAX]))
        zl = _height(hm, tp, _clip(fx - w * sy, tp[_T_X0], tp[_T_XMAX]), _clip(fy + w * cy, tp[_T_Y0], tp[_T_YMAX]))
        sum_r += zr
        sum_l += zl
        if k == 1:
            z_r = zr
    theta = math.atan2(sum_l / 3.0 - sum_r / 3.0, w)
    a_in = xs * cy + ys * sy
    eta_in = -xs * sy + ys * cy
    d = eta_in * math.cos(theta) + (z_r + r) * math.sin(theta)
    a_left = a_in
    if math.isfinite(init[0]):
        theta = init[0]
    if math.isfinite(init[1]):
        d = init[1]
    if math.isfinite(init[2]):
        a_left = init[2]
    warm = True
    for k in range(3, 7):
        warm = warm and math.isfinite(init[k])
    warm_jac = True
    for k in range(7, N_STATE):
        warm_jac = warm_jac and math.isfinite(init[k])
    sol[:, :] = 0.0
    work.rec[:, _C_N] = -1.0
    if warm:
        sol[0, _S_PHIF], sol[1, _S_PHIF], sol[0, _S_PHIR], sol[1, _S_PHIR] = init[3], init[4], init[5], init[6]
    residual = math.inf
    iterations = 0
    side_status = _OK
    have_jac = False
    worse = False
    for it in range(max_iter if inside else 0):
        _frames(yaw, theta, fr)
        cr, sr = fr[2], fr[3]
        _solve_sides(hm, tp, g, fr, theta, d, a_in, a_left, warm or it > 0, work, sol, sweep)
        e_a = sol[1, _S_PA] - sol[0, _S_PA]
        e_b = sol[1, _S_PB] - sol[0, _S_PB]
        e_eta = d * cr - sol[0, _S_MB] * sr - eta_in
        res = max(max(abs(e_a), abs(e_b)), abs(e_eta))
        if e_a != e_a or e_b != e_b or e_eta != e_eta:
            res = math.nan
        residual = res
        iterations = it + 1
        side_status = int(max(sol[0, _S_STATUS], sol[1, _S_STATUS]))
        if res < tol or side_status != _OK:
            break
        # Broyden's method from diag(1, -track, cos(roll)), reset whenever a step fails to reduce |F|.
        f_now[0], f_now[1], f_now[2] = e_a, e_b, e_eta
        u_now[0], u_now[1], u_now[2] = a_left, theta, d
        if have_jac:
            du0, du1, du2 = u_now[0] - u_prev[0], u_now[1] - u_prev[1], u_now[2] - u_prev[2]
            denom = du0 * du0 + du1 * du1 + du2 * du2
            scale = 1.0 / max(denom, 1e-30) if denom > 1e-30 else 0.0
            for i in range(3):
                upd = (f_now[i] - f_prev[i]) - (jac[i, 0] * du0 + jac[i, 1] * du1 + jac[i, 2] * du2)
                jac_now[i, 0] = jac[i, 0] + upd * du0 * scale
                jac_now[i, 1] = jac[i, 1] + upd * du1 * scale
                jac_now[i, 2] = jac[i, 2] + upd * du2 * scale
            worse = max(max(abs(f_now[0]), abs(f_now[1])), abs(f_now[2])) > 0.9 * max(
                max(abs(f_prev[0]), abs(f_prev[1])), abs(f_prev[2]))
        if not have_jac and warm_jac:
            # A warm start's first step uses the Jacobian estimate the nearby solution ended with.
            for i in range(9):
                jac_now[i // 3, i % 3] = init[7 + i]
        elif not have_jac or worse:
            jac_now[:, :] = 0.0
            jac_now[0, 0], jac_now[1, 1], jac_now[2, 2] = 1.0, -w, cr
        det = _solve3(jac_now, f_now, step)
        if not abs(det) > 1e-6 * w:
            jac_now[:, :] = 0.0
            jac_now[0, 0], jac_now[1, 1], jac_now[2, 2] = 1.0, -w, cr
            _solve3(jac_now, f_now, step)
        jac[:, :] = jac_now
        u_prev[:] = u_now
        f_prev[:] = f_now
        have_jac = True
        a_left += _clip(-step[0], -r, r)
        theta += _clip(-step[1], -0.2, 0.2)
        d += _clip(-step[2], -r, r)
    # Statuses: a failure where the flat-ground footprint leaves the map is reported off the map.
    if status == _OK:
        status = side_status
    if status != _OK and not _footprint_inside(tp, g, xs, ys, yaw):
        status = _OFF_MAP
    if status == _OK and not residual <= tol:
        status = _NOT_CONVERGED
    _assemble(hm, tp, g, yaw, theta, d, sol, status, residual, iterations, fr, of, oi)
    of[_O_STATE], of[_O_STATE + 1], of[_O_STATE + 2] = theta, d, sol[1, _S_MA]
    of[_O_STATE + 3], of[_O_STATE + 4] = sol[0, _S_PHIF], sol[1, _S_PHIF]
    of[_O_STATE + 5], of[_O_STATE + 6] = sol[0, _S_PHIR], sol[1, _S_PHIR]
    for i in range(9):
        of[_O_STATE + 7 + i] = jac[i // 3, i % 3] if have_jac else init[7 + i]


def solve_batch(hm, tp, g, x, y, yaw, tol, max_iter, init, out_f, out_i):
    """Solve the poses (x, y, yaw) (N,) into out_f (N, N_FLOAT) and out_i (N, N_INT); ``init`` (N, N_STATE) or
    (0, N_STATE) holds warm starts (NaN: not given)."""
    work = _Work(np.empty((6, hm.shape[1] + 1)), np.empty((_BLOCK, 10)), np.empty((32, 7)),
                 np.empty((6, _LIST_CAP), dtype=np.int64), np.full((6, _C_WIDTH), -1.0))
    sol = np.zeros((2, _S_WIDTH))
    sweep = np.zeros((2, 6))
    fr = np.zeros(4)
    jac = np.zeros((3, 3))
    jac_now = np.zeros((3, 3))
    vec = np.zeros((5, 3))
    none = np.full(N_STATE, np.nan)
    for i in range(x.shape[0]):
        start = init[i] if init.shape[0] > 0 else none
        _solve_pose(hm, tp, g, x[i], y[i], yaw[i], tol, max_iter, start, out_f[i], out_i[i], work, sol, sweep, fr,
                    jac, jac_now, vec[0], vec[1], vec[2], vec[3], vec[4])


# ---------------------------------------------------------------------------------------------------- compiling
_FUNCTIONS = ("_height", "_inside", "_clip", "_facet_normal", "_window", "_eta_range", "_arc_range", "_row_values",
              "_crossing", "_flush", "_vertex", "_region", "_list_valid", "_scan", "_sweep_pair", "_take_sweep",
              "_solve_sides", "_solve3", "_frames", "_footprint_inside", "_point", "_assemble", "_solve_pose",
              "solve_batch")
_state: dict = {}


def compiled():
    """The numba-compiled :func:`solve_batch`, or None when disabled or when numba is missing or cannot compile it
    (:func:`rover_model.jit.compile_kernel`); compiled or loaded from numba's cache once per process."""
    if "kernel" not in _state:
        _state["kernel"] = jit.compile_kernel(globals(), _FUNCTIONS, "solve_batch", _warm_up,
                                              "the compiled exact-contact kernel")
    return _state["kernel"]


def _warm_up(kernel) -> None:
    """Compile (or load) the kernel for the argument types the callers pass, on a flat 3 x 3 grid."""
    hm = np.zeros((3, 3))
    hm.setflags(write=False)                       # as Terrain.heights_m
    tp = np.array([0.0, 0.0, 1.0, -1e-9, 1e-9, 2.0, 2.0])
    g = np.array([0.05, 0.01, 0.1, 0.1, 0.5, 0.1, 0.0, 0.1, 3.0, 0.5, 0.0, 0.3, -0.2, 0.2, 1.0, 1.0])
    one = np.ones(1)
    kernel(hm, tp, g, one, one, one * 0.0, 1e-9, 2, np.zeros((0, N_STATE)), np.zeros((1, N_FLOAT)),
           np.zeros((1, N_INT), dtype=np.int64))


# ---------------------------------------------------------------------------------------------------- callers
_TERRAINS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_GEOMETRIES: dict = {}


def _inputs(terrain, geometry, side_geometry):
    tp = _TERRAINS.get(terrain)
    if tp is None:
        tp = _TERRAINS[terrain] = terrain_vector(terrain)
    g = _GEOMETRIES.get(geometry)
    if g is None:
        if len(_GEOMETRIES) > 64:
            _GEOMETRIES.clear()
        g = _GEOMETRIES[geometry] = geometry_vector(side_geometry(geometry), geometry)
    return tp, g


def solve(kernel, terrain, geometry, side_geometry, x, y, yaw, tolerance_m, max_iterations, init=None):
    """Run the kernel on poses (x, y, yaw) (N,) (C-contiguous float64) of a geometry (``side_geometry``: the
    function giving its ``kinematics._SideGeometry``); ``init`` (N, N_STATE) warm starts, NaN where not given.
    Returns the raw blocks (out_f (N, N_FLOAT), out_i (N, N_INT)) of :func:`fields`."""
    tp, g = _inputs(terrain, geometry, side_geometry)
    n = x.shape[0]
    out_f = np.empty((n, N_FLOAT))
    out_i = np.empty((n, N_INT), dtype=np.int64)
    start = _NO_INIT if init is None else np.ascontiguousarray(init, dtype=np.float64)
    kernel(terrain.heights_m, tp, g, x, y, yaw, float(tolerance_m), int(max_iterations), start, out_f, out_i)
    return out_f, out_i


_NO_INIT = np.zeros((0, N_STATE))


def fields(out_f, out_i) -> dict:
    """The posture fields (``kinematics._BATCH_FIELDS`` and ``status``) of the blocks of :func:`solve` as views
    with a leading pose axis, and the closure state ``_state`` (N, N_STATE)."""
    n = out_f.shape[0]
    f = out_f
    return dict(
        body_position_m=f[:, _O_BODY:_O_BODY + 3], roll_rad=f[:, _O_ROLL], pitch_rad=f[:, _O_PITCH],
        joint_angles_rad=f[:, _O_JOINT:_O_JOINT + 4], suspension_angles_rad=f[:, _O_SUSP:_O_SUSP + 4],
        pivot_positions_m=f[:, _O_PIVOTS:_O_PIVOTS + 12].reshape(n, 4, 3),
        wheel_centers_m=f[:, _O_CENTERS:_O_CENTERS + 18].reshape(n, 6, 3),
        contact_points_m=f[:, _O_CONTACTS:_O_CONTACTS + 18].reshape(n, 6, 3),
        contact_normals=f[:, _O_CNORMALS:_O_CNORMALS + 18].reshape(n, 6, 3),
        ground_normals=f[:, _O_GNORMALS:_O_GNORMALS + 18].reshape(n, 6, 3),
        contact_angles_rad=f[:, _O_CANGLES:_O_CANGLES + 6], contact_circle=out_i[:, _I_CIRCLE:_I_CIRCLE + 6],
        rotation=f[:, _O_ROT:_O_ROT + 9].reshape(n, 3, 3), residual_m=f[:, _O_RESIDUAL],
        iterations=out_i[:, _I_ITER], status=out_i[:, _I_STATUS], _state=f[:, _O_STATE:_O_STATE + N_STATE])


def posture_values(out_f, out_i) -> dict:
    """The ``Posture`` fields of the first pose of the blocks of :func:`solve` (views), with ``closure_state``."""
    f, i = out_f[0], out_i[0]
    return dict(
        body_position_m=f[_O_BODY:_O_BODY + 3], roll_rad=float(f[_O_ROLL]), pitch_rad=float(f[_O_PITCH]),
        joint_angles_rad=f[_O_JOINT:_O_JOINT + 4], suspension_angles_rad=f[_O_SUSP:_O_SUSP + 4],
        pivot_positions_m=f[_O_PIVOTS:_O_PIVOTS + 12].reshape(4, 3),
        wheel_centers_m=f[_O_CENTERS:_O_CENTERS + 18].reshape(6, 3),
        contact_points_m=f[_O_CONTACTS:_O_CONTACTS + 18].reshape(6, 3),
        contact_normals=f[_O_CNORMALS:_O_CNORMALS + 18].reshape(6, 3),
        ground_normals=f[_O_GNORMALS:_O_GNORMALS + 18].reshape(6, 3),
        contact_angles_rad=f[_O_CANGLES:_O_CANGLES + 6], contact_circle=i[_I_CIRCLE:_I_CIRCLE + 6],
        rotation=f[_O_ROT:_O_ROT + 9].reshape(3, 3), residual_m=float(f[_O_RESIDUAL]), iterations=int(i[_I_ITER]),
        closure_state=f[_O_STATE:_O_STATE + N_STATE])
