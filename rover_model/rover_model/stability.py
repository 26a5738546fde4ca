"""Static stability of a wheeled rover from its contact points and centre of mass.

Three measures are provided, all as pure functions over arrays with leading
batch dimensions ``...``:

* the support-polygon margin of the thesis (section 3.5.1, eqs. 3-43 to 3-45):
  signed distances from the centre of mass, projected on the plane normal to
  ``up``, to the edges of the convex hull of the projected contact points;
* the force-angle stability measure of Papadopoulos and Rey, which accounts
  for top-heaviness and for any net force and moment on the centre of mass;
* the thesis's angle margin (eq. 3-46), the force angle under gravity alone
  normalised by its value in a nominal posture.

Edges are keyed by contact index: edge ``k`` runs from contact ``k`` to the
next hull vertex counter-clockwise seen from the ``up`` side
(``SupportPolygon.next_vertex[..., k]``) and exists only where
``SupportPolygon.is_vertex[..., k]`` is true.  Per-edge arrays therefore have
the shape ``(..., n)`` of the contacts; entries of contacts that start no edge
hold ``+inf`` so that a minimum over the last axis ignores them.

Contacts inside the hull or on one of its edges (the middle wheels of a
rocker-bogie on flat ground) are not vertices, so no edge has zero length.
Fewer than three non-collinear contacts make a degenerate polygon: it has no
edge, its margins are zero and its ``degenerate`` flag is set.

Large batches are processed in column blocks with a fixed number of numpy
calls per block.  When the cyclic order of the contacts round the footprint
is known (``ROCKER_BOGIE_CYCLIC_ORDER`` for the six wheels in the project's
order), passing it as ``cyclic_order`` skips the angular sort; poses where
the order does not hold are detected and sorted.

Frames follow REP 103 (x forward, y left, z up); lengths are in metres, forces
in newtons, moments in newton metres and angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import validation
from .errors import RoverModelError, StaticsError

__all__ = [
    "DEFAULT_TOLERANCE_M",
    "ROCKER_BOGIE_CYCLIC_ORDER",
    "SupportPolygon",
    "SupportMarginResult",
    "ForceAngleResult",
    "ThesisAngleMarginResult",
    "support_polygon",
    "support_polygon_margin",
    "force_angle_stability",
    "normalised_margin",
    "thesis_angle_margin",
    "StabilityMargins",
    "stability_margin",
    "EARTH_GRAVITY_M_S2",
    "MARS_GRAVITY_M_S2",
]

#: Default distance below which a contact counts as lying on a hull edge or on
#: another contact, m.
DEFAULT_TOLERANCE_M = 1e-9

#: Counter-clockwise order (seen from above, x forward, y left) of a
#: rocker-bogie's six contacts given in the project's wheel order (rear right,
#: middle right, front right, rear left, middle left, front left): rear right,
#: middle right, front right, front left, middle left, rear left.
ROCKER_BOGIE_CYCLIC_ORDER = (0, 1, 2, 5, 4, 3)

# Number of array elements (poses times contacts) handled per block.
_BLOCK_ELEMENTS = 1 << 15


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class SupportPolygon:
    """Convex support polygon of a set of contact points.

    Attributes
    ----------
    contact_points_m : ndarray, shape (..., n, 3)
        The contact points the polygon was built from, m.
    basis : ndarray, shape (..., 3, 3)
        Right-handed orthonormal basis whose rows are the two in-plane axes and
        the unit ``up`` vector; the identity for ``up = (0, 0, 1)``.
    is_vertex : ndarray of bool, shape (..., n)
        True where the contact is a polygon vertex, hence starts an edge.  All
        false when the polygon is degenerate.
    next_vertex : ndarray of int, shape (..., n)
        Index of the next vertex counter-clockwise seen from ``up``; ``-1``
        where ``is_vertex`` is false.
    spanning_vertex : ndarray of int, shape (..., n)
        For a vertex, its own index; for any other contact, the vertex that
        precedes it counter-clockwise, i.e. the start of the edge that spans
        it (for a middle wheel on flat ground, the edge it lies on); ``-1``
        when degenerate.
    n_vertices : ndarray of int, shape (...)
        Number of vertices: 0 when degenerate, otherwise at least 3.
    area_m2 : ndarray, shape (...)
        Area of the polygon, m^2 (0 when degenerate).
    degenerate : ndarray of bool, shape (...)
        True when fewer than three non-collinear contacts are in contact.
    """

    contact_points_m: np.ndarray
    basis: np.ndarray
    is_vertex: np.ndarray
    next_vertex: np.ndarray
    spanning_vertex: np.ndarray
    n_vertices: np.ndarray
    area_m2: np.ndarray
    degenerate: np.ndarray

    @cached_property
    def plane_points_m(self) -> np.ndarray:
        """Contact points in the plane normal to ``up``, shape (..., n, 2), m.

        Coordinates along the in-plane axes ``basis[..., 0, :]`` and
        ``basis[..., 1, :]``; for ``up = (0, 0, 1)`` they are x and y.
        """
        plane = np.einsum("...ij,...nj->...ni", self.basis[..., :2, :], self.contact_points_m)
        return _read_only(plane)

    @cached_property
    def order(self) -> np.ndarray:
        """Vertex indices counter-clockwise from the smallest, padded with -1, shape (..., n)."""
        n = self.is_vertex.shape[-1]
        is_vertex = self.is_vertex.reshape(-1, n)
        next_vertex = np.maximum(self.next_vertex.reshape(-1, n), 0)
        count = is_vertex.sum(axis=-1)
        rows = np.arange(is_vertex.shape[0])
        current = np.argmax(is_vertex, axis=-1)
        order = np.full(is_vertex.shape, -1, dtype=np.intp)
        for k in range(n):
            order[:, k] = np.where(k < count, current, -1)
            current = next_vertex[rows, current]
        return _read_only(order.reshape(self.is_vertex.shape))


@dataclass(frozen=True)
class SupportMarginResult:
    """Support-polygon stability margin (thesis eqs. 3-44 and 3-45).

    Attributes
    ----------
    polygon : SupportPolygon
        The support polygon the margin refers to.
    distances_m : ndarray, shape (..., n)
        Signed distance from the projected centre of mass to the line of the
        edge starting at each contact, positive on the inner side, m; ``+inf``
        where no edge starts.
    margin_m : ndarray, shape (...)
        The thesis's ``d_min``: the smallest edge distance when the projected
        centre of mass is inside the polygon, 0 when it is outside or the
        polygon is degenerate, m.
    signed_margin_m : ndarray, shape (...)
        Signed Euclidean distance from the projected centre of mass to the
        polygon boundary: ``margin_m`` inside, minus the distance to the
        nearest edge outside, 0 when degenerate, m.
    edge_index : ndarray of int, shape (...)
        Contact index starting the edge nearest the projected centre of mass
        (the critical edge); ``-1`` when degenerate.
    inside : ndarray of bool, shape (...)
        True when the projected centre of mass lies in the closed polygon.
    degenerate : ndarray of bool, shape (...)
        True when the polygon is degenerate (see :class:`SupportPolygon`).
    """

    polygon: SupportPolygon
    distances_m: np.ndarray
    margin_m: np.ndarray
    signed_margin_m: np.ndarray
    edge_index: np.ndarray
    inside: np.ndarray
    degenerate: np.ndarray


@dataclass(frozen=True)
class ForceAngleResult:
    """Force-angle stability measure of Papadopoulos and Rey.

    Attributes
    ----------
    polygon : SupportPolygon
        The support polygon whose edges are the tip-over axes.
    angles_rad : ndarray, shape (..., n)
        Signed force angle ``theta_i`` about the tip-over axis starting at each
        contact, rad: positive when the net force holds the rover on that axis,
        zero at tip-over, negative when the rover tips about it; ``+inf`` where
        no edge starts.
    weighted_angles : ndarray, shape (..., n)
        ``theta_i |d_i| |f_i|``, the top-heaviness weighted measure per axis,
        rad N m; ``+inf`` where no edge starts.
    min_angle_rad : ndarray, shape (...)
        Smallest force angle, rad (0 when degenerate).
    angle_edge_index : ndarray of int, shape (...)
        Contact index starting the axis of the smallest angle (``-1`` when
        degenerate).
    measure : ndarray, shape (...)
        ``beta = min_i theta_i |d_i| |f_i|``, rad N m (0 when degenerate).
    measure_edge_index : ndarray of int, shape (...)
        Contact index starting the axis that sets ``measure`` (``-1`` when
        degenerate).
    stable : ndarray of bool, shape (...)
        True when the polygon is not degenerate and every angle is positive.
    degenerate : ndarray of bool, shape (...)
        True when the polygon is degenerate.
    """

    polygon: SupportPolygon
    angles_rad: np.ndarray
    weighted_angles: np.ndarray
    min_angle_rad: np.ndarray
    angle_edge_index: np.ndarray
    measure: np.ndarray
    measure_edge_index: np.ndarray
    stable: np.ndarray
    degenerate: np.ndarray


@dataclass(frozen=True)
class ThesisAngleMarginResult:
    """Angle stability margin of the thesis (eq. 3-46).

    Attributes
    ----------
    polygon : SupportPolygon
        The support polygon whose edges are the lines ``L_i``.
    angles_rad : ndarray, shape (..., n)
        Signed angle ``eta_i`` between the gravity direction and the line from
        the centre of mass perpendicular to the edge starting at each contact,
        measured in the plane normal to the edge (positive on the stable side),
        rad; ``+inf`` where no edge starts.
    contact_angles_rad : ndarray, shape (..., n)
        ``angles_rad`` completed for every contact: a contact that starts no
        edge takes the angle of the edge spanning it
        (``polygon.spanning_vertex``).  Pass this as ``nominal_angles_rad``
        when the result describes the nominal posture.  Zero when degenerate.
    ratios : ndarray or None, shape (..., n)
        ``eta_i / eta_i_nom`` (``+inf`` where no edge starts); None without
        nominal angles.
    margin : ndarray or None, shape (...)
        ``S = min_i eta_i / eta_i_nom``, dimensionless, negative once the rover
        tips, 0 when degenerate; None without nominal angles.
    edge_index : ndarray of int, shape (...)
        Contact index starting the edge that sets ``margin`` (without nominal
        angles, the edge of smallest ``eta_i``); ``-1`` when degenerate.
    degenerate : ndarray of bool, shape (...)
        True when the polygon is degenerate.
    """

    polygon: SupportPolygon
    angles_rad: np.ndarray
    contact_angles_rad: np.ndarray
    ratios: np.ndarray | None
    margin: np.ndarray | None
    edge_index: np.ndarray
    degenerate: np.ndarray


# --------------------------------------------------------------------------- public functions


def support_polygon(
    contact_points_m,
    *,
    up=None,
    in_contact=None,
    cyclic_order=None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> SupportPolygon:
    """Convex hull of the contact points projected on the plane normal to ``up``.

    Parameters
    ----------
    contact_points_m : array_like, shape (..., n, 3)
        Wheel-ground contact points, m, in any order.
    up : array_like, shape (..., 3), optional
        Direction the polygon is seen from (opposite to gravity); any non-zero
        length.  Default ``(0, 0, 1)``.
    in_contact : array_like of bool, shape (..., n), optional
        Which contacts bear load; the others are left out.  Default: all.
    cyclic_order : sequence of int, length n, optional
        The contacts' counter-clockwise order round the footprint, if known
        (``ROCKER_BOGIE_CYCLIC_ORDER`` for the usual rocker-bogie layout).  It
        only saves time: poses whose in-contact points are not in this angular
        order about their centroid are sorted as without it.
    tolerance_m : float, optional
        A contact within this distance of the line through its hull
        neighbours, or of a kept contact, is not a vertex, m.  Default 1e-9 m.

    Returns
    -------
    SupportPolygon
        Vertices keyed by contact index, counter-clockwise seen from ``up``.

    Raises
    ------
    RoverModelError
        If an input has the wrong shape or a non-finite value, ``up`` is zero,
        ``in_contact`` is not boolean, ``cyclic_order`` is not a permutation
        of the contact indices or ``tolerance_m`` is not positive.

    Notes
    -----
    The in-contact points are ordered by angle about their centroid, which
    lies inside their hull; then every vertex lying less than ``tolerance_m``
    outside the chord of its two neighbours is removed, all of them at once,
    until none is left.  In a polygon star-shaped about an inner point a
    removed vertex lies in the triangle formed by that point and the vertex's
    neighbours, and a run of removed vertices lies under the chord of its
    ends, so the survivors are the vertices of the hull.
    """
    flat = _prepare(contact_points_m, None, None, None, up, in_contact, tolerance_m, cyclic_order)
    out = _Outputs(flat, per_edge=(), per_pose=())
    for block in flat.blocks():
        poly = _block_polygon(flat, block)
        out.store_polygon(block, poly)
    return out.polygon()


def support_polygon_margin(
    contact_points_m,
    com_m,
    *,
    up=None,
    in_contact=None,
    cyclic_order=None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> SupportMarginResult:
    """Distances from the projected centre of mass to the support polygon edges.

    Implements eqs. 3-44 and 3-45 of the thesis: with ``v_i`` the unit inner
    normal of edge ``[P_i P_i+1]``, ``d_i = (O - P_i) . v_i`` where ``O`` is
    the projected centre of mass, and ``d_min = min_i d_i`` when every
    ``d_i`` is non-negative, 0 otherwise.  :func:`normalised_margin` turns it
    into the thesis's ``S = d_min / d_min^0`` (eq. 3-43).

    Parameters
    ----------
    contact_points_m : array_like, shape (..., n, 3), or SupportPolygon
        Wheel-ground contact points, m; or the :class:`SupportPolygon` of
        these contacts from :func:`support_polygon`, whose vertices are then
        reused instead of computed again (``up``, ``in_contact`` and
        ``cyclic_order`` come with it and must be left out).
    com_m : array_like, shape (..., 3)
        Centre of mass in the same frame, m.
    up : array_like, shape (..., 3), optional
        Direction opposite to gravity, normal of the projection plane.
        Default ``(0, 0, 1)``.
    in_contact : array_like of bool, shape (..., n), optional
        Which contacts bear load.  Default: all.
    cyclic_order : sequence of int, length n, optional
        Known counter-clockwise order of the contacts (see
        :func:`support_polygon`).
    tolerance_m : float, optional
        Collinearity tolerance of the hull, m (see :func:`support_polygon`).

    Returns
    -------
    SupportMarginResult
        Per-edge signed distances, the clamped and signed margins and the
        critical edge.

    Raises
    ------
    RoverModelError
        If an input has the wrong shape or a non-finite value.
    """
    flat = _prepare(contact_points_m, validation.required(com_m, "com_m"), None, None, up, in_contact, tolerance_m,
                    cyclic_order)
    out = _Outputs(flat, per_edge=("distances",),
                   per_pose=(("margin", float), ("signed", float), ("edge", np.intp), ("inside", bool)))
    for block in flat.blocks():
        poly = _block_polygon(flat, block)
        out.store_polygon(block, poly)
        com_x, com_y = _project(flat, block, flat.com[block].T[:, None, :])
        out.store(block, **_block_margin(poly, com_x[0], com_y[0]))
    fields = out.finish(inf_fill=("distances",))
    polygon = out.polygon()
    return SupportMarginResult(
        polygon=polygon,
        distances_m=fields["distances"],
        margin_m=fields["margin"],
        signed_margin_m=fields["signed"],
        edge_index=fields["edge"],
        inside=fields["inside"],
        degenerate=polygon.degenerate,
    )


def force_angle_stability(
    contact_points_m,
    com_m,
    force_n,
    *,
    moment_nm=None,
    up=None,
    in_contact=None,
    cyclic_order=None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> ForceAngleResult:
    """Force-angle stability measure (Papadopoulos and Rey).

    With the tip-over axes ``a_i = unit(p_i+1 - p_i)`` taken counter-clockwise
    round the support polygon seen from ``up``:

    * ``l_i = (I - a_i a_i^T)(p_i+1 - p_c)``, the perpendicular from the centre
      of mass to axis ``i``;
    * ``f_i = (I - a_i a_i^T) f_r + (unit(l_i) x (a_i a_i^T) n_r) / |l_i|``,
      the part of the net force that turns the rover about the axis, the
      moment about the axis replaced by an equivalent force couple;
    * ``theta_i = sigma_i acos(unit(f_i) . unit(l_i))`` with
      ``sigma_i = sign((l_i x f_i) . a_i)``, positive when stable;
    * ``d_i = -l_i + (l_i . unit(f_i)) unit(f_i)``, the perpendicular from the
      axis to the line of ``f_i`` through the centre of mass, and
      ``beta = min_i theta_i |d_i| |f_i|``, which shrinks as the centre of
      mass rises (top-heaviness).

    Parameters
    ----------
    contact_points_m : array_like, shape (..., n, 3), or SupportPolygon
        Wheel-ground contact points, m; or the :class:`SupportPolygon` of
        these contacts from :func:`support_polygon`, whose vertices are then
        reused instead of computed again (``up``, ``in_contact`` and
        ``cyclic_order`` come with it and must be left out).
    com_m : array_like, shape (..., 3)
        Centre of mass, m.
    force_n : array_like, shape (..., 3)
        Net force on the centre of mass other than the support forces
        (gravity, inertial and manipulator forces), N.
    moment_nm : array_like, shape (..., 3), optional
        Net moment about the centre of mass other than from the support
        forces, N m.  Default: none.
    up : array_like, shape (..., 3), optional
        Side from which the polygon is ordered counter-clockwise (opposite to
        gravity).  Default ``(0, 0, 1)``.
    in_contact : array_like of bool, shape (..., n), optional
        Which contacts bear load.  Default: all.
    cyclic_order : sequence of int, length n, optional
        Known counter-clockwise order of the contacts (see
        :func:`support_polygon`).
    tolerance_m : float, optional
        Collinearity tolerance of the hull, and the smallest distance from the
        centre of mass to an axis, m.

    Returns
    -------
    ForceAngleResult
        Per-axis angles and weighted measures, their minima and the critical
        axes.

    Raises
    ------
    RoverModelError
        If an input has the wrong shape or a non-finite value.
    StaticsError
        If the force angle is undefined on some axis: zero net force, the
        centre of mass within ``tolerance_m`` of an axis, or a net force
        parallel to an axis with no moment about it.
    """
    flat = _prepare(contact_points_m, validation.required(com_m, "com_m"), validation.required(force_n, "force_n"),
                    moment_nm, up, in_contact, tolerance_m, cyclic_order)
    out = _Outputs(flat, per_edge=("angles", "weighted"),
                   per_pose=(("min_angle", float), ("angle_edge", np.intp),
                             ("measure", float), ("measure_edge", np.intp)))
    for block in flat.blocks():
        poly = _block_polygon(flat, block)
        out.store_polygon(block, poly)
        force = flat.force[block].T
        moment = None if flat.moment is None else flat.moment[block].T
        angles, weighted = _block_force_angles(poly, flat.com[block].T, force, moment, flat.tolerance_m)
        min_angle, angle_edge = _masked_min(angles, poly.is_vertex, poly.degenerate)
        measure, measure_edge = _masked_min(weighted, poly.is_vertex, poly.degenerate)
        out.store(block, angles=angles, weighted=weighted, min_angle=min_angle, angle_edge=angle_edge,
                  measure=measure, measure_edge=measure_edge)
    fields = out.finish(inf_fill=("angles", "weighted"))
    polygon = out.polygon()
    stable = fields["min_angle"] > 0.0  # a degenerate polygon has a minimum angle of 0
    return ForceAngleResult(
        polygon=polygon,
        angles_rad=fields["angles"],
        weighted_angles=fields["weighted"],
        min_angle_rad=fields["min_angle"],
        angle_edge_index=fields["angle_edge"],
        measure=fields["measure"],
        measure_edge_index=fields["measure_edge"],
        stable=_read_only(stable),
        degenerate=polygon.degenerate,
    )


def normalised_margin(value, nominal):
    """Ratio of a stability margin to its nominal value.

    The thesis normalises its margins by their value with the rover on
    horizontal ground: ``S = d_min / d_min^0`` (eq. 3-43) and
    ``eta_i / eta_i^nom`` (eq. 3-46).

    Parameters
    ----------
    value : array_like, shape (...)
        Margin to normalise, any unit; ``+inf`` is allowed and stays ``+inf``.
    nominal : array_like, broadcastable with ``value``
        Nominal margin in the same unit, finite and strictly positive.

    Returns
    -------
    ndarray or numpy scalar
        ``value / nominal``, dimensionless, with the broadcast shape.

    Raises
    ------
    RoverModelError
        If ``value`` holds NaN or ``-inf``, ``nominal`` is not finite and
        positive, or the shapes do not broadcast.
    """
    value_arr = validation.real_array(value, "value", finite=False)
    nominal_arr = validation.real_array(nominal, "nominal", finite=False)
    if np.isnan(value_arr).any() or np.isneginf(value_arr).any():
        raise RoverModelError("value must not hold NaN or -inf; finite values and +inf are allowed.")
    if nominal_arr.size == 0 or not np.isfinite(nominal_arr).all() or (nominal_arr <= 0.0).any():
        raise RoverModelError("nominal must be finite and strictly positive; got "
                              f"{nominal_arr.ravel()[:6]}{'...' if nominal_arr.size > 6 else ''}.")
    try:
        shape = np.broadcast_shapes(value_arr.shape, nominal_arr.shape)
    except ValueError as exc:
        raise RoverModelError(f"value of shape {value_arr.shape} and nominal of shape "
                              f"{nominal_arr.shape} do not broadcast together.") from exc
    return (np.broadcast_to(value_arr, shape) / nominal_arr)[()]


def thesis_angle_margin(
    contact_points_m,
    com_m,
    gravity_dir,
    *,
    nominal_angles_rad=None,
    up=None,
    in_contact=None,
    cyclic_order=None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> ThesisAngleMarginResult:
    """Angle stability margin that accounts for top-heaviness (thesis eq. 3-46).

    ``eta_i`` is the angle between the vertical (the gravity direction) and
    the line through the centre of mass orthogonal to edge ``L_i``, and
    ``S = min_i eta_i / eta_i^nom``.  The angle is measured in the plane
    normal to the edge, which makes it the force angle of
    :func:`force_angle_stability` under gravity alone: it equals the angle
    between the two lines when the edge is horizontal and, unlike that angle,
    is zero exactly at tip-over when the edge is inclined.

    Parameters
    ----------
    contact_points_m : array_like, shape (..., n, 3), or SupportPolygon
        Wheel-ground contact points, m; or the :class:`SupportPolygon` of
        these contacts from :func:`support_polygon`, whose vertices are then
        reused instead of computed again (``up``, ``in_contact`` and
        ``cyclic_order`` come with it and must be left out).
    com_m : array_like, shape (..., 3)
        Centre of mass, m.
    gravity_dir : array_like, shape (..., 3)
        Direction of gravity, any non-zero length.
    nominal_angles_rad : array_like, shape (..., n), optional
        Nominal angle of the edge starting at each contact, rad, finite and
        positive wherever an edge starts: ``contact_angles_rad`` of this
        function in the rover's posture on horizontal ground.  Without it only
        the angles are returned.
    up : array_like, shape (..., 3), optional
        Side from which the polygon is ordered; default ``-gravity_dir``.
    in_contact : array_like of bool, shape (..., n), optional
        Which contacts bear load.  Default: all.
    cyclic_order : sequence of int, length n, optional
        Known counter-clockwise order of the contacts (see
        :func:`support_polygon`).
    tolerance_m : float, optional
        Collinearity tolerance of the hull, m (see :func:`support_polygon`).

    Returns
    -------
    ThesisAngleMarginResult
        Per-edge angles, the angles completed per contact and, with nominal
        angles, the ratios and the margin ``S``.

    Raises
    ------
    RoverModelError
        If an input has the wrong shape or a non-finite value, or a nominal
        angle needed by an existing edge is not finite and positive.
    StaticsError
        If gravity is zero or parallel to an edge, or the centre of mass lies
        on an edge.
    """
    gravity = validation.real_array(validation.required(gravity_dir, "gravity_dir"), "gravity_dir", tail=(3,))
    if up is None and not isinstance(contact_points_m, SupportPolygon):
        up = -gravity
    flat = _prepare(contact_points_m, validation.required(com_m, "com_m"), gravity, None, up, in_contact, tolerance_m,
                    cyclic_order)
    with_nominal = nominal_angles_rad is not None
    if with_nominal:
        nominal = validation.real_array(nominal_angles_rad, "nominal_angles_rad", finite=False)
        if nominal.ndim < 1 or nominal.shape[-1] != flat.n:
            raise RoverModelError(f"nominal_angles_rad must have shape (..., {flat.n}); got {nominal.shape}.")
        nominal = _broadcast_to(nominal, flat.batch_shape + (flat.n,), "nominal_angles_rad")
        nominal = nominal.reshape(flat.size, flat.n)
    per_pose = [("edge", np.intp)] + ([("margin", float)] if with_nominal else [])
    per_edge = ("angles", "contact_angles") + (("ratios",) if with_nominal else ())
    out = _Outputs(flat, per_edge=per_edge, per_pose=tuple(per_pose))
    for block in flat.blocks():
        poly = _block_polygon(flat, block)
        out.store_polygon(block, poly)
        angles, _ = _block_force_angles(poly, flat.com[block].T, flat.force[block].T, None, flat.tolerance_m)
        span = np.maximum(poly.spanning, 0)
        contact_angles = _take_rows(angles, span)  # rows without an edge hold 0 here
        stored = {"angles": angles, "contact_angles": contact_angles}
        if with_nominal:
            nom = nominal[block].T
            bad = poly.is_vertex & ~(np.isfinite(nom) & (nom > 0.0))
            if bad.any():
                k = int(np.nonzero(bad.any(axis=1))[0][0])
                raise RoverModelError("nominal_angles_rad must be finite and positive at every contact that "
                                      f"starts an edge; contact {k} starts one and its nominal angle is "
                                      f"{nom[k][bad[k]][0]!r}.")
            ratios = angles / np.where(poly.is_vertex, nom, 1.0)
            margin, edge = _masked_min(ratios, poly.is_vertex, poly.degenerate)
            stored.update(ratios=ratios, margin=margin, edge=edge)
        else:
            _, edge = _masked_min(angles, poly.is_vertex, poly.degenerate)
            stored.update(edge=edge)
        out.store(block, **stored)
    fields = out.finish(inf_fill=("angles", "ratios") if with_nominal else ("angles",))
    polygon = out.polygon()
    return ThesisAngleMarginResult(
        polygon=polygon,
        angles_rad=fields["angles"],
        contact_angles_rad=fields["contact_angles"],
        ratios=fields.get("ratios"),
        margin=fields.get("margin"),
        edge_index=fields["edge"],
        degenerate=polygon.degenerate,
    )


# --------------------------------------------------------------------------- input handling


@dataclass(frozen=True)
class _Flat:
    """Inputs broadcast to one batch shape and flattened to ``size`` poses."""

    batch_shape: tuple
    size: int
    n: int
    points: np.ndarray  # (size, n, 3)
    com: np.ndarray | None  # (size, 3)
    force: np.ndarray | None  # (size, 3)
    moment: np.ndarray | None  # (size, 3)
    basis: np.ndarray  # (3, 3) shared by every pose, or (size, 3, 3)
    active: np.ndarray  # (size, n) bool
    tolerance_m: float
    cyclic_order: np.ndarray | None  # (n,) int
    given: tuple | None  # (is_vertex, next_vertex with own index, spanning, area) of a polygon passed in

    def blocks(self):
        step = max(1, _BLOCK_ELEMENTS // self.n)
        for start in range(0, self.size, step):
            yield slice(start, min(start + step, self.size))


def _broadcast_to(arr, shape, name):
    try:
        return np.broadcast_to(arr, shape)
    except ValueError as exc:
        raise RoverModelError(f"{name} of shape {arr.shape} does not broadcast to {shape}.") from exc


def _prepare(points, com, force, moment, up, in_contact, tolerance_m, cyclic_order) -> _Flat:
    tolerance_m = validation.positive(tolerance_m, "tolerance_m", unit="m")
    polygon = points if isinstance(points, SupportPolygon) else None
    if polygon is not None:
        if up is not None or in_contact is not None or cyclic_order is not None:
            raise RoverModelError("up, in_contact and cyclic_order come with the SupportPolygon passed as "
                                  "contact_points_m; leave them out.")
        points, up = polygon.contact_points_m, polygon.basis[..., 2, :]
        if up.ndim > 1 and up.size and (up == up.reshape(-1, 3)[0]).all():
            up = up.reshape(-1, 3)[0]  # one plane for every pose: keep the cheaper shared basis
    elif up is None:
        up = (0.0, 0.0, 1.0)
    pts = validation.real_array(points, "contact_points_m", tail=(None, 3))
    n = pts.shape[-2]
    if n < 1:
        raise RoverModelError("contact_points_m must hold at least one contact point.")
    up_arr = validation.real_array(up, "up", tail=(3,))
    vectors = {"com_m": com, "force_n": force, "moment_nm": moment}
    arrays = {name: None if v is None else validation.real_array(v, name, tail=(3,)) for name, v in vectors.items()}
    if in_contact is None:
        active = np.ones((n,), dtype=bool)
    else:
        active = np.asarray(in_contact)
        if active.dtype != bool:
            raise RoverModelError(f"in_contact must be a boolean mask of shape (..., {n}); "
                                  f"got dtype {active.dtype}.")
        if active.ndim < 1 or active.shape[-1] != n:
            raise RoverModelError(f"in_contact must have shape (..., {n}) to match the contacts; "
                                  f"got {active.shape}.")
    order = None
    if cyclic_order is not None:
        order = np.asarray(cyclic_order)
        if (order.shape != (n,) or not np.issubdtype(order.dtype, np.integer)
                or not np.array_equal(np.sort(order), np.arange(n))):
            raise RoverModelError(f"cyclic_order must be a permutation of the {n} contact indices; "
                                  f"got {cyclic_order!r}.")
        order = order.astype(np.intp)
    shapes = [pts.shape[:-2], up_arr.shape[:-1], active.shape[:-1]]
    shapes += [a.shape[:-1] for a in arrays.values() if a is not None]
    try:
        batch_shape = tuple(np.broadcast_shapes(*shapes))
    except ValueError as exc:
        raise RoverModelError("the batch dimensions of the inputs do not broadcast together: "
                              f"{[tuple(s) for s in shapes]}.") from exc
    size = int(np.prod(batch_shape, dtype=np.int64))

    def flat(arr, trailing):
        if arr is None:
            return None
        return np.broadcast_to(arr, batch_shape + trailing).reshape((size,) + trailing)

    force_flat = flat(arrays["force_n"], (3,))
    if force_flat is not None and not (np.einsum("bi,bi->b", force_flat, force_flat) > 0.0).all():
        raise StaticsError("the net force (or gravity_dir) is zero in some pose; the force angle needs a "
                           "non-zero force.")
    up_norm = np.linalg.norm(up_arr, axis=-1, keepdims=True)
    if (up_norm <= 0.0).any():
        raise RoverModelError("up must be a non-zero vector.")
    basis = _plane_basis(up_arr / up_norm)
    if basis.ndim > 2:
        basis = flat(basis, (3, 3))
    given = None
    if polygon is not None:
        is_vertex = flat(polygon.is_vertex, (n,))
        given = (is_vertex, np.where(is_vertex, flat(polygon.next_vertex, (n,)), np.arange(n)),
                 flat(polygon.spanning_vertex, (n,)), flat(polygon.area_m2, ()))
    return _Flat(
        batch_shape=batch_shape,
        size=size,
        n=n,
        points=flat(pts, (n, 3)),
        com=flat(arrays["com_m"], (3,)),
        force=force_flat,
        moment=flat(arrays["moment_nm"], (3,)),
        basis=basis,
        active=flat(active, (n,)),
        tolerance_m=float(tolerance_m),
        cyclic_order=order,
        given=given,
    )


def _plane_basis(up_unit):
    """Rows (e1, e2, up) with e1 x e2 = up; e1 = x and e2 = y when up = z.  Shape (..., 3, 3)."""
    helper = np.zeros(up_unit.shape)
    use_y = np.abs(up_unit[..., 0]) > 0.9
    helper[..., 0] = ~use_y
    helper[..., 1] = use_y
    e1 = helper - np.sum(helper * up_unit, axis=-1, keepdims=True) * up_unit
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(up_unit, e1)
    return np.stack([e1, e2, up_unit], axis=-2)


# --------------------------------------------------------------------------- block helpers
#
# Inside a block, per-contact arrays are laid out (n, b): one row per contact,
# one column per pose, so that loops over the few contacts act on whole rows.


def _select(mask, a, b):
    """Exact ``where(mask, a, b)`` for finite values, by arithmetic (faster than np.where)."""
    return a * mask + b * ~mask


def _take_rows(values, rows):
    """``values[rows[k, j], j]`` for (n, b) arrays."""
    n, b = values.shape
    return values.reshape(-1).take(rows * b + np.arange(b))


def _cyclic_neighbours(alive):
    """Row of the previous and next alive entry of each row, cyclically; 0 where none is alive."""
    n, b = alive.shape
    prev = np.empty((n, b), dtype=np.intp)
    nxt = np.empty((n, b), dtype=np.intp)
    last = np.full(b, -1, dtype=np.intp)
    for k in range(n):
        prev[k] = last
        last = np.where(alive[k], k, last)
    prev = np.where(prev < 0, last, prev)
    first = np.full(b, n, dtype=np.intp)
    for k in range(n - 1, -1, -1):
        nxt[k] = first
        first = np.where(alive[k], k, first)
    nxt = np.where(nxt >= n, first, nxt)
    np.clip(prev, 0, n - 1, out=prev)
    np.clip(nxt, 0, n - 1, out=nxt)
    return prev, nxt


def _masked_min(values, valid, degenerate):
    """Minimum over the valid rows and its first row; 0 and -1 where degenerate."""
    masked = np.where(valid, values, np.inf)
    best = masked.min(axis=0)
    index = (masked == best).argmax(axis=0)
    return np.where(degenerate, 0.0, best), np.where(degenerate, -1, index)


def _project(flat, block, vectors):
    """In-plane coordinates of (3, n, b) vectors for the poses of ``block``."""
    basis = flat.basis
    if basis.ndim == 2:
        if np.array_equal(basis, np.eye(3)):
            return vectors[0], vectors[1]
        e1, e2 = basis[0], basis[1]
        return (e1[0] * vectors[0] + e1[1] * vectors[1] + e1[2] * vectors[2],
                e2[0] * vectors[0] + e2[1] * vectors[1] + e2[2] * vectors[2])
    e = basis[block].T  # (3 components, 3 rows, b)
    return (e[0, 0] * vectors[0] + e[1, 0] * vectors[1] + e[2, 0] * vectors[2],
            e[0, 1] * vectors[0] + e[1, 1] * vectors[1] + e[2, 1] * vectors[2])


@dataclass(frozen=True)
class _BlockPolygon:
    points: np.ndarray  # (3, n, b) contact points
    x: np.ndarray  # (n, b) in-plane coordinates
    y: np.ndarray
    is_vertex: np.ndarray  # (n, b)
    next_vertex: np.ndarray  # (n, b), own index where not a vertex
    spanning: np.ndarray  # (n, b), -1 where degenerate
    n_vertices: np.ndarray  # (b,)
    area: np.ndarray  # (b,)
    degenerate: np.ndarray  # (b,)


def _wrapped(values):
    """Rows k-1 and k+1 of (n, b) values, cyclically, as views of one padded copy."""
    padded = np.concatenate([values[-1:], values, values[:1]])
    return padded[:-2], padded[2:]


def _removable(x, y, alive, ux, uy, wx, wy, tol):
    """Vertices to drop: those lying less than ``tol`` outside the chord of their neighbours."""
    tol2 = tol * tol
    vx, vy = x - ux, y - uy
    cx, cy = wx - ux, wy - uy
    turn = vx * cy - vy * cx  # > 0: the vertex lies outside the chord of its neighbours
    # A vertex within tol of its predecessor has |turn| <= tol |chord| and goes; its
    # predecessor is kept for this pass unless it too duplicates the one before.
    keep = (turn > 0.0) & (turn * turn > tol2 * (cx * cx + cy * cy))
    dx, dy = wx - x, wy - y
    keep |= (dx * dx + dy * dy <= tol2) & (vx * vx + vy * vy > tol2)
    return alive & ~keep & (alive.sum(axis=0) >= 3)


def _first_two_passes(x, y, tol):
    """The first two elimination passes when every row is alive, without index arithmetic.

    The first pass uses fixed neighbours.  Where it removed no two adjacent
    rows, each survivor's neighbours are at most two rows away, so the second
    pass is also written with shifted copies.  Returns the alive mask after
    the first pass, the neighbour rows, and the poses that need more passes.
    """
    n, b = x.shape
    rows = np.arange(n)[:, None]
    (x_prev, x_next), (y_prev, y_next) = _wrapped(x), _wrapped(y)
    remove = _removable(x, y, np.ones((n, b), dtype=bool), x_prev, y_prev, x_next, y_next, tol)
    alive = ~remove
    gone_prev, gone_next = _wrapped(remove)
    x2 = np.concatenate([x[-2:], x, x[:2]])
    y2 = np.concatenate([y[-2:], y, y[:2]])
    ux, uy = _select(gone_prev, x2[:n], x2[1:n + 1]), _select(gone_prev, y2[:n], y2[1:n + 1])
    wx, wy = _select(gone_next, x2[4:], x2[3:n + 3]), _select(gone_next, y2[4:], y2[3:n + 3])
    again = _removable(x, y, alive, ux, uy, wx, wy, tol)
    isolated = ~(remove & gone_next).any(axis=0)
    pending = remove.any(axis=0) & ~(isolated & ~again.any(axis=0))
    return alive, (rows - 1 - gone_prev) % n, (rows + 1 + gone_next) % n, pending


def _eliminate(x, y, alive, tol, all_alive):
    """Drop non-convex vertices of polygons given row by row in cyclic order.

    Every pass removes, at once, each vertex that does not turn left; only
    the poses changed by a pass are examined again.  Returns the surviving
    mask and, for every row, the previous and next surviving row.
    """
    n, b = x.shape
    if all_alive and n >= 5:
        alive, prev, nxt, pending = _first_two_passes(x, y, tol)
        cols = np.nonzero(pending)[0]
    else:
        alive = alive.copy()
        prev = np.empty((n, b), dtype=np.intp)
        nxt = np.empty((n, b), dtype=np.intp)
        cols = np.arange(b)
    while cols.size:
        index = slice(None) if cols.size == b else cols
        sub_alive, sub_x, sub_y = alive[:, index], x[:, index], y[:, index]
        sub_prev, sub_next = _cyclic_neighbours(sub_alive)
        prev[:, index], nxt[:, index] = sub_prev, sub_next
        remove = _removable(sub_x, sub_y, sub_alive, _take_rows(sub_x, sub_prev), _take_rows(sub_y, sub_prev),
                            _take_rows(sub_x, sub_next), _take_rows(sub_y, sub_next), tol)
        alive[:, index] = sub_alive & ~remove
        cols = cols[remove.any(axis=0)]
    return alive, prev, nxt


def _winds_once(x, y, active, all_active):
    """True for poses whose active points, row by row, turn strictly round their centroid once."""
    n, b = x.shape
    count = active.sum(axis=0)
    if all_active:
        dx, dy = x - x.mean(axis=0), y - y.mean(axis=0)
        dxn, dyn = _wrapped(dx)[1], _wrapped(dy)[1]
    else:
        safe = np.maximum(count, 1)
        dx, dy = x - (x * active).sum(axis=0) / safe, y - (y * active).sum(axis=0) / safe
        _, nxt = _cyclic_neighbours(active)
        dxn, dyn = _take_rows(dx, nxt), _take_rows(dy, nxt)
    turns = (dx * dyn - dy * dxn > 0.0) | ~active
    winds = (active & (dy < 0.0) & (dyn >= 0.0)).sum(axis=0)
    return (count < 3) | (turns.all(axis=0) & (winds == 1))


def _angular_order(x, y, active):
    """Per-pose order (n, b) of all points by angle about the centroid of the active ones."""
    count = active.sum(axis=0)
    dx = x - (x * active).sum(axis=0) / np.maximum(count, 1)
    dy = y - (y * active).sum(axis=0) / np.maximum(count, 1)
    span = np.abs(dx) + np.abs(dy)
    ratio = dy / (span + (span == 0.0))
    key = _select(dx >= 0.0, ratio, 2.0 - ratio)  # increases with the angle, from -pi/2 to 3 pi/2
    return np.argsort(key, axis=0, kind="stable")


def _hull_rows(xs, ys, act, tol, all_active):
    """Hull of polygons given row by row in cyclic order, in row positions.

    Returns the vertex mask, the next vertex row (own row where not a vertex),
    the spanning vertex row and the degenerate flag.
    """
    n = xs.shape[0]
    alive, prev, nxt = _eliminate(xs, ys, act, tol, all_active)
    degenerate = alive.sum(axis=0) < 3
    alive &= ~degenerate
    own = np.arange(n)[:, None]
    return alive, _select(alive, nxt, own), _select(alive, own, prev), degenerate


def _hull_sorted(x, y, active, tol):
    """Hull with a per-pose angular sort; arrays indexed by contact."""
    n, b = x.shape
    perm = _angular_order(x, y, active)
    flat_perm = (perm * b + np.arange(b)).reshape(-1)
    xs, ys = x.reshape(-1).take(flat_perm).reshape(n, b), y.reshape(-1).take(flat_perm).reshape(n, b)
    act = active.reshape(-1).take(flat_perm).reshape(n, b)
    alive, nxt, span, degenerate = _hull_rows(xs, ys, act, tol, False)
    is_vertex = np.empty((n, b), dtype=bool)
    next_vertex = np.empty((n, b), dtype=np.intp)
    spanning = np.empty((n, b), dtype=np.intp)
    is_vertex.reshape(-1)[flat_perm] = alive.reshape(-1)
    next_vertex.reshape(-1)[flat_perm] = _take_rows(perm, nxt).reshape(-1)
    spanning.reshape(-1)[flat_perm] = (_take_rows(perm, span) * ~degenerate - degenerate).reshape(-1)
    return is_vertex, next_vertex, spanning


def _block_polygon(flat, block) -> _BlockPolygon:
    points = np.ascontiguousarray(flat.points[block].transpose(2, 1, 0))  # (3, n, b)
    x, y = _project(flat, block, points)
    x, y = np.ascontiguousarray(x), np.ascontiguousarray(y)
    active = np.ascontiguousarray(flat.active[block].T)
    n, b = x.shape
    tol = flat.tolerance_m
    order = flat.cyclic_order
    if flat.given is not None:
        is_vertex, next_vertex, spanning = (np.ascontiguousarray(a[block].T) for a in flat.given[:3])
        area = flat.given[3][block]
        n_vertices = is_vertex.sum(axis=0)
        return _BlockPolygon(points=points, x=x, y=y, is_vertex=is_vertex, next_vertex=next_vertex,
                             spanning=spanning, n_vertices=n_vertices, area=area, degenerate=n_vertices < 3)
    if order is None:
        is_vertex, next_vertex, spanning = _hull_sorted(x, y, active, tol)
    else:
        xs, ys, act = x[order], y[order], active[order]
        all_active = bool(act.all())
        alive, nxt, span, degenerate = _hull_rows(xs, ys, act, tol, all_active)
        is_vertex = np.empty((n, b), dtype=bool)
        next_vertex = np.empty((n, b), dtype=np.intp)
        spanning = np.empty((n, b), dtype=np.intp)
        is_vertex[order] = alive
        next_vertex[order] = order[nxt]
        spanning[order] = order[span] * ~degenerate - degenerate
        misordered = np.nonzero(~_winds_once(xs, ys, act, all_active))[0]
        if misordered.size:
            sub = _hull_sorted(x[:, misordered], y[:, misordered], active[:, misordered], tol)
            for target, source in zip((is_vertex, next_vertex, spanning), sub):
                target[:, misordered] = source
    n_vertices = is_vertex.sum(axis=0)
    degenerate = n_vertices < 3
    area = 0.5 * (x * _take_rows(y, next_vertex) - y * _take_rows(x, next_vertex)).sum(axis=0)
    return _BlockPolygon(points=points, x=x, y=y, is_vertex=is_vertex, next_vertex=next_vertex,
                         spanning=spanning, n_vertices=n_vertices, area=area, degenerate=degenerate)


def _block_margin(poly, com_x, com_y):
    """Support-margin fields of one block; com_x, com_y have shape (b,)."""
    x, y, valid = poly.x, poly.y, poly.is_vertex
    ex = _take_rows(x, poly.next_vertex) - x
    ey = _take_rows(y, poly.next_vertex) - y
    length2 = ex * ex + ey * ey + ~valid
    tx, ty = com_x - x, com_y - y
    distances = (ex * ty - ey * tx) / np.sqrt(length2)
    line_min, line_edge = _masked_min(distances, valid, poly.degenerate)
    inside = ~poly.degenerate & (line_min >= 0.0)
    signed = line_min.copy()
    edge = line_edge.copy()
    outside = np.nonzero(~inside & ~poly.degenerate)[0]
    if outside.size:
        t = np.clip((tx[:, outside] * ex[:, outside] + ty[:, outside] * ey[:, outside]) / length2[:, outside],
                    0.0, 1.0)
        gx = tx[:, outside] - t * ex[:, outside]
        gy = ty[:, outside] - t * ey[:, outside]
        gap, gap_edge = _masked_min(np.sqrt(gx * gx + gy * gy), valid[:, outside], poly.degenerate[outside])
        signed[outside] = -gap
        edge[outside] = gap_edge
    margin = np.maximum(signed, 0.0)
    return {"distances": distances, "margin": margin, "signed": signed, "edge": edge, "inside": inside}


def _block_force_angles(poly, com, force, moment, tol):
    """Signed force angles and weighted measures (n, b) of one block.

    ``com``, ``force`` and ``moment`` have shape (3, b).
    """
    valid = poly.is_vertex
    p = poly.points
    end = [_take_rows(p[i], poly.next_vertex) for i in range(3)]
    ax, ay, az = (end[i] - p[i] for i in range(3))
    norm = np.sqrt(ax * ax + ay * ay + az * az + ~valid)
    ax, ay, az = ax / norm, ay / norm, az / norm

    def perpendicular(vx, vy, vz):
        along = vx * ax + vy * ay + vz * az
        return vx - along * ax, vy - along * ay, vz - along * az

    lx, ly, lz = perpendicular(end[0] - com[0], end[1] - com[1], end[2] - com[2])
    lever2 = lx * lx + ly * ly + lz * lz
    on_axis = valid & (lever2 <= tol * tol)
    if on_axis.any():
        k = int(np.nonzero(on_axis.any(axis=1))[0][0])
        raise StaticsError(f"the centre of mass lies on the tip-over axis starting at contact {k}; the force angle "
                           "is undefined there.")
    fx, fy, fz = perpendicular(force[0], force[1], force[2])
    scale = np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
    if moment is not None:
        # Moment about the axis as a couple: (unit(l) x (a a^T) n) / |l| = (a . n) (l x a) / |l|^2.
        along = (moment[0] * ax + moment[1] * ay + moment[2] * az) / (lever2 + ~valid)
        fx = fx + along * (ly * az - lz * ay)
        fy = fy + along * (lz * ax - lx * az)
        fz = fz + along * (lx * ay - ly * ax)
    force2 = fx * fx + fy * fy + fz * fz
    parallel = valid & (force2 <= (1e-12 * scale) ** 2)
    if parallel.any():
        k = int(np.nonzero(parallel.any(axis=1))[0][0])
        raise StaticsError(f"the net force is parallel to the tip-over axis starting at contact {k} with no moment "
                           "about it; the force angle is undefined there.")
    # (l x f) . a and l . f; |d| |f| = |l x f| = |(l x f) . a| since l and f are normal to a.
    sine = ax * (ly * fz - lz * fy) + ay * (lz * fx - lx * fz) + az * (lx * fy - ly * fx)
    cosine = lx * fx + ly * fy + lz * fz
    with np.errstate(divide="ignore"):
        theta = np.arctan(sine / (cosine + ~valid))  # rows without an edge give arctan(0) = 0
    theta = theta + np.copysign(np.pi, sine) * (cosine < 0.0)
    return theta, theta * np.abs(sine)


# --------------------------------------------------------------------------- output assembly


def _read_only(arr):
    arr = np.asarray(arr)
    if arr.ndim == 0:
        return arr[()]
    arr.flags.writeable = False
    return arr


class _Outputs:
    """Collects block results, laid out (n, poses), and shapes them to the batch at the end."""

    def __init__(self, flat, per_edge, per_pose):
        self.flat = flat
        size, n = flat.size, flat.n
        self.edge_fields = {name: np.empty((n, size)) for name in per_edge}
        self.pose_fields = {name: np.empty(size, dtype=dtype) for name, dtype in per_pose}
        self.is_vertex = np.empty((n, size), dtype=bool)
        self.next_vertex = np.empty((n, size), dtype=np.intp)
        self.spanning = np.empty((n, size), dtype=np.intp)
        self.area = np.empty(size)

    def store_polygon(self, block, poly):
        self.is_vertex[:, block] = poly.is_vertex
        self.next_vertex[:, block] = poly.next_vertex
        self.spanning[:, block] = poly.spanning
        self.area[block] = poly.area

    def store(self, block, **fields):
        for name, value in fields.items():
            if name in self.edge_fields:
                self.edge_fields[name][:, block] = value
            else:
                self.pose_fields[name][block] = value

    def _per_contact(self, values):
        return _read_only(np.ascontiguousarray(values.T).reshape(self.flat.batch_shape + (self.flat.n,)))

    def finish(self, inf_fill):
        result = {}
        for name, value in self.edge_fields.items():
            if name in inf_fill:
                np.putmask(value, ~self.is_vertex, np.inf)
            result[name] = self._per_contact(value)
        for name, value in self.pose_fields.items():
            result[name] = _read_only(value.reshape(self.flat.batch_shape))
        return result

    def polygon(self):
        flat = self.flat
        shape, n = flat.batch_shape, flat.n
        is_vertex = self.is_vertex
        n_vertices = is_vertex.sum(axis=0)
        if flat.basis.ndim == 2:
            basis = np.broadcast_to(flat.basis, shape + (3, 3))
        else:
            basis = flat.basis.reshape(shape + (3, 3))
        return SupportPolygon(
            contact_points_m=_read_only(np.array(flat.points).reshape(shape + (n, 3))),
            basis=_read_only(basis),
            is_vertex=self._per_contact(is_vertex),
            next_vertex=self._per_contact(np.where(is_vertex, self.next_vertex, -1)),
            spanning_vertex=self._per_contact(self.spanning),
            n_vertices=_read_only(n_vertices.reshape(shape)),
            area_m2=_read_only(self.area.reshape(shape)),
            degenerate=_read_only((n_vertices < 3).reshape(shape)),
        )


# --------------------------------------------------------------------------- rover postures

#: Standard gravity (Earth), m/s^2; Mars's is 3.711 m/s^2.
EARTH_GRAVITY_M_S2 = 9.80665
MARS_GRAVITY_M_S2 = 3.711


@dataclass(frozen=True)
class StabilityMargins:
    """Stability of a rover posture (thesis 3.5.1), for one pose or a batch (shapes ``(...)``).

    Attributes
    ----------
    support_margin : ndarray
        ``S = d_min / d_min^0`` (3-43): the distance from the centre of mass, projected on the horizontal plane, to
        the nearest edge of the support polygon (3-44, 3-45), over its value on horizontal ground; 0 once the
        centre of mass leaves the polygon.
    support_distance_m : ndarray
        ``d_min``, m (0 outside); ``signed_support_distance_m`` keeps the sign (negative outside).
    force_angle_margin : ndarray
        ``S = min_i eta_i / eta_i^nom`` (3-46): the top-heaviness margin, 0 at tip-over, negative beyond.
    force_angle_rad : ndarray
        Smallest force angle of Papadopoulos and Rey under the net force on the centre of mass, rad.
    force_angle_measure : ndarray
        Their weighted measure ``beta = min_i theta_i |d_i| |f_i|`` (rad N m).
    tipping_edge : ndarray of int, shape (..., 2)
        Wheels (wheel order) at the ends of the edge that sets ``force_angle_margin``; -1 when degenerate.
    center_of_mass_m : ndarray, shape (..., 3)
        Centre of mass of the whole rover (mass distribution in its configuration), map frame, m.
    stable : ndarray of bool
        The rover does not tip (every force angle positive).
    """

    support_margin: np.ndarray
    support_distance_m: np.ndarray
    signed_support_distance_m: np.ndarray
    force_angle_margin: np.ndarray
    force_angle_rad: np.ndarray
    force_angle_measure: np.ndarray
    tipping_edge: np.ndarray
    center_of_mass_m: np.ndarray
    stable: np.ndarray


def _nominal_stability(geometry):
    """Support distance and per-edge thesis angles of the geometry standing on horizontal ground."""
    cached = _NOMINAL_CACHE.get(geometry)
    if cached is not None:
        return cached
    from .mass import rover_center_of_mass

    nom = geometry.nominal
    w = geometry.track_width_m
    side = np.array([[nom.rear_axle_m[0], 0.0, 0.0], [0.0, 0.0, 0.0], [nom.front_axle_m[0], 0.0, 0.0]])
    wheels = np.concatenate([side, side + [0.0, w, 0.0]]) + [0.0, 0.0, geometry.wheel_radius_m]
    contacts = wheels - [0.0, 0.0, geometry.wheel_radius_m]
    bp = np.array([nom.bogie_pivot_m[0], 0.0, nom.bogie_pivot_m[1] + geometry.wheel_radius_m])
    rp = np.array([nom.rocker_pivot_m[0], 0.0, nom.rocker_pivot_m[1] + geometry.wheel_radius_m])
    pivots = np.stack([rp, bp, rp + [0.0, w, 0.0], bp + [0.0, w, 0.0]])
    body = (pivots[0] + pivots[2]) / 2.0
    com = rover_center_of_mass(geometry.mass, body, np.eye(3), wheels, pivots)
    margin = support_polygon_margin(contacts, com, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
    angles = thesis_angle_margin(contacts, com, (0.0, 0.0, -1.0), cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
    value = (float(margin.margin_m), np.asarray(angles.contact_angles_rad, dtype=float))
    if not value[0] > 0.0:
        raise StaticsError(f"geometry {geometry.name!r}: the centre of mass is not inside the support polygon on "
                           "horizontal ground, so its margins cannot be normalised")
    _NOMINAL_CACHE[geometry] = value
    return value


_NOMINAL_CACHE: dict = {}


def stability_margin(posture, geometry, *, gravity_m_s2: float = EARTH_GRAVITY_M_S2,
                     external_force_n=None, external_moment_nm=None) -> StabilityMargins:
    """Stability margins of a rover posture (thesis 3.5.1), from the centre of mass of its whole mass distribution.

    Parameters
    ----------
    posture : Posture or PostureBatch
        From :func:`rover_model.kinematics.solve_posture` or :func:`~rover_model.kinematics.solve_posture_batch`;
        batch rows that were not solved give NaN margins (their ``status`` says why).
    geometry : RoverGeometry
        The geometry the posture was solved with (its mass distribution and manipulator configuration).
    gravity_m_s2 : float
        Gravitational acceleration, m/s^2 (Earth by default; ``MARS_GRAVITY_M_S2`` for Mars).
    external_force_n, external_moment_nm : array_like, shape (..., 3), optional
        Other forces on the rover (a manipulator pushing on a rock), applied at the centre of mass, map frame.

    Returns
    -------
    StabilityMargins
    """
    from .mass import rover_center_of_mass

    g = float(gravity_m_s2)
    if not np.isfinite(g) or g <= 0.0:
        raise RoverModelError(f"gravity_m_s2 must be a finite acceleration > 0 m/s^2; got {gravity_m_s2!r}")
    batch = np.ndim(posture.roll_rad) > 0
    ok = np.asarray(posture.status == 0) if batch else np.array(True)
    sel = (lambda a: np.asarray(a)[ok]) if batch else (lambda a: np.asarray(a)[None])
    contacts = sel(posture.contact_points_m)
    com = rover_center_of_mass(geometry.mass, sel(posture.body_position_m), sel(posture.rotation),
                               sel(posture.wheel_centers_m), sel(posture.pivot_positions_m))
    weight = np.array([0.0, 0.0, -geometry.total_mass_kg * g])
    force = np.broadcast_to(weight, com.shape).copy()
    moment = None
    if external_force_n is not None:
        force = force + sel(np.broadcast_to(np.asarray(external_force_n, float), np.shape(posture.roll_rad) + (3,)))
    if external_moment_nm is not None:
        moment = sel(np.broadcast_to(np.asarray(external_moment_nm, float), np.shape(posture.roll_rad) + (3,)))
    d0, eta_nom = _nominal_stability(geometry)
    polygon = support_polygon(contacts, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
    margin = support_polygon_margin(polygon, com)
    fa = force_angle_stability(polygon, com, force, moment_nm=moment)
    if moment is None:
        # Without an external moment the thesis's eta_i are these force angles (see thesis_angle_margin): the
        # ratio to the nominal angle of the edge's starting contact, minimum over the edges.
        ratios = np.asarray(fa.angles_rad) / eta_nom
        edge_start = np.where(np.asarray(fa.degenerate), -1, np.argmin(ratios, axis=-1))
        thesis_margin = np.where(np.asarray(fa.degenerate), 0.0,
                                 np.take_along_axis(ratios, np.maximum(edge_start, 0)[..., None], -1)[..., 0])
    else:
        angles = thesis_angle_margin(polygon, com, force,
                                     nominal_angles_rad=np.broadcast_to(eta_nom, contacts.shape[:-1]))
        edge_start = np.asarray(angles.edge_index)
        thesis_margin = np.asarray(angles.margin)
    nxt = np.asarray(polygon.next_vertex)
    edge_end = np.where(edge_start >= 0, np.take_along_axis(nxt, np.maximum(edge_start, 0)[..., None], -1)[..., 0],
                        -1)
    values = {
        "support_margin": np.asarray(margin.margin_m) / d0,
        "support_distance_m": np.asarray(margin.margin_m),
        "signed_support_distance_m": np.asarray(margin.signed_margin_m),
        "force_angle_margin": thesis_margin,
        "force_angle_rad": np.asarray(fa.min_angle_rad),
        "force_angle_measure": np.asarray(fa.measure),
        "tipping_edge": np.stack([edge_start, edge_end], -1),
        "center_of_mass_m": com,
        "stable": np.asarray(fa.stable),
    }
    out = {}
    for key, value in values.items():
        if batch:
            full_shape = ok.shape + value.shape[1:]
            if value.dtype == bool:
                full = np.zeros(full_shape, dtype=bool)
            elif np.issubdtype(value.dtype, np.integer):
                full = np.full(full_shape, -1, dtype=value.dtype)
            else:
                full = np.full(full_shape, np.nan)
            full[ok] = value
            out[key] = full
        else:
            out[key] = value[0] if value.ndim > 1 or key in ("tipping_edge", "center_of_mass_m") else value[0][()]
    return StabilityMargins(**out)
