r"""Normal forces of one rocker-bogie side against each wheel's torque: thesis figures 4-2, 4-4 and 4-6 (4.3).

The planar quasi-static model of thesis 4.2 (:func:`rover_model.planar.planar_response`) is swept over one wheel
torque at a time, the other two held at their base value, on the three grounds of section 4.3:

* **Figure 4-2, flat ground** (4.3.1): the side's flat-ground layout, every contact angle zero.
* **Figure 4-4, middle wheel on a step** (4.3.2, figure 4-3): the middle wheel on top of a step of height
  ``step_height_m`` (default 3 in, the step of the thesis's experiments, figure 5-7), the front wheel already down
  in front of it at the rear wheel's altitude; every contact angle zero (each wheel on level ground). The linkage
  is solved in the side plane: the bogie turns nose-down until the front wheel is back at ground level, then the
  rocker turns about the bogie pivot until the rear wheel is (:func:`middle_step_side`).
* **Figure 4-6, front wheel on a 70 degree slope** (4.3.3): the wheel centres at the flat-ground layout (equal
  altitudes), the front wheel touching ground inclined at 70 degrees, the others level ground; a constant middle
  torque of 30 oz-in is added, as in the thesis, because the bogie cannot hold by itself there (both normal forces
  turn it the same way about its pivot).

Frame and load
--------------
Positions are (x'', z'') in the side plane with x'' forward along the heading and z'' up; R'' of the thesis
(2.4.1) has no pitch, so gravity is along -z''. The middle wheel axle is at x'' = 0 and the lower ground at
z'' = 0. As in the thesis's massless-link model, the side carries half the rover's weight, applied by the body at
the rocker pivot: ``force_z_n = -m g / 2`` with Earth's standard gravity, and the moment of that weight about the
pivot when the centre of mass is not above it, ``moment_y_nm = (m g / 2) (x_com - x_pivot)`` (about +y'', nose
down positive: a centre of mass ahead of the pivot pitches the rocker nose down). Two placements of the centre of
mass are offered (:data:`COM_PLACEMENTS`):

* ``"rocker_pivot"`` (the default): on the rocker pivot, as the thesis states for figure 4-2 ("the center of mass
  is located on the body/rocker joint"); the moment is zero. Used for all three figures so that they compare.
* ``"preset"``: the geometry's own mass distribution in the posture of the case (the body pitched with the rocker,
  as both sides stand alike; wheels, rockers and bogies where the posture puts them). The ``fsrl`` preset puts it
  above the middle axles, which gives equal front and rear loads rather than the thesis's 60/30/10 split.

Sweeps
------
Each swept wheel's torque covers the motor range ``[-torque_limit_nm, +torque_limit_nm]`` (default +-100 oz-in,
the lab rover's gear-head rating, thesis 5.2.3); the other two wheels keep the base torques (zero, and 30 oz-in on
the middle wheel for figure 4-6, whose middle-wheel panel sweeps that wheel's total torque over the same range).
Friction: ``mu_static = 0.6``, ``mu_dynamic = 0.5`` by default (the thesis gives no value for these figures; 0.6
is a dry sand-on-rubber order of magnitude and leaves the front-wheel slip plateau of 4.3.1 inside the sweep).
With ``mu_dynamic < mu_static`` a wheel between the two limits can both stick and slip; the sweep reports the
model's preferred (sticking) state, i.e. the branch reached by increasing the torque from rest.

The command ``statics_figures`` (:func:`main`) draws the three figures as PNG files; matplotlib is imported there
only, so this module imports without it.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from rover_model import validation
from rover_model.errors import GeometryError, RoverModelError, StaticsError
from rover_model.geometry import PRESETS, RoverGeometry, preset
from rover_model.mass import rover_center_of_mass
from rover_model.planar import PlanarSide, WheelState, planar_response
from rover_model.units import STANDARD_GRAVITY_M_S2, inch_to_m, m_to_inch, nm_to_oz_in, oz_in_to_nm

__all__ = [
    "MOTOR_TORQUE_LIMIT_NM",
    "SLOPE_MIDDLE_TORQUE_NM",
    "STEP_HEIGHT_M",
    "FRONT_SLOPE_ANGLE_RAD",
    "MU_STATIC",
    "MU_DYNAMIC",
    "COM_PLACEMENTS",
    "WHEEL_LABELS",
    "SideLoad",
    "StaticsCase",
    "TorqueSweep",
    "FigureCurves",
    "flat_ground_side",
    "middle_step_side",
    "front_slope_side",
    "side_load",
    "flat_ground_case",
    "middle_step_case",
    "front_slope_case",
    "torque_sweep",
    "figure_curves",
    "thesis_figures",
    "write_figure",
    "main",
]

#: Motor torque range of the lab rover at the wheel: 100 oz-in (thesis 5.2.3), N m.
MOTOR_TORQUE_LIMIT_NM: float = oz_in_to_nm(100.0)
#: Constant middle-wheel torque of figure 4-6: 30 oz-in (thesis 4.3.3), N m.
SLOPE_MIDDLE_TORQUE_NM: float = oz_in_to_nm(30.0)
#: Default step height of figure 4-4: 3 in, the step of the thesis's experiments (figure 5-7), m.
STEP_HEIGHT_M: float = inch_to_m(3.0)
#: Ground angle under the front wheel in figure 4-6: 70 degrees (thesis 4.3.3), rad.
FRONT_SLOPE_ANGLE_RAD: float = math.radians(70.0)
#: Default static and kinetic friction coefficients (not given by the thesis for these figures).
MU_STATIC: float = 0.6
MU_DYNAMIC: float = 0.5
#: Where the rover's centre of mass is taken (see the module docstring).
COM_PLACEMENTS = ("rocker_pivot", "preset")
#: Wheel names in the order of the thesis (1 rear, 2 middle, 3 front).
WHEEL_LABELS = ("rear", "middle", "front")


# The argument checks, raising StaticsError.
_real = partial(validation.real, error=StaticsError)
_positive = partial(validation.positive, error=StaticsError)
_non_negative = partial(validation.non_negative, error=StaticsError)


def _rotate(v: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotate planar vectors ``v`` (..., 2) counter-clockwise in the (x'' right, z'' up) picture."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def _wrap(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


# ---------------------------------------------------------------------------------------------------- postures
@dataclass(frozen=True, eq=False)
class _Posture:
    """A side's posture: wheel centres (3, 2), pivots (2,), ground angles (3,), rocker rotation, m and rad."""

    wheel_centers_m: np.ndarray
    bogie_pivot_m: np.ndarray
    rocker_pivot_m: np.ndarray
    contact_angles_rad: np.ndarray
    rocker_rotation_rad: float
    bogie_rotation_rad: float


def _nominal_points(geometry: RoverGeometry):
    nom = geometry.nominal
    r = geometry.wheel_radius_m
    lift = np.array([0.0, r])       # the nominal layout has the axles at height 0; put the ground there
    centers = np.array([nom.rear_axle_m, (0.0, 0.0), nom.front_axle_m], dtype=float) + lift
    return centers, np.array(nom.bogie_pivot_m, float) + lift, np.array(nom.rocker_pivot_m, float) + lift


def _side(geometry: RoverGeometry, posture: _Posture) -> PlanarSide:
    a = posture.contact_angles_rad
    normals = np.stack([-np.sin(a), np.cos(a)], axis=-1)
    contacts = posture.wheel_centers_m - geometry.wheel_radius_m * normals
    return PlanarSide(contacts, a, posture.bogie_pivot_m, posture.rocker_pivot_m, geometry.wheel_radius_m)


def _flat_posture(geometry: RoverGeometry, contact_angles_rad=(0.0, 0.0, 0.0)) -> _Posture:
    centers, q, p = _nominal_points(geometry)
    return _Posture(centers, q, p, np.asarray(contact_angles_rad, float), 0.0, 0.0)


def _step_posture(geometry: RoverGeometry, step_height_m: float) -> _Posture:
    h = _positive(step_height_m, "step_height_m")
    centers, q0, p0 = _nominal_points(geometry)
    rear0, mid0, front0 = centers
    spacing = front0[0] - mid0[0]
    if h >= spacing:
        raise GeometryError(
            f"a {h:.4f} m step under the middle wheel cannot have the front wheel at the lower level: the bogie's "
            f"wheelbase is {spacing:.4f} m; use a step height below it")
    # Bogie about the middle axle (on the step): nose down until the front axle is back at the lower level.
    phi2 = -math.asin(h / spacing)
    mid = mid0 + np.array([0.0, h])
    q = mid + _rotate(q0 - mid0, phi2)
    front = mid + _rotate(front0 - mid0, phi2)
    # Rocker about the bogie pivot: until the rear axle is at the lower level, z(q + R(phi1) d) = r.
    d = rear0 - q0
    reach = float(np.hypot(*d))
    target = (rear0[1] - q[1]) / reach
    if abs(target) > 1.0:
        raise GeometryError(
            f"on a {h:.4f} m step the rear wheel cannot reach the lower ground: the bogie pivot stands "
            f"{q[1] - rear0[1]:.4f} m above the rear axle's level, beyond the rocker's reach {reach:.4f} m")
    base = math.atan2(d[1], d[0])
    roots = [_wrap(math.asin(target) - base), _wrap(math.pi - math.asin(target) - base)]
    phi1 = min(roots, key=abs)
    rear = q + _rotate(d, phi1)
    p = q + _rotate(p0 - q0, phi1)
    if rear[0] >= mid[0]:
        raise GeometryError(f"on a {h:.4f} m step the rocker would fold the rear wheel ahead of the middle wheel")
    if abs(phi2 - phi1) > geometry.bogie_limit_rad:
        raise GeometryError(
            f"a {h:.4f} m step turns the bogie {math.degrees(abs(phi2 - phi1)):.1f} deg relative to the rocker, "
            f"beyond its {math.degrees(geometry.bogie_limit_rad):.1f} deg limit; use a lower step")
    return _Posture(np.stack([rear, mid, front]), q, p, np.zeros(3), phi1, phi2)


def flat_ground_side(geometry: RoverGeometry) -> PlanarSide:
    """The side on flat ground (figure 4-2): the flat-ground layout, ground at z'' = 0, every contact angle zero.

    Parameters
    ----------
    geometry : RoverGeometry

    Returns
    -------
    PlanarSide
        Unbatched; contact points directly below the wheel centres.
    """
    return _side(geometry, _flat_posture(geometry))


def middle_step_side(geometry: RoverGeometry, step_height_m: float = STEP_HEIGHT_M) -> PlanarSide:
    """The side with its middle wheel on a step, the front wheel below at the rear wheel's altitude (figure 4-3).

    The middle wheel stands on the step's level top (contact at ``z'' = step_height_m``, directly below its
    axle); rear and front wheels stand on the lower level ground (``z'' = 0``); every contact angle is zero. The
    bogie turns about the middle axle by ``-asin(h / s)`` (``s`` the bogie wheelbase, nose down) to bring the
    front wheel down; the rocker then turns about the bogie pivot, by the root nearest zero, to bring the rear
    wheel down. The rocker pivot follows the rocker.

    Parameters
    ----------
    geometry : RoverGeometry
    step_height_m : float, optional
        Height of the step under the middle wheel, m (> 0, below the bogie wheelbase); default 3 in.

    Returns
    -------
    PlanarSide

    Raises
    ------
    GeometryError
        If the step is too high for the front or rear wheel to reach the lower level, or turns the bogie beyond
        ``geometry.bogie_limit_rad`` relative to the rocker.
    StaticsError
        If ``step_height_m`` is not a finite positive number.
    """
    return _side(geometry, _step_posture(geometry, step_height_m))


def front_slope_side(geometry: RoverGeometry, slope_rad: float = FRONT_SLOPE_ANGLE_RAD) -> PlanarSide:
    """The side with equal wheel-centre altitudes and the front wheel touching ground at ``slope_rad`` (4.3.3).

    The wheel centres and pivots are those of the flat-ground layout; the front contact point is at
    ``c_3 - r n_3`` with ``n_3 = (-sin a, cos a)``: ahead of and below the front axle, on a rising slope.

    Parameters
    ----------
    geometry : RoverGeometry
    slope_rad : float, optional
        Ground angle under the front wheel, rad, in (-pi/2, pi/2); default 70 degrees.

    Returns
    -------
    PlanarSide

    Raises
    ------
    StaticsError
        If ``slope_rad`` is not finite or not within (-pi/2, pi/2).
    """
    a = _real(slope_rad, "slope_rad")
    if not -math.pi / 2 < a < math.pi / 2:
        raise StaticsError(f"slope_rad must be within (-pi/2, pi/2) rad; got {a!r}")
    return _side(geometry, _flat_posture(geometry, (0.0, 0.0, a)))


# ---------------------------------------------------------------------------------------------------- load
@dataclass(frozen=True, eq=False)
class SideLoad:
    """Load of one side: half the rover's weight at the rocker pivot and its moment (module docstring).

    Attributes
    ----------
    force_z_n : float
        Force along z'' the body applies to the rocker, N (negative: ``-m g / 2``).
    moment_y_nm : float
        Moment about +y'' the body applies to the rocker, N m (``(m g / 2)(x_com - x_pivot)``, nose down
        positive).
    center_of_mass_m : ndarray (2,)
        Centre of mass used, (x'', z''), m.
    placement : str
        One of :data:`COM_PLACEMENTS`.
    """

    force_z_n: float
    moment_y_nm: float
    center_of_mass_m: np.ndarray
    placement: str


def _center_of_mass(geometry: RoverGeometry, posture: _Posture) -> np.ndarray:
    """The preset's centre of mass (x'', z'') with both sides in ``posture`` and the body pitched with the rocker."""
    w = geometry.track_width_m

    def lift(points):     # side plane (x'', z'') -> rover frame (x, y, z) on the right side, y = 0
        points = np.atleast_2d(points)
        return np.stack([points[:, 0], np.zeros(len(points)), points[:, 1]], axis=-1)

    right = lift(posture.wheel_centers_m)
    wheels = np.concatenate([right, right + [0.0, w, 0.0]])
    rp, bp = lift(posture.rocker_pivot_m)[0], lift(posture.bogie_pivot_m)[0]
    pivots = np.stack([rp, bp, rp + [0.0, w, 0.0], bp + [0.0, w, 0.0]])
    c, s = math.cos(posture.rocker_rotation_rad), math.sin(posture.rocker_rotation_rad)
    # The body turns nose up by the rocker's counter-clockwise rotation: x -> (c, 0, s), z -> (-s, 0, c).
    rotation = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    body = rp + [0.0, w / 2.0, 0.0]
    com = rover_center_of_mass(geometry.mass, body, rotation, wheels, pivots)
    return np.array([com[0], com[2]])


def _side_load(geometry: RoverGeometry, posture: _Posture, placement: str, gravity_m_s2: float) -> SideLoad:
    if placement not in COM_PLACEMENTS:
        raise StaticsError(f"com must be one of {', '.join(COM_PLACEMENTS)}; got {placement!r}")
    g = _positive(gravity_m_s2, "gravity_m_s2")
    half_weight = geometry.total_mass_kg * g / 2.0
    com = posture.rocker_pivot_m.copy() if placement == "rocker_pivot" else _center_of_mass(geometry, posture)
    return SideLoad(force_z_n=-half_weight,
                    moment_y_nm=half_weight * float(com[0] - posture.rocker_pivot_m[0]),
                    center_of_mass_m=com, placement=placement)


def side_load(geometry: RoverGeometry, *, ground: str = "flat", com: str = "rocker_pivot",
              step_height_m: float = STEP_HEIGHT_M, slope_rad: float = FRONT_SLOPE_ANGLE_RAD,
              gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> SideLoad:
    """Load of one side on one of the three grounds (module docstring).

    Parameters
    ----------
    geometry : RoverGeometry
    ground : {"flat", "middle_step", "front_slope"}
        Which posture (the centre of mass of the ``"preset"`` placement depends on it).
    com : {"rocker_pivot", "preset"}
        Placement of the centre of mass.
    step_height_m, slope_rad : float, optional
        Parameters of the ``"middle_step"`` and ``"front_slope"`` grounds, m and rad.
    gravity_m_s2 : float, optional
        Gravity, m/s^2 (> 0); default Earth's standard gravity.

    Returns
    -------
    SideLoad

    Raises
    ------
    StaticsError
        For an unknown ground or placement, or a bad number.
    GeometryError
        If the step posture does not exist.
    """
    return _side_load(geometry, _posture(geometry, ground, step_height_m, slope_rad), com, gravity_m_s2)


def _posture(geometry: RoverGeometry, ground: str, step_height_m: float, slope_rad: float) -> _Posture:
    if ground == "flat":
        return _flat_posture(geometry)
    if ground == "middle_step":
        return _step_posture(geometry, step_height_m)
    if ground == "front_slope":
        a = _real(slope_rad, "slope_rad")
        if not -math.pi / 2 < a < math.pi / 2:
            raise StaticsError(f"slope_rad must be within (-pi/2, pi/2) rad; got {a!r}")
        return _flat_posture(geometry, (0.0, 0.0, a))
    raise StaticsError(f"ground must be one of flat, middle_step, front_slope; got {ground!r}")


# ---------------------------------------------------------------------------------------------------- cases
@dataclass(frozen=True, eq=False)
class StaticsCase:
    """One ground of section 4.3: the side, its load and the base torques the sweeps start from.

    Attributes
    ----------
    name : str
        ``"flat"``, ``"middle_step"`` or ``"front_slope"``.
    figure : str
        Thesis figure number, e.g. ``"4-2"``.
    description : str
        One line for titles.
    side : PlanarSide
        Unbatched side.
    wheel_centers_m : ndarray (3, 2)
        Rear, middle, front wheel centres (x'', z''), m.
    load : SideLoad
    base_torques_nm : ndarray (3,)
        Torques of the wheels not swept, N m.
    geometry_name : str
    file_tag : str
        Suffix of the figure's file name (``flat``, ``middle_step``, ``front_70deg``).
    """

    name: str
    figure: str
    description: str
    side: PlanarSide
    wheel_centers_m: np.ndarray
    load: SideLoad
    base_torques_nm: np.ndarray
    geometry_name: str
    file_tag: str


def _case(name, figure, description, geometry, posture, com, gravity_m_s2, base, tag) -> StaticsCase:
    return StaticsCase(name=name, figure=figure, description=description, side=_side(geometry, posture),
                       wheel_centers_m=posture.wheel_centers_m, load=_side_load(geometry, posture, com, gravity_m_s2),
                       base_torques_nm=np.asarray(base, float), geometry_name=geometry.name, file_tag=tag)


def flat_ground_case(geometry: RoverGeometry | None = None, *, com: str = "rocker_pivot",
                     gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> StaticsCase:
    """Figure 4-2: flat ground, no base torque (``geometry`` defaults to the ``fsrl`` preset)."""
    geometry = preset("fsrl") if geometry is None else geometry
    return _case("flat", "4-2", "flat ground", geometry, _flat_posture(geometry), com, gravity_m_s2, np.zeros(3),
                 "flat")


def middle_step_case(geometry: RoverGeometry | None = None, *, step_height_m: float = STEP_HEIGHT_M,
                     com: str = "rocker_pivot", gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> StaticsCase:
    """Figure 4-4: middle wheel on a step of ``step_height_m`` (m), front wheel down, no base torque."""
    geometry = preset("fsrl") if geometry is None else geometry
    posture = _step_posture(geometry, step_height_m)
    desc = f"middle wheel on a {step_height_m * 100:.2f} cm ({m_to_inch(step_height_m):.2f} in) step"
    return _case("middle_step", "4-4", desc, geometry, posture, com, gravity_m_s2, np.zeros(3), "middle_step")


def front_slope_case(geometry: RoverGeometry | None = None, *, slope_rad: float = FRONT_SLOPE_ANGLE_RAD,
                     middle_torque_nm: float = SLOPE_MIDDLE_TORQUE_NM, com: str = "rocker_pivot",
                     gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> StaticsCase:
    """Figure 4-6: front wheel on a ``slope_rad`` slope, equal centre altitudes, ``middle_torque_nm`` (N m) added."""
    geometry = preset("fsrl") if geometry is None else geometry
    posture = _posture(geometry, "front_slope", STEP_HEIGHT_M, slope_rad)
    tau2 = _real(middle_torque_nm, "middle_torque_nm")
    deg = math.degrees(slope_rad)
    desc = f"front wheel on a {deg:.0f} deg slope, middle torque {nm_to_oz_in(tau2):.0f} oz-in added"
    return _case("front_slope", "4-6", desc, geometry, posture, com, gravity_m_s2, [0.0, tau2, 0.0],
                 f"front_{deg:.0f}deg")


# ---------------------------------------------------------------------------------------------------- sweeps
@dataclass(frozen=True, eq=False)
class TorqueSweep:
    """The side's response while one wheel's torque is swept (the others at the case's base torques).

    Attributes
    ----------
    swept_wheel : int
        0 rear, 1 middle, 2 front.
    swept_torque_nm : ndarray (P,)
        Torque of the swept wheel, N m, increasing.
    torques_nm : ndarray (P, 3)
        All three wheel torques, N m.
    normal_forces_n, traction_forces_n : ndarray (P, 3)
        ``N_1..N_3`` and ``T_1..T_3``, N (zero on lifted wheels).
    body_force_x_n : ndarray (P,)
        Force along x'' the body applies to the rocker, N.
    wheel_states : ndarray of int8 (P, 3)
        :class:`~rover_model.planar.WheelState` values.
    consistent : ndarray of bool (P,)
        The states satisfy every condition of the model; False where the side has no quasi-static equilibrium
        (the least-violating combination is reported there).

    The arrays are read-only.
    """

    swept_wheel: int
    swept_torque_nm: np.ndarray
    torques_nm: np.ndarray
    normal_forces_n: np.ndarray
    traction_forces_n: np.ndarray
    body_force_x_n: np.ndarray
    wheel_states: np.ndarray
    consistent: np.ndarray

    @property
    def swept_torque_oz_in(self) -> np.ndarray:
        """Torque of the swept wheel in oz-in, (P,)."""
        return nm_to_oz_in(self.swept_torque_nm)

    @property
    def all_stick(self) -> np.ndarray:
        """Samples where every wheel sticks (the linear regime of 3-33), bool (P,)."""
        return np.all(self.wheel_states == WheelState.STICK, axis=-1) & self.consistent


@dataclass(frozen=True, eq=False)
class FigureCurves:
    """One figure: a case and its three sweeps (rear, middle, front wheel swept).

    Attributes
    ----------
    case : StaticsCase
    sweeps : tuple of 3 TorqueSweep
    mu_static, mu_dynamic : float
    torque_limit_nm : float
        Half-width of the sweeps, N m.
    file_name : str
        PNG file name, e.g. ``fig_4_2_flat.png``.
    """

    case: StaticsCase
    sweeps: tuple
    mu_static: float
    mu_dynamic: float
    torque_limit_nm: float
    file_name: str


def _check_friction(mu_static, mu_dynamic) -> tuple[float, float]:
    mu_s = _non_negative(mu_static, "mu_static")
    mu_d = _non_negative(mu_dynamic, "mu_dynamic")
    if mu_d > mu_s:
        raise StaticsError(f"mu_dynamic ({mu_d}) must not exceed mu_static ({mu_s})")
    return mu_s, mu_d


def torque_sweep(case: StaticsCase, wheel: int, *, torque_limit_nm: float = MOTOR_TORQUE_LIMIT_NM,
                 points: int = 401, mu_static: float = MU_STATIC, mu_dynamic: float = MU_DYNAMIC) -> TorqueSweep:
    """Sweep wheel ``wheel``'s torque over ``[-torque_limit_nm, torque_limit_nm]``, the others at base torques.

    Parameters
    ----------
    case : StaticsCase
    wheel : int
        0 rear, 1 middle, 2 front.
    torque_limit_nm : float, optional
        Half-width of the sweep, N m (> 0); default 100 oz-in.
    points : int, optional
        Number of evenly spaced torques (>= 2); an odd number samples zero.
    mu_static, mu_dynamic : float, optional
        Friction coefficients, ``0 <= mu_dynamic <= mu_static``.

    Returns
    -------
    TorqueSweep

    Raises
    ------
    StaticsError
        For a wheel index outside 0..2, fewer than 2 points, a bad torque limit or bad friction coefficients.
    """
    if not isinstance(wheel, (int, np.integer)) or isinstance(wheel, bool) or not 0 <= int(wheel) <= 2:
        raise StaticsError(f"wheel must be 0 (rear), 1 (middle) or 2 (front); got {wheel!r}")
    if not isinstance(points, (int, np.integer)) or isinstance(points, bool) or points < 2:
        raise StaticsError(f"points must be an integer >= 2; got {points!r}")
    limit = _positive(torque_limit_nm, "torque_limit_nm")
    mu_s, mu_d = _check_friction(mu_static, mu_dynamic)
    swept = np.linspace(-limit, limit, int(points))
    torques = np.tile(case.base_torques_nm, (int(points), 1))
    torques[:, int(wheel)] = swept
    res = planar_response(case.side, torques, case.load.force_z_n, case.load.moment_y_nm,
                          mu_static=mu_s, mu_dynamic=mu_d)
    arrays = dict(swept_torque_nm=swept, torques_nm=torques, normal_forces_n=res.normal_forces_n,
                  traction_forces_n=res.traction_forces_n, body_force_x_n=res.body_force_x_n,
                  wheel_states=res.wheel_states, consistent=res.consistent)
    for arr in arrays.values():
        arr.setflags(write=False)
    return TorqueSweep(swept_wheel=int(wheel), **arrays)


def figure_curves(case: StaticsCase, *, torque_limit_nm: float = MOTOR_TORQUE_LIMIT_NM, points: int = 401,
                  mu_static: float = MU_STATIC, mu_dynamic: float = MU_DYNAMIC) -> FigureCurves:
    """The three sweeps of one figure (rear, middle, front wheel swept); arguments as :func:`torque_sweep`."""
    sweeps = tuple(torque_sweep(case, k, torque_limit_nm=torque_limit_nm, points=points, mu_static=mu_static,
                                mu_dynamic=mu_dynamic) for k in range(3))
    file_name = f"fig_{case.figure.replace('-', '_')}_{case.file_tag}.png"
    return FigureCurves(case=case, sweeps=sweeps, mu_static=float(mu_static), mu_dynamic=float(mu_dynamic),
                        torque_limit_nm=float(torque_limit_nm), file_name=file_name)


def thesis_figures(geometry: RoverGeometry | None = None, *, com: str = "rocker_pivot",
                   step_height_m: float = STEP_HEIGHT_M, torque_limit_nm: float = MOTOR_TORQUE_LIMIT_NM,
                   points: int = 401, mu_static: float = MU_STATIC, mu_dynamic: float = MU_DYNAMIC,
                   gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> tuple[FigureCurves, FigureCurves, FigureCurves]:
    """Curves of figures 4-2, 4-4 and 4-6 (``geometry`` defaults to the ``fsrl`` preset).

    Parameters
    ----------
    geometry : RoverGeometry, optional
    com : {"rocker_pivot", "preset"}, optional
        Placement of the centre of mass, the same for the three figures.
    step_height_m : float, optional
        Step of figure 4-4, m.
    torque_limit_nm, points, mu_static, mu_dynamic
        As :func:`torque_sweep`.
    gravity_m_s2 : float, optional
        Gravity, m/s^2.

    Returns
    -------
    tuple of 3 FigureCurves
        Flat ground (4-2), middle wheel on a step (4-4), front wheel on a 70 degree slope with 30 oz-in on the
        middle wheel (4-6).
    """
    geometry = preset("fsrl") if geometry is None else geometry
    cases = (flat_ground_case(geometry, com=com, gravity_m_s2=gravity_m_s2),
             middle_step_case(geometry, step_height_m=step_height_m, com=com, gravity_m_s2=gravity_m_s2),
             front_slope_case(geometry, com=com, gravity_m_s2=gravity_m_s2))
    return tuple(figure_curves(c, torque_limit_nm=torque_limit_nm, points=points, mu_static=mu_static,
                               mu_dynamic=mu_dynamic) for c in cases)


# ---------------------------------------------------------------------------------------------------- drawing
_COLORS = ("tab:blue", "tab:orange", "tab:green")
_STYLES = ((WheelState.STICK, "-", "sticks"), (WheelState.SLIP_FORWARD, "--", "slips forward"),
           (WheelState.SLIP_BACKWARD, "-.", "slips backward"), (WheelState.LIFTED, ":", "lifted (N = 0)"))
_PLACEMENT_TEXT = {"rocker_pivot": "centre of mass on the rocker pivot", "preset": "centre of mass of the preset"}


def _tau(k: int) -> str:
    """Mathtext symbol of wheel ``k``'s torque (0 rear -> tau_1)."""
    return f"$\\tau_{k + 1}$"


def _runs(mask: np.ndarray):
    """(start, stop) index pairs of the True runs of a boolean array."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2]))


def write_figure(curves: FigureCurves, path) -> Path:
    """Draw one figure (three panels, one per swept wheel) into a PNG file with matplotlib's Agg backend.

    Each panel shows ``N_1..N_3`` (N) against the swept wheel's torque (oz-in below, N m above). A curve's line
    style gives the state of its own wheel (solid sticking, dashed slipping forward, dash-dot slipping backward,
    dotted lifted); grey bands mark torques with no consistent quasi-static state (no curve is drawn there); a
    thin vertical line marks the base torque.

    Parameters
    ----------
    curves : FigureCurves
    path : path-like
        Output file (.png).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    case = curves.case
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 5.4), constrained_layout=True)
    any_inconsistent = False
    for ax, sweep in zip(axes, curves.sweeps):
        x = sweep.swept_torque_oz_in
        half = 0.5 * (x[1] - x[0])
        for lo, hi in _runs(~sweep.consistent):
            any_inconsistent = True
            ax.axvspan(max(x[lo] - half, x[0]), min(x[hi - 1] + half, x[-1]), color="0.85", lw=0)
        for i in range(3):
            y = sweep.normal_forces_n[:, i]
            state = sweep.wheel_states[:, i]
            for value, style, _ in _STYLES:
                mask = (state == value) & sweep.consistent
                if not mask.any():
                    continue
                mask = mask | np.r_[False, mask[:-1]]     # join each run to the next sample: no gaps
                ax.plot(np.where(mask, x, np.nan), np.where(mask, y, np.nan), style, color=_COLORS[i], lw=2.0)
        base = nm_to_oz_in(case.base_torques_nm[sweep.swept_wheel])
        ax.axvline(base, color="0.4", lw=0.8, ls=(0, (1, 3)))
        ax.axhline(0.0, color="0.6", lw=0.6)
        k = sweep.swept_wheel
        others = [f"{_tau(j)} = {nm_to_oz_in(case.base_torques_nm[j]):.0f} oz-in" for j in range(3) if j != k]
        ax.set_title(f"{WHEEL_LABELS[k]} wheel torque {_tau(k)} swept\n({', '.join(others)})", fontsize=11)
        ax.set_xlabel(f"{WHEEL_LABELS[k]} wheel torque {_tau(k)} (oz-in)")
        ax.set_xlim(x[0], x[-1])
        shown = sweep.normal_forces_n[sweep.consistent]
        top = max(float(shown.max()) if shown.size else 0.0, -case.load.force_z_n)
        ax.set_ylim(-0.03 * top, 1.08 * top)
        ax.grid(True, alpha=0.3)
        sec = ax.secondary_xaxis("top", functions=(oz_in_to_nm, nm_to_oz_in))
        sec.set_xlabel(f"{_tau(k)} (N m)", fontsize=9)
        ax.set_ylabel("normal force (N)")
    handles = [Line2D([], [], color=_COLORS[i], lw=2.0, label=f"$N_{i + 1}$ ({WHEEL_LABELS[i]})")
               for i in range(3)]
    handles += [Line2D([], [], color="0.3", ls=style, lw=2.0, label=f"wheel {label}") for _, style, label in _STYLES]
    if any_inconsistent:
        handles.append(Patch(color="0.85", label="no quasi-static equilibrium"))
    handles.append(Line2D([], [], color="0.4", lw=0.8, ls=(0, (1, 3)), label="base torque"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9, frameon=False)
    weight = -case.load.force_z_n
    fig.suptitle(
        f"Figure {case.figure}: normal forces of one side vs. wheel torque - {case.description}\n"
        f"{case.geometry_name} rover, side load {weight:.1f} N, {_PLACEMENT_TEXT[case.load.placement]}, "
        f"$\\mu_s$ = {curves.mu_static:g}, $\\mu_d$ = {curves.mu_dynamic:g}", fontsize=12)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------------- command
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="statics_figures",
        description="Draw thesis figures 4-2, 4-4 and 4-6: the normal forces of the three wheels of one "
                    "rocker-bogie side against each wheel's torque (planar quasi-static model, section 4.3), on "
                    "flat ground, with the middle wheel on a step, and with the front wheel on a 70 degree slope.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out-dir", type=Path, default=Path("."), help="folder for the PNG files (created if missing)")
    p.add_argument("--mu-static", type=float, default=MU_STATIC, help="static friction coefficient")
    p.add_argument("--mu-dynamic", type=float, default=MU_DYNAMIC, help="kinetic friction coefficient")
    p.add_argument("--points", type=int, default=401, help="torques per sweep")
    p.add_argument("--geometry", choices=sorted(PRESETS), default="fsrl", help="geometry preset")
    p.add_argument("--com", choices=[c.replace("_", "-") for c in COM_PLACEMENTS], default="rocker-pivot",
                   help="centre of mass: on the rocker pivot (the thesis's figure 4-2) or the preset's own")
    p.add_argument("--step-height-m", type=float, default=float(f"{STEP_HEIGHT_M:.6g}"),
                   help="height of the step under the middle wheel (figure 4-4), m (0.0762 m = 3 in)")
    p.add_argument("--torque-limit-oz-in", type=float, default=100.0,
                   help="each sweep covers +- this wheel torque, oz-in")
    return p


def _summary_lines(curves: FigureCurves) -> list[str]:
    case = curves.case
    lines = [f"figure {case.figure} ({case.description}), {curves.file_name}:"]
    base = planar_response(case.side, case.base_torques_nm, case.load.force_z_n, case.load.moment_y_nm,
                           mu_static=curves.mu_static, mu_dynamic=curves.mu_dynamic)
    n = base.normal_forces_n
    share = 100.0 * n / max(n.sum(), 1e-300)
    lines.append("  at the base torques: N = " + ", ".join(f"{v:.2f}" for v in n) + " N (rear, middle, front) = "
                 + " / ".join(f"{v:.1f}" for v in share) + " %")
    for sweep in curves.sweeps:
        k = sweep.swept_wheel
        x = sweep.swept_torque_oz_in
        stick = sweep.all_stick
        text = "never all sticking"
        if stick.any():
            text = f"all wheels stick from {x[stick].min():.1f} to {x[stick].max():.1f} oz-in"
        bad = int((~sweep.consistent).sum())
        lines.append(f"  tau{k + 1} ({WHEEL_LABELS[k]}) swept: {text}"
                     + (f"; {bad} of {len(x)} torques have no equilibrium" if bad else ""))
    return lines


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``statics_figures``; returns the process exit code."""
    args = _parser().parse_args(argv)
    try:
        import matplotlib

        matplotlib.use("Agg")
    except ImportError:
        print("statics_figures: error: matplotlib is needed to draw the figures (pip install matplotlib)",
              file=sys.stderr)
        return 2
    try:
        limit = oz_in_to_nm(_positive(args.torque_limit_oz_in, "--torque-limit-oz-in"))
        figures = thesis_figures(preset(args.geometry), com=args.com.replace("-", "_"),
                                 step_height_m=args.step_height_m, torque_limit_nm=limit, points=args.points,
                                 mu_static=args.mu_static, mu_dynamic=args.mu_dynamic)
        args.out_dir.mkdir(parents=True, exist_ok=True)
        for curves in figures:
            path = write_figure(curves, args.out_dir / curves.file_name)
            print("\n".join(_summary_lines(curves)))
            print(f"  wrote {path}")
    except RoverModelError as exc:
        print(f"statics_figures: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"statics_figures: error: cannot write the figures: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
