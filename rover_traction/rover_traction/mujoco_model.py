"""The rover and its terrain as a MuJoCo model, generated from the rover's description (no hand-written XML).

:func:`build_model` turns a :class:`~rover_model.geometry.RoverGeometry` (linkage, joint limits, wheel size and
its :class:`~rover_model.mass.MassDistribution`), the six :class:`~rover_model.motor.MotorParams` and a
:class:`~rover_model.terrain.Terrain` grid into a compiled ``mujoco.MjModel`` through ``mujoco.MjSpec``, so the
dynamic plant (:mod:`rover_traction.mujoco_plant`) always drives the rover that posture and statics describe, on
the same surface. The tree: a free body (the main body, origin at the midpoint of the rocker-body pivots, axes
x forward, y left, z up); under it the two rockers on hinges about y at their pivots, the differential as a joint
equality (left rocker angle = - right rocker angle); under each rocker its rear wheel and its bogie, under each
bogie its middle and front wheels. Suspension joint angles are measured from the flat-ground configuration,
positive nose-up (about -y: the values of :attr:`rover_model.kinematics.Posture.suspension_angles_rad`), limited
to the geometry's ``rocker_limit_rad`` and ``bogie_limit_rad``; wheel angles are positive rolling forward.

Masses, with ``weight_at="parts"``: the body's and everything fixed to it (manipulator, samples) at its centre of
mass, with the inertia of a uniform box (length the wheelbase, width the track less a wheel width, height half the
rocker pivot's height above the axles: an assumption, the thesis gives none) plus the point masses; each wheel at
its axle as a solid cylinder; each rocker and bogie as three equal point masses at its three joints (centroid
where :mod:`rover_model.mass` puts it), spread across a wheel width. With ``weight_at="centre_of_mass"`` the
masses and inertias stay where they are but their weight acts at the rover's flat-ground centre of mass: every
body's gravity is compensated (MuJoCo's ``gravcomp``) and the whole weight is applied there by the plant (the
thesis's lumping of 3.2.2, which :mod:`rover_model.statics` uses today).

Motors (5-1): a torque actuator per wheel with the rated current limit (``ctrlrange`` = +- ``r k i_max``), the
viscous friction ``b`` as joint ``damping``, the Coulomb friction ``tau_c`` as ``frictionloss`` (a dry-friction
constraint: at rest it holds up to ``tau_c`` against the drive, turning it opposes the motion), the rotor
inertia reflected through the gear head (``ROTOR_INERTIA_KGM2 r^2``, about 0.038 kg m^2 at 501:1) as
``armature``. The 8 rpm envelope of the amplifiers (torque in the direction of motion falling to zero at the rated
speed) has no MuJoCo actuator form: the plant applies it every physics step.

Contacts: only the wheels touch the ground (as in the kinematics), ellipsoids (or cylinders) against the terrain
as an ``hfield`` whose grid points are the terrain's, turned a quarter turn so that MuJoCo's split of each cell
falls on the anti-diagonal of :class:`~rover_model.terrain.Terrain`: the two surfaces are the same facets. The
wheels' contact parameters (friction, ``solref``) govern their contacts (higher ``priority``). Friction: MuJoCo has one
coefficient per contact (a soft elliptic cone, ``condim`` 3: no rolling or torsional friction) and no distinct
static and dynamic coefficients; the plant emulates them by switching each wheel's coefficient on its slip speed.
Soft contacts let a wheel held by static friction creep at a small speed (``impratio`` and ``noslip_iterations``
reduce it); see :class:`MujocoSettings`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from rover_model.errors import RoverModelError
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import WHEEL_NAMES, quaternion_xyzw
from rover_model.motor import FSRL_MOTORS, MotorParams
from rover_model.stability import EARTH_GRAVITY_M_S2
from rover_model.terrain import Terrain
from rover_traction.simulation import ROTOR_INERTIA_KGM2

__all__ = ["MujocoSettings", "RoverMujocoModel", "build_model", "rover_spec", "initial_qpos", "SUSPENSION_NAMES",
           "WEIGHT_AT", "WHEEL_SHAPES"]

#: Suspension joints in the order of ``Posture.suspension_angles_rad``.
SUSPENSION_NAMES = ("rocker_right", "bogie_right", "rocker_left", "bogie_left")
#: Where the weight acts: at each part, or all at the rover's centre of mass (the thesis's lumping).
WEIGHT_AT = ("parts", "centre_of_mass")
#: Wheel collision shapes (radius r in the wheel plane, the wheel's width across).
WHEEL_SHAPES = {"ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
# The sides and their offsets along the body's y axis in tracks (the right side at -track/2).
_SIDES = (("right", -0.5), ("left", 0.5))


@dataclass(frozen=True)
class MujocoSettings:
    """Settings of the MuJoCo model and plant (the feasibility study's values by default), SI units.

    Attributes
    ----------
    timestep_s : float
        Physics step, s; the control period must be a whole number of steps.
    integrator : {"implicitfast", "implicit", "euler"}
    cone : {"elliptic", "pyramidal"}
        Friction cone.
    contact_time_constant_s, contact_damping_ratio : float
        Contact softness (MuJoCo ``solref``): time constant, s, and damping ratio.
    differential_time_constant_s : float
        Time constant of the differential's joint equality, s (MuJoCo keeps it at least two steps); its impedance
        is near hard (``solimp`` 0.99-0.999).
    impratio : float
        Ratio of frictional to normal constraint impedance (> 1 stiffens friction: less creep).
    noslip_iterations : int
        Iterations of MuJoCo's no-slip post-solver (0: off); removes most creep at some cost.
    solver_iterations : int
    solver_tolerance : float
    multiccd : bool
        MuJoCo's multi-point convex collision (off: on the study's box edges it gave horizontal normals and
        spikes).
    native_ccd : bool
        MuJoCo's own convex collision (the default of MuJoCo 4) instead of libccd with its normal fix. Off: against
        the height field's prisms its penetration search resolved a wheel crossing a grid line through a prism's
        side wall, with horizontal normals, contact forces of 18 times the weight and 1.5 mm penetration at a
        crest.
    wheel_shape : {"ellipsoid", "cylinder"}
    weight_at : {"parts", "centre_of_mass"}
        Where the weight acts (module docstring).
    hfield_base_m : float
        Thickness of the height field below its lowest point, m.
    stick_speed_m_s, slip_speed_m_s : float
        Friction switching: a wheel whose contact slips faster than ``slip_speed_m_s`` gets the dynamic
        coefficient, and the static one again once its slip speed falls below ``stick_speed_m_s``, m/s.
    settle_s : float
        Physics time run at the start pose (holding torques applied) before time 0, s, so trials start at rest.
    tipped_tilt_rad : float
        A trial whose body z axis leans further than this from the vertical has tipped over, rad.
    """

    timestep_s: float = 0.001
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    contact_time_constant_s: float = 0.004
    contact_damping_ratio: float = 1.0
    differential_time_constant_s: float = 0.002
    impratio: float = 10.0
    noslip_iterations: int = 0
    solver_iterations: int = 100
    solver_tolerance: float = 1e-8
    multiccd: bool = False
    native_ccd: bool = False
    wheel_shape: str = "ellipsoid"
    weight_at: str = "parts"
    hfield_base_m: float = 0.05
    stick_speed_m_s: float = 0.0015
    slip_speed_m_s: float = 0.004
    settle_s: float = 0.2
    tipped_tilt_rad: float = math.radians(60.0)

    def __post_init__(self) -> None:
        choices = {"integrator": _INTEGRATORS, "cone": _CONES, "wheel_shape": WHEEL_SHAPES, "weight_at": WEIGHT_AT}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise RoverModelError(f"MujocoSettings.{name} must be one of {', '.join(allowed)}; "
                                      f"got {getattr(self, name)!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in choices or isinstance(value, bool):
                continue
            if not (math.isfinite(value) and value >= 0):
                raise RoverModelError(f"MujocoSettings.{f.name} must be a finite number >= 0; got {value!r}")
        for name in ("timestep_s", "contact_time_constant_s", "contact_damping_ratio", "differential_time_constant_s",
                     "impratio", "solver_tolerance", "hfield_base_m", "slip_speed_m_s", "tipped_tilt_rad"):
            if not getattr(self, name) > 0:
                raise RoverModelError(f"MujocoSettings.{name} must be > 0; got {getattr(self, name)!r}")
        for name in ("noslip_iterations", "solver_iterations"):
            if int(getattr(self, name)) != getattr(self, name):
                raise RoverModelError(f"MujocoSettings.{name} must be a whole number; got {getattr(self, name)!r}")
        if self.solver_iterations < 1:
            raise RoverModelError("MujocoSettings.solver_iterations must be >= 1")
        if self.impratio < 1:
            raise RoverModelError(f"MujocoSettings.impratio must be >= 1; got {self.impratio!r}")
        if not self.stick_speed_m_s < self.slip_speed_m_s:
            raise RoverModelError(f"MujocoSettings.stick_speed_m_s ({self.stick_speed_m_s}) must be below "
                                  f"slip_speed_m_s ({self.slip_speed_m_s})")


@dataclass(frozen=True, eq=False)
class RoverMujocoModel:
    """A compiled rover model and where its parts are (indices into the ``MjModel``'s arrays).

    Attributes
    ----------
    model : mujoco.MjModel
    settings : MujocoSettings
    geometry : RoverGeometry
    terrain : Terrain
    chassis_body : int
        The main body (free joint; its qpos are ``qpos[0:7]``, its qvel ``qvel[0:6]``).
    wheel_bodies, wheel_geoms, wheel_dofs, wheel_qpos, actuators : ndarray of int (6,)
        Per wheel, wheel order.
    suspension_qpos, suspension_dofs : ndarray of int (4,)
        Right rocker, right bogie, left rocker, left bogie.
    terrain_geom : int
    accelerometer_adr : int
        First of the accelerometer's three values in ``sensordata``.
    com_site : int
        Site at the rover's flat-ground centre of mass (fixed in the main body).
    weight_n : float
        The rover's weight, N.
    """

    model: mujoco.MjModel
    settings: MujocoSettings
    geometry: RoverGeometry
    terrain: Terrain
    chassis_body: int
    wheel_bodies: np.ndarray
    wheel_geoms: np.ndarray
    wheel_dofs: np.ndarray
    wheel_qpos: np.ndarray
    actuators: np.ndarray
    suspension_qpos: np.ndarray
    suspension_dofs: np.ndarray
    terrain_geom: int
    accelerometer_adr: int
    com_site: int
    weight_n: float


# ---------------------------------------------------------------------------------------------------- inertia
def _point_inertia(masses, points) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre and inertia tensor about that centre of point masses (k,), (k, 3)."""
    m = np.asarray(masses, dtype=float)
    p = np.asarray(points, dtype=float)
    total = float(m.sum())
    c = m @ p / total
    d = p - c
    inertia = np.einsum("k,kij->ij", m, np.einsum("ki,ki->k", d, d)[:, None, None] * np.eye(3)
                        - d[:, :, None] * d[:, None, :])
    return total, c, inertia


def _shifted(inertia, mass, offset) -> np.ndarray:
    """An inertia tensor about a point ``offset`` away from the centre of mass (parallel axes)."""
    d = np.asarray(offset, dtype=float)
    return inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))


def _full_inertia(inertia) -> list[float]:
    """MuJoCo's ``fullinertia`` (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)."""
    i = np.asarray(inertia)
    return [float(i[0, 0]), float(i[1, 1]), float(i[2, 2]), float(i[0, 1]), float(i[0, 2]), float(i[1, 2])]


def _chassis_inertial(geometry: RoverGeometry) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre (main body frame) and inertia of everything fixed to the main body."""
    m = geometry.mass
    length = geometry.wheelbase_m
    width = geometry.track_width_m - geometry.wheel_width_m
    height = 0.5 * (geometry.nominal.rocker_pivot_m[1])
    box = m.body_mass_kg / 12.0 * np.diag([width ** 2 + height ** 2, length ** 2 + height ** 2,
                                            length ** 2 + width ** 2])
    parts = [(m.body_mass_kg, np.asarray(m.body_com_m), box)]
    if m.manipulator is not None and m.manipulator.mass_kg > 0:
        parts.append((m.manipulator.mass_kg, m.manipulator.center_of_mass_m(), np.zeros((3, 3))))
    parts += [(s.mass_kg, np.asarray(s.position_m), np.zeros((3, 3))) for s in m.samples if s.mass_kg > 0]
    total = sum(p[0] for p in parts)
    center = sum(p[0] * p[1] for p in parts) / total
    inertia = sum(_shifted(p[2], p[0], p[1] - center) for p in parts)
    return total, center, inertia


def _link_inertial(mass_kg: float, joints, spread_m: float):
    """A rocker or bogie: three equal point masses at its joints (link frame), spread across ``spread_m``."""
    total, center, inertia = _point_inertia(np.full(3, mass_kg / 3.0), joints)
    inertia = inertia + mass_kg * spread_m ** 2 / 12.0 * np.diag([1.0, 0.0, 1.0])
    return total, center, inertia


# ---------------------------------------------------------------------------------------------------- the model
def _layout(geometry: RoverGeometry) -> dict:
    """Flat-ground positions in the main body's frame of each side's pivots and axles, {name: (3,) per side}."""
    nom = geometry.nominal
    ra, rb = nom.rocker_pivot_m

    def at(point, side_y):
        return np.array([point[0] - ra, side_y * geometry.track_width_m, point[1] - rb])

    out = {}
    for side, y in _SIDES:
        out[side] = dict(rocker=at(nom.rocker_pivot_m, y), bogie=at(nom.bogie_pivot_m, y),
                         rear=at(nom.rear_axle_m, y), middle=at((0.0, 0.0), y), front=at(nom.front_axle_m, y))
    return out


def _motor_limits(motors) -> np.ndarray:
    """Largest drive torque ``r k i_max`` of each motor, (6,) N m."""
    return np.array([m.output_torque_constant_nm_per_a * m.max_current_a for m in motors])


def rover_spec(geometry: RoverGeometry, terrain: Terrain, *, motors=FSRL_MOTORS, mu: float = 0.6,
               gravity_m_s2: float = EARTH_GRAVITY_M_S2, settings: MujocoSettings = MujocoSettings()):
    """The MuJoCo specification (``mujoco.MjSpec``) of a rover on a terrain.

    Parameters
    ----------
    geometry : RoverGeometry
    terrain : Terrain
    motors : sequence of 6 MotorParams
        Wheel motors, wheel order.
    mu : float
        Wheel-ground friction coefficient (> 0).
    gravity_m_s2 : float
    settings : MujocoSettings

    Returns
    -------
    mujoco.MjSpec
        Compile it with :func:`build_model` (which also fills the height field).
    """
    motors = tuple(motors)
    if len(motors) != 6 or not all(isinstance(m, MotorParams) for m in motors):
        raise RoverModelError("motors must be six MotorParams in wheel order")
    if not (math.isfinite(mu) and mu > 0):
        raise RoverModelError(f"mu must be a finite friction coefficient > 0; got {mu!r}")
    if not (math.isfinite(gravity_m_s2) and gravity_m_s2 > 0):
        raise RoverModelError(f"gravity_m_s2 must be a finite acceleration > 0 m/s^2; got {gravity_m_s2!r}")
    s = settings
    spec = mujoco.MjSpec()
    spec.modelname = f"rocker_bogie_{geometry.name}"
    opt = spec.option
    opt.timestep = s.timestep_s
    opt.integrator = _INTEGRATORS[s.integrator]
    opt.cone = _CONES[s.cone]
    opt.impratio = s.impratio
    opt.noslip_iterations = int(s.noslip_iterations)
    opt.iterations = int(s.solver_iterations)
    opt.tolerance = s.solver_tolerance
    opt.gravity = [0.0, 0.0, -gravity_m_s2]
    opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    if not s.multiccd:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
    if not s.native_ccd:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD)
    spec.compiler.autolimits = True
    spec.compiler.degree = False                                # every angle here is in radians
    lumped = s.weight_at == "centre_of_mass"
    gravcomp = 1.0 if lumped else 0.0
    solref = [s.contact_time_constant_s, s.contact_damping_ratio]

    # Terrain: a height field with the terrain's grid points (heights filled in by build_model), turned a quarter
    # turn about z (see _hfield_heights).
    rows, cols = terrain.shape
    h = terrain.spacing_m
    low, high = float(terrain.heights_m.min()), float(terrain.heights_m.max())
    field = spec.add_hfield()
    field.name = "terrain"
    field.nrow, field.ncol = cols, rows
    field.size = [(rows - 1) * h / 2.0, (cols - 1) * h / 2.0, max(high - low, 1e-6), s.hfield_base_m]
    field.userdata = [0.0] * (rows * cols)
    ground = spec.worldbody.add_geom()
    ground.name = "terrain"
    ground.type = mujoco.mjtGeom.mjGEOM_HFIELD
    ground.hfieldname = "terrain"
    ground.pos = [terrain.origin_m[0] + (cols - 1) * h / 2.0, terrain.origin_m[1] + (rows - 1) * h / 2.0, low]
    ground.quat = [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]
    ground.contype, ground.conaffinity = 1, 0
    ground.friction = [0.0, 0.0, 0.0]

    # Main body with the free joint.
    layout = _layout(geometry)
    nom = geometry.nominal
    chassis = spec.worldbody.add_body()
    chassis.name = "chassis"
    chassis.pos = [0.0, 0.0, nom.rocker_pivot_m[1] + geometry.wheel_radius_m]
    chassis.gravcomp = gravcomp
    mass, center, inertia = _chassis_inertial(geometry)
    chassis.mass, chassis.ipos, chassis.fullinertia = mass, center.tolist(), _full_inertia(inertia)
    chassis.explicitinertial = True
    chassis.add_freejoint().name = "chassis"
    imu = chassis.add_site()
    imu.name = "imu"
    com_site = chassis.add_site()
    com_site.name = "center_of_mass"
    com_site.pos = (geometry.flat_ground_com_m() - geometry.body_center_nominal_m()).tolist()
    accel = spec.add_sensor()
    accel.name = "accelerometer"
    accel.type = mujoco.mjtSensor.mjSENS_ACCELEROMETER
    accel.objtype = mujoco.mjtObj.mjOBJ_SITE
    accel.objname = "imu"

    r = geometry.wheel_radius_m
    w = geometry.wheel_width_m
    m = geometry.mass
    limits = _motor_limits(motors)
    wheel_inertia = m.wheel_mass_kg * np.diag([(3 * r * r + w * w) / 12.0, r * r / 2.0, (3 * r * r + w * w) / 12.0])

    def link(parent, name, origin, anchor, limit, link_mass, joints):
        body = parent.add_body()
        body.name = name
        body.pos = (anchor - origin).tolist()
        body.gravcomp = gravcomp
        lm, lc, li = _link_inertial(max(link_mass, 1e-6), [j - anchor for j in joints], w)
        body.mass, body.ipos, body.fullinertia = lm, lc.tolist(), _full_inertia(li)
        body.explicitinertial = True
        joint = body.add_joint()
        joint.name = name
        joint.type = mujoco.mjtJoint.mjJNT_HINGE
        joint.axis = [0.0, -1.0, 0.0]                           # positive nose-up, as the suspension angles
        joint.range = [-limit, limit]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        return body

    def wheel(parent, index, origin, axle):
        motor = motors[index]
        name = WHEEL_NAMES[index]
        body = parent.add_body()
        body.name = name
        body.pos = (axle - origin).tolist()
        body.gravcomp = gravcomp
        body.mass = max(m.wheel_mass_kg, 1e-6)
        body.ipos = [0.0, 0.0, 0.0]
        body.fullinertia = _full_inertia(np.maximum(wheel_inertia, 1e-9 * np.eye(3)))
        body.explicitinertial = True
        joint = body.add_joint()
        joint.name = name
        joint.type = mujoco.mjtJoint.mjJNT_HINGE
        joint.axis = [0.0, 1.0, 0.0]
        joint.damping = [motor.viscous_friction_nm_s_per_rad, 0.0, 0.0]
        joint.frictionloss = motor.coulomb_friction_nm
        joint.armature = ROTOR_INERTIA_KGM2 * motor.gear_ratio ** 2
        geom = body.add_geom()
        geom.name = name
        geom.type = WHEEL_SHAPES[s.wheel_shape]
        if s.wheel_shape == "ellipsoid":
            geom.size = [r, w / 2.0, r]
        else:                                                   # a cylinder's axis is its z: turn it onto y
            geom.size = [r, w / 2.0, 0.0]
            geom.quat = [math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0]
        geom.contype, geom.conaffinity = 0, 1
        geom.condim = 3
        geom.priority = 1
        geom.friction = [mu, 0.0, 0.0]
        geom.solref = solref
        geom.mass = 0.0
        actuator = spec.add_actuator()
        actuator.name = name
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.target = name
        actuator.gear = [1.0, 0, 0, 0, 0, 0]
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = [-limits[index], limits[index]]
        return body

    for k, (side, _) in enumerate(_SIDES):
        p = layout[side]
        rocker = link(chassis, f"rocker_{side}", np.zeros(3), p["rocker"], geometry.rocker_limit_rad,
                      m.rocker_mass_kg, [p["rocker"], p["rear"], p["bogie"]])
        wheel(rocker, 3 * k, p["rocker"], p["rear"])
        bogie = link(rocker, f"bogie_{side}", p["rocker"], p["bogie"], geometry.bogie_limit_rad, m.bogie_mass_kg,
                     [p["bogie"], p["middle"], p["front"]])
        wheel(bogie, 3 * k + 1, p["bogie"], p["middle"])
        wheel(bogie, 3 * k + 2, p["bogie"], p["front"])
    diff = spec.add_equality()
    diff.name = "differential"
    diff.type = mujoco.mjtEq.mjEQ_JOINT
    diff.objtype = mujoco.mjtObj.mjOBJ_JOINT
    diff.name1, diff.name2 = "rocker_left", "rocker_right"
    diff.data = [0.0, -1.0, 0.0, 0.0, 0.0] + [0.0] * (len(diff.data) - 5)
    diff.solref = [s.differential_time_constant_s, 1.0]
    diff.solimp = [0.99, 0.999, 0.001, 0.5, 2.0]
    return spec



def _hfield_heights(terrain: Terrain, scale_m: float) -> np.ndarray:
    """The height field's data (row-major, values in [0, 1] of ``scale_m`` above the lowest point) for a terrain.

    MuJoCo splits each height-field cell along its main diagonal (grid points (r, c)-(r+1, c+1)), the terrain along
    its anti-diagonal (2-3, 2-4). A quarter turn of the field about z (its geom turned by +90 degrees) maps one
    diagonal onto the other: the field's local u axis is the map's y, its v axis the map's -x, so its row i (along
    v) is the terrain's column ``n_cols - 1 - i`` and its column j the terrain's row j.
    """
    heights = terrain.heights_m
    return ((heights[:, ::-1].T - heights.min()) / scale_m).ravel()


def build_model(geometry: RoverGeometry, terrain: Terrain, *, motors=FSRL_MOTORS, mu: float = 0.6,
                gravity_m_s2: float = EARTH_GRAVITY_M_S2,
                settings: MujocoSettings = MujocoSettings()) -> RoverMujocoModel:
    """Compile the rover on a terrain (:func:`rover_spec`) and fill the height field with the terrain's heights.

    Parameters
    ----------
    geometry, terrain, motors, mu, gravity_m_s2, settings
        As in :func:`rover_spec`.

    Returns
    -------
    RoverMujocoModel
    """
    spec = rover_spec(geometry, terrain, motors=motors, mu=mu, gravity_m_s2=gravity_m_s2, settings=settings)
    model = spec.compile()
    model.hfield_data[:] = _hfield_heights(terrain, float(model.hfield_size[0, 2]))

    def ids(kind, names):
        return np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=np.int64)

    joints = ids(mujoco.mjtObj.mjOBJ_JOINT, WHEEL_NAMES)
    suspension = ids(mujoco.mjtObj.mjOBJ_JOINT, SUSPENSION_NAMES)
    chassis = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis"))
    sensor = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "accelerometer"))
    return RoverMujocoModel(
        model=model, settings=settings, geometry=geometry, terrain=terrain, chassis_body=chassis,
        wheel_bodies=ids(mujoco.mjtObj.mjOBJ_BODY, WHEEL_NAMES),
        wheel_geoms=ids(mujoco.mjtObj.mjOBJ_GEOM, WHEEL_NAMES),
        wheel_dofs=model.jnt_dofadr[joints].astype(np.int64), wheel_qpos=model.jnt_qposadr[joints].astype(np.int64),
        actuators=ids(mujoco.mjtObj.mjOBJ_ACTUATOR, WHEEL_NAMES),
        suspension_qpos=model.jnt_qposadr[suspension].astype(np.int64),
        suspension_dofs=model.jnt_dofadr[suspension].astype(np.int64),
        terrain_geom=int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain")),
        accelerometer_adr=int(model.sensor_adr[sensor]),
        com_site=int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "center_of_mass")),
        weight_n=geometry.total_mass_kg * gravity_m_s2)


def initial_qpos(rover: RoverMujocoModel, body_position_m, body_rotation, suspension_angles_rad) -> np.ndarray:
    """The generalised positions (nq,) of a posture (the fields of :class:`rover_model.kinematics.Posture`).

    Parameters
    ----------
    rover : RoverMujocoModel
    body_position_m : array_like (3,)
        Body centre in the map frame, m.
    body_rotation : array_like (3, 3)
        Body-to-map rotation.
    suspension_angles_rad : array_like (4,)
        Right rocker, right bogie, left rocker, left bogie, rad; the wheels start at zero.
    """
    qpos = rover.model.qpos0.copy()
    qpos[0:3] = body_position_m
    x, y, z, w = quaternion_xyzw(body_rotation)
    qpos[3:7] = [w, x, y, z]
    qpos[rover.suspension_qpos] = suspension_angles_rad
    qpos[rover.wheel_qpos] = 0.0
    return qpos
