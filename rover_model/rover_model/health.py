"""The health of each wheel and of the rover from a force estimate: OK, WARN or ERROR, and why.

A wheel is ERROR when it slips (state slip forward or backward, or a slip ratio of at least 1) or has lost
contact (state lifted, or no normal force), else WARN from a slip ratio of :data:`SLIP_WARN_RATIO` or a torque
ratio of :data:`TORQUE_WARN_RATIO` on, else OK.  The rover is ERROR at a stability margin at or below the error
margin (or an undefined one), WARN at or below the warn margin, when no consistent contact state exists (the
bogie cannot hold by itself, 4.3.3) or when the measured orientation differs from the solved posture's by more
than :data:`ORIENTATION_WARN_RAD`; OK otherwise.  The levels have the values of ``diagnostic_msgs``'s
``DiagnosticStatus`` OK, WARN and ERROR.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from rover_model.attitude import rotation_from_quaternion
from rover_model.force_estimate import ForceEstimate
from rover_model.kinematics import Posture
from rover_model.planar import WheelState

__all__ = ["Level", "SLIP_WARN_RATIO", "TORQUE_WARN_RATIO", "ORIENTATION_WARN_RAD", "wheel_level", "rover_level",
           "orientation_error_rad"]

#: A wheel is WARN from this slip ratio on.
SLIP_WARN_RATIO = 0.8
#: A wheel is WARN from this ratio of commanded to maximum torque on.
TORQUE_WARN_RATIO = 0.9
#: The rover is WARN when the measured orientation and the solved posture's differ by more than this, rad.
ORIENTATION_WARN_RAD = 0.05


class Level(enum.IntEnum):
    """Severity of a status (the values of ``DiagnosticStatus.OK``, ``WARN`` and ``ERROR``)."""

    OK = 0
    WARN = 1
    ERROR = 2


def _verdict(errors: list[str], warnings: list[str], fine: str) -> tuple[Level, str]:
    if errors:
        return Level.ERROR, "; ".join(errors + warnings)
    if warnings:
        return Level.WARN, "; ".join(warnings)
    return Level.OK, fine


def wheel_level(estimate: ForceEstimate, wheel: int) -> tuple[Level, str]:
    """Level and summary of one wheel (rules in the module docstring).

    Parameters
    ----------
    estimate : ForceEstimate
    wheel : int
        Wheel index 0..5, wheel order.

    Returns
    -------
    level : Level
    message : str
    """
    state = WheelState(int(estimate.wheel_states[wheel]))
    slip = float(estimate.slip_ratios[wheel])
    torque = float(estimate.torque_ratios[wheel])
    errors, warnings = [], []
    if state in (WheelState.SLIP_FORWARD, WheelState.SLIP_BACKWARD):
        errors.append("slipping " + ("forward" if state == WheelState.SLIP_FORWARD else "backward"))
    elif slip >= 1.0:
        errors.append(f"at the slip limit (slip ratio {slip:.3g})")
    if state == WheelState.LIFTED or estimate.normal_forces_n[wheel] <= 0.0:
        errors.append("lost contact")
    if not errors and slip >= SLIP_WARN_RATIO:
        warnings.append(f"slip ratio {slip:.3g} >= {SLIP_WARN_RATIO}")
    if torque >= TORQUE_WARN_RATIO:
        warnings.append(f"torque at {torque:.3g} of saturation (>= {TORQUE_WARN_RATIO})")
    return _verdict(errors, warnings, "holding")


def rover_level(estimate: ForceEstimate, *, warn_margin: float, error_margin: float,
                orientation_error_rad: float = 0.0) -> tuple[Level, str]:
    """Level and summary of the rover (rules in the module docstring).

    Parameters
    ----------
    estimate : ForceEstimate
    warn_margin, error_margin : float
        Stability margins (3-46) at or below which the rover is WARN, ERROR.
    orientation_error_rad : float, optional
        Angle between the measured orientation and the solved posture's, rad.
    """
    margin = estimate.stability_margin
    errors, warnings = [], []
    if not margin > error_margin:  # NaN (no support polygon) counts as unstable
        errors.append(f"stability margin {margin:.3g} <= {error_margin:g}")
    elif margin <= warn_margin:
        warnings.append(f"stability margin {margin:.3g} <= {warn_margin:g}")
    if not estimate.consistent:
        warnings.append("no consistent contact state (the least-violation one is reported)")
    if orientation_error_rad > ORIENTATION_WARN_RAD:
        warnings.append(f"the pose's orientation is {orientation_error_rad:.3g} rad from the solved posture's")
    return _verdict(errors, warnings, f"stability margin {margin:.3g}")


def orientation_error_rad(quaternion_xyzw, posture: Posture) -> float:
    """Angle of the rotation between a measured orientation and a posture's, rad, in [0, pi].

    Parameters
    ----------
    quaternion_xyzw : array_like, shape (4,)
        Measured body orientation (unit quaternion, x y z w).
    posture : rover_model.kinematics.Posture
    """
    r1, r2 = rotation_from_quaternion(quaternion_xyzw), np.asarray(posture.rotation)
    c = (float(np.trace(r1.T @ r2)) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, c)))
