"""The posture of the rover whose body centre stands at a given place: the inverse of the kinematics' pose.

:func:`rover_model.kinematics.solve_posture` (thesis 2.4.5-2.4.6) is posed at the right middle wheel's centre.
What a rover knows of its own position (odometry, a pose estimate) is the body centre instead, the midpoint of the
rocker-body pivots (:attr:`~rover_model.kinematics.Posture.body_position_m`).  :func:`solve_posture_at_body`
finds the wheel position whose posture puts the body centre at a given horizontal position and heading.

On flat ground the wheel-to-body offset is constant, so one solve is exact.  Where a wheel climbs a step, the
body can stand still or move back while the wheels advance: several postures may then share one body position,
and a branch of solutions can end.  The search starts from a given offset (the previous solution's, for a moving
rover), so that it follows the branch continuous with the previous pose, the one a rover driving on reaches.

Units are SI and frames REP 103: map ``(x, y)`` in metres, headings in radians counter-clockwise from x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rover_model import validation
from rover_model.errors import OffMapError, PostureError, RoverModelError
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import Posture, solve_posture, solve_posture_batch
from rover_model.terrain import Terrain

__all__ = ["BodyPosture", "solve_posture_at_body", "heading_rotation", "CONTACT_MODELS", "BODY_TOLERANCE_M",
           "BODY_ACCEPT_M", "MAX_SOLVES"]

#: Contact models of :func:`rover_model.kinematics.solve_posture` (and of :func:`solve_posture_at_body`).
CONTACT_MODELS = ("exact", "plane")
#: :func:`solve_posture_at_body` iterates until the solved body is this close to the asked one (each axis), m.
BODY_TOLERANCE_M = 1e-11
#: ... and, when the iterations run out, accepts the closest posture if it is within this, m.
BODY_ACCEPT_M = 1e-6
#: Most kinematic solves of one :func:`solve_posture_at_body` call.
MAX_SOLVES = 25


@dataclass(frozen=True)
class BodyPosture:
    """A posture solved for a body position (:func:`solve_posture_at_body`).

    Attributes
    ----------
    posture : rover_model.kinematics.Posture
        The posture; ``posture.x_m, posture.y_m`` is the right middle wheel centre that puts the body there.
    body_residual_m : float
        Largest horizontal distance (per axis) between the posture's body centre and the asked one, m.
    solves : int
        Kinematic solves used.
    offset_m : numpy.ndarray, shape (2,)
        Body centre minus right middle wheel centre, horizontal, in the heading frame (forward, left), m: the
        guess for the next, nearby pose.
    """

    posture: Posture
    body_residual_m: float
    solves: int
    offset_m: np.ndarray


def heading_rotation(yaw_rad: float) -> np.ndarray:
    """The horizontal rotation by a heading: heading-frame (forward, left) to map (x, y) coordinates.

    Parameters
    ----------
    yaw_rad : float
        Heading, rad, counter-clockwise from the map's x axis (REP 103).

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        ``[[cos, -sin], [sin, cos]]`` of ``yaw_rad``.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


def solve_posture_at_body(terrain: Terrain, geometry: RoverGeometry, body_x_m: float, body_y_m: float,
                          yaw_rad: float, *, contact: str = "exact", offset_guess_m=None,
                          tolerance_m: float = BODY_TOLERANCE_M, max_solves: int = MAX_SOLVES,
                          previous: Posture | None = None) -> BodyPosture:
    """The posture whose body centre lies at a given horizontal position.

    :func:`rover_model.kinematics.solve_posture` is posed at the right middle wheel's centre ``w``.  This solves
    ``b(w) = b`` for the body position ``b`` by Broyden's method from ``w0 = b - R(yaw) offset`` and the identity
    Jacobian (on flat ground ``b(w) - w`` is constant, so one step is exact); a step is limited to one wheel radius
    and halved when it leaves the map or loses a contact.  It starts from ``offset_guess_m``, then from the
    flat-ground offset; if neither converges (where a wheel climbs a step, ``b(w)`` folds back and a branch of
    solutions can end), the wheel positions along the heading within half a wheelbase of the flat-ground guess
    are solved together (:func:`rover_model.kinematics.solve_posture_batch`, every tenth of a wheel radius) and
    the iteration restarts from each crossing of the body position, nearest the preferred guess first.

    Parameters
    ----------
    terrain : rover_model.terrain.Terrain
        The ground the rover stands on.
    geometry : rover_model.geometry.RoverGeometry
        The rover.
    body_x_m, body_y_m : float
        Body centre (midpoint of the rocker-body pivots) in the map, m.
    yaw_rad : float
        Heading, rad.
    contact : {"exact", "plane"}, optional
        Contact model of :func:`rover_model.kinematics.solve_posture` (:data:`CONTACT_MODELS`).
    offset_guess_m : array_like, shape (2,), optional
        Body minus wheel offset (forward, left), m, to start from; default the flat-ground one
        (``geometry.body_center_nominal_m()[:2]``).  Pass the previous :attr:`BodyPosture.offset_m` to follow a
        moving rover: where several postures share a body position, the one nearest the guess is found first.
    tolerance_m : float, optional
        Body position match sought (each axis), m.
    max_solves : int, optional
        Most kinematic solves of each iteration.
    previous : rover_model.kinematics.Posture, optional
        The posture at a nearby pose (the previous :attr:`BodyPosture.posture` of a moving rover): the first
        kinematic solve starts from it (``solve_posture``'s warm start), each later one from the last (exact
        contact; several times faster, the posture found is the cold start's to within its closure tolerance).
        Without it every solve starts cold.

    Returns
    -------
    BodyPosture

    Raises
    ------
    OffMapError
        If the rover does not fit on the map there.
    PostureError
        If no posture touches the ground with six wheels there, or none puts the body within
        :data:`BODY_ACCEPT_M` of the asked position.
    """
    for name, value in (("body_x_m", body_x_m), ("body_y_m", body_y_m), ("yaw_rad", yaw_rad)):
        validation.real(value, name, error=PostureError)
    target = np.array([float(body_x_m), float(body_y_m)])
    yaw = float(yaw_rad)
    rot = heading_rotation(yaw)
    nominal = np.asarray(geometry.body_center_nominal_m()[:2], dtype=float)
    offsets = [nominal] if offset_guess_m is None else [np.asarray(offset_guess_m, dtype=float), nominal]
    solves = [0]                   # kinematic solves so far (every attempt counts)
    last = [previous, previous is not None]     # the warm start of the next kinematic solve; whether to chain
    failure: RoverModelError | None = None
    for offset in offsets:
        try:
            found = _match_body(terrain, geometry, target, yaw, target - rot @ offset, contact, tolerance_m,
                                max_solves, solves, last)
        except (OffMapError, PostureError) as error:
            failure = failure if isinstance(failure, PostureError) else error
            continue
        return _body_posture(found, rot, solves[0])
    # Scan along the heading for the crossings of the body position.
    heading = rot[:, 0]
    base = target - rot @ nominal
    half = 0.5 * geometry.wheelbase_m
    step = 0.1 * geometry.wheel_radius_m
    s = np.linspace(-half, half, 2 * math.ceil(half / step) + 1)
    batch = solve_posture_batch(terrain, geometry, base[0] + s * heading[0], base[1] + s * heading[1], yaw,
                                contact=contact)
    solves[0] += s.size
    ok = batch.ok
    if not ok.any():
        raise failure
    along = (target - batch.body_position_m[:, :2]) @ heading   # > 0: the body lies behind the target
    preferred = float((rot @ (nominal - offsets[0])) @ heading)
    roots = []
    for i in range(s.size - 1):
        if ok[i] and ok[i + 1] and (along[i] == 0.0 or along[i] * along[i + 1] < 0.0):
            roots.append(s[i] + (s[i + 1] - s[i]) * along[i] / (along[i] - along[i + 1]))
    for root in sorted(roots, key=lambda r: abs(r - preferred)):
        try:
            found = _match_body(terrain, geometry, target, yaw, base + root * heading, contact, tolerance_m,
                                max_solves, solves, last)
        except (OffMapError, PostureError) as error:
            failure = error
            continue
        return _body_posture(found, rot, solves[0])
    raise failure if roots else PostureError(
        f"no posture puts the body at x={target[0]:.4f} m, y={target[1]:.4f} m (yaw {yaw:.4f} rad): the body "
        f"never reaches it for the right middle wheel within {half:.3g} m of the flat-ground guess.")


def _body_posture(found, rot: np.ndarray, solves: int) -> BodyPosture:
    posture, err, w = found
    return BodyPosture(posture=posture, body_residual_m=err, solves=solves,
                       offset_m=rot.T @ (posture.body_position_m[:2] - w))


def _match_body(terrain, geometry, target, yaw, w0, contact, tolerance_m, max_solves, counter, last):
    """Broyden's iteration on the wheel position ``w`` for ``body(w) = target``: (posture, error, w).

    ``counter[0]`` is increased by the number of kinematic solves; ``last[0]`` is the posture the next solve
    starts from (None: a cold start), the last one solved afterwards when ``last[1]``.
    """
    def solve(w: np.ndarray) -> tuple[Posture, np.ndarray]:
        counter[0] += 1
        p = solve_posture(terrain, geometry, float(w[0]), float(w[1]), yaw, contact=contact,
                          previous=last[0] if contact == "exact" else None)
        if last[1]:
            last[0] = p
        return p, target - p.body_position_m[:2]

    w = np.asarray(w0, dtype=float)
    posture, r = solve(w)          # the errors of the starting pose (off the map, no contact) are raised
    solves = 1
    best = (float(np.max(np.abs(r))), posture, w)
    jac = np.eye(2)
    max_step = geometry.wheel_radius_m
    while best[0] > tolerance_m and solves < max_solves:
        try:
            step = np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            jac, step = np.eye(2), r.copy()
        norm = float(np.linalg.norm(step))
        if norm > max_step:
            step *= max_step / norm
        trial = None
        while trial is None and solves < max_solves:
            solves += 1
            try:
                trial = solve(w + step)
            except (OffMapError, PostureError):   # overshot: off the map or out of the linkage's reach
                step, jac = 0.5 * step, np.eye(2)
        if trial is None:
            break
        new_posture, new_r = trial
        # Broyden's update: the wheel step moved the body by r - new_r.
        jac = jac + np.outer((r - new_r) - jac @ step, step) / float(step @ step)
        w, posture, r = w + step, new_posture, new_r
        err = float(np.max(np.abs(r)))
        if err < best[0]:
            best = (err, posture, w)
    err, posture, w = best
    if err > BODY_ACCEPT_M:
        raise PostureError(
            f"no posture puts the body at x={target[0]:.4f} m, y={target[1]:.4f} m (yaw {yaw:.4f} rad): the "
            f"closest of {solves} solves is {err:.3g} m away (at most {BODY_ACCEPT_M} m is accepted).")
    return posture, err, w
