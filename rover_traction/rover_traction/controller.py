"""The interface shared by every traction controller, and the controller factory.

A traction controller turns wheel speed measurements into six wheel torque
commands, once per control period.  All controllers implement
:class:`TractionController`, so a controller node can swap them while the
rover drives: it reads the torques the running controller last commanded and
hands them to the new one with :meth:`TractionController.reset`, and the new
controller continues from them (bumpless transfer).

Wheel order everywhere (the rover's six motors, the thesis's subscripts
1 = rear, 2 = middle, 3 = front, r/l = side): rear right, middle right, front
right, rear left, middle left, front left; see :data:`WHEEL_NAMES`.  Torques
are at the wheel axle (gearhead output), N m, positive driving the rover
forward (+x of the REP 103 base frame); speeds are wheel angular speeds,
rad/s, with the same sign convention.

Controllers are stateful objects with plain attributes; their parameters are
frozen dataclasses validated on construction.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from rover_model.errors import RoverModelError

__all__ = [
    "WHEEL_NAMES",
    "WHEEL_COUNT",
    "SUSPENSION_ANGLE_NAMES",
    "CONTROLLER_NAMES",
    "ControllerError",
    "WheelMeasurements",
    "TractionController",
    "ZeroController",
    "as_wheel_vector",
    "check_period_s",
    "make_controller",
]

#: Wheel order of every six-vector (thesis wheels 1r, 2r, 3r, 1l, 2l, 3l).
WHEEL_NAMES: tuple[str, ...] = (
    "rear_right",
    "middle_right",
    "front_right",
    "rear_left",
    "middle_left",
    "front_left",
)
#: Number of driven wheels.
WHEEL_COUNT: int = len(WHEEL_NAMES)
#: Order of the optional suspension angles (the four joint potentiometers of MOD 1.1, appendix D).
SUSPENSION_ANGLE_NAMES: tuple[str, ...] = ("right_rocker", "right_bogie", "left_rocker", "left_bogie")
#: Names accepted by :func:`make_controller`.
CONTROLLER_NAMES: tuple[str, ...] = ("fuzzy", "pi", "off")


class ControllerError(RoverModelError):
    """A traction controller was given invalid parameters, measurements or commands."""


def as_wheel_vector(values: ArrayLike, what: str, size: int = WHEEL_COUNT) -> np.ndarray:
    """Return ``values`` as a new finite ``float64`` array of shape ``(size,)``.

    Parameters
    ----------
    values : array_like, shape (size,)
        One value per wheel (or per joint).
    what : str
        Name used in the error message.
    size : int
        Expected length, default 6.

    Returns
    -------
    numpy.ndarray, shape (size,)
        A copy.

    Raises
    ------
    ControllerError
        If the shape is wrong or a value is non-finite.
    """
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise ControllerError(f"{what} must be {size} real numbers, got {values!r}") from error
    if array.shape != (size,):
        raise ControllerError(f"{what} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ControllerError(f"{what} must be finite, got {array.tolist()}")
    return array


def check_period_s(dt_s: float) -> float:
    """Return the control period as a float after checking it is finite and > 0.

    Raises
    ------
    ControllerError
        If ``dt_s`` is not a finite positive number.
    """
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float, np.integer, np.floating)):
        raise ControllerError(f"dt_s must be a real number of seconds, got {dt_s!r}")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ControllerError(f"dt_s must be a finite period > 0 s, got {dt_s!r}")
    return float(dt_s)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class WheelMeasurements:
    """What a traction controller sees at one control instant.

    Parameters
    ----------
    wheel_speeds_rad_s : array_like, shape (6,)
        Measured wheel angular speeds (tachometers), rad/s, :data:`WHEEL_NAMES` order.
    desired_speeds_rad_s : array_like, shape (6,)
        Desired wheel angular speeds, rad/s, same order.
    time_s : float
        Time stamp of the measurement, s (finite; default 0).
    suspension_angles_rad : array_like, shape (4,), optional
        Rocker and bogie joint angles, rad, :data:`SUSPENSION_ANGLE_NAMES`
        order, when measured.  The present controllers do not use them.

    The arrays are stored as read-only ``float64`` copies.

    Raises
    ------
    ControllerError
        If a shape is wrong or a value non-finite.
    """

    wheel_speeds_rad_s: np.ndarray
    desired_speeds_rad_s: np.ndarray
    time_s: float = 0.0
    suspension_angles_rad: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "wheel_speeds_rad_s", _read_only(as_wheel_vector(self.wheel_speeds_rad_s, "wheel_speeds_rad_s"))
        )
        object.__setattr__(
            self,
            "desired_speeds_rad_s",
            _read_only(as_wheel_vector(self.desired_speeds_rad_s, "desired_speeds_rad_s")),
        )
        if isinstance(self.time_s, bool) or not isinstance(self.time_s, (int, float, np.integer, np.floating)):
            raise ControllerError(f"time_s must be a real number of seconds, got {self.time_s!r}")
        if not math.isfinite(self.time_s):
            raise ControllerError(f"time_s must be finite, got {self.time_s!r}")
        object.__setattr__(self, "time_s", float(self.time_s))
        if self.suspension_angles_rad is not None:
            angles = as_wheel_vector(
                self.suspension_angles_rad, "suspension_angles_rad", size=len(SUSPENSION_ANGLE_NAMES)
            )
            object.__setattr__(self, "suspension_angles_rad", _read_only(angles))

    @property
    def speed_errors_rad_s(self) -> np.ndarray:
        """Measured minus desired wheel speed, rad/s, shape (6,)."""
        return self.wheel_speeds_rad_s - self.desired_speeds_rad_s


class TractionController(abc.ABC):
    """A stateful wheel torque controller.

    Subclasses set :attr:`name`, keep their state in plain attributes and
    implement :meth:`reset` and :meth:`step`.

    Attributes
    ----------
    name : str
        Factory name (class attribute), one of :data:`CONTROLLER_NAMES`.
    params : frozen dataclass or None
        The controller's parameters.
    torques_nm : numpy.ndarray, shape (6,)
        Last commanded torques, N m (zeros before the first step; the given
        torques after :meth:`reset`, zeros for the "off" controller).  Read it to hand over to another
        controller.
    """

    #: Name under which :func:`make_controller` builds this controller.
    name: ClassVar[str]

    def __init__(self) -> None:
        self.torques_nm = np.zeros(WHEEL_COUNT)

    @abc.abstractmethod
    def reset(self, initial_torques_nm: ArrayLike) -> None:
        """Restart from given wheel torques so the next output continues from them.

        Parameters
        ----------
        initial_torques_nm : array_like, shape (6,)
            Torques currently applied to the wheels, N m, e.g. the last output
            of the controller being replaced.
        """

    @abc.abstractmethod
    def step(self, measurements: WheelMeasurements, dt_s: float) -> np.ndarray:
        """Advance one control period and return the new torque commands.

        Parameters
        ----------
        measurements : WheelMeasurements
            Speeds measured at this instant.
        dt_s : float
            Time since the previous step, s (> 0).

        Returns
        -------
        numpy.ndarray, shape (6,)
            Wheel torques, N m, within the controller's saturation limits.
        """

    @staticmethod
    def _check_measurements(measurements: WheelMeasurements) -> WheelMeasurements:
        if not isinstance(measurements, WheelMeasurements):
            raise ControllerError(f"measurements must be a WheelMeasurements, got {type(measurements).__name__}")
        return measurements


class ZeroController(TractionController):
    """The "off" controller: commands zero torque on every wheel.

    Parameters
    ----------
    params : None
        Accepted for a uniform factory signature; must be None.
    """

    name: ClassVar[str] = "off"

    def __init__(self, params: None = None) -> None:
        if params is not None:
            raise ControllerError(f"the 'off' controller takes no parameters, got {params!r}")
        super().__init__()
        self.params = None

    def reset(self, initial_torques_nm: ArrayLike) -> None:
        """Validate and ignore the torques: the next output is zero regardless."""
        as_wheel_vector(initial_torques_nm, "initial_torques_nm")
        self.torques_nm = np.zeros(WHEEL_COUNT)

    def step(self, measurements: WheelMeasurements, dt_s: float) -> np.ndarray:
        """Return six zero torques, N m."""
        self._check_measurements(measurements)
        check_period_s(dt_s)
        self.torques_nm = np.zeros(WHEEL_COUNT)
        return self.torques_nm.copy()


def make_controller(name: str, params: Any = None) -> TractionController:
    """Build a traction controller by name.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`: ``"fuzzy"`` (thesis section 4.4),
        ``"pi"`` (wheel speed PI, thesis section 5.3.2) or ``"off"`` (zero torque).
    params : FuzzyParams, PIParams or None
        Parameters of the named controller; None uses its defaults
        (must be None for ``"off"``).

    Returns
    -------
    TractionController
        A fresh controller with zero initial torques.

    Raises
    ------
    ControllerError
        If the name is unknown or ``params`` is of the wrong type.
    """
    # Imported here: fuzzy and pi import this module for the base class.
    from rover_traction.fuzzy import FuzzyParams, FuzzyTractionController
    from rover_traction.pi import PIParams, PIController

    builders: dict[str, tuple[type, type | None]] = {
        "fuzzy": (FuzzyTractionController, FuzzyParams),
        "pi": (PIController, PIParams),
        "off": (ZeroController, None),
    }
    if name not in builders:
        valid = ", ".join(repr(item) for item in CONTROLLER_NAMES)
        raise ControllerError(f"unknown traction controller {name!r}; valid names are {valid}")
    controller_type, params_type = builders[name]
    if params is None:
        return controller_type() if params_type is None else controller_type(params_type())
    if params_type is None or not isinstance(params, params_type):
        expected = "None" if params_type is None else f"a {params_type.__name__} or None"
        raise ControllerError(
            f"the {name!r} controller takes {expected} as params, got {type(params).__name__}"
        )
    return controller_type(params)
