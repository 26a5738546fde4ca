r"""Geared DC wheel motor with Coulomb and viscous friction (thesis eq. 5-1).

The MIT/FSRL rover drives each wheel with a Portescap 23 HL 11 216E motor and
a 501:1 gearhead, powered by voltage-to-current amplifiers, so the command is a
current.  Thesis section 5.2.3 models the torque at the gearhead output as

.. math::

    \tau_{out} = r\,k\,i - b\,\omega - \tau_c\,\mathrm{sgn}(\omega)
    \qquad (5\text{-}1)

with ``r`` the gear ratio, ``k`` the motor torque constant, ``i`` the current,
``omega`` the gearhead output speed, and ``b`` and ``tau_c`` the viscous and
Coulomb friction "as seen from the output".

Readings of the published numbers
---------------------------------
Torque constant (table 5-1).  The table gives k = 781 to 1096 oz-in/A.  Read as
a constant at the motor shaft, the output constant ``r k`` would be
501 * 781 = 391,000 oz-in/A: the rated 100 oz-in would need 0.26 mA, far below
anything an LM12 amplifier resolves, and a 23 mm motor has a torque constant of
a few oz-in/A, not hundreds.  Read as the output constant ``r k`` (the slope of
the static calibration line of figure D-5, which appendix D says is ``r k``),
100 oz-in needs about 0.1 A, a sensible amplifier range, and
``k = 781 / 501 = 1.56 oz-in/A = 11.0 mN m/A`` at the motor shaft is the size
expected for a small ironless motor.  So this module reads table 5-1 as the
output-side constant ``r k`` and stores the motor-side constant
``torque_constant_nm_per_a = (table value) / r``.  Because it comes from a
torque measured at the output, it is an *effective* constant that already
includes the gearhead efficiency.

Viscous friction (table 5-2).  Two entries are printed in oz-in/rpm and four in
oz-in/V (the tachometers deliver volts).  All six values lie between 1.16 and
3.61 oz-in per unit, the same size whatever the printed unit, and at the
rated 8 rpm a coefficient per output rpm gives 9 to 29 oz-in of viscous drag,
of the size of the Coulomb terms and compatible with the statement that the
motors "exhibit significant friction".  Per motor-shaft rpm (4008 rpm at the
rated output speed) the drag would be 4,600 to 14,500 oz-in, 46 to 145 times
the rated torque, which is impossible.  This module therefore treats every entry as oz-in per *output*
rpm; for the oz-in/V entries this amounts to a tachometer scale of 1 V per
output rpm (8 V at the rated 8 rpm, inside a +-10 V acquisition range).  The thesis does not give
the tachometer constant, so that scale is an assumption, stated here once.

Winding resistance.  Needed only for the power estimate of eqs. 3-38 to 3-41
and not given in the thesis.  :data:`DEFAULT_RESISTANCE_OHM` = 8 ohm is an
assumed order of magnitude for a 12 V winding of a 23 mm ironless motor, not a
datasheet value; the power estimate scales linearly with it.

Friction at rest
----------------
``sgn(omega)`` is undefined at rest.  When the output turns
(``|omega| > rest_band_rad_s``) Coulomb friction opposes the motion, exactly as
in 5-1.  When it is at rest, friction opposes the *drive torque* ``r k i`` and
cancels it up to ``tau_c``: the output torque is ``r k i - clip(r k i, -tau_c,
tau_c)``, zero inside the stiction dead zone and ``r k i - tau_c sgn(r k i)``
beyond it, which is eq. D-2 of the static calibration.  The viscous term
vanishes at rest.  The default band is 0 (exact comparison with zero); a
positive band treats measured speeds below it as rest, useful with noisy
tachometers.

Vectorisation
-------------
Every function takes either one :class:`MotorParams` (scalar parameters,
inputs of any shape) or a sequence of ``n`` of them such as
:data:`FSRL_MOTORS` (parameters along the last axis: inputs must broadcast
against shape ``(..., n)``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from rover_model import validation
from rover_model.errors import RoverModelError
from rover_model.kinematics import WHEEL_NAMES
from rover_model.units import OZ_IN_PER_RPM_TO_NM_S_PER_RAD, OZ_IN_TO_NM, RPM_TO_RAD_S

__all__ = [
    "DEFAULT_RESISTANCE_OHM",
    "FSRL_GEAR_RATIO",
    "FSRL_MAX_OUTPUT_SPEED_RAD_S",
    "FSRL_MAX_OUTPUT_TORQUE_NM",
    "FSRL_WHEEL_NAMES",
    "FSRL_MOTORS",
    "MotorParams",
    "motor_from_thesis_units",
    "output_torque_nm",
    "current_for_torque_a",
    "saturate_torque_nm",
    "saturate_current_a",
    "saturate_speed_rad_s",
    "resistive_power_w",
    "power_for_output_torques_w",
]

#: Assumed winding resistance of the Portescap 23 HL 11 216E, ohm (see module notes).
DEFAULT_RESISTANCE_OHM: float = 8.0
#: Gearhead ratio of the FSRL rover's wheel motors (thesis 5.2.3).
FSRL_GEAR_RATIO: float = 501.0
#: Rated output speed, 8 rpm (thesis 5.2.3), in rad/s.
FSRL_MAX_OUTPUT_SPEED_RAD_S: float = 8.0 * RPM_TO_RAD_S
#: Rated output torque, 100 oz-in (thesis 5.2.3), in N m.
FSRL_MAX_OUTPUT_TORQUE_NM: float = 100.0 * OZ_IN_TO_NM
#: Wheel order of the presets: the core's (:data:`rover_model.kinematics.WHEEL_NAMES`).
FSRL_WHEEL_NAMES: tuple[str, ...] = WHEEL_NAMES


@dataclass(frozen=True)
class MotorParams:
    """Parameters of one geared wheel motor, SI units.

    Parameters
    ----------
    torque_constant_nm_per_a : float
        Effective torque constant ``k`` at the motor shaft, N m/A (> 0).  The
        output-side constant is ``gear_ratio * torque_constant_nm_per_a``.
    gear_ratio : float
        Gearhead reduction ``r`` (>= 1), motor turns per output turn.
    viscous_friction_nm_s_per_rad : float
        Viscous coefficient ``b`` at the output, N m per rad/s (>= 0).
    coulomb_friction_nm : float
        Coulomb friction ``tau_c`` at the output, N m (>= 0, below the rated torque).
    max_output_speed_rad_s : float
        Rated output speed, rad/s (> 0).
    max_output_torque_nm : float
        Rated output torque, N m (> 0).
    resistance_ohm : float
        Winding resistance ``R``, ohm (> 0), for the power estimate only.
    wheel : str
        Free label, e.g. ``"rear_right"``.

    Raises
    ------
    RoverModelError
        If a value is non-finite or outside its range.
    """

    torque_constant_nm_per_a: float
    gear_ratio: float = FSRL_GEAR_RATIO
    viscous_friction_nm_s_per_rad: float = 0.0
    coulomb_friction_nm: float = 0.0
    max_output_speed_rad_s: float = FSRL_MAX_OUTPUT_SPEED_RAD_S
    max_output_torque_nm: float = FSRL_MAX_OUTPUT_TORQUE_NM
    resistance_ohm: float = DEFAULT_RESISTANCE_OHM
    wheel: str = ""

    def __post_init__(self) -> None:
        for field in fields(self):
            if field.name != "wheel":
                object.__setattr__(self, field.name, validation.real(getattr(self, field.name),
                                                                     f"MotorParams.{field.name}"))
        for name in ("torque_constant_nm_per_a", "max_output_speed_rad_s", "max_output_torque_nm", "resistance_ohm"):
            validation.positive(getattr(self, name), f"MotorParams.{name}")
        validation.bounded(self.gear_ratio, "MotorParams.gear_ratio", low=1.0)          # a reduction
        for name in ("viscous_friction_nm_s_per_rad", "coulomb_friction_nm"):
            validation.non_negative(getattr(self, name), f"MotorParams.{name}")
        if self.coulomb_friction_nm >= self.max_output_torque_nm:
            raise RoverModelError(
                "MotorParams.coulomb_friction_nm must be below max_output_torque_nm, otherwise the motor "
                f"cannot deliver torque; got {self.coulomb_friction_nm!r} >= {self.max_output_torque_nm!r}"
            )
        if not isinstance(self.wheel, str):
            raise RoverModelError(f"MotorParams.wheel must be a string, got {self.wheel!r}")

    @property
    def output_torque_constant_nm_per_a(self) -> float:
        """Output-side torque constant ``r k``, N m/A (what table 5-1 prints, in oz-in/A)."""
        return self.gear_ratio * self.torque_constant_nm_per_a

    @property
    def max_current_a(self) -> float:
        """Current limit of :func:`current_for_torque_a`, A.

        The current that delivers the rated output torque while turning at the
        rated speed against both frictions:
        ``(tau_max + tau_c + b omega_max) / (r k)``.
        """
        return (
            self.max_output_torque_nm
            + self.coulomb_friction_nm
            + self.viscous_friction_nm_s_per_rad * self.max_output_speed_rad_s
        ) / self.output_torque_constant_nm_per_a


def motor_from_thesis_units(
    output_constant_oz_in_per_a: float,
    coulomb_friction_oz_in: float,
    viscous_friction_oz_in_per_rpm: float,
    *,
    gear_ratio: float = FSRL_GEAR_RATIO,
    max_output_speed_rpm: float = 8.0,
    max_output_torque_oz_in: float = 100.0,
    resistance_ohm: float = DEFAULT_RESISTANCE_OHM,
    wheel: str = "",
) -> MotorParams:
    """Build :class:`MotorParams` from numbers in the thesis's units.

    Parameters
    ----------
    output_constant_oz_in_per_a : float
        Output-side torque constant ``r k`` as printed in table 5-1, oz-in/A.
    coulomb_friction_oz_in : float
        Coulomb friction at the output (table 5-1), oz-in.
    viscous_friction_oz_in_per_rpm : float
        Viscous coefficient at the output (table 5-2), oz-in per output rpm.
    gear_ratio : float
        Gearhead ratio, default 501.
    max_output_speed_rpm, max_output_torque_oz_in : float
        Rated output limits, default 8 rpm and 100 oz-in.
    resistance_ohm : float
        Winding resistance, ohm.
    wheel : str
        Label.

    Returns
    -------
    MotorParams
        The same motor in SI units.
    """
    return MotorParams(
        torque_constant_nm_per_a=output_constant_oz_in_per_a * OZ_IN_TO_NM / gear_ratio,
        gear_ratio=gear_ratio,
        viscous_friction_nm_s_per_rad=viscous_friction_oz_in_per_rpm * OZ_IN_PER_RPM_TO_NM_S_PER_RAD,
        coulomb_friction_nm=coulomb_friction_oz_in * OZ_IN_TO_NM,
        max_output_speed_rad_s=max_output_speed_rpm * RPM_TO_RAD_S,
        max_output_torque_nm=max_output_torque_oz_in * OZ_IN_TO_NM,
        resistance_ohm=resistance_ohm,
        wheel=wheel,
    )


# Tables 5-1 and 5-2 as printed, one row per wheel in WHEEL_NAMES order (rear right, middle right, front right,
# rear left, middle left, front left): (r k in oz-in/A, tau_c in oz-in, b in oz-in per output rpm).
# b of front right and of the three left wheels is printed in oz-in/V; see the module notes.
_FSRL_TABLE = (
    (781.0, 6.7, 3.61),
    (932.0, 8.5, 1.41),
    (1022.0, 17.2, 2.97),
    (920.0, 4.2, 1.16),
    (822.0, 7.9, 1.26),
    (1096.0, 11.0, 1.77),
)

#: The six motors of the MIT/FSRL rover (tables 5-1 and 5-2) in SI, in :data:`FSRL_WHEEL_NAMES` order.
FSRL_MOTORS: tuple[MotorParams, ...] = tuple(
    motor_from_thesis_units(k, tau_c, b, wheel=wheel) for wheel, (k, tau_c, b) in zip(WHEEL_NAMES, _FSRL_TABLE)
)


MotorLike = MotorParams | Sequence[MotorParams]


def _parameter(params: MotorLike, name: str) -> float | np.ndarray:
    """Return one parameter (or property) as a float, or as an ``(n,)`` array for a sequence."""
    if isinstance(params, MotorParams):
        return getattr(params, name)
    if isinstance(params, (str, bytes)) or not isinstance(params, Sequence) or len(params) == 0:
        raise RoverModelError(
            f"params must be a MotorParams or a non-empty sequence of MotorParams, got {params!r}"
        )
    for item in params:
        if not isinstance(item, MotorParams):
            raise RoverModelError(f"every element of params must be a MotorParams, got {item!r}")
    return np.array([getattr(item, name) for item in params], dtype=float)


def _result(array: np.ndarray) -> float | np.ndarray:
    return float(array) if array.ndim == 0 else array


def output_torque_nm(
    params: MotorLike,
    current_a: ArrayLike,
    omega_rad_s: ArrayLike,
    *,
    rest_band_rad_s: float = 0.0,
) -> float | np.ndarray:
    """Output torque of the geared motor, eq. 5-1 with stiction at rest.

    Parameters
    ----------
    params : MotorParams or sequence of n MotorParams
        Motor(s); a sequence puts the motors along the last axis.
    current_a : float or array_like, shape (...) or (..., n)
        Motor current, A.
    omega_rad_s : float or array_like, broadcastable with ``current_a``
        Output shaft speed, rad/s.
    rest_band_rad_s : float
        Speeds with ``|omega| <= rest_band_rad_s`` count as rest (default 0).

    Returns
    -------
    float or numpy.ndarray
        Output torque, N m, broadcast shape.  Turning:
        ``r k i - b omega - tau_c sgn(omega)``.  At rest:
        ``r k i - clip(r k i, -tau_c, tau_c)``.
    """
    gain = _parameter(params, "output_torque_constant_nm_per_a")
    viscous = _parameter(params, "viscous_friction_nm_s_per_rad")
    coulomb = _parameter(params, "coulomb_friction_nm")
    current = validation.real_array(current_a, "current_a")
    omega = validation.real_array(omega_rad_s, "omega_rad_s")
    band = validation.non_negative(rest_band_rad_s, "rest_band_rad_s", unit="rad/s")
    drive = gain * current
    moving = np.abs(omega) > band
    turning = drive - viscous * omega - coulomb * np.sign(omega)
    resting = drive - np.clip(drive, -coulomb, coulomb)
    return _result(np.where(moving, turning, resting))


def current_for_torque_a(
    params: MotorLike,
    torque_nm: ArrayLike,
    omega_rad_s: ArrayLike,
    *,
    rest_band_rad_s: float = 0.0,
) -> float | np.ndarray:
    """Current that makes the motor deliver a requested output torque (inverse of 5-1), saturated.

    The request is first clipped to the rated output torque.  Turning, the
    current also overcomes viscous and Coulomb friction:
    ``i = (tau + b omega + tau_c sgn(omega)) / (r k)``.  At rest it overcomes
    stiction in the direction of the request: ``i = (tau + tau_c sgn(tau)) /
    (r k)``, and a zero request gives zero current.  The current is finally
    clipped to ``MotorParams.max_current_a``, which binds only above the rated
    speed.  Within those limits ``output_torque_nm(params, i, omega)`` returns
    the clipped request.

    Parameters
    ----------
    params : MotorParams or sequence of n MotorParams
        Motor(s).
    torque_nm : float or array_like, shape (...) or (..., n)
        Requested output torque, N m.
    omega_rad_s : float or array_like, broadcastable with ``torque_nm``
        Output shaft speed, rad/s.
    rest_band_rad_s : float
        Speeds with ``|omega| <= rest_band_rad_s`` count as rest (default 0).

    Returns
    -------
    float or numpy.ndarray
        Current, A, broadcast shape.
    """
    gain = _parameter(params, "output_torque_constant_nm_per_a")
    viscous = _parameter(params, "viscous_friction_nm_s_per_rad")
    coulomb = _parameter(params, "coulomb_friction_nm")
    limit_current = _parameter(params, "max_current_a")
    limit_torque = _parameter(params, "max_output_torque_nm")
    torque = np.clip(validation.real_array(torque_nm, "torque_nm"), -limit_torque, limit_torque)
    omega = validation.real_array(omega_rad_s, "omega_rad_s")
    band = validation.non_negative(rest_band_rad_s, "rest_band_rad_s", unit="rad/s")
    moving = np.abs(omega) > band
    turning = torque + viscous * omega + coulomb * np.sign(omega)
    resting = torque + coulomb * np.sign(torque)
    current = np.where(moving, turning, resting) / gain
    return _result(np.clip(current, -limit_current, limit_current))


def saturate_torque_nm(params: MotorLike, torque_nm: ArrayLike) -> float | np.ndarray:
    """Clip output torques to ``[-max_output_torque_nm, max_output_torque_nm]``.

    Parameters
    ----------
    params : MotorParams or sequence of n MotorParams
        Motor(s).
    torque_nm : float or array_like, shape (...) or (..., n)
        Output torques, N m.

    Returns
    -------
    float or numpy.ndarray
        Clipped torques, N m.
    """
    limit = _parameter(params, "max_output_torque_nm")
    return _result(np.clip(validation.real_array(torque_nm, "torque_nm"), -limit, limit))


def saturate_current_a(params: MotorLike, current_a: ArrayLike) -> float | np.ndarray:
    """Clip currents to ``[-max_current_a, max_current_a]`` (see :attr:`MotorParams.max_current_a`)."""
    limit = _parameter(params, "max_current_a")
    return _result(np.clip(validation.real_array(current_a, "current_a"), -limit, limit))


def saturate_speed_rad_s(params: MotorLike, omega_rad_s: ArrayLike) -> float | np.ndarray:
    """Clip output speeds to ``[-max_output_speed_rad_s, max_output_speed_rad_s]``."""
    limit = _parameter(params, "max_output_speed_rad_s")
    return _result(np.clip(validation.real_array(omega_rad_s, "omega_rad_s"), -limit, limit))


def resistive_power_w(params: MotorLike, current_a: ArrayLike) -> float | np.ndarray:
    """Power dissipated in each winding, ``R i^2`` (the terms of eq. 3-38).

    Parameters
    ----------
    params : MotorParams or sequence of n MotorParams
        Motor(s).
    current_a : float or array_like, shape (...) or (..., n)
        Motor currents, A.

    Returns
    -------
    float or numpy.ndarray
        Power per motor, W; sum over the motor axis for the rover's ``P``.
    """
    resistance = _parameter(params, "resistance_ohm")
    current = validation.real_array(current_a, "current_a")
    return _result(resistance * current**2)


def power_for_output_torques_w(params: MotorLike, torque_nm: ArrayLike) -> float | np.ndarray:
    """Winding power needed for given output torques, friction ignored (eqs. 3-38 to 3-40).

    With ``i = tau_motor / k`` (3-39) and ``tau_motor = tau / r`` (3-40),
    ``P = R tau^2 / (r k)^2`` per motor.  Eq. 3-41 prints the factor as
    ``R / (r k^2)``; substituting 3-39 and 3-40 into 3-38 gives ``(r k)^2``
    in the denominator, which is what is computed here.

    Parameters
    ----------
    params : MotorParams or sequence of n MotorParams
        Motor(s).
    torque_nm : float or array_like, shape (...) or (..., n)
        Output torques, N m.

    Returns
    -------
    float or numpy.ndarray
        Power per motor, W.
    """
    resistance = _parameter(params, "resistance_ohm")
    gain = _parameter(params, "output_torque_constant_nm_per_a")
    torque = validation.real_array(torque_nm, "torque_nm")
    return _result(resistance * (torque / gain) ** 2)
