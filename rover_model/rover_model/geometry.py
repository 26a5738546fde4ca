"""Kinematic parameters of a rocker-bogie rover (thesis Appendix A, figure A-1) and presets.

Each side of the rover is a planar linkage in the plane normal to the body's y axis (the rocker-body pivot
axis). Positions in that side plane are written (a, b): a along the heading x'', b along z'' (thesis 2.4.1).
The Appendix A parameters are read from equations A-1 to A-10 and 2-10 to 2-14 as:

* ``l3_m``: middle wheel axle -> bogie pivot, at the in-plane angle Theta2 (Theta4 on the left);
* ``l4_m`` and ``beta_rad``: bogie pivot -> front wheel axle is ``-l4 (cos(Theta2 + beta), sin(Theta2 + beta))``,
  so beta is the bogie's included angle between its two arms;
* ``l2_m`` and ``alpha_rad``: bogie pivot -> rocker-body pivot is ``l2 (cos(Theta1 + alpha), sin(Theta1 + alpha))``;
* ``l1_m``: rocker-body pivot -> rear wheel axle is ``-l1 (cos Theta1, sin Theta1)``; alpha is the rocker's
  included angle;
* ``gamma``: Theta1 when the rover stands on horizontal ground; with the body level there (the body is mounted
  so), the differential gives the pitch 2-8. gamma follows from the other parameters and is computed
  (:attr:`RoverGeometry.gamma_rad`), never set independently.
* ``track_width_m`` is the thesis's ``width``: the distance between the mid-planes of the left and right wheels.

The thesis measures Theta1..Theta4 counter-clockwise from x'' towards z'' (nose-up positive). This package reports
pitch in REP 103's sense (positive pitch = nose down), so ``pitch = gamma - (Theta1 + Theta3) / 2``.

Presets
-------
``fsrl``: the MIT Field and Space Robotics Laboratory rover of thesis chapter 5 (MOD 1.1). Published: a 14 in x
13 in footprint, 6 in ground clearance, a kinematic scale model of LSR-1, motors limited to 8 rpm and 100 oz-in
at the output (5.2.1, 5.2.3). No link lengths or masses are published. Derived here: wheel diameter 0.10 m and
width 0.04 m (assumed, so that the 14 in footprint gives a 0.2556 m wheelbase and the 13 in width a 0.2902 m
track); equal wheel spacing; the pivot positions are chosen so that, with the centre of mass above the
rocker-body pivot, flat ground gives the 60 % / 30 % / 10 % rear / middle / front load split the thesis reports
for that case (4.3.1): this puts the rocker pivot midway between rear and middle axles and the bogie pivot a
quarter of the bogie wheelbase ahead of the middle axle; pivot heights 0.14 m and 0.06 m above the axles give the
rocker pivot 0.19 m above ground (body underside near the published 6 in clearance). Masses (5.3 kg in all) are
assumed: body 2.5 kg, wheels with motor and 501:1 gear head 0.30 kg each, rockers 0.30 kg, bogies 0.20 kg; the
body's centre of mass is placed so that the rover's is above the middle axles (equal front and rear loads), which
keeps the rover from tipping backwards on the 3 in step of figure 5-7.

``lsr1``: JPL's LSR-1 (2.2.3). Published: 7 kg, 0.97 m long, 0.70 m wide, 0.20 m wheel diameter, 0.29 m ground
clearance, a 1 kg, 0.7 m three-degree-of-freedom arm. Derived: the same linkage proportions as ``fsrl`` (the lab
rover is its kinematic scale model) scaled to a 0.77 m wheelbase; wheel width 0.10 m and track 0.60 m (from the
0.70 m width); pivot heights 0.30 m and 0.15 m above the axles (rocker pivot 0.40 m above ground, body underside
near 0.29 m); masses split as body 3.2 kg, wheels 0.35 kg each, rockers 0.25 kg, bogies 0.10 kg, arm 1.0 kg
(0.35 m + 0.35 m links, stowed folded over the body's front), totalling the published 7 kg; the body's centre of
mass is placed so that the rover's lies near the middle axles. The wheel motors' saturation torque is not
published; 2.0 N m is assumed (about three times what one wheel needs on a 30 degree slope).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from rover_model import validation
from rover_model.errors import GeometryError
from rover_model.mass import Manipulator, MassDistribution, PointMass

__all__ = ["RoverGeometry", "NominalConfiguration", "PRESETS", "preset", "load_geometry"]


@dataclass(frozen=True)
class NominalConfiguration:
    """The flat-ground configuration of one side, in the side plane relative to the middle wheel axle.

    All positions are (a, b) in metres, a forward, b up; wheel axles at b = 0.
    """

    theta1_rad: float
    theta2_rad: float
    rear_axle_m: tuple[float, float]
    front_axle_m: tuple[float, float]
    bogie_pivot_m: tuple[float, float]
    rocker_pivot_m: tuple[float, float]


@dataclass(frozen=True)
class RoverGeometry:
    """Kinematic parameters and mass distribution of a rocker-bogie rover.

    Parameters
    ----------
    l1_m, l2_m, l3_m, l4_m : float
        Link lengths of Appendix A (see the module docstring), m, > 0.
    alpha_rad, beta_rad : float
        Rocker and bogie included angles, rad, in (0, pi).
    track_width_m : float
        Distance between the left and right wheel mid-planes, m (the thesis's ``width``).
    wheel_radius_m : float
        Effective wheel radius (thesis figure 2-10), m.
    wheel_width_m : float
        Wheel width, m; the contact model uses three circles across it (2.4.4).
    mass : MassDistribution
        Masses (3.2.2.1).
    bogie_limit_rad, rocker_limit_rad : float
        Largest rotation of a bogie relative to its rocker, and of a rocker relative to the body, away from the
        flat-ground configuration, rad. A posture beyond them is reported as impossible.
    max_wheel_torque_nm : float
        Saturation torque of each wheel motor at the wheel, N m (the thesis's tau_sat; default 100 oz-in, the lab
        rover's gear-head rating, 5.2.3).
    name : str
        Preset or user name.
    """

    l1_m: float
    l2_m: float
    l3_m: float
    l4_m: float
    alpha_rad: float
    beta_rad: float
    track_width_m: float
    wheel_radius_m: float
    wheel_width_m: float
    mass: MassDistribution
    bogie_limit_rad: float = math.radians(70.0)
    rocker_limit_rad: float = math.radians(50.0)
    max_wheel_torque_nm: float = 100.0 * 0.0254 * 0.45359237 * 9.80665 / 16.0
    name: str = "custom"
    _nominal: NominalConfiguration = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("l1_m", "l2_m", "l3_m", "l4_m", "track_width_m", "wheel_radius_m", "wheel_width_m",
                     "bogie_limit_rad", "rocker_limit_rad", "max_wheel_torque_nm"):
            object.__setattr__(self, name, validation.positive(getattr(self, name), f"RoverGeometry.{name}",
                                                               error=GeometryError))
        for name in ("alpha_rad", "beta_rad"):     # included angles
            object.__setattr__(self, name, validation.bounded(getattr(self, name), f"RoverGeometry.{name}", low=0.0,
                                                              high=math.pi, low_open=True, high_open=True,
                                                              error=GeometryError, unit="rad"))
        if not isinstance(self.mass, MassDistribution):
            raise GeometryError("RoverGeometry.mass must be a MassDistribution")
        if self.wheel_width_m >= self.track_width_m:
            raise GeometryError(
                f"wheel_width_m ({self.wheel_width_m} m) must be smaller than track_width_m ({self.track_width_m} m): "
                "the left and right wheels would overlap")
        object.__setattr__(self, "_nominal", self._solve_nominal())
        self._check_can_stand()

    # ------------------------------------------------------------------ nominal configuration
    def _solve_nominal(self) -> NominalConfiguration:
        l1, l2, l3, l4 = self.l1_m, self.l2_m, self.l3_m, self.l4_m
        a, b = self.alpha_rad, self.beta_rad
        # Bogie: front - middle = R(theta2) (l3 e1 - l4 u(beta)) must be horizontal and point forward.
        v0 = np.array([l3 - l4 * math.cos(b), -l4 * math.sin(b)])
        theta2 = -math.atan2(v0[1], v0[0])
        s2 = float(np.hypot(*v0))
        bogie = (l3 * math.cos(theta2), l3 * math.sin(theta2))
        # Rocker: rear - bogie pivot = R(theta1) (l2 u(alpha) - l1 e1), rear axle at height 0 behind.
        w0 = np.array([l2 * math.cos(a) - l1, l2 * math.sin(a)])
        lr = float(np.hypot(*w0))
        phi_w = math.atan2(w0[1], w0[0])
        if lr <= abs(bogie[1]):
            raise GeometryError(
                f"the rear wheel cannot reach the ground: the rear wheel is {lr:.4f} m from the bogie pivot, "
                f"which stands {bogie[1]:.4f} m above the axles; lengthen l1 or l2 or change alpha")
        theta1 = math.pi + math.asin(bogie[1] / lr) - phi_w
        theta1 = math.atan2(math.sin(theta1), math.cos(theta1))
        rocker = (bogie[0] + l2 * math.cos(theta1 + a), bogie[1] + l2 * math.sin(theta1 + a))
        rear = (rocker[0] - l1 * math.cos(theta1), rocker[1] - l1 * math.sin(theta1))
        return NominalConfiguration(theta1, theta2, (rear[0], 0.0), (s2, 0.0), bogie, rocker)

    def _check_can_stand(self) -> None:
        nom = self._nominal
        r = self.wheel_radius_m
        rear_a, front_a = nom.rear_axle_m[0], nom.front_axle_m[0]
        if front_a <= 0.0 or rear_a >= 0.0:
            raise GeometryError(
                f"on flat ground the wheels must be ordered rear < middle < front; got rear axle at {rear_a:.4f} m "
                f"and front axle at {front_a:.4f} m from the middle axle")
        if front_a < 2.0 * r or -rear_a < 2.0 * r:
            raise GeometryError(
                f"adjacent wheels overlap: axle spacings {-rear_a:.4f} m and {front_a:.4f} m are below the wheel "
                f"diameter {2 * r:.4f} m")
        if nom.bogie_pivot_m[1] <= 0.0 or nom.rocker_pivot_m[1] <= 0.0:
            raise GeometryError("the bogie and rocker pivots must stand above the wheel axles on flat ground")
        # Centre of mass on flat ground: it must lie over the rocker, between the rear axle and the bogie pivot
        # (thesis 4.3.1: above the bogie pivot the rear load is zero; ahead of it the rocker tips).
        com = self.flat_ground_com_m()
        if not rear_a <= com[0] <= nom.bogie_pivot_m[0]:
            raise GeometryError(
                f"the rover cannot stand: on flat ground its centre of mass is {com[0]:.4f} m from the middle axle, "
                f"outside [{rear_a:.4f}, {nom.bogie_pivot_m[0]:.4f}] m (rear axle to bogie pivot), so a wheel "
                "would need a negative load")
        lateral = com[1] - self.track_width_m / 2.0
        if abs(lateral) >= self.track_width_m / 2.0:
            raise GeometryError(
                f"the rover cannot stand: its centre of mass is {lateral:.4f} m to the side of the body centre, "
                f"beyond half the track ({self.track_width_m / 2:.4f} m)")

    # ------------------------------------------------------------------ derived quantities
    @property
    def gamma_rad(self) -> float:
        """Theta1 on horizontal ground (thesis 2-8), rad."""
        return self._nominal.theta1_rad

    @property
    def nominal(self) -> NominalConfiguration:
        """The flat-ground configuration of one side."""
        return self._nominal

    @property
    def bogie_wheelbase_m(self) -> float:
        """Middle to front axle distance, m (constant: the bogie is rigid)."""
        return self._nominal.front_axle_m[0]

    @property
    def rocker_reach_m(self) -> float:
        """Bogie pivot to rear axle distance, m (constant: the rocker is rigid)."""
        nom = self._nominal
        return float(np.hypot(nom.rear_axle_m[0] - nom.bogie_pivot_m[0], nom.rear_axle_m[1] - nom.bogie_pivot_m[1]))

    @property
    def wheelbase_m(self) -> float:
        """Rear to front axle distance on flat ground, m."""
        return self._nominal.front_axle_m[0] - self._nominal.rear_axle_m[0]

    @property
    def total_mass_kg(self) -> float:
        """Total mass, kg."""
        return self.mass.total_mass_kg

    def body_center_nominal_m(self) -> np.ndarray:
        """Body centre relative to the right middle wheel axle on flat ground, rover frame (x, y, z), m."""
        nom = self._nominal
        return np.array([nom.rocker_pivot_m[0], self.track_width_m / 2.0, nom.rocker_pivot_m[1]])

    def flat_ground_com_m(self) -> np.ndarray:
        """Centre of mass relative to the right middle wheel axle on flat ground, rover frame, m."""
        nom = self._nominal
        w = self.track_width_m
        body = self.body_center_nominal_m()
        m_fixed, com_fixed = self.mass.body_fixed_mass()
        wheels = np.array([[nom.rear_axle_m[0], 0.0, 0.0], [0.0, 0.0, 0.0], [nom.front_axle_m[0], 0.0, 0.0]])
        wheels = np.concatenate([wheels, wheels + [0.0, w, 0.0]])
        bp = np.array([nom.bogie_pivot_m[0], 0.0, nom.bogie_pivot_m[1]])
        rp = np.array([nom.rocker_pivot_m[0], 0.0, nom.rocker_pivot_m[1]])
        pivots = np.stack([rp, bp, rp + [0.0, w, 0.0], bp + [0.0, w, 0.0]])
        from rover_model.mass import rover_center_of_mass

        return rover_center_of_mass(self.mass, body, np.eye(3), wheels, pivots)

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_layout(cls, *, rear_spacing_m: float, front_spacing_m: float, bogie_pivot_m: tuple[float, float],
                    rocker_pivot_m: tuple[float, float], track_width_m: float, wheel_radius_m: float,
                    wheel_width_m: float, mass: MassDistribution, name: str = "custom",
                    **limits) -> "RoverGeometry":
        """Build the Appendix A parameters from a flat-ground side layout.

        Parameters
        ----------
        rear_spacing_m, front_spacing_m : float
            Rear-to-middle and middle-to-front axle distances on flat ground, m.
        bogie_pivot_m, rocker_pivot_m : tuple of 2 floats
            (forward, up) positions of the pivots relative to the middle axle, m.
        track_width_m, wheel_radius_m, wheel_width_m, mass, name, **limits
            As in :class:`RoverGeometry`.
        """
        xb, hb = (float(v) for v in bogie_pivot_m)
        xr, hr = (float(v) for v in rocker_pivot_m)
        s1, s2 = float(rear_spacing_m), float(front_spacing_m)
        if not all(math.isfinite(v) for v in (xb, hb, xr, hr, s1, s2)) or s1 <= 0 or s2 <= 0:
            raise GeometryError("layout values must be finite and the axle spacings > 0 m")
        if hb <= 0.0 or hr <= 0.0:
            raise GeometryError(
                f"the bogie and rocker pivots must stand above the wheel axles on flat ground; got heights "
                f"{hb} m and {hr} m")
        l3 = math.hypot(xb, hb)
        theta2 = math.atan2(hb, xb)
        l4 = math.hypot(s2 - xb, hb)
        beta = math.atan2(hb, xb - s2) - theta2
        l1 = math.hypot(xr + s1, hr)
        theta1 = math.atan2(hr, xr + s1)
        l2 = math.hypot(xr - xb, hr - hb)
        alpha = math.atan2(hr - hb, xr - xb) - theta1
        return cls(l1_m=l1, l2_m=l2, l3_m=l3, l4_m=l4, alpha_rad=alpha, beta_rad=beta,
                   track_width_m=track_width_m, wheel_radius_m=wheel_radius_m, wheel_width_m=wheel_width_m,
                   mass=mass, name=name, **limits)

    def with_mass(self, mass: MassDistribution) -> "RoverGeometry":
        """The same linkage with another mass distribution (a new arm pose, a sample loaded)."""
        return replace(self, mass=mass)

    # ------------------------------------------------------------------ ROS 2 parameter files
    def to_parameters(self, prefix: str = "geometry") -> dict:
        """Flat ``{dotted.name: value}`` dictionary of ROS 2 parameters (SI units in the names)."""
        p = f"{prefix}." if prefix else ""
        out: dict = {f"{p}name": self.name}
        for key in ("l1_m", "l2_m", "l3_m", "l4_m", "alpha_rad", "beta_rad", "track_width_m", "wheel_radius_m",
                    "wheel_width_m", "bogie_limit_rad", "rocker_limit_rad", "max_wheel_torque_nm"):
            out[f"{p}{key}"] = float(getattr(self, key))
        m = self.mass
        out[f"{p}mass.body_mass_kg"] = m.body_mass_kg
        out[f"{p}mass.body_com_m"] = list(m.body_com_m)
        out[f"{p}mass.wheel_mass_kg"] = m.wheel_mass_kg
        out[f"{p}mass.rocker_mass_kg"] = m.rocker_mass_kg
        out[f"{p}mass.bogie_mass_kg"] = m.bogie_mass_kg
        if m.samples:  # ROS 2 parameter files cannot hold empty arrays (no element type)
            out[f"{p}mass.sample_masses_kg"] = [s.mass_kg for s in m.samples]
            out[f"{p}mass.sample_positions_m"] = [c for s in m.samples for c in s.position_m]
        arm = m.manipulator
        out[f"{p}mass.manipulator.enabled"] = arm is not None
        if arm is not None:
            for key, value in asdict(arm).items():
                out[f"{p}mass.manipulator.{key}"] = list(value) if isinstance(value, tuple) else float(value)
        return out

    @classmethod
    def from_parameters(cls, params: dict, prefix: str = "geometry") -> "RoverGeometry":
        """Inverse of :meth:`to_parameters`; unknown keys are ignored, missing ones raise GeometryError."""
        p = f"{prefix}." if prefix else ""

        def get(key, default=...):
            if f"{p}{key}" in params:
                return params[f"{p}{key}"]
            if default is ...:
                raise GeometryError(f"geometry parameter '{p}{key}' is missing")
            return default

        arm = None
        if bool(get("mass.manipulator.enabled", False)):
            arm = Manipulator(**{k: get(f"mass.manipulator.{k}") for k in (
                "base_position_m", "upper_arm_length_m", "forearm_length_m", "upper_arm_mass_kg",
                "forearm_mass_kg", "tool_mass_kg", "held_sample_mass_kg", "joint_angles_rad")})
        sm = list(get("mass.sample_masses_kg", []))
        sp = list(get("mass.sample_positions_m", []))
        if len(sp) != 3 * len(sm):
            raise GeometryError(
                f"mass.sample_positions_m must hold 3 numbers per sample ({3 * len(sm)}); got {len(sp)}")
        samples = tuple(PointMass(m, tuple(sp[3 * i:3 * i + 3])) for i, m in enumerate(sm))
        mass = MassDistribution(
            body_mass_kg=get("mass.body_mass_kg"), body_com_m=tuple(get("mass.body_com_m", (0.0, 0.0, 0.0))),
            wheel_mass_kg=get("mass.wheel_mass_kg", 0.0), rocker_mass_kg=get("mass.rocker_mass_kg", 0.0),
            bogie_mass_kg=get("mass.bogie_mass_kg", 0.0), manipulator=arm, samples=samples)
        kwargs = {key: get(key) for key in ("l1_m", "l2_m", "l3_m", "l4_m", "alpha_rad", "beta_rad",
                                            "track_width_m", "wheel_radius_m", "wheel_width_m")}
        for key in ("bogie_limit_rad", "rocker_limit_rad", "max_wheel_torque_nm"):
            value = get(key, None)
            if value is not None:
                kwargs[key] = value
        return cls(mass=mass, name=str(get("name", "custom")), **kwargs)

    def save_yaml(self, path, node_name: str = "/**", header: str | None = None) -> None:
        """Write a ROS 2 parameter file (``node: ros__parameters: geometry: ...``), with an optional comment header."""
        import yaml

        nested: dict = {}
        for dotted, value in self.to_parameters().items():
            cursor = nested
            *parents, leaf = dotted.split(".")
            for part in parents:
                cursor = cursor.setdefault(part, {})
            cursor[leaf] = value
        text = yaml.safe_dump({node_name: {"ros__parameters": nested}}, sort_keys=False)
        if header:
            text = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines()) + text
        Path(path).write_text(text)

    @classmethod
    def load_yaml(cls, path, node_name: str | None = None) -> "RoverGeometry":
        """Read a ROS 2 parameter file written by :meth:`save_yaml` (or by hand, nested or dotted keys).

        Parameters
        ----------
        path : path-like
        node_name : str, optional
            Which node's block to read; by default the only block, or ``/**``.
        """
        import yaml

        try:
            doc = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise GeometryError(f"cannot read geometry parameter file {path}: {exc}") from exc
        if not isinstance(doc, dict) or not doc:
            raise GeometryError(f"{path} is not a ROS 2 parameter file (expected 'node: ros__parameters: ...')")
        if node_name is None:
            node_name = "/**" if "/**" in doc else next(iter(doc))
        block = doc.get(node_name, {})
        params = block.get("ros__parameters") if isinstance(block, dict) else None
        if not isinstance(params, dict):
            raise GeometryError(f"{path}: no 'ros__parameters' block under '{node_name}'")
        flat: dict = {}

        def walk(prefix: str, value) -> None:
            if isinstance(value, dict):
                for k, v in value.items():
                    walk(f"{prefix}.{k}" if prefix else str(k), v)
            else:
                flat[prefix] = value

        walk("", params)
        return cls.from_parameters(flat)


def _fsrl() -> RoverGeometry:
    # Body centre of mass 0.068 m ahead of the rocker pivots: the rover's centre of mass is then above the middle
    # axles (equal front and rear loads, 4.3.1) rather than at the pivots (the 60/30/10 case).
    mass = MassDistribution(body_mass_kg=2.5, body_com_m=(0.068, 0.0, 0.02), wheel_mass_kg=0.30,
                            rocker_mass_kg=0.30, bogie_mass_kg=0.20)
    s = 0.1278
    return RoverGeometry.from_layout(
        rear_spacing_m=s, front_spacing_m=s, bogie_pivot_m=(s / 4.0, 0.06), rocker_pivot_m=(-s / 2.0, 0.14),
        track_width_m=0.2902, wheel_radius_m=0.05, wheel_width_m=0.04, mass=mass, name="fsrl")


def _lsr1() -> RoverGeometry:
    arm = Manipulator(base_position_m=(0.20, 0.0, 0.05), upper_arm_length_m=0.35, forearm_length_m=0.35,
                      upper_arm_mass_kg=0.45, forearm_mass_kg=0.35, tool_mass_kg=0.20,
                      joint_angles_rad=(0.0, 0.3, -2.2))
    mass = MassDistribution(body_mass_kg=3.2, body_com_m=(0.12, 0.0, 0.03), wheel_mass_kg=0.35,
                            rocker_mass_kg=0.25, bogie_mass_kg=0.10, manipulator=arm)
    s = 0.385
    return RoverGeometry.from_layout(
        rear_spacing_m=s, front_spacing_m=s, bogie_pivot_m=(s / 4.0, 0.15), rocker_pivot_m=(-s / 2.0, 0.30),
        track_width_m=0.60, wheel_radius_m=0.10, wheel_width_m=0.10, mass=mass, max_wheel_torque_nm=2.0,
        name="lsr1")


PRESETS = {"fsrl": _fsrl, "lsr1": _lsr1}


def preset(name: str) -> RoverGeometry:
    """A named geometry preset: ``"fsrl"`` (the MIT/FSRL lab rover) or ``"lsr1"`` (JPL LSR-1)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise GeometryError(f"unknown geometry preset {name!r}; choose one of {sorted(PRESETS)}") from None


def load_geometry(source: str) -> RoverGeometry:
    """The geometry a ``geometry`` parameter or option names: a preset, else a geometry parameter file.

    Parameters
    ----------
    source : str
        A key of :data:`PRESETS` (``"fsrl"``, ``"lsr1"``), else the path of a ROS 2 parameter file (YAML) as
        :meth:`RoverGeometry.save_yaml` writes it (``~`` expanded; relative to the working directory).

    Returns
    -------
    RoverGeometry

    Raises
    ------
    GeometryError
        If ``source`` is empty or not a string, neither a preset nor an existing file, or a file that does not
        describe a rover (unreadable, not a parameter file, a parameter missing or invalid); the message names
        the presets.
    """
    presets = ", ".join(sorted(PRESETS))
    if not isinstance(source, str) or not source.strip():
        raise GeometryError(f"geometry must be a preset ({presets}) or the path of a geometry parameter file "
                            f"(.yaml); got {source!r}.")
    if source in PRESETS:
        return preset(source)
    path = Path(source).expanduser()
    if not path.is_file():
        raise GeometryError(f"geometry {source!r} is neither a preset ({presets}) nor an existing geometry "
                            "parameter file (.yaml).")
    try:
        return RoverGeometry.load_yaml(path)
    except GeometryError:
        raise
    except (ValueError, TypeError, KeyError, AttributeError, OSError) as error:
        raise GeometryError(f"geometry file {source!r} does not describe a rover ({error}); a geometry is a "
                            f"preset ({presets}) or a file written by RoverGeometry.save_yaml.") from error
