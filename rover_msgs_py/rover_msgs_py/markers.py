"""RViz markers of the rover, its contact forces and the terrain (``/rover/markers``).

Pure functions from the core's results (:class:`rover_model.kinematics.Posture`,
:class:`rover_model.geometry.RoverGeometry`, :class:`rover_model.terrain.Terrain`
and per-wheel force arrays) to ``visualization_msgs/MarkerArray``: the graphical
view of the rover of thesis 2.4 (links, wheels, ground) with the forces of
chapter 3 drawn at the contacts.  No node, no graph, no clock.

Markers
-------
Every marker is in frame ``map`` (positions in metres) with an infinite lifetime.
Its ``(ns, id)`` names the same object in every update, so a new array replaces
the previous one in place:

====================  ======  ===============  ============================================================
namespace             ids     type             content
====================  ======  ===============  ============================================================
``body``              0       LINE_LIST        rectangle through the two rocker-body pivots (half a
                                               wheelbase long) and the differential axle between them
``rockers``           0, 1    LINE_LIST        right, left rocker: rocker-body pivot to rear wheel centre
                                               and to bogie pivot
``bogies``            0, 1    LINE_LIST        right, left bogie: bogie pivot to middle and front wheel
                                               centres
``wheels``            0..5    CYLINDER         wheel order; axis along the axle, diameter ``2 r``, height
                                               the wheel width; coloured by the wheel's diagnostic level
``normal_forces``     0..5    ARROW            from the contact point along the contact normal, length
                                               ``scale N`` (m, ``scale`` in m/N)
``traction_forces``   0..5    ARROW            from the contact point along the ground tangent (forward
                                               positive), length ``scale T``; points backwards when T < 0
``terrain``           0       TRIANGLE_LIST    the terrain's facets (the anti-diagonal split of
                                               :mod:`rover_model.terrain`), decimated to a point budget,
                                               coloured by height
====================  ======  ===============  ============================================================

An arrow whose length is below :data:`MIN_ARROW_LENGTH_M` (no force, or no force
estimate) is sent as ``DELETE`` with its id, so RViz never draws a degenerate arrow;
:func:`delete_rover_markers` removes every rover marker and keeps the terrain;
:func:`delete_all_marker` is the ``DELETEALL`` command that clears everything a
display holds (sent first, it clears what an earlier run left).  RViz applies the
markers of an array in order.

Widths (line width, arrow shaft and head) scale with the wheel radius, so the
laboratory rover and LSR-1 both look proportionate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from rover_model import validation
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import Posture, quaternion_xyzw
from rover_model.terrain import Terrain

from rover_msgs_py.conversions import _stamp
from rover_msgs_py.errors import MessageError
from rover_msgs_py.interface import MAP_FRAME, N_WHEELS

__all__ = [
    "BODY_NS", "ROCKERS_NS", "BOGIES_NS", "WHEELS_NS", "NORMAL_FORCES_NS", "TRACTION_FORCES_NS", "TERRAIN_NS",
    "ROVER_MARKER_IDS", "DEFAULT_FORCE_ARROW_SCALE_M_PER_N", "DEFAULT_TERRAIN_MAX_POINTS", "MIN_ARROW_LENGTH_M",
    "POINTS_PER_CELL", "level_color", "rover_markers", "delete_rover_markers", "delete_terrain_marker",
    "delete_all_marker",
    "terrain_decimation_step", "terrain_mesh_vertices", "terrain_marker",
]

BODY_NS = "body"
ROCKERS_NS = "rockers"
BOGIES_NS = "bogies"
WHEELS_NS = "wheels"
NORMAL_FORCES_NS = "normal_forces"
TRACTION_FORCES_NS = "traction_forces"
TERRAIN_NS = "terrain"
#: The ids of every rover marker (all but the terrain), by namespace.
ROVER_MARKER_IDS: dict[str, tuple[int, ...]] = {
    BODY_NS: (0,),
    ROCKERS_NS: (0, 1),
    BOGIES_NS: (0, 1),
    WHEELS_NS: tuple(range(N_WHEELS)),
    NORMAL_FORCES_NS: tuple(range(N_WHEELS)),
    TRACTION_FORCES_NS: tuple(range(N_WHEELS)),
}
#: Default length of a force arrow per newton, m/N (the laboratory rover's 9 N wheel load is drawn 9 cm long).
DEFAULT_FORCE_ARROW_SCALE_M_PER_N = 0.01
#: Default point budget of the terrain mesh (a TRIANGLE_LIST point is one triangle vertex).
DEFAULT_TERRAIN_MAX_POINTS = 20_000
#: Arrows shorter than this are deleted rather than drawn, m.
MIN_ARROW_LENGTH_M = 1e-6
#: TRIANGLE_LIST points per terrain cell (two triangles).
POINTS_PER_CELL = 6

_LINK_COLOR = (0.25, 0.35, 0.55, 1.0)
_BODY_COLOR = (0.15, 0.2, 0.3, 1.0)
_NORMAL_COLOR = (0.1, 0.45, 0.95, 1.0)
_TRACTION_COLOR = (0.95, 0.45, 0.05, 1.0)
_NO_LEVEL_COLOR = (0.35, 0.35, 0.35, 1.0)
_LEVEL_COLORS = {
    DiagnosticStatus.OK: (0.15, 0.7, 0.2, 1.0),
    DiagnosticStatus.WARN: (1.0, 0.75, 0.0, 1.0),
    DiagnosticStatus.ERROR: (0.9, 0.1, 0.1, 1.0),
    DiagnosticStatus.STALE: (0.6, 0.6, 0.6, 1.0),
}
_TERRAIN_LOW_COLOR = np.array([0.30, 0.22, 0.14])
_TERRAIN_HIGH_COLOR = np.array([0.88, 0.78, 0.58])


# ------------------------------------------------------------------------------------------------------- helpers
def _color(rgba: Sequence[float]) -> ColorRGBA:
    r, g, b, a = (float(v) for v in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _points(xyz: np.ndarray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(xyz, dtype=np.float64).tolist()]


def _marker(ns: str, marker_id: int, marker_type: int, stamp: Time, frame_id: str) -> Marker:
    m = Marker()
    m.header.stamp = Time(sec=stamp.sec, nanosec=stamp.nanosec)
    m.header.frame_id = frame_id
    m.ns = ns
    m.id = int(marker_id)
    m.type = marker_type
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    return m


def _deleted(ns: str, marker_id: int, stamp: Time, frame_id: str) -> Marker:
    m = _marker(ns, marker_id, Marker.ARROW, stamp, frame_id)
    m.action = Marker.DELETE
    return m


def _line_list(ns: str, marker_id: int, segments: np.ndarray, width_m: float, rgba, stamp: Time,
               frame_id: str) -> Marker:
    """A LINE_LIST of segments (k, 2, 3)."""
    m = _marker(ns, marker_id, Marker.LINE_LIST, stamp, frame_id)
    m.scale.x = float(width_m)
    m.color = _color(rgba)
    m.points = _points(np.asarray(segments).reshape(-1, 3))
    return m


def level_color(level: Any) -> ColorRGBA:
    """Colour of a diagnostic level: OK green, WARN amber, ERROR red, STALE light grey; None dark grey.

    Parameters
    ----------
    level : bytes or None
        A ``DiagnosticStatus`` level constant (``DiagnosticStatus.OK`` ...), or None for "no status".
    """
    if level is None:
        return _color(_NO_LEVEL_COLOR)
    key = bytes(level) if isinstance(level, (bytes, bytearray)) else bytes([int(level)])
    if key not in _LEVEL_COLORS:
        raise MessageError(f"unknown diagnostic level {level!r}; use the DiagnosticStatus constants.")
    return _color(_LEVEL_COLORS[key])


# ---------------------------------------------------------------------------------------------------- the rover
def _contact_directions(posture: Posture) -> tuple[np.ndarray, np.ndarray]:
    """Ground tangent and contact normal of each wheel (6, 3), map frame, as in the planar statics."""
    yaw = float(posture.yaw_rad)
    xpp = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    ypp = np.asarray(posture.rotation, dtype=np.float64)[:, 1]
    zpp = np.cross(xpp, ypp)
    alpha = np.asarray(posture.contact_angles_rad, dtype=np.float64)[:, None]
    tangent = np.cos(alpha) * xpp + np.sin(alpha) * zpp
    normal = -np.sin(alpha) * xpp + np.cos(alpha) * zpp
    return tangent, normal


def _arrow(ns: str, marker_id: int, start: np.ndarray, vector: np.ndarray, shaft_m: float, rgba, stamp: Time,
           frame_id: str) -> Marker:
    if float(np.linalg.norm(vector)) < MIN_ARROW_LENGTH_M:
        return _deleted(ns, marker_id, stamp, frame_id)
    m = _marker(ns, marker_id, Marker.ARROW, stamp, frame_id)
    m.scale.x = shaft_m          # shaft diameter
    m.scale.y = 2.0 * shaft_m    # head diameter
    m.scale.z = 0.0              # head length: RViz's default share of the arrow
    m.color = _color(rgba)
    m.points = _points(np.stack([start, start + vector]))
    return m


def rover_markers(geometry: RoverGeometry, posture: Posture, stamp: Any, *, normal_forces_n: Any = None,
                  traction_forces_n: Any = None, wheel_levels: Sequence[Any] | None = None,
                  force_arrow_scale_m_per_n: float = DEFAULT_FORCE_ARROW_SCALE_M_PER_N,
                  frame_id: str = MAP_FRAME) -> MarkerArray:
    """The rover in a posture, with its contact forces, as markers (table in the module docstring).

    Parameters
    ----------
    geometry : rover_model.geometry.RoverGeometry
        The geometry the posture was solved with (wheel radius and width, wheelbase, track).
    posture : rover_model.kinematics.Posture
        Map-frame positions of the pivots, wheel centres and contacts, m.
    stamp : Time, rclpy Time or float
        Header stamp of every marker.
    normal_forces_n, traction_forces_n : array_like, shape (6,), optional
        N_i and T_i of each wheel (wheel order), N; finite.  Omitted: the arrows are deleted.
    wheel_levels : sequence of 6 levels, optional
        ``DiagnosticStatus`` level of each wheel (wheel order), for the wheel colours; omitted: dark grey.
    force_arrow_scale_m_per_n : float, optional
        Arrow length per newton, m/N, > 0.
    frame_id : str, optional
        Frame of the posture; default ``"map"``.

    Returns
    -------
    visualization_msgs.msg.MarkerArray
        In this order: body, rockers (right, left), bogies (right, left), six wheels, six normal force arrows,
        six traction force arrows (24 markers).

    Raises
    ------
    MessageError
        For forces that are not six finite values, unknown levels, a non-positive scale or a posture with
        non-finite positions.
    """
    t = _stamp(stamp)
    scale = validation.positive(force_arrow_scale_m_per_n, "force_arrow_scale_m_per_n", error=MessageError,
                                unit="m/N")
    pivots = np.asarray(posture.pivot_positions_m, dtype=np.float64)
    centers = np.asarray(posture.wheel_centers_m, dtype=np.float64)
    contacts = np.asarray(posture.contact_points_m, dtype=np.float64)
    rotation = np.asarray(posture.rotation, dtype=np.float64)
    for what, arr in (("pivot positions", pivots), ("wheel centres", centers), ("contact points", contacts),
                      ("rotation", rotation)):
        if not np.all(np.isfinite(arr)):
            raise MessageError(f"the posture's {what} must be finite to draw the rover.")
    r = geometry.wheel_radius_m
    width = 0.1 * r
    x_b, y_b, z_b = rotation[:, 0], rotation[:, 1], rotation[:, 2]
    out = []

    # Body: a rectangle through the two rocker-body pivots, half a wheelbase long, and the differential axle.
    half = 0.25 * geometry.wheelbase_m * x_b
    right, left = pivots[0], pivots[2]
    corners = np.stack([right - half, right + half, left + half, left - half])
    body = [(corners[i], corners[(i + 1) % 4]) for i in range(4)] + [(right, left)]
    out.append(_line_list(BODY_NS, 0, np.array(body), width, _BODY_COLOR, t, frame_id))
    # Rockers and bogies of each side (wheel indices 0..2 right, 3..5 left; pivots 0, 1 right, 2, 3 left).
    for side in (0, 1):
        rocker, bogie, rear = pivots[2 * side], pivots[2 * side + 1], centers[3 * side]
        out.append(_line_list(ROCKERS_NS, side, np.array([(rocker, rear), (rocker, bogie)]), width, _LINK_COLOR,
                              t, frame_id))
    for side in (0, 1):
        bogie = pivots[2 * side + 1]
        middle, front = centers[3 * side + 1], centers[3 * side + 2]
        out.append(_line_list(BOGIES_NS, side, np.array([(bogie, middle), (bogie, front)]), width, _LINK_COLOR,
                              t, frame_id))
    # Wheels: the cylinder's axis (marker z) along the axle y_b; x_b and -z_b complete a right-handed frame.
    levels = [None] * N_WHEELS if wheel_levels is None else list(wheel_levels)
    if len(levels) != N_WHEELS:
        raise MessageError(f"wheel_levels must hold {N_WHEELS} levels in wheel order; got {len(levels)}.")
    qx, qy, qz, qw = (float(v) for v in quaternion_xyzw(np.stack([x_b, -z_b, y_b], axis=1)))
    for i in range(N_WHEELS):
        m = _marker(WHEELS_NS, i, Marker.CYLINDER, t, frame_id)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in centers[i])
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = qx, qy, qz, qw
        m.scale.x = m.scale.y = 2.0 * r
        m.scale.z = float(geometry.wheel_width_m)
        m.color = level_color(levels[i])
        out.append(m)
    # Force arrows at the contacts.
    tangent, normal = _contact_directions(posture)
    shaft = 0.12 * r
    for ns, forces, direction, rgba, what in (
            (NORMAL_FORCES_NS, normal_forces_n, normal, _NORMAL_COLOR, "the normal forces"),
            (TRACTION_FORCES_NS, traction_forces_n, tangent, _TRACTION_COLOR, "the traction forces")):
        values = (np.zeros(N_WHEELS) if forces is None
                  else validation.real_vector(forces, what, N_WHEELS, error=MessageError, unit="N"))
        for i in range(N_WHEELS):
            out.append(_arrow(ns, i, contacts[i], scale * values[i] * direction[i], shaft, rgba, t, frame_id))
    return MarkerArray(markers=out)


def delete_rover_markers(stamp: Any = 0.0, frame_id: str = MAP_FRAME) -> MarkerArray:
    """``DELETE`` of every rover marker (:data:`ROVER_MARKER_IDS`); the terrain stays.

    For a rover whose posture is no longer known.  ``stamp`` and ``frame_id`` only fill the headers.
    """
    t = _stamp(stamp)
    return MarkerArray(markers=[_deleted(ns, i, t, frame_id) for ns, ids in ROVER_MARKER_IDS.items() for i in ids])


def delete_terrain_marker(stamp: Any = 0.0, frame_id: str = MAP_FRAME) -> Marker:
    """``DELETE`` of the terrain marker (ns ``terrain``, id 0), for a terrain no longer known."""
    return _deleted(TERRAIN_NS, 0, _stamp(stamp), frame_id)


def delete_all_marker() -> Marker:
    """The ``DELETEALL`` marker: RViz drops every marker it holds from this topic (put it first in an array)."""
    m = Marker()
    m.action = Marker.DELETEALL
    return m


# ------------------------------------------------------------------------------------------------------ terrain
def _grid_indices(n: int, step: int) -> np.ndarray:
    """Every ``step``-th index of 0..n-1, with the last one always included (the mesh covers the whole map)."""
    idx = np.arange(0, n, step)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def terrain_decimation_step(shape: tuple[int, int], max_points: int) -> int:
    """Smallest grid step that keeps the terrain mesh within a point budget.

    With step ``k`` the mesh keeps rows and columns ``0, k, 2k, ...`` and the last one, and draws each cell of
    that coarser grid as two triangles (:data:`POINTS_PER_CELL` points).

    Parameters
    ----------
    shape : (int, int)
        ``(n_rows, n_cols)`` of the terrain grid, each >= 2.
    max_points : int
        Largest number of TRIANGLE_LIST points, >= :data:`POINTS_PER_CELL`.

    Returns
    -------
    int
        ``k >= 1``; 1 when the full grid fits.

    Raises
    ------
    MessageError
        For a budget below one cell or a grid under 2 x 2.
    """
    n_rows, n_cols = (int(v) for v in shape)
    if n_rows < 2 or n_cols < 2:
        raise MessageError(f"a terrain grid has at least 2 x 2 points; got {n_rows} x {n_cols}.")
    if isinstance(max_points, bool) or int(max_points) != max_points or max_points < POINTS_PER_CELL:
        raise MessageError(
            f"the terrain marker's point budget must be an integer >= {POINTS_PER_CELL} (one cell); got "
            f"{max_points!r}.")

    def points(k: int) -> int:
        return POINTS_PER_CELL * (len(_grid_indices(n_rows, k)) - 1) * (len(_grid_indices(n_cols, k)) - 1)

    # The count falls as the step grows (not strictly: the kept last line); a lower bound then a scan.
    k = max(1, math.floor(math.sqrt(POINTS_PER_CELL * (n_rows - 1) * (n_cols - 1) / max_points)))
    while points(k) > max_points:
        k += 1
    return k


def terrain_mesh_vertices(terrain: Terrain, max_points: int = DEFAULT_TERRAIN_MAX_POINTS) -> np.ndarray:
    """The terrain's facets as triangle vertices, decimated to a point budget.

    Each cell of the (decimated) grid gives the two triangles of :mod:`rover_model.terrain`'s anti-diagonal split,
    lower-left ``(r, c), (r, c+1), (r+1, c)`` then upper-right ``(r+1, c+1), (r+1, c), (r, c+1)``, both
    counter-clockwise seen from above (normals up).  At step 1 the mesh is the terrain surface exactly.

    Parameters
    ----------
    terrain : rover_model.terrain.Terrain
    max_points : int, optional
        Largest number of vertices (see :func:`terrain_decimation_step`).

    Returns
    -------
    numpy.ndarray, shape (6 m, 3)
        Map-frame vertices (x, y, z), m; ``m`` cells, ``6 m <= max_points``.
    """
    step = terrain_decimation_step(terrain.shape, max_points)
    rows = _grid_indices(terrain.n_rows, step)
    cols = _grid_indices(terrain.n_cols, step)
    x0, y0 = terrain.origin_m
    h = terrain.spacing_m
    gx, gy = np.meshgrid(x0 + h * cols, y0 + h * rows)
    grid = np.stack([gx, gy, np.asarray(terrain.heights_m)[np.ix_(rows, cols)]], axis=-1)   # (nr, nc, 3)
    p00, p01 = grid[:-1, :-1], grid[:-1, 1:]
    p10, p11 = grid[1:, :-1], grid[1:, 1:]
    cells = np.stack([p00, p01, p10, p11, p10, p01], axis=2)                                  # (nr-1, nc-1, 6, 3)
    return cells.reshape(-1, 3)


def terrain_marker(terrain: Terrain, stamp: Any, *, max_points: int = DEFAULT_TERRAIN_MAX_POINTS,
                   frame_id: str = MAP_FRAME) -> Marker:
    """The terrain as one TRIANGLE_LIST marker (ns ``terrain``, id 0), coloured by height.

    Parameters
    ----------
    terrain : rover_model.terrain.Terrain
    stamp : Time, rclpy Time or float
    max_points : int, optional
        Point budget (:func:`terrain_decimation_step`).
    frame_id : str, optional
        The terrain's frame; default ``"map"``.

    Returns
    -------
    visualization_msgs.msg.Marker
        ``points`` from :func:`terrain_mesh_vertices`, one colour per point (dark brown at the lowest height,
        sand at the highest), identity pose and unit scale.
    """
    vertices = terrain_mesh_vertices(terrain, max_points)
    m = _marker(TERRAIN_NS, 0, Marker.TRIANGLE_LIST, _stamp(stamp), frame_id)
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color = _color((*((_TERRAIN_LOW_COLOR + _TERRAIN_HIGH_COLOR) / 2.0), 1.0))
    z = vertices[:, 2]
    span = float(z.max() - z.min())
    share = (z - z.min()) / span if span > 0.0 else np.full(z.shape, 0.5)
    rgb = _TERRAIN_LOW_COLOR + share[:, None] * (_TERRAIN_HIGH_COLOR - _TERRAIN_LOW_COLOR)
    m.points = _points(vertices)
    m.colors = [ColorRGBA(r=r, g=g, b=b, a=1.0) for r, g, b in rgb.tolist()]
    return m
