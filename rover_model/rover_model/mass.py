"""Mass distribution of a rocker-bogie rover (thesis 3.2.2.1) and its centre of mass.

The rover's mass is the sum of

* the main body (science payload, computer, power), a rigid mass with its own centre of mass in the body frame;
* six wheels with their motors, each a point mass at its wheel centre;
* two rockers and two bogies, each a point mass at the centroid of its three joints
  (rocker: rocker-body pivot, rear wheel axle, bogie pivot; bogie: bogie pivot, middle and front wheel axles);
* an optional manipulator (torso yaw, shoulder pitch, elbow pitch, as the LSR-1's torso-shoulder-elbow arm)
  whose links are uniform rods and whose tool and held sample sit at its tip;
* carried samples, point masses fixed in the body frame.

All positions in the body frame (x forward, y left, z up, origin at the body centre: the midpoint of the two
rocker-body pivots, as the thesis's input wrench point of 3.2.2.2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from rover_model import validation
from rover_model.errors import GeometryError

# The argument checks, raising GeometryError.
_positive = partial(validation.positive, error=GeometryError)
_non_negative = partial(validation.non_negative, error=GeometryError)
_triple = partial(validation.real_tuple, n=3, error=GeometryError)

__all__ = ["PointMass", "Manipulator", "MassDistribution", "rover_center_of_mass"]


@dataclass(frozen=True)
class PointMass:
    """A point mass fixed in the body frame (a carried rock sample, a battery).

    Parameters
    ----------
    mass_kg : float
        Mass, kg, >= 0.
    position_m : tuple of 3 floats
        Position in the body frame, m.
    """

    mass_kg: float
    position_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass_kg", _non_negative(self.mass_kg, "PointMass.mass_kg", unit="kg"))
        object.__setattr__(self, "position_m", _triple(self.position_m, "PointMass.position_m", unit="m"))


@dataclass(frozen=True)
class Manipulator:
    """A torso-yaw / shoulder-pitch / elbow-pitch arm mounted on the body.

    The torso turns about the body z axis at ``base_position_m``; the shoulder and elbow pitch in the arm's
    vertical plane. A shoulder angle of zero points the upper arm along the torso's x axis (forward when the
    torso angle is zero); positive shoulder and elbow angles raise the arm (rotation about the arm plane's -y
    axis, so that the tip moves up). Links are uniform rods (centre of mass at mid-length); the tool and any
    held sample sit at the tip.

    Parameters
    ----------
    base_position_m : tuple of 3 floats
        Shoulder position in the body frame, m.
    upper_arm_length_m, forearm_length_m : float
        Link lengths, m, > 0.
    upper_arm_mass_kg, forearm_mass_kg, tool_mass_kg : float
        Link and end-effector masses, kg.
    held_sample_mass_kg : float
        Mass of a rock held in the clamshell tool, kg.
    joint_angles_rad : tuple of 3 floats
        (torso yaw, shoulder pitch, elbow pitch), rad.
    """

    base_position_m: tuple[float, float, float]
    upper_arm_length_m: float
    forearm_length_m: float
    upper_arm_mass_kg: float
    forearm_mass_kg: float
    tool_mass_kg: float = 0.0
    held_sample_mass_kg: float = 0.0
    joint_angles_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_position_m", _triple(self.base_position_m, "Manipulator.base_position_m",
                                                            unit="m"))
        for name in ("upper_arm_length_m", "forearm_length_m"):
            object.__setattr__(self, name, _positive(getattr(self, name), f"Manipulator.{name}", unit="m"))
        for name in ("upper_arm_mass_kg", "forearm_mass_kg", "tool_mass_kg", "held_sample_mass_kg"):
            object.__setattr__(self, name, _non_negative(getattr(self, name), f"Manipulator.{name}", unit="kg"))
        object.__setattr__(self, "joint_angles_rad", _triple(self.joint_angles_rad, "Manipulator.joint_angles_rad",
                                                             unit="rad"))

    @property
    def mass_kg(self) -> float:
        """Total mass of the arm, its tool and any held sample, kg."""
        return self.upper_arm_mass_kg + self.forearm_mass_kg + self.tool_mass_kg + self.held_sample_mass_kg

    def with_joint_angles(self, joint_angles_rad) -> "Manipulator":
        """The same arm in another configuration."""
        from dataclasses import replace

        return replace(self, joint_angles_rad=tuple(float(a) for a in joint_angles_rad))

    def link_points_m(self) -> np.ndarray:
        """Shoulder, elbow and tip positions in the body frame, shape (3, 3), m."""
        yaw, shoulder, elbow = self.joint_angles_rad
        base = np.asarray(self.base_position_m)
        heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        upper = self.upper_arm_length_m * (np.cos(shoulder) * heading + np.sin(shoulder) * up)
        fore_angle = shoulder + elbow
        fore = self.forearm_length_m * (np.cos(fore_angle) * heading + np.sin(fore_angle) * up)
        elbow_point = base + upper
        return np.stack([base, elbow_point, elbow_point + fore])

    def center_of_mass_m(self) -> np.ndarray:
        """Centre of mass of the arm in the body frame, shape (3,), m (the base if the arm is massless)."""
        shoulder, elbow_point, tip = self.link_points_m()
        masses = np.array([self.upper_arm_mass_kg, self.forearm_mass_kg,
                           self.tool_mass_kg + self.held_sample_mass_kg])
        points = np.stack([(shoulder + elbow_point) / 2.0, (elbow_point + tip) / 2.0, tip])
        total = masses.sum()
        if total == 0.0:
            return shoulder.copy()
        return masses @ points / total


@dataclass(frozen=True)
class MassDistribution:
    """The rover's masses (thesis 3.2.2.1).

    Parameters
    ----------
    body_mass_kg : float
        Main body mass, kg, > 0.
    body_com_m : tuple of 3 floats
        Body centre of mass in the body frame, m.
    wheel_mass_kg : float
        Mass of one wheel with its motor and gear head, kg (same for all six).
    rocker_mass_kg, bogie_mass_kg : float
        Mass of one rocker / one bogie, kg.
    manipulator : Manipulator or None
        The arm, or None for a rover without one.
    samples : tuple of PointMass
        Samples carried in the body.
    """

    body_mass_kg: float
    body_com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wheel_mass_kg: float = 0.0
    rocker_mass_kg: float = 0.0
    bogie_mass_kg: float = 0.0
    manipulator: Manipulator | None = None
    samples: tuple[PointMass, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "body_mass_kg", _positive(self.body_mass_kg, "MassDistribution.body_mass_kg",
                                                           unit="kg"))
        object.__setattr__(self, "body_com_m", _triple(self.body_com_m, "MassDistribution.body_com_m", unit="m"))
        for name in ("wheel_mass_kg", "rocker_mass_kg", "bogie_mass_kg"):
            object.__setattr__(self, name, _non_negative(getattr(self, name), f"MassDistribution.{name}", unit="kg"))
        if self.manipulator is not None and not isinstance(self.manipulator, Manipulator):
            raise GeometryError("MassDistribution.manipulator must be a Manipulator or None")
        samples = tuple(self.samples)
        for s in samples:
            if not isinstance(s, PointMass):
                raise GeometryError("MassDistribution.samples must be PointMass instances")
        object.__setattr__(self, "samples", samples)

    @property
    def total_mass_kg(self) -> float:
        """Total rover mass, kg."""
        arm = self.manipulator.mass_kg if self.manipulator is not None else 0.0
        return (self.body_mass_kg + 6 * self.wheel_mass_kg + 2 * (self.rocker_mass_kg + self.bogie_mass_kg)
                + arm + sum(s.mass_kg for s in self.samples))

    def body_fixed_mass(self) -> tuple[float, np.ndarray]:
        """Mass and centre of mass (body frame) of everything rigidly attached to the body, (kg, (3,) m).

        Body, manipulator in its current configuration and carried samples.
        """
        masses = [self.body_mass_kg]
        points = [np.asarray(self.body_com_m)]
        if self.manipulator is not None and self.manipulator.mass_kg > 0.0:
            masses.append(self.manipulator.mass_kg)
            points.append(self.manipulator.center_of_mass_m())
        for s in self.samples:
            masses.append(s.mass_kg)
            points.append(np.asarray(s.position_m))
        m = np.asarray(masses)
        return float(m.sum()), m @ np.stack(points) / m.sum()


def rover_center_of_mass(mass: MassDistribution, body_position_m, body_rotation,
                         wheel_centers_m, pivot_positions_m) -> np.ndarray:
    """Centre of mass of the whole rover in the map frame.

    Parameters
    ----------
    mass : MassDistribution
    body_position_m : array_like, shape (..., 3)
        Body centre in the map frame, m.
    body_rotation : array_like, shape (..., 3, 3)
        Rotation from the body frame to the map frame.
    wheel_centers_m : array_like, shape (..., 6, 3)
        Wheel centres in the map frame (wheel order RR, MR, FR, RL, ML, FL), m.
    pivot_positions_m : array_like, shape (..., 4, 3)
        Right rocker-body pivot, right bogie pivot, left rocker-body pivot, left bogie pivot, m.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Centre of mass, m.
    """
    body_position_m = np.asarray(body_position_m, dtype=float)
    rot = np.asarray(body_rotation, dtype=float)
    wheels = np.asarray(wheel_centers_m, dtype=float)
    pivots = np.asarray(pivot_positions_m, dtype=float)
    m_fixed, com_fixed_body = mass.body_fixed_mass()
    com_fixed = body_position_m + np.einsum("...ij,j->...i", rot, com_fixed_body)
    total = m_fixed * com_fixed + mass.wheel_mass_kg * wheels.sum(axis=-2)
    if mass.rocker_mass_kg > 0.0:
        right = (pivots[..., 0, :] + wheels[..., 0, :] + pivots[..., 1, :]) / 3.0
        left = (pivots[..., 2, :] + wheels[..., 3, :] + pivots[..., 3, :]) / 3.0
        total = total + mass.rocker_mass_kg * (right + left)
    if mass.bogie_mass_kg > 0.0:
        right = (pivots[..., 1, :] + wheels[..., 1, :] + wheels[..., 2, :]) / 3.0
        left = (pivots[..., 3, :] + wheels[..., 4, :] + wheels[..., 5, :]) / 3.0
        total = total + mass.bogie_mass_kg * (right + left)
    m_total = m_fixed + 6 * mass.wheel_mass_kg + 2 * (mass.rocker_mass_kg + mass.bogie_mass_kg)
    return total / m_total
