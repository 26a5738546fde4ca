"""Three-dimensional inverse kinematics of a rocker-bogie rover on a terrain grid (thesis 2.4).

Problem (2.4.5): given the map position (x, y) of the right middle wheel's centre and the heading psi, find the
posture in which all six wheels touch the ground: the roll theta, the rocker and bogie angles Theta1..Theta4 (the
pitch follows from the differential, 2-8), the body position and every wheel centre and contact.

Frames (2.4.1, REP 103). The map frame is x east, y north, z up. ``R'`` is the map frame turned by the yaw psi about
z; ``R''`` is ``R'`` rolled by theta about x' (positive roll lifts the left side, REP 103's right-hand rule); the
body frame is ``R''`` pitched by phi about y'' (positive pitch lowers the nose). So ``R_body = Rz(psi) Rx(theta)
Ry(phi)``: the Euler order of the thesis (yaw, roll, pitch), with REP 103's signs. The thesis measures the link
angles Theta1..Theta4 counter-clockwise from x'' to z'' (nose-up positive); they are reported in that convention,
and ``pitch = gamma - (Theta1 + Theta3) / 2`` (2-8 with REP 103's sign).

The rocker-body pivot axis is the body's y axis, which is y'' whatever the pitch; every rocker and bogie joint
axis is parallel to it. Each side of the rover is therefore exactly a planar linkage in a plane normal to y''
(the right side at offset ``d`` along y'', the left side at ``d + track``), and the kinematics of 2.4.5 is exact in
3-D, not an approximation: positions in a side plane are written (a, b) along (x'', z'').

Contact model (2.4.4). Each wheel is a rigid cylinder of the effective radius, represented, as in the thesis, by
three circles across its width (at -w/2, 0, +w/2 along its axle); each circle lies in a plane normal to y''. The
terrain is the piecewise-planar surface of :class:`~rover_model.terrain.Terrain`; its intersection with a circle's
plane is a polyline (one segment per triangular facet the plane crosses). A circle touches the ground when it
rests on that polyline without crossing it: against a facet's plane (the thesis's "ground as a local plane" of
figure 2-11, case 2) when the tangency point lies inside the facet, or on the facets' common edge (a polyline
vertex) at a crest or a step edge. A wheel's altitude is the highest of its three circles' (figure 2-12). Two
contact models are offered:

* ``contact="exact"`` (default): every facet under a circle is considered, so a wheel rests on the highest local
  plane or edge it meets and never sinks into a neighbouring facet (the base of a step, a bump beside the contact).
* ``contact="plane"``: the thesis's single local plane per circle (2-5 to 2-7): the plane of the facet under the
  point one radius below the circle's centre. It is many times faster (a planner's mode); it is exact on uniform
  slopes and facet interiors, and where the ground bends under a wheel it may leave the rim slightly inside a
  neighbouring facet (the thesis's accepted approximation for ground whose "characteristic length is larger than
  the rover's", 2.4.6). Its wheel heights jump where a centre crosses a facet edge, so the closure may cycle
  between two facets with no exact solution: it is then accepted within ``PLANE_RESOLUTION_FRACTION`` of the
  wheel diameter, and beyond that the pose is solved by the exact model (``PostureBatch.exact_fallback``).

Solving method (2.4.6). As in the thesis, the roll is first estimated from the ground under the two sides
(2-17, here the mean height under each side's three wheels); the right middle wheel is lowered onto the ground (2-9); the bogie is turned about the middle wheel until
the front wheel touches (2-10), then the rocker about the bogie pivot until the rear wheel touches (2-11); the left
side is solved the same way from its middle wheel. Each of these one-dimensional searches is done in closed form:
for a circle moving on a line or turning about a point, the first contact with each polyline segment or vertex is
the root of a sinusoid, and the earliest one over all features is the contact, so convergence is guaranteed
(the property the thesis sought with bisection) and exact to rounding. The two sides' rocker-body pivots must then
coincide (the body is rigid): their mismatch along z'' is removed by the roll correction of 2-18, their mismatch
along x'' by sliding the left middle wheel, and the right middle wheel's horizontal position is kept on the asked
point; these three corrections are iterated together (Broyden's method from the Jacobian estimate that the
thesis's correction and a rigid slide imply) until every closure residual is below ``tolerance_m``.
``residual_m`` reports the largest one.

The exact model runs as compiled code (:mod:`rover_model.contact_kernel`), pose by pose as the numpy functions
below do it, which stay as the reference (``ROVER_MODEL_COMPILED=0``, :mod:`rover_model.jit`).

Wheel order everywhere: rear right, middle right, front right, rear left, middle left, front left.
Pivot order: right rocker-body pivot, right bogie pivot, left rocker-body pivot, left bogie pivot.
"""

from __future__ import annotations

import enum
import math
import weakref
from dataclasses import dataclass, field, replace

import numpy as np

from rover_model import contact_kernel, validation
from rover_model.errors import OffMapError, PostureError
from rover_model.geometry import RoverGeometry
from rover_model.terrain import Terrain

__all__ = ["Posture", "PostureBatch", "PostureStatus", "solve_posture", "solve_posture_batch",
           "WHEEL_NAMES", "SUSPENSION_NAMES", "rotation_matrix", "quaternion_xyzw"]

WHEEL_NAMES = ("rear_right", "middle_right", "front_right", "rear_left", "middle_left", "front_left")
#: Suspension joints in the order of ``Posture.suspension_angles_rad`` (the thesis's Theta1..Theta4): right rocker,
#: right bogie, left rocker, left bogie; also the rover's ROS joint names.
SUSPENSION_NAMES = ("rocker_right", "bogie_right", "rocker_left", "bogie_left")

#: Half-range of the search of the front wheel about the middle wheel and of the rear wheel about the bogie
#: pivot, measured from their flat-ground directions, rad.
SWEEP_HALF_RANGE_RAD = math.radians(75.0)
_EPS = 1e-12
# Tie-break margins: circles whose contacts agree this closely count as touching together.
_TIE_M = 1e-12
_TIE_RAD = 1e-12
#: With ``contact="plane"``, a closure residual below this fraction of the wheel diameter is accepted when the
#: iteration cycles between facets (the single-plane model has no exact solution there).
PLANE_RESOLUTION_FRACTION = 2e-4
#: Default closure tolerance of each contact model, m.
DEFAULT_TOLERANCE_M = {"exact": 1e-9, "plane": 1e-7}
#: Default number of poses solved together by each contact model.
DEFAULT_CHUNK = {"exact": 2048, "plane": 8192}


class PostureStatus(enum.IntEnum):
    """Outcome of one posture solution."""

    OK = 0
    OFF_MAP = 1          #: a wheel's footprint leaves the terrain map
    NO_CONTACT = 2       #: a wheel cannot reach the ground within the linkage's range
    BLOCKED = 3          #: the terrain is in the way of a wheel even at the top of its range
    JOINT_LIMIT = 4      #: a rocker or bogie would have to turn beyond the geometry's limits
    NOT_CONVERGED = 5    #: the closure iteration did not reach the tolerance


_STATUS_TEXT = {
    PostureStatus.OFF_MAP: "a wheel's footprint leaves the terrain map",
    PostureStatus.NO_CONTACT: "a wheel cannot reach the ground within the range of its rocker or bogie",
    PostureStatus.BLOCKED: "the terrain blocks a wheel at every rocker/bogie angle",
    PostureStatus.JOINT_LIMIT: "a rocker or bogie would turn beyond the geometry's joint limits",
    PostureStatus.NOT_CONVERGED: "the two sides' closure did not converge",
}


# ---------------------------------------------------------------------------------------------------- rotations
def rotation_matrix(yaw_rad, roll_rad, pitch_rad) -> np.ndarray:
    """Body-to-map rotation ``Rz(yaw) Rx(roll) Ry(pitch)``, shape (..., 3, 3)."""
    yaw, roll, pitch = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (yaw_rad, roll_rad, pitch_rad)))
    cy, sy, cr, sr, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    r = np.empty(yaw.shape + (3, 3))
    # Columns: x_body, y_body = y'', z_body.
    xpp = np.stack([cy, sy, np.zeros_like(cy)], -1)
    ypp = np.stack([-sy * cr, cy * cr, sr], -1)
    zpp = np.stack([sy * sr, -cy * sr, cr], -1)
    r[..., :, 0] = cp[..., None] * xpp - sp[..., None] * zpp
    r[..., :, 1] = ypp
    r[..., :, 2] = sp[..., None] * xpp + cp[..., None] * zpp
    return r


def quaternion_xyzw(rotation) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix, shape (..., 4), with w >= 0."""
    m = np.asarray(rotation, dtype=float)
    if m.shape[-2:] == (3, 3) and m.size == 9 and np.isfinite(m).all():
        return _quaternion_xyzw_one(m.reshape(3, 3).tolist()).reshape(m.shape[:-2] + (4,))
    w = np.sqrt(np.maximum(0.0, 1.0 + m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2])) / 2.0
    x = np.sqrt(np.maximum(0.0, 1.0 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2])) / 2.0
    y = np.sqrt(np.maximum(0.0, 1.0 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2])) / 2.0
    z = np.sqrt(np.maximum(0.0, 1.0 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2])) / 2.0
    x = np.copysign(x, m[..., 2, 1] - m[..., 1, 2])
    y = np.copysign(y, m[..., 0, 2] - m[..., 2, 0])
    z = np.copysign(z, m[..., 1, 0] - m[..., 0, 1])
    q = np.stack([x, y, z, w], -1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _quaternion_xyzw_one(m) -> np.ndarray:
    """:func:`quaternion_xyzw` of one rotation given as nested lists (the same arithmetic with Python floats)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    w = math.sqrt(max(0.0, 1.0 + m00 + m11 + m22)) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + m00 - m11 - m22)) / 2.0, m21 - m12)
    y = math.copysign(math.sqrt(max(0.0, 1.0 - m00 + m11 - m22)) / 2.0, m02 - m20)
    z = math.copysign(math.sqrt(max(0.0, 1.0 - m00 - m11 + m22)) / 2.0, m10 - m01)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return np.array([x / norm, y / norm, z / norm, w / norm])


# ---------------------------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Posture:
    """The posture of the rover at one pose (all positions in the map frame, metres).

    Attributes
    ----------
    x_m, y_m, yaw_rad : float
        The asked pose: right middle wheel centre (x, y) and heading.
    body_position_m : ndarray (3,)
        Body centre (midpoint of the rocker-body pivots).
    roll_rad, pitch_rad : float
        Roll and pitch (REP 103 signs; Euler order yaw-roll-pitch, see the module docstring).
    joint_angles_rad : ndarray (4,)
        Theta1..Theta4 of the thesis (right rocker, right bogie, left rocker, left bogie), absolute in-plane
        angles in R''.
    suspension_angles_rad : ndarray (4,)
        Joint positions relative to the flat-ground configuration: right rocker relative to the body, right bogie
        relative to its rocker, left rocker, left bogie (zero on flat ground; positive = counter-clockwise seen
        from the rover's left, i.e. about +y).
    pivot_positions_m : ndarray (4, 3)
        Right rocker-body pivot, right bogie pivot, left rocker-body pivot, left bogie pivot.
    wheel_centers_m, contact_points_m : ndarray (6, 3)
        Wheel centres (on the wheel's mid-plane) and contact points (on the touching circle).
    contact_normals : ndarray (6, 3)
        Unit normal of each contact in its wheel plane (from the contact point to the circle's centre): the
        direction of the normal force of the planar model.
    ground_normals : ndarray (6, 3)
        Unit upward normal of the terrain facet at each contact point.
    contact_angles_rad : ndarray (6,)
        Ground angle alpha_i of the planar analysis (3.3): the contact tangent's angle from x'' in the side plane.
    contact_circle : ndarray (6,) int
        Which of the three circles touches: 0 at -w/2 (towards the rover's right), 1 mid-plane, 2 at +w/2.
    rotation : ndarray (3, 3)
        Body-to-map rotation.
    residual_m : float
        Largest closure residual of the solution, m.
    iterations : int
        Closure iterations used.
    terrain_fingerprint : str
        Fingerprint of the terrain the posture was solved on.
    closure_state : ndarray or None
        What a warm start from this posture reuses (:func:`solve_posture`'s ``previous``): the closure unknowns,
        the sweep angles and the last Jacobian estimate (:data:`rover_model.contact_kernel.N_STATE` values);
        None when not kept.
    """

    x_m: float
    y_m: float
    yaw_rad: float
    body_position_m: np.ndarray
    roll_rad: float
    pitch_rad: float
    joint_angles_rad: np.ndarray
    suspension_angles_rad: np.ndarray
    pivot_positions_m: np.ndarray
    wheel_centers_m: np.ndarray
    contact_points_m: np.ndarray
    contact_normals: np.ndarray
    ground_normals: np.ndarray
    contact_angles_rad: np.ndarray
    contact_circle: np.ndarray
    rotation: np.ndarray
    residual_m: float
    iterations: int
    terrain_fingerprint: str
    closure_state: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        """Body orientation as a unit quaternion (x, y, z, w)."""
        return quaternion_xyzw(self.rotation)


_BATCH_FIELDS = ("body_position_m", "roll_rad", "pitch_rad", "joint_angles_rad", "suspension_angles_rad",
                 "pivot_positions_m", "wheel_centers_m", "contact_points_m", "contact_normals", "ground_normals",
                 "contact_angles_rad", "contact_circle", "rotation", "residual_m", "iterations")
# Every array of a PostureBatch with one row per pose.
_POSE_ARRAYS = ("x_m", "y_m", "yaw_rad", *_BATCH_FIELDS, "status", "exact_fallback")


@dataclass(frozen=True)
class PostureBatch:
    """Postures of many poses: every field of :class:`Posture` with a leading dimension N.

    Rows whose ``status`` is not ``OK`` hold NaN in their float fields; ``status`` says why. With
    ``contact="plane"``, ``exact_fallback`` marks the poses the exact model had to resolve.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    body_position_m: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    joint_angles_rad: np.ndarray
    suspension_angles_rad: np.ndarray
    pivot_positions_m: np.ndarray
    wheel_centers_m: np.ndarray
    contact_points_m: np.ndarray
    contact_normals: np.ndarray
    ground_normals: np.ndarray
    contact_angles_rad: np.ndarray
    contact_circle: np.ndarray
    rotation: np.ndarray
    residual_m: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    terrain_fingerprint: str
    exact_fallback: np.ndarray

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the poses solved."""
        return self.status == PostureStatus.OK

    def __getitem__(self, index):
        """``batch[i]``: pose ``i``'s :class:`Posture` (as :meth:`posture`); ``batch[mask]``, ``batch[slice]``,
        ``batch[indices]``: the :class:`PostureBatch` of those poses (boolean mask of shape (N,), slice, or 1-D
        integer array), in that order."""
        if isinstance(index, (int, np.integer)) and not isinstance(index, (bool, np.bool_)):
            return self.posture(index)
        if not isinstance(index, slice):
            index = np.asarray(index)
            if index.size == 0 and index.dtype != bool:
                index = index.astype(np.intp)
            if index.ndim != 1 or index.dtype.kind not in "biu":
                raise TypeError(f"a PostureBatch is indexed by an integer, a slice, a boolean mask of shape "
                                f"({len(self)},) or a 1-D integer array; got {index!r}")
            if index.dtype == bool and index.shape != (len(self),):
                raise IndexError(f"a boolean mask of a PostureBatch of {len(self)} poses must have shape "
                                 f"({len(self)},); got {index.shape}")
        return replace(self, **{name: getattr(self, name)[index] for name in _POSE_ARRAYS})

    def posture(self, index: int) -> Posture:
        """One pose's :class:`Posture`; raises :class:`PostureError` if that pose has no solution."""
        status = PostureStatus(int(self.status[index]))
        if status != PostureStatus.OK:
            raise PostureError(
                f"no posture at x={self.x_m[index]:.4f} m, y={self.y_m[index]:.4f} m, "
                f"yaw={self.yaw_rad[index]:.4f} rad: {_STATUS_TEXT[status]}")
        values = {name: getattr(self, name)[index] for name in _BATCH_FIELDS}
        for name in ("roll_rad", "pitch_rad", "residual_m"):
            values[name] = float(values[name])
        values["iterations"] = int(values["iterations"])
        return Posture(x_m=float(self.x_m[index]), y_m=float(self.y_m[index]), yaw_rad=float(self.yaw_rad[index]),
                       terrain_fingerprint=self.terrain_fingerprint, **values)


# ---------------------------------------------------------------------------------------------------- sections
class _Frames:
    """x'', y'', z'' of each pose (N, 3), with the horizontal heading and left vectors."""

    def __init__(self, yaw: np.ndarray, roll: np.ndarray):
        cy, sy, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(roll), np.sin(roll)
        self.cy, self.sy, self.cr, self.sr = cy, sy, cr, sr
        zero = np.zeros_like(cy)
        self.xpp = np.stack([cy, sy, zero], -1)
        self.ypp = np.stack([-sy * cr, cy * cr, sr], -1)
        self.zpp = np.stack([sy * sr, -cy * sr, cr], -1)


class _Sections:
    """Terrain sections seen by the three circles of one wheel on each side, compacted.

    Arrays over (N, S, K): N poses, S = 2 sides, K segments; segment k lies in circle plane ``plane[..., k]``.
    ``p``, ``q``: end points (a, b) in the side plane with a_p <= a_q; ``valid`` marks real segments;
    (na, nb) is each segment's unit normal pointing to the free side (up).
    """

    __slots__ = ("pa", "pb", "qa", "qb", "valid", "plane", "na", "nb")

    def __init__(self, pa, pb, qa, qb, valid, plane):
        self.pa, self.pb, self.qa, self.qb, self.valid, self.plane = pa, pb, qa, qb, valid, plane
        da, db = qa - pa, qb - pb
        length = np.hypot(da, db)
        safe = np.where(length > _EPS, length, 1.0)
        self.na = -db / safe
        self.nb = da / safe


def _compact(mask, *arrays):
    """Move the True entries of ``mask`` (…, T) to the front and drop the columns no row needs."""
    keep = max(1, int(mask.sum(-1).max()))
    if keep >= mask.shape[-1]:
        return (mask,) + arrays
    order = np.argsort(~mask, axis=-1, kind="stable")[..., :keep]
    return tuple(np.take_along_axis(a, order if a.ndim == order.ndim else order[..., None], -1 if a.ndim ==
                                    order.ndim else -2) for a in (mask,) + arrays)


def _window_cells(terrain: Terrain, fr: _Frames, a_lo, a_hi, eta_lo, eta_hi):
    """Grid-aligned block of cells covering the rectangle [a_lo, a_hi] x [eta_lo, eta_hi] of every (pose, side).

    Returns the block's first row/column (N, S) and its size (NR, NC), clipped to the map.
    """
    h = terrain.spacing_m
    x0, y0 = terrain.origin_m
    n_rows, n_cols = terrain.heights_m.shape
    cy, sy = fr.cy[:, None], fr.sy[:, None]
    u_lo = u_hi = v_lo = v_hi = None
    for a in (a_lo, a_hi):
        for eta in (eta_lo, eta_hi):
            u = (a * cy - eta * sy - x0) / h
            v = (a * sy + eta * cy - y0) / h
            u_lo = u if u_lo is None else np.minimum(u_lo, u)
            u_hi = u if u_hi is None else np.maximum(u_hi, u)
            v_lo = v if v_lo is None else np.minimum(v_lo, v)
            v_hi = v if v_hi is None else np.maximum(v_hi, v)
    c0 = np.floor(u_lo).astype(np.int64)
    r0 = np.floor(v_lo).astype(np.int64)
    nc = int(min(max(1, (np.floor(u_hi).astype(np.int64) - c0).max() + 1), n_cols - 1))
    nr = int(min(max(1, (np.floor(v_hi).astype(np.int64) - r0).max() + 1), n_rows - 1))
    c0 = np.clip(c0, 0, n_cols - 1 - nc)
    r0 = np.clip(r0, 0, n_rows - 1 - nr)
    return r0, c0, nr, nc


_TRIANGLES: dict = {}


def _window_triangles(nr: int, nc: int) -> np.ndarray:
    """Vertex indices (T, 3) of the facets of an nr x nc block of cells, in the block's raveled vertex grid."""
    key = (nr, nc)
    tri = _TRIANGLES.get(key)
    if tri is None:
        i, j = np.meshgrid(np.arange(nr), np.arange(nc), indexing="ij")
        v00 = (i * (nc + 1) + j).ravel()
        v01, v10, v11 = v00 + 1, v00 + nc + 1, v00 + nc + 2
        # Lower-left triangles (00, 01, 10) and upper-right ones (11, 10, 01), as in Terrain.height.
        tri = np.concatenate([np.stack([v00, v01, v10], -1), np.stack([v11, v10, v01], -1)])
        _TRIANGLES[key] = tri
    return tri


def _sections(terrain: Terrain, fr: _Frames, d_side, offsets, a_lo, a_hi, eta_lo, eta_hi) -> _Sections:
    """Exact sections, by the planes ``y''.p = d_side + offsets[k]``, of the facets in a window of the map."""
    h = terrain.spacing_m
    x0, y0 = terrain.origin_m
    heights = terrain.heights_m
    n_cols = heights.shape[1]
    r0, c0, nr, nc = _window_cells(terrain, fr, a_lo, a_hi, eta_lo, eta_hi)
    rows = r0[..., None] + np.arange(nr + 1)            # (N, S, nr+1)
    cols = c0[..., None] + np.arange(nc + 1)            # (N, S, nc+1)
    n, n_s = rows.shape[:2]
    z = np.take(heights.ravel(), rows[..., :, None] * n_cols + cols[..., None, :]).reshape(n, n_s, -1)
    x = np.broadcast_to((x0 + cols * h)[..., None, :], (n, n_s, nr + 1, nc + 1)).reshape(n, n_s, -1)
    y = np.broadcast_to((y0 + rows * h)[..., :, None], (n, n_s, nr + 1, nc + 1)).reshape(n, n_s, -1)
    xpp, ypp, zpp = (v[:, None, None, :] for v in (fr.xpp, fr.ypp, fr.zpp))
    vd = x * ypp[..., 0] + y * ypp[..., 1] + z * ypp[..., 2]
    tri = _window_triangles(nr, nc)
    offsets = np.asarray(offsets)
    td = vd[..., tri]                                           # (N, S, T, 3)
    # Keep the facets that any of the circle planes crosses.
    cand = (td.max(-1) >= (d_side + offsets[0])[..., None]) & (td.min(-1) <= (d_side + offsets[-1])[..., None])
    keep = max(1, int(cand.sum(-1).max()))
    order = np.argsort(~cand, axis=-1, kind="stable")[..., :keep]
    cand = np.take_along_axis(cand, order, -1)
    vidx = tri[order].reshape(n, n_s, -1)                       # (N, S, K*3)
    ta = np.take_along_axis(x * xpp[..., 0] + y * xpp[..., 1], vidx, -1).reshape(n, n_s, keep, 3)
    tb = np.take_along_axis(x * zpp[..., 0] + y * zpp[..., 1] + z * zpp[..., 2], vidx, -1).reshape(n, n_s, keep, 3)
    td = np.take_along_axis(vd, vidx, -1).reshape(n, n_s, keep, 3)
    planes = d_side[..., None] + offsets                       # (N, S, P)
    sv = td[:, :, None] - planes[..., None, None]              # (N, S, P, K, 3)
    ta = ta[:, :, None]
    tb = tb[:, :, None]
    pos = sv >= 0.0
    nxt = [1, 2, 0]
    cross = pos != pos[..., nxt]                               # edge k: vertex k -> vertex k+1
    denom = np.where(cross, sv - sv[..., nxt], 1.0)
    t = np.where(cross, sv / denom, 0.0)
    ea = ta + t * (ta[..., nxt] - ta)
    eb = tb + t * (tb[..., nxt] - tb)
    c0_, c1_, c2_ = cross[..., 0], cross[..., 1], cross[..., 2]
    valid = ((c0_ & c1_) | (c1_ & c2_) | (c0_ & c2_)) & cand[:, :, None]
    # The two crossed edges: (0, 1), (1, 2) or (0, 2).
    pa = np.where(c0_, ea[..., 0], ea[..., 1])
    pb = np.where(c0_, eb[..., 0], eb[..., 1])
    qa = np.where(c2_, ea[..., 2], ea[..., 1])
    qb = np.where(c2_, eb[..., 2], eb[..., 1])
    swap = qa < pa
    pa, qa = np.where(swap, qa, pa), np.where(swap, pa, qa)
    pb, qb = np.where(swap, qb, pb), np.where(swap, pb, qb)
    p_, k_ = valid.shape[2:]
    plane = np.broadcast_to(np.arange(p_)[:, None], (n, n_s, p_, k_))
    flat = [v.reshape(n, n_s, p_ * k_) for v in (valid, pa, pb, qa, qb, plane)]
    valid, pa, pb, qa, qb, plane = _compact(*flat)
    return _Sections(pa, pb, qa, qb, valid, plane)


_FACET_TABLES: "weakref.WeakKeyDictionary[Terrain, tuple]" = weakref.WeakKeyDictionary()


def _facet_table(terrain: Terrain):
    """Per-facet plane coefficients (z at the cell's (r, c) corner, dz/dx, dz/dy), each (2 (R-1) (C-1),)."""
    table = _FACET_TABLES.get(terrain)
    if table is None:
        m = terrain.heights_m
        h = terrain.spacing_m
        z00, z01, z10, z11 = m[:-1, :-1], m[:-1, 1:], m[1:, :-1], m[1:, 1:]
        gx = np.stack([z01 - z00, z11 - z10], -1) / h
        gy = np.stack([z10 - z00, z11 - z01], -1) / h
        zc = np.stack([z00, z11 - (gx[..., 1] + gy[..., 1]) * h], -1)
        table = (np.ascontiguousarray(zc.ravel()), np.ascontiguousarray(gx.ravel()),
                 np.ascontiguousarray(gy.ravel()))
        _FACET_TABLES[terrain] = table
    return table


def _facet_lines_at(terrain: Terrain, fr: _Frames, planes, pa, pb):
    """Lines ``ka a + kb b + k0 = 0`` ((ka, kb) the unit upward normal), in the circle planes ``planes`` (N, S, P),
    of the terrain facets under the in-plane points (pa, pb).

    Points off the map take the nearest facet (their poses are reported off the map afterwards).
    """
    h = terrain.spacing_m
    x0, y0 = terrain.origin_m
    n_rows, n_cols = terrain.heights_m.shape
    zc_t, gx_t, gy_t = _facet_table(terrain)
    xpp, ypp, zpp = (v[:, None, None, :] for v in (fr.xpp, fr.ypp, fr.zpp))
    # Grid coordinates of the points (x'' is horizontal: xpp[..., 2] = 0).
    u = pa * (xpp[..., 0] / h) + planes * (ypp[..., 0] / h) + pb * (zpp[..., 0] / h)
    u -= x0 / h
    v = pa * (xpp[..., 1] / h) + planes * (ypp[..., 1] / h) + pb * (zpp[..., 1] / h)
    v -= y0 / h
    np.clip(u, 0.0, n_cols - 1.0, out=u)
    np.clip(v, 0.0, n_rows - 1.0, out=v)
    c = np.minimum(u.astype(np.int64), n_cols - 2)
    r = np.minimum(v.astype(np.int64), n_rows - 2)
    u -= c
    v -= r
    u += v
    facet = r * (n_cols - 1)
    facet += c
    facet *= 2
    facet += u > 1.0
    zc, gx, gy = zc_t[facet], gx_t[facet], gy_t[facet]
    # Points a x'' + d y'' + b z'' of the plane z = zc + gx (x - xc) + gy (y - yc): linear in (a, b).
    ka = -(gx * xpp[..., 0] + gy * xpp[..., 1])
    kb = zpp[..., 2] - gx * zpp[..., 0] - gy * zpp[..., 1]
    k0 = planes * (ypp[..., 2] - gx * ypp[..., 0] - gy * ypp[..., 1])
    k0 -= zc
    k0 += gx * (x0 + c * h)
    k0 += gy * (y0 + r * h)
    inv = 1.0 / np.sqrt(ka * ka + kb * kb)
    ka *= inv
    kb *= inv
    k0 *= inv
    return ka, kb, k0


def _plane_lines(terrain: Terrain, fr: _Frames, d_side, offsets, ca, cb, r):
    """Facet lines of the thesis's plane model for circles centred at (ca, cb) (N, S) in the side plane.

    As in 2.4.4 (equations 2-5 to 2-7), the local ground plane of each circle is the facet under the circle's
    centre, looked up at the point one radius below the centre along z'' (the thesis shifts the look-up point
    across the wheel for the roll, not along it). Returns the lines (ka, kb, k0), (N, S, P), and their plane index.
    """
    planes = d_side[..., None] + np.asarray(offsets)
    return _facet_lines_at(terrain, fr, planes, ca[..., None], (cb - r)[..., None]), np.arange(planes.shape[-1])


def _plane_lower(lines, plane, a_c, r):
    """Closed-form lowering of circles at abscissa a_c (N, S) onto their facet lines; the highest circle wins."""
    ka, kb, k0 = lines
    A = a_c[..., None]
    bc = (r - k0 - ka * A) / kb
    idx = np.argmax(bc - _TIE_M * np.abs(plane - 1), axis=-1)[..., None]
    b = np.max(bc, axis=-1)
    return b, A[..., 0] - r * _pick(ka, idx), b - r * _pick(kb, idx), plane[idx[..., 0]]


def _pseudo_angle(y, x):
    """A cheap increasing function of atan2(y, x) mod 2 pi, in [0, 4): orders angles without trigonometry."""
    denom = np.abs(x) + np.abs(y)
    p = np.where(denom > 0.0, y / np.where(denom > 0.0, denom, 1.0), 0.0)   # in [-1, 1]
    return np.where(x >= 0.0, np.where(y >= 0.0, p, 4.0 + p), 2.0 - p)


def _plane_sweep(lines, plane, oa, ob, length, phi_up, direction, span_rad, r):
    """Closed-form sweep of circles about (oa, ob) onto their facet lines; the first touching circle wins.

    The entering root of cos(phi - phi_n) = rho is u(phi) = rho n + direction sqrt(1 - rho^2) n_perp, with n the
    line's unit normal; the candidates are ordered along the sweep by their (pseudo-)angle from u(phi_up), and the
    true angle is computed for the winner only.
    """
    ka, kb, k0 = lines
    OA, OB = oa[..., None], ob[..., None]
    rho = (r - (ka * OA + kb * OB + k0)) / length
    sq = np.sqrt(np.maximum(1.0 - rho * rho, 0.0))
    ux = rho * ka - direction * sq * kb
    uy = rho * kb + direction * sq * ka
    cu, su = np.cos(phi_up), np.sin(phi_up)
    cross = direction * (cu[..., None] * uy - su[..., None] * ux)
    dot = cu[..., None] * ux + su[..., None] * uy
    order = np.where(np.abs(rho) <= 1.0, _pseudo_angle(cross, dot), np.inf)
    order = order + _TIE_RAD * np.abs(plane - 1)
    idx = np.argmin(order, axis=-1)[..., None]
    reach = np.isfinite(_pick(order, idx))
    bx, by = _pick(ux, idx), _pick(uy, idx)
    t_best = np.arctan2(direction * (cu * by - su * bx), cu * bx + su * by)
    t_best = np.where(t_best < 0.0, t_best + 2.0 * math.pi, t_best)
    found = reach & (t_best <= span_rad)
    phi_best = phi_up + direction * np.where(found, t_best, 0.0)
    cos_b = np.where(found, bx, cu)
    sin_b = np.where(found, by, su)
    ca = oa + length * cos_b - r * _pick(ka, idx)
    cb = ob + length * sin_b - r * _pick(kb, idx)
    return phi_best, found, np.zeros_like(found), ca, cb, plane[idx[..., 0]]


# ---------------------------------------------------------------------------------------------------- contacts
def _pick(values, idx):
    return np.take_along_axis(values, idx, -1)[..., 0]


def _lower_onto(sec: _Sections, a_c, r):
    """Lower circles of radius r at in-plane abscissa a_c (N, S) until they first touch a section.

    Returns b of the centre (N, S) (-inf where nothing is under the circle), the contact point (a, b) and the
    touching circle's plane index.
    """
    A = a_c[..., None]
    nb_safe = np.where(sec.nb > _EPS, sec.nb, 1.0)
    # Tangency with a segment's line: centre = foot + r n, tangency point within the segment.
    ta = A - r * sec.na
    best = np.where((sec.nb > _EPS) & (ta >= sec.pa) & (ta <= sec.qa) & sec.valid,
                    sec.pb + (r - sec.na * (A - sec.pa)) / nb_safe, -np.inf)
    best_a = np.broadcast_to(ta, best.shape)
    best_b = best - r * sec.nb
    for ea, eb in ((sec.pa, sec.pb), (sec.qa, sec.qb)):
        dx = ea - A
        cand = np.where((np.abs(dx) <= r) & sec.valid, eb + np.sqrt(np.maximum(r * r - dx * dx, 0.0)), -np.inf)
        better = cand > best
        best = np.where(better, cand, best)
        best_a = np.where(better, ea, best_a)
        best_b = np.where(better, eb, best_b)
    # Where several circles touch at once (a wheel flat on a plane), report the one nearest the mid-plane.
    idx = np.argmax(best - _TIE_M * np.abs(sec.plane - 1), axis=-1)[..., None]
    return np.max(best, axis=-1), _pick(best_a, idx), _pick(best_b, idx), _pick(sec.plane, idx)


def _sweep_onto(sec: _Sections, oa, ob, length, phi_up, direction, span_rad, r):
    """Turn circles of radius r about (oa, ob) (N, S) at distance ``length`` from angle ``phi_up`` (N, S) in
    ``direction`` (+1 counter-clockwise, -1 clockwise) until they first touch a section.

    Returns the contact angle (N, S), found mask, blocked mask (the circle already overlaps the ground at phi_up),
    contact point (a, b) and plane index.
    """
    OA = oa[..., None]
    OB = ob[..., None]
    up = phi_up[..., None]
    two_pi = 2.0 * math.pi
    # Tangency with segment lines: n.(O + L u(phi) - p) = r  <=>  cos(phi - phi_n) = k / L. The entering root is
    # the one where the distance decreases along the sweep, i.e. sin(phi - phi_n) has the sign of direction.
    ratio = (r - (sec.na * (OA - sec.pa) + sec.nb * (OB - sec.pb))) / length
    phi = np.arctan2(sec.nb, sec.na) + direction * np.arccos(np.clip(ratio, -1.0, 1.0))
    tpa = OA + length * np.cos(phi) - r * sec.na
    ok = (np.abs(ratio) <= 1.0) & sec.valid & (tpa >= sec.pa - 1e-12) & (tpa <= sec.qa + 1e-12)
    best = np.where(ok, np.mod(direction * (phi - up), two_pi), np.inf)
    best_a = tpa
    best_b = OB + length * np.sin(phi) - r * sec.nb
    # Vertices: |O + L u(phi) - e| = r  <=>  cos(phi - phi_e) = (L^2 + rho^2 - r^2) / (2 L rho); entering when
    # direction * sin(phi - phi_e) < 0.
    for ea, eb in ((sec.pa, sec.pb), (sec.qa, sec.qb)):
        dxa, dxb = ea - OA, eb - OB
        rho = np.hypot(dxa, dxb)
        cosv = (length * length + rho * rho - r * r) / np.maximum(2.0 * length * rho, _EPS)
        phi = np.arctan2(dxb, dxa) - direction * np.arccos(np.clip(cosv, -1.0, 1.0))
        cand = np.where((np.abs(cosv) <= 1.0) & sec.valid, np.mod(direction * (phi - up), two_pi), np.inf)
        better = cand < best
        best = np.where(better, cand, best)
        best_a = np.where(better, ea, best_a)
        best_b = np.where(better, eb, best_b)
    # Where several circles touch at once, report the one nearest the mid-plane (the angle is the earliest).
    idx = np.argmin(best + _TIE_RAD * np.abs(sec.plane - 1), axis=-1)[..., None]
    t_best = np.min(best, axis=-1)
    found = t_best <= span_rad
    blocked = _clearance(sec, oa + length * np.cos(phi_up), ob + length * np.sin(phi_up)) < r - 1e-12
    phi_best = phi_up + direction * np.where(found, t_best, 0.0)
    return phi_best, found & ~blocked, blocked, _pick(best_a, idx), _pick(best_b, idx), _pick(sec.plane, idx)


def _clearance(sec: _Sections, ca, cb):
    """Smallest distance from points (N, S) to the valid segments of the sections, (N, S)."""
    A = ca[..., None]
    B = cb[..., None]
    da, db = sec.qa - sec.pa, sec.qb - sec.pb
    l2 = np.maximum(da * da + db * db, _EPS * _EPS)
    t = np.clip(((A - sec.pa) * da + (B - sec.pb) * db) / l2, 0.0, 1.0)
    dist = np.hypot(A - sec.pa - t * da, B - sec.pb - t * db)
    return np.where(sec.valid, dist, np.inf).min(-1)


def _arc_a_range(oa, length, phi_a, phi_b, r):
    """Range of abscissae covered by circles of radius r whose centres run on an arc about oa (N, S)."""
    lo_phi = np.minimum(phi_a, phi_b)
    hi_phi = np.maximum(phi_a, phi_b)
    c_lo, c_hi = np.cos(lo_phi), np.cos(hi_phi)
    cmin = np.minimum(c_lo, c_hi)
    cmax = np.maximum(c_lo, c_hi)
    # cos reaches +1 at 2 pi k and -1 at pi + 2 pi k.
    cmax = np.where(np.ceil(lo_phi / (2 * math.pi)) * 2 * math.pi <= hi_phi, 1.0, cmax)
    cmin = np.where(np.ceil((lo_phi - math.pi) / (2 * math.pi)) * 2 * math.pi + math.pi <= hi_phi, -1.0, cmin)
    return oa + length * cmin - r, oa + length * cmax + r


# ---------------------------------------------------------------------------------------------------- solver
@dataclass(frozen=True)
class _SideGeometry:
    r: float
    offsets: tuple[float, float, float]
    l2: float
    l3: float
    alpha: float
    bogie_len: float
    bogie_phi0: float       # angle of (front - middle) minus Theta2
    rocker_len: float
    rocker_phi0: float      # angle of (rear - bogie pivot) minus Theta1
    theta1_nom: float
    theta2_nom: float
    track: float


def _side_geometry(g: RoverGeometry) -> _SideGeometry:
    v0 = (g.l3_m - g.l4_m * math.cos(g.beta_rad), -g.l4_m * math.sin(g.beta_rad))
    w0 = (g.l2_m * math.cos(g.alpha_rad) - g.l1_m, g.l2_m * math.sin(g.alpha_rad))
    half = g.wheel_width_m / 2.0
    return _SideGeometry(
        r=g.wheel_radius_m, offsets=(-half, 0.0, half), l2=g.l2_m, l3=g.l3_m, alpha=g.alpha_rad,
        bogie_len=math.hypot(*v0), bogie_phi0=math.atan2(v0[1], v0[0]),
        rocker_len=math.hypot(*w0), rocker_phi0=math.atan2(w0[1], w0[0]),
        theta1_nom=g.nominal.theta1_rad, theta2_nom=g.nominal.theta2_rad, track=g.track_width_m)


class _SideSolution:
    """Both sides' planar solutions, arrays (N, S)."""

    __slots__ = ("ma", "mb", "phi_f", "phi_r", "theta2", "theta1", "ba", "bb", "pa", "pb", "fa", "fb", "ra",
                 "rb", "contacts", "status")


def _take(fr: _Frames, idx) -> _Frames:
    sub = _Frames.__new__(_Frames)
    for name in ("cy", "sy", "cr", "sr", "xpp", "ypp", "zpp"):
        setattr(sub, name, getattr(fr, name)[idx])
    return sub


#: Half-width of the narrow searches about the previous iteration's angles, rad.
_NARROW_RAD = 0.05


class _SideSolver:
    """Planar linkage solution of both sides for a fixed roll and right side plane offset."""

    def __init__(self, terrain: Terrain, sg: _SideGeometry, contact: str, z_lo: float, z_hi: float):
        self.terrain, self.sg, self.contact = terrain, sg, contact
        self.z_lo, self.z_hi = z_lo, z_hi

    def _exact(self, fr, d_side, a_lo, a_hi):
        cr, sr = fr.cr[:, None], fr.sr[:, None]
        half = self.sg.offsets[2]
        e = [(d_side + s * half - z * sr) / cr for s in (-1.0, 1.0) for z in (self.z_lo, self.z_hi)]
        eta_lo = np.minimum(np.minimum(e[0], e[1]), np.minimum(e[2], e[3]))
        eta_hi = np.maximum(np.maximum(e[0], e[1]), np.maximum(e[2], e[3]))
        return _sections(self.terrain, fr, d_side, self.sg.offsets, a_lo, a_hi, eta_lo, eta_hi)

    def _sweep(self, fr, d_side, oa, ob, length, phi_up, direction, span, prev_phi):
        """A sweep: narrow about prev_phi where given, falling back to the full range where that fails.

        The plane model takes the facets under the circle at prev_phi (at mid-range on the first iteration).
        """
        r = self.sg.r
        if self.contact == "plane":
            guess = prev_phi if prev_phi is not None else phi_up + direction * SWEEP_HALF_RANGE_RAD
            lines, plane = _plane_lines(self.terrain, fr, d_side, self.sg.offsets, oa + length * np.cos(guess),
                                        ob + length * np.sin(guess), r)
            return _plane_sweep(lines, plane, oa, ob, length, phi_up, direction, span, r)
        if prev_phi is not None:
            n_up = prev_phi - direction * _NARROW_RAD
            lo, hi = _arc_a_range(oa, length, n_up, prev_phi + direction * _NARROW_RAD, r)
            sec = self._exact(fr, d_side, lo, hi)
            out = list(_sweep_onto(sec, oa, ob, length, n_up, direction, 2.0 * _NARROW_RAD, r))
            retry = np.nonzero((~out[1]).any(-1))[0]
        else:
            out = None
            retry = np.arange(oa.shape[0])
        if retry.size:
            sub = _take(fr, retry)
            lo, hi = _arc_a_range(oa[retry], length, phi_up[retry], phi_up[retry] + direction * span, r)
            sec = self._exact(sub, d_side[retry], lo, hi)
            full = _sweep_onto(sec, oa[retry], ob[retry], length, phi_up[retry], direction, span, r)
            if out is None:
                return full
            for k in range(len(out)):
                out[k] = out[k].copy()
                out[k][retry] = full[k]
        return tuple(out)

    def solve(self, fr, d, a_mid, prev: "_SideSolution | None") -> _SideSolution:
        sg, r = self.sg, self.sg.r
        n = d.shape[0]
        d_side = np.stack([d, d + sg.track], -1)                  # (N, S)
        status = np.zeros((n, 2), dtype=np.int64)
        sol = _SideSolution()
        # Middle wheel lowered onto the ground (2-9); the plane model takes the facets under the previous
        # iteration's centre (a first guess one radius above the ground on the first iteration).
        if self.contact == "plane":
            guess_b = _ground_guess_b(self.terrain, fr, a_mid, d_side) + r if prev is None else prev.mb
            lines, plane = _plane_lines(self.terrain, fr, d_side, sg.offsets, a_mid, guess_b, r)
            mb, mca, mcb, mpl = _plane_lower(lines, plane, a_mid, r)
        else:
            sec = self._exact(fr, d_side, a_mid - r, a_mid + r)
            mb, mca, mcb, mpl = _lower_onto(sec, a_mid, r)
        status[~np.isfinite(mb)] = PostureStatus.NO_CONTACT
        mb = np.where(np.isfinite(mb), mb, 0.0)
        # Front wheel: the bogie turned about the middle wheel (2-10); angle of (front - middle) = theta2 + phi0.
        span = 2.0 * SWEEP_HALF_RANGE_RAD
        phi_nom = sg.theta2_nom + sg.bogie_phi0
        up = np.full((n, 2), phi_nom + SWEEP_HALF_RANGE_RAD)
        phi_f, found, blocked, fca, fcb, fpl = self._sweep(
            fr, d_side, a_mid, mb, sg.bogie_len, up, -1.0, span, None if prev is None else prev.phi_f)
        status[(status == 0) & blocked] = PostureStatus.BLOCKED
        status[(status == 0) & ~found] = PostureStatus.NO_CONTACT
        theta2 = phi_f - sg.bogie_phi0
        ba = a_mid + sg.l3 * np.cos(theta2)
        bb = mb + sg.l3 * np.sin(theta2)
        # Rear wheel: the rocker turned about the bogie pivot (2-11); angle of (rear - bogie) = theta1 + phi0r.
        phi_nom_r = sg.theta1_nom + sg.rocker_phi0
        up_r = np.full((n, 2), phi_nom_r - SWEEP_HALF_RANGE_RAD)
        phi_r, found, blocked, rca, rcb, rpl = self._sweep(
            fr, d_side, ba, bb, sg.rocker_len, up_r, 1.0, span, None if prev is None else prev.phi_r)
        status[(status == 0) & blocked] = PostureStatus.BLOCKED
        status[(status == 0) & ~found] = PostureStatus.NO_CONTACT
        theta1 = phi_r - sg.rocker_phi0
        sol.ma, sol.mb, sol.phi_f, sol.phi_r = a_mid, mb, phi_f, phi_r
        sol.theta1, sol.theta2 = theta1, theta2
        sol.ba, sol.bb = ba, bb
        sol.pa = ba + sg.l2 * np.cos(theta1 + sg.alpha)
        sol.pb = bb + sg.l2 * np.sin(theta1 + sg.alpha)
        sol.fa, sol.fb = a_mid + sg.bogie_len * np.cos(phi_f), mb + sg.bogie_len * np.sin(phi_f)
        sol.ra, sol.rb = ba + sg.rocker_len * np.cos(phi_r), bb + sg.rocker_len * np.sin(phi_r)
        sol.contacts = [(rca, rcb, rpl), (mca, mcb, mpl), (fca, fcb, fpl)]     # rear, middle, front
        sol.status = status
        return sol


class _Store(_SideSolution):
    """A full-size copy of side solutions, updated on the poses still iterating."""

    __slots__ = ()

    @staticmethod
    def scatter(store: "_Store | None", n: int, idx, sol: _SideSolution) -> "_Store":
        if store is None:
            store = _Store()
            for name in _SideSolution.__slots__:
                if name == "contacts":
                    store.contacts = [tuple(np.zeros((n,) + c.shape[1:], dtype=c.dtype) for c in triple)
                                      for triple in sol.contacts]
                else:
                    value = getattr(sol, name)
                    setattr(store, name, np.zeros((n,) + value.shape[1:], dtype=value.dtype))
        for name in _SideSolution.__slots__:
            if name == "contacts":
                for dst, src in zip(store.contacts, sol.contacts):
                    for d_arr, s_arr in zip(dst, src):
                        d_arr[idx] = s_arr
            else:
                getattr(store, name)[idx] = getattr(sol, name)
        return store

    def take(self, idx) -> _SideSolution:
        out = _SideSolution()
        for name in _SideSolution.__slots__:
            if name == "contacts":
                out.contacts = [tuple(c[idx] for c in triple) for triple in self.contacts]
            else:
                setattr(out, name, getattr(self, name)[idx])
        return out


def _ground_guess_b(terrain: Terrain, fr: _Frames, a, d_side):
    """In-plane b of the terrain below (a, d) for a first guess (N, S)."""
    eta = d_side / fr.cr[:, None]
    x = a * fr.cy[:, None] - eta * fr.sy[:, None]
    y = a * fr.sy[:, None] + eta * fr.cy[:, None]
    x = np.clip(x, terrain.x_min_m, terrain.x_max_m)
    y = np.clip(y, terrain.y_min_m, terrain.y_max_m)
    z = terrain.height(x, y)
    return -eta * fr.sr[:, None] + z * fr.cr[:, None]


def solve_posture_batch(terrain: Terrain, geometry: RoverGeometry, x_m, y_m, yaw_rad, *, contact: str = "exact",
                        tolerance_m: float | None = None, max_iterations: int = 40,
                        chunk_size: int | None = None) -> PostureBatch:
    """Solve the posture of many poses at once (vectorised).

    Parameters
    ----------
    terrain : Terrain
    geometry : RoverGeometry
    x_m, y_m, yaw_rad : array_like, shape (N,)
        Right middle wheel centre (map x, y, m) and heading (rad) of each pose; scalars broadcast.
    contact : {"exact", "plane"}
        Contact model (see the module docstring).
    tolerance_m : float, optional
        Closure tolerance, m; by default 1e-9 m with ``contact="exact"`` and 1e-7 m with ``contact="plane"``.
    max_iterations : int
        Largest number of closure iterations.
    chunk_size : int, optional
        Poses solved together (bounds the memory: about 150 kB per pose in exact mode, 10 kB in plane mode);
        by default 2048 (exact) or 8192 (plane).

    Returns
    -------
    PostureBatch
        Rows that could not be solved have ``status != OK`` and NaN values.
    """
    if contact not in ("exact", "plane"):
        raise PostureError(f"contact must be 'exact' or 'plane'; got {contact!r}")
    if tolerance_m is None:
        tolerance_m = DEFAULT_TOLERANCE_M[contact]
    if chunk_size is None:
        chunk_size = DEFAULT_CHUNK[contact]
    if int(chunk_size) < 1:
        raise PostureError(f"chunk_size must be a whole number >= 1; got {chunk_size!r}")
    chunk_size = int(chunk_size)
    tolerance_m = validation.positive(tolerance_m, "tolerance_m", error=PostureError, unit="m")
    x, y, yaw = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (x_m, y_m, yaw_rad)))
    x, y, yaw = (np.ascontiguousarray(v.ravel()) for v in (x, y, yaw))
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(yaw))):
        raise PostureError("x_m, y_m and yaw_rad must be finite numbers")
    kernel = contact_kernel.compiled()
    if contact == "exact" and kernel is not None:
        fields = contact_kernel.fields(*contact_kernel.solve(kernel, terrain, geometry, _side_geometry, x, y, yaw,
                                                             tolerance_m, max_iterations))
        fields.pop("_state")
        return PostureBatch(x_m=x, y_m=y, yaw_rad=yaw, terrain_fingerprint=terrain.fingerprint,
                            exact_fallback=np.zeros(x.shape, dtype=bool), **fields)
    # Poses of similar heading together: the window of grid cells each pose needs is then of similar size.
    order = np.argsort(np.abs(np.sin(2.0 * yaw)), kind="stable")
    parts = [_solve_chunk(terrain, geometry, x[idx], y[idx], yaw[idx], contact, tolerance_m, max_iterations)
             for idx in (order[i:i + chunk_size] for i in range(0, len(x), chunk_size))]
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    fields = {name: np.concatenate([p[name] for p in parts])[inverse] for name in parts[0]}
    state = fields.pop("_state")
    fallback = np.zeros(x.shape, dtype=bool)
    if contact == "plane":
        # Where the single-plane model has no consistent solution (it cycles between facets beyond its
        # resolution), the exact contact model resolves the pose, starting from where the plane model cycled.
        redo = np.nonzero(fields["status"] == PostureStatus.NOT_CONVERGED)[0]
        step = DEFAULT_CHUNK["exact"] if kernel is None else max(redo.size, 1)
        for i in range(0, redo.size, step):
            idx = redo[i:i + step]
            init = {"theta": state[idx, 0], "d": state[idx, 1], "a_left": state[idx, 2]}
            if kernel is None:
                exact = _solve_chunk(terrain, geometry, x[idx], y[idx], yaw[idx], "exact", tolerance_m,
                                     max_iterations, init=init)
            else:
                start = np.full((idx.size, contact_kernel.N_STATE), np.nan)
                start[:, :3] = state[idx]
                exact = contact_kernel.fields(*contact_kernel.solve(kernel, terrain, geometry, _side_geometry,
                                                                    x[idx], y[idx], yaw[idx], tolerance_m,
                                                                    max_iterations, init=start))
            exact.pop("_state")
            for name in fields:
                fields[name][idx] = exact[name]
            fallback[idx] = True
    return PostureBatch(x_m=x, y_m=y, yaw_rad=yaw, terrain_fingerprint=terrain.fingerprint, exact_fallback=fallback,
                        **fields)


def solve_posture(terrain: Terrain, geometry: RoverGeometry, x_m: float, y_m: float, yaw_rad: float, *,
                  contact: str = "exact", tolerance_m: float | None = None, max_iterations: int = 40,
                  previous: Posture | None = None) -> Posture:
    """Solve the posture of the rover at one pose.

    Parameters
    ----------
    terrain : Terrain
    geometry : RoverGeometry
    x_m, y_m : float
        Map position of the right middle wheel's centre, m.
    yaw_rad : float
        Heading, rad (0 = +x, counter-clockwise).
    contact : {"exact", "plane"}
        Contact model (see the module docstring).
    tolerance_m : float, optional
        Closure tolerance, m (defaults as in :func:`solve_posture_batch`).
    max_iterations : int
        Largest number of closure iterations.
    previous : Posture, optional
        A solution at a nearby pose on the same terrain (the previous pose of a moving rover): the closure starts
        from it (exact contact only; the solution found is the cold start's to within the tolerance).

    Returns
    -------
    Posture

    Raises
    ------
    OffMapError
        If the asked point or a wheel's footprint is off the map.
    PostureError
        If no posture touches the ground with all six wheels within the linkage's range.
    """
    for name, value in (("x_m", x_m), ("y_m", y_m), ("yaw_rad", yaw_rad)):
        validation.real(value, name, error=PostureError)
    if previous is not None and not isinstance(previous, Posture):
        raise PostureError(f"previous must be a Posture; got {type(previous).__name__}")
    kernel = contact_kernel.compiled() if contact == "exact" else None
    x_m, y_m, yaw_rad = float(x_m), float(y_m), float(yaw_rad)
    batch = None
    if kernel is not None or (previous is not None and contact == "exact"):
        posture, status = _solve_one_exact(kernel, terrain, geometry, x_m, y_m, yaw_rad, tolerance_m,
                                           max_iterations, previous)
    else:
        batch = solve_posture_batch(terrain, geometry, [x_m], [y_m], [yaw_rad], contact=contact,
                                    tolerance_m=tolerance_m, max_iterations=max_iterations)
        status = PostureStatus(int(batch.status[0]))
    if status == PostureStatus.OFF_MAP:
        raise OffMapError(
            f"the rover at x={x_m:.4f} m, y={y_m:.4f} m, yaw={yaw_rad:.4f} rad does not fit on the terrain map "
            f"x in [{terrain.x_min_m:.4f}, {terrain.x_max_m:.4f}] m, y in [{terrain.y_min_m:.4f}, "
            f"{terrain.y_max_m:.4f}] m: {_STATUS_TEXT[status]}")
    if batch is not None:
        return batch.posture(0)
    if status != PostureStatus.OK:
        raise PostureError(f"no posture at x={x_m:.4f} m, y={y_m:.4f} m, yaw={yaw_rad:.4f} rad: "
                           f"{_STATUS_TEXT[status]}")
    return posture


def _warm_start(geometry: RoverGeometry, previous: Posture, x: float, y: float, yaw: float) -> np.ndarray:
    """The closure state (contact_kernel.N_STATE) at a pose from a solution at a nearby one: its roll, its left
    middle wheel's offset along the heading and right plane offset carried to the new pose, its sweep angles and
    its last Jacobian estimate (when it kept one)."""
    sg = _side_geometry(geometry)
    cy0, sy0 = math.cos(previous.yaw_rad), math.sin(previous.yaw_rad)
    cy, sy = math.cos(yaw), math.sin(yaw)
    (_, _, _), (mx, my, mz), (_, _, _), (_, _, _), (lx, ly, _), (_, _, _) = previous.wheel_centers_m.tolist()
    (_, y0, _), (_, y1, _), (_, y2, _) = previous.rotation.tolist()
    roll = previous.roll_rad
    d0 = y0 * mx + y1 * my + y2 * mz
    eta_change = (-x * sy + y * cy) - (-previous.x_m * sy0 + previous.y_m * cy0)
    a_left = (x * cy + y * sy) + ((lx * cy0 + ly * sy0) - (previous.x_m * cy0 + previous.y_m * sy0))
    t1r, t2r, t1l, t2l = previous.joint_angles_rad.tolist()
    init = np.full(contact_kernel.N_STATE, np.nan)
    init[:7] = (roll, d0 + eta_change / math.cos(roll), a_left, t2r + sg.bogie_phi0, t2l + sg.bogie_phi0,
                t1r + sg.rocker_phi0, t1l + sg.rocker_phi0)
    if previous.closure_state is not None:
        init[7:] = previous.closure_state[7:]
    return init


def _solve_one_exact(kernel, terrain, geometry, x, y, yaw, tolerance_m, max_iterations, previous):
    """One pose with exact contact, warm-started from ``previous`` if given: the compiled kernel, or the numpy
    reference (which starts its closure there but searches the first contacts over the full range).

    Returns (posture, status): the Posture (with its closure state from the kernel), None where not solved."""
    tol = DEFAULT_TOLERANCE_M["exact"] if tolerance_m is None else tolerance_m
    if not (math.isfinite(tol) and tol > 0):
        raise PostureError(f"tolerance_m must be a finite length > 0 m; got {tolerance_m!r}")
    if previous is not None and previous.terrain_fingerprint != terrain.fingerprint:
        raise PostureError("previous was solved on another terrain; a warm start needs a solution on this one")
    init = None if previous is None else _warm_start(geometry, previous, x, y, yaw)[None]
    xs, ys, yaws = np.array([x]), np.array([y]), np.array([yaw])
    if kernel is not None:
        out_f, out_i = contact_kernel.solve(kernel, terrain, geometry, _side_geometry, xs, ys, yaws, tol,
                                            max_iterations, init=init)
        status = PostureStatus(int(out_i[0, contact_kernel.STATUS_COLUMN]))
        if status != PostureStatus.OK:
            return None, status
        return Posture(x_m=x, y_m=y, yaw_rad=yaw, terrain_fingerprint=terrain.fingerprint,
                       **contact_kernel.posture_values(out_f, out_i)), status
    start = None if init is None else {"theta": init[:, 0], "d": init[:, 1], "a_left": init[:, 2]}
    fields = _solve_chunk(terrain, geometry, xs, ys, yaws, "exact", tol, max_iterations, init=start)
    fields.pop("_state")
    batch = PostureBatch(x_m=xs, y_m=ys, yaw_rad=yaws, terrain_fingerprint=terrain.fingerprint,
                         exact_fallback=np.zeros(1, dtype=bool), **fields)
    status = PostureStatus(int(batch.status[0]))
    return (batch.posture(0) if status == PostureStatus.OK else None), status


def _solve_chunk(terrain, geometry, x, y, yaw, contact, tol, max_iter, init=None) -> dict:
    n = x.shape[0]
    sg = _side_geometry(geometry)
    r = sg.r
    w = sg.track
    status = np.zeros(n, dtype=np.int64)
    inside = terrain.contains(x, y)
    status[~inside] = PostureStatus.OFF_MAP
    # Work on the poses whose middle wheel is on the map; others are reported off-map.
    xs = np.where(inside, x, terrain.x_min_m)
    ys = np.where(inside, y, terrain.y_min_m)
    cy, sy = np.cos(yaw), np.sin(yaw)
    # Roll estimate (2-17) from the ground under the flat-ground footprint of each side's three wheels.
    nom = geometry.nominal
    along = np.array([nom.rear_axle_m[0], 0.0, nom.front_axle_m[0]])
    fx = xs[:, None] + along * cy[:, None]
    fy = ys[:, None] + along * sy[:, None]
    clip_x = (terrain.x_min_m, terrain.x_max_m)
    clip_y = (terrain.y_min_m, terrain.y_max_m)
    z_side_r = terrain.height(np.clip(fx, *clip_x), np.clip(fy, *clip_y))
    z_side_l = terrain.height(np.clip(fx - w * sy[:, None], *clip_x), np.clip(fy + w * cy[:, None], *clip_y))
    z_r = z_side_r[:, 1]
    theta = np.arctan2(z_side_l.mean(1) - z_side_r.mean(1), w)   # 2-17 (REP 103 sign)
    heights = terrain.heights_m
    z_lo, z_hi = float(heights.min()) - 1e-9, float(heights.max()) + 1e-9
    a_in = xs * cy + ys * sy
    eta_in = -xs * sy + ys * cy
    # Plane offset of the right side from the centre's height guess z_r + r.
    d = eta_in * np.cos(theta) + (z_r + r) * np.sin(theta)
    a_left = a_in.copy()
    if init is not None:
        # Warm start (roll, right plane offset, left middle wheel abscissa) where finite.
        for name, arr in (("theta", theta), ("d", d), ("a_left", a_left)):
            good = np.isfinite(init[name])
            arr[good] = init[name][good]
    residual = np.full(n, np.inf)
    iterations = np.zeros(n, dtype=np.int64)
    side_status = np.zeros(n, dtype=np.int64)
    active = status == 0
    solver = _SideSolver(terrain, sg, contact, z_lo, z_hi)
    plane_resolution = PLANE_RESOLUTION_FRACTION * 2.0 * r
    # Closure unknowns u = (left middle wheel abscissa, roll, right plane offset) and residuals
    # F = (pivot mismatch along x'', along z'', right middle wheel's lateral offset from the asked point), solved by
    # Broyden's method from the Jacobian estimate diag(1, -track, cos(roll)) (the thesis's roll correction 2-18 and
    # a rigid slide of the left side), reset to that estimate whenever a step fails to reduce |F|.
    work = np.arange(n)            # poses computed this iteration (a superset of the active ones)
    store = None
    sol = None
    jac = u_prev = f_prev = None
    for it in range(max_iter):
        if sol is not None and not active[work].any():
            break
        if sol is not None and active[work].sum() < 0.5 * work.size:
            # Shrink the working set; keep what the finished poses reached.
            store = _Store.scatter(store, n, work, sol)
            keep = active[work]
            work = work[keep]
            sol = store.take(work)
            jac, u_prev, f_prev = jac[keep], u_prev[keep], f_prev[keep]
        fr = _Frames(yaw[work], theta[work])
        sol = solver.solve(fr, d[work], np.stack([a_in[work], a_left[work]], -1), sol)
        e_a = sol.pa[:, 1] - sol.pa[:, 0]
        e_b = sol.pb[:, 1] - sol.pb[:, 0]
        e_eta = d[work] * fr.cr - sol.mb[:, 0] * fr.sr - eta_in[work]
        res = np.maximum(np.maximum(np.abs(e_a), np.abs(e_b)), np.abs(e_eta))
        act = active[work]
        stalled = np.zeros(work.size, dtype=bool)
        if contact == "plane" and it >= 8:
            # The single-plane model jumps where a contact passes from one facet to the next and may cycle between
            # two facets with no exact fixed point there: stop once the residual no longer falls.
            stalled = res >= 0.5 * residual[work]
        residual[work] = np.where(act, res, residual[work])
        iterations[work] = np.where(act, it + 1, iterations[work])
        side_status[work] = np.where(act, sol.status.max(-1), side_status[work])
        done = (res < tol) | stalled | (side_status[work] != 0)
        f_now = np.stack([e_a, e_b, e_eta], -1)
        u_now = np.stack([a_left[work], theta[work], d[work]], -1)
        j0 = np.zeros((work.size, 3, 3))
        j0[:, 0, 0] = 1.0
        j0[:, 1, 1] = -w
        j0[:, 2, 2] = fr.cr
        if jac is None:
            jac_now = j0
        else:
            du = u_now - u_prev
            df = f_now - f_prev
            denom = np.einsum("ij,ij->i", du, du)
            upd = df - np.einsum("ijk,ik->ij", jac, du)
            scale = np.where(denom > 1e-30, 1.0 / np.maximum(denom, 1e-30), 0.0)
            jac_now = jac + upd[:, :, None] * du[:, None, :] * scale[:, None, None]
            worse = np.abs(f_now).max(-1) > 0.9 * np.abs(f_prev).max(-1)
            jac_now = np.where(worse[:, None, None], j0, jac_now)
        step, det = _solve3(jac_now, f_now)
        bad = ~(np.abs(det) > 1e-6 * w)
        if bad.any():
            jac_now = np.where(bad[:, None, None], j0, jac_now)
            step, _ = _solve3(jac_now, f_now)
        step = -step
        step = np.clip(step, [-r, -0.2, -r], [r, 0.2, r])
        jac, u_prev, f_prev = jac_now, u_now, f_now
        move = act & ~done
        a_left[work] += np.where(move, step[:, 0], 0.0)
        theta[work] += np.where(move, step[:, 1], 0.0)
        d[work] += np.where(move, step[:, 2], 0.0)
        active[work] = move
    sol = _Store.scatter(store, n, work, sol)
    # Statuses. A wheel that found no ground, or no posture, where the rover's flat-ground footprint leaves the
    # map is reported off the map: the terrain beyond the map is unknown, not absent.
    status = np.where(status == 0, side_status, status)
    nominal_off = ~_nominal_footprint_inside(terrain, geometry, xs, ys, yaw)
    status = np.where((status != 0) & nominal_off, PostureStatus.OFF_MAP, status)
    limit = max(tol, plane_resolution) if contact == "plane" else tol
    status = np.where((status == 0) & ~(residual <= limit), PostureStatus.NOT_CONVERGED, status)
    out = _assemble(terrain, geometry, sg, x, y, yaw, theta, d, sol, status, residual, iterations)
    out["_state"] = np.stack([theta, d, sol.ma[:, 1]], -1)       # the closure unknowns, for warm starts
    return out


def _solve3(m, f):
    """Solve m x = f for stacks of 3 x 3 systems by Cramer's rule; returns x (N, 3) and det (N,)."""
    a, b, c = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    d, e, g = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    h, i, k = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    co0 = e * k - g * i
    co1 = g * h - d * k
    co2 = d * i - e * h
    det = a * co0 + b * co1 + c * co2
    inv = 1.0 / np.where(det != 0.0, det, 1.0)
    f0, f1, f2 = f[:, 0], f[:, 1], f[:, 2]
    x0 = (co0 * f0 + (c * i - b * k) * f1 + (b * g - c * e) * f2) * inv
    x1 = (co1 * f0 + (a * k - c * h) * f1 + (c * d - a * g) * f2) * inv
    x2 = (co2 * f0 + (b * h - a * i) * f1 + (a * e - b * d) * f2) * inv
    return np.stack([x0, x1, x2], -1), det


def _facet_normals(terrain: Terrain, x, y):
    """Unit upward normals of the facets under map points (as Terrain.normal), from the facet table."""
    h = terrain.spacing_m
    x0, y0 = terrain.origin_m
    n_rows, n_cols = terrain.heights_m.shape
    _, gx_t, gy_t = _facet_table(terrain)
    u = np.clip((x - x0) / h, 0.0, n_cols - 1.0)
    v = np.clip((y - y0) / h, 0.0, n_rows - 1.0)
    c = np.minimum(u.astype(np.int64), n_cols - 2)
    r = np.minimum(v.astype(np.int64), n_rows - 2)
    facet = 2 * (r * (n_cols - 1) + c) + ((u - c) + (v - r) > 1.0)
    gx, gy = gx_t[facet], gy_t[facet]
    inv = 1.0 / np.sqrt(1.0 + gx * gx + gy * gy)
    return np.stack([-gx * inv, -gy * inv, inv], -1)


def _nominal_footprint_inside(terrain: Terrain, geometry: RoverGeometry, x, y, yaw) -> np.ndarray:
    """Whether the flat-ground footprint of every wheel (from the asked pose) lies on the map, (N,)."""
    nom = geometry.nominal
    r, half = geometry.wheel_radius_m, geometry.wheel_width_m / 2.0
    heading = np.stack([np.cos(yaw), np.sin(yaw)], -1)
    left = np.stack([-np.sin(yaw), np.cos(yaw)], -1)
    base = np.stack([x, y], -1)
    inside = np.ones(x.shape, dtype=bool)
    for a in (nom.rear_axle_m[0] - r, nom.front_axle_m[0] + r, -r, r):
        for lateral in (-half, half, geometry.track_width_m - half, geometry.track_width_m + half):
            p = base + a * heading + lateral * left
            inside &= terrain.contains(p[:, 0], p[:, 1])
    return inside


def _assemble(terrain, geometry, sg, x, y, yaw, theta, d, sol, status, residual, iterations) -> dict:
    with np.errstate(invalid="ignore", divide="ignore"):
        return _assemble_values(terrain, geometry, sg, x, y, yaw, theta, d, sol, status, residual, iterations)


def _assemble_values(terrain, geometry, sg, x, y, yaw, theta, d, sol, status, residual, iterations) -> dict:
    n = x.shape[0]
    fr = _Frames(yaw, theta)
    d_side = np.stack([d, d + sg.track], -1)
    xpp, ypp, zpp = fr.xpp[:, None], fr.ypp[:, None], fr.zpp[:, None]

    def point(a, b, off=0.0):
        return a[..., None] * xpp + (d_side + off)[..., None] * ypp + b[..., None] * zpp

    theta1, theta2 = sol.theta1, sol.theta2                       # (N, S): right = theta1/theta2, left = 3/4
    joint = np.stack([theta1[:, 0], theta2[:, 0], theta1[:, 1], theta2[:, 1]], -1)
    pitch = sg.theta1_nom - (theta1[:, 0] + theta1[:, 1]) / 2.0
    # Relative joint angles: rocker relative to the body (in-plane angle + pitch), bogie relative to the rocker.
    rocker_rel = (theta1 - sg.theta1_nom) + pitch[:, None]
    bogie_rel = (theta2 - sg.theta2_nom) - (theta1 - sg.theta1_nom)
    suspension = np.stack([rocker_rel[:, 0], bogie_rel[:, 0], rocker_rel[:, 1], bogie_rel[:, 1]], -1)
    lim = (np.abs(rocker_rel) > geometry.rocker_limit_rad) | (np.abs(bogie_rel) > geometry.bogie_limit_rad)
    status = np.where((status == 0) & lim.any(-1), PostureStatus.JOINT_LIMIT, status)
    pivots = np.stack([point(sol.pa, sol.pb)[:, 0], point(sol.ba, sol.bb)[:, 0],
                       point(sol.pa, sol.pb)[:, 1], point(sol.ba, sol.bb)[:, 1]], 1)
    centers_sides = [point(sol.ra, sol.rb), point(sol.ma, sol.mb), point(sol.fa, sol.fb)]   # each (N, S, 3)
    wheel_centers = np.stack([centers_sides[0][:, 0], centers_sides[1][:, 0], centers_sides[2][:, 0],
                              centers_sides[0][:, 1], centers_sides[1][:, 1], centers_sides[2][:, 1]], 1)
    offsets = np.asarray(sg.offsets)
    cps, cns, angles, circles = [], [], [], []
    centers_ab = [(sol.ra, sol.rb), (sol.ma, sol.mb), (sol.fa, sol.fb)]
    for (ca, cb, pl), (wa, wb) in zip(sol.contacts, centers_ab):
        off = offsets[pl]
        cps.append(point(ca, cb, off))
        na, nb = wa - ca, wb - cb
        norm = np.hypot(na, nb)
        norm = np.where(norm > _EPS, norm, 1.0)
        na, nb = na / norm, nb / norm
        cns.append(na[..., None] * xpp + nb[..., None] * zpp)
        angles.append(np.arctan2(-na, nb))
        circles.append(pl)

    def order(lst):
        return np.stack([lst[0][:, 0], lst[1][:, 0], lst[2][:, 0], lst[0][:, 1], lst[1][:, 1], lst[2][:, 1]], 1)

    contact_points = order(cps)
    contact_normals = order(cns)
    contact_angles = order(angles)
    contact_circle = order(circles)
    # Footprints on the map: every circle's extreme points must lie inside.
    ext = []
    for da in (-sg.r, sg.r):
        for off in offsets:
            ext.append(wheel_centers + da * fr.xpp[:, None] + off * fr.ypp[:, None])
    ext = np.stack(ext, 1)                                            # (N, 6 extremes, 6 wheels, 3)
    inside = terrain.contains(ext[..., 0], ext[..., 1]).reshape(n, -1).all(-1)
    cpin = terrain.contains(contact_points[..., 0], contact_points[..., 1]).all(-1)
    status = np.where((status == 0) & ~(inside & cpin), PostureStatus.OFF_MAP, status)
    ok = status == 0
    cpx = np.where(ok[:, None], contact_points[..., 0], terrain.x_min_m)
    cpy = np.where(ok[:, None], contact_points[..., 1], terrain.y_min_m)
    ground_normals = _facet_normals(terrain, cpx, cpy)
    rot = rotation_matrix(yaw, theta, pitch)
    body = (pivots[:, 0] + pivots[:, 2]) / 2.0
    out = dict(body_position_m=body, roll_rad=theta.copy(), pitch_rad=pitch, joint_angles_rad=joint,
               suspension_angles_rad=suspension, pivot_positions_m=pivots, wheel_centers_m=wheel_centers,
               contact_points_m=contact_points, contact_normals=contact_normals, ground_normals=ground_normals,
               contact_angles_rad=contact_angles, contact_circle=contact_circle.astype(np.int64), rotation=rot,
               residual_m=residual, iterations=iterations, status=status)
    bad = ~ok
    if bad.any():
        for key, value in out.items():
            if key in ("status", "iterations", "contact_circle"):
                continue
            value[bad] = np.nan
    return out
