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

Batches of rovers
-----------------
One controller object can drive a batch of rovers in lockstep (a Monte Carlo
simulation, say): every wheel array then has shape ``(..., 6)``, any leading
batch shape, one row of six wheels per rover; ``(6,)`` is the batch of one.
The state of a controller (PI integrals, previous fuzzy torques) takes the
batch shape of the torques given to the last :meth:`TractionController.reset`;
a step without a prior reset starts from zero torques of the shape of its
measurements.  Later steps must keep that shape (reset again to change it).
Rovers never interact: row ``i`` of a batch step equals a single-rover step
on row ``i``.

The numeric fields of :class:`~rover_traction.pi.PIParams` and
:class:`~rover_traction.fuzzy.FuzzyParams` (gains, spacings, limits) may be
arrays instead of numbers, to give each rover or wheel its own value: shape
``(..., 1)`` for one value per rover, ``(..., 6)`` for one per wheel (of
every rover, or of each rover).  They must broadcast to the controller's
state shape without enlarging it; reset and step check this.  See
:func:`make_controller`.
"""

from __future__ import annotations

import abc
import dataclasses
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
    "as_wheel_array",
    "as_parameter",
    "parameter_shape",
    "format_parameter",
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


def _non_finite_text(array: np.ndarray) -> str:
    """Describe the non-finite entries of a wheel array briefly, whatever its size."""
    if array.ndim <= 1:
        return str(array.tolist())
    bad = ~np.isfinite(array)
    first = tuple(int(i) for i in np.argwhere(bad)[0])
    return f"{int(bad.sum())} non-finite values, the first {float(array[first])!r} at {first}"


def as_wheel_array(
    values: ArrayLike,
    what: str,
    size: int = WHEEL_COUNT,
    batch_shape: tuple[int, ...] | None = None,
    like: str | None = None,
) -> np.ndarray:
    """Return ``values`` as a new finite ``float64`` array of shape ``(..., size)``.

    Parameters
    ----------
    values : array_like, shape (..., size)
        One value per wheel (or per joint), for one rover ``(size,)`` or a
        batch of rovers ``(..., size)``.
    what : str
        Name used in the error message.
    size : int
        Length of the last axis, default 6.
    batch_shape : tuple of int, optional
        If given, the leading shape required (``()`` for a single rover).
    like : str, optional
        Name of the array that set ``batch_shape``, for the error message.

    Returns
    -------
    numpy.ndarray, shape (..., size)
        A copy.

    Raises
    ------
    ControllerError
        If the shape is wrong or a value is non-finite.
    """
    if type(values) is np.ndarray and values.dtype == np.float64:
        array = values.copy()
    else:
        try:
            array = np.array(values, dtype=float)
        except (TypeError, ValueError) as error:
            raise ControllerError(
                f"{what} must be {size} real numbers, or (..., {size}) for a batch, got {values!r}"
            ) from error
    if batch_shape is not None:
        expected = tuple(batch_shape) + (size,)
        if array.shape != expected:
            source = f" like {like}" if like else ""
            raise ControllerError(f"{what} must have shape {expected}{source}, got shape {array.shape}")
    elif array.ndim == 0 or array.shape[-1] != size:
        raise ControllerError(
            f"{what} must have shape ({size},) or (..., {size}) for a batch of rovers, got shape {array.shape}"
        )
    if not _all_finite(array):
        raise ControllerError(f"{what} must be finite, got {_non_finite_text(array)}")
    return array


def _all_finite(array: np.ndarray) -> bool:
    """Whether every value of a float array is finite; cheap for the few values of one rover (a finite sum of
    the values proves it; a NaN or an infinity makes the sum non-finite)."""
    if array.size > 64:
        return bool(np.isfinite(array).all())
    values = array.ravel().tolist()
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def as_wheel_vector(values: ArrayLike, what: str, size: int = WHEEL_COUNT) -> np.ndarray:
    """Return ``values`` as a new finite ``float64`` array of shape ``(size,)`` (a single rover).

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
    return as_wheel_array(values, what, size, batch_shape=())


def as_parameter(value: float | ArrayLike, what: str) -> float | np.ndarray:
    """Return a controller parameter as a float, or as a per-rover array.

    Parameters
    ----------
    value : float or array_like, shape (..., 1) or (..., 6)
        A real number (the same for every wheel of every rover), or an
        array with one value per rover (last axis 1) or per wheel (last
        axis 6).
    what : str
        Name used in the error message, e.g. ``"PIParams.kp_nm_s_per_rad"``.

    Returns
    -------
    float or numpy.ndarray
        A float for a number (or a 0-d array), else a read-only ``float64``
        copy.  Range checks are left to the caller.

    Raises
    ------
    ControllerError
        If the value is not real, has another shape, or is non-finite.
    """
    allowed = "a real number or an array of shape (..., 1) (per rover) or (..., 6) (per wheel)"
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        raise ControllerError(f"{what} must be {allowed}, got {value!r}")
    try:
        raw = np.asarray(value)
    except ValueError as error:
        raise ControllerError(f"{what} must be {allowed}, got {value!r}") from error
    if raw.dtype.kind not in "iuf":
        raise ControllerError(f"{what} must be {allowed}, got {value!r}")
    if raw.ndim == 0:
        number = float(raw)
        if not math.isfinite(number):
            raise ControllerError(f"{what} must be finite, got {number!r}")
        return number
    if raw.shape[-1] not in (1, WHEEL_COUNT):
        raise ControllerError(f"{what} must be {allowed}, got shape {raw.shape}")
    array = np.array(raw, dtype=float)
    if not np.isfinite(array).all():
        raise ControllerError(f"{what} must be finite, got {_non_finite_text(array)}")
    return _read_only(array)


def parameter_shape(params: Any) -> tuple[int, ...]:
    """Broadcast shape of the array-valued fields of a parameter dataclass.

    Parameters
    ----------
    params : dataclass instance or None
        Controller parameters.

    Returns
    -------
    tuple of int
        ``()`` when every field is a number (or ``params`` is None).

    Raises
    ------
    ControllerError
        If the array fields do not broadcast together.
    """
    if params is None:
        return ()
    shapes = {
        field.name: getattr(params, field.name).shape
        for field in dataclasses.fields(params)
        if isinstance(getattr(params, field.name), np.ndarray)
    }
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError as error:
        listed = ", ".join(f"{name} {shape}" for name, shape in shapes.items())
        raise ControllerError(
            f"{type(params).__name__} array fields must broadcast together, got shapes {listed}"
        ) from error


def format_parameter(value: float | np.ndarray) -> str:
    """Show a parameter in an error message: a number as itself, an array by its shape and range."""
    if isinstance(value, np.ndarray) and value.size > 1:
        return f"an array of shape {value.shape} from {float(value.min())!r} to {float(value.max())!r}"
    return repr(value)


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


_FLOAT64 = np.dtype(np.float64)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class WheelMeasurements:
    """What a traction controller sees at one control instant, for one rover or a batch.

    Parameters
    ----------
    wheel_speeds_rad_s : array_like, shape (6,) or (..., 6)
        Measured wheel angular speeds (tachometers), rad/s, :data:`WHEEL_NAMES`
        order; the leading shape, if any, is the batch of rovers.
    desired_speeds_rad_s : array_like, same shape as ``wheel_speeds_rad_s``
        Desired wheel angular speeds, rad/s, same order.
    time_s : float
        Time stamp of the measurement, s (finite; default 0), shared by the
        whole batch.
    suspension_angles_rad : array_like, shape (4,) or (..., 4), optional
        Rocker and bogie joint angles, rad, :data:`SUSPENSION_ANGLE_NAMES`
        order, when measured, with the batch shape of the wheel speeds.  The
        present controllers do not use them.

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
        if self._checked_quickly():
            return
        speeds = as_wheel_array(self.wheel_speeds_rad_s, "wheel_speeds_rad_s")
        batch = speeds.shape[:-1]
        object.__setattr__(self, "wheel_speeds_rad_s", _read_only(speeds))
        desired = as_wheel_array(
            self.desired_speeds_rad_s, "desired_speeds_rad_s", batch_shape=batch, like="wheel_speeds_rad_s"
        )
        object.__setattr__(self, "desired_speeds_rad_s", _read_only(desired))
        if isinstance(self.time_s, bool) or not isinstance(self.time_s, (int, float, np.integer, np.floating)):
            raise ControllerError(f"time_s must be a real number of seconds, got {self.time_s!r}")
        if not math.isfinite(self.time_s):
            raise ControllerError(f"time_s must be finite, got {self.time_s!r}")
        object.__setattr__(self, "time_s", float(self.time_s))
        if self.suspension_angles_rad is not None:
            angles = as_wheel_array(
                self.suspension_angles_rad,
                "suspension_angles_rad",
                size=len(SUSPENSION_ANGLE_NAMES),
                batch_shape=batch,
                like="the batch of wheel_speeds_rad_s",
            )
            object.__setattr__(self, "suspension_angles_rad", _read_only(angles))

    def _checked_quickly(self) -> bool:
        """The checks of ``__post_init__`` for the common case of a simulator or a node (float64 arrays of the
        same shape with a few finite values, a float time, no suspension angles), done cheaply; False to leave
        any other case, and every error message, to the general checks."""
        speeds, desired, time_s = self.wheel_speeds_rad_s, self.desired_speeds_rad_s, self.time_s
        if not (type(speeds) is np.ndarray and type(desired) is np.ndarray and speeds.dtype is _FLOAT64
                and desired.dtype is _FLOAT64 and type(time_s) is float and self.suspension_angles_rad is None
                and speeds.ndim > 0 and speeds.shape[-1] == WHEEL_COUNT and desired.shape == speeds.shape
                and speeds.size <= 8 * WHEEL_COUNT):
            return False
        if not math.isfinite(sum(speeds.ravel().tolist()) + sum(desired.ravel().tolist()) + time_s):
            return False                        # a non-finite value (or a sum that overflows): checked in full
        object.__setattr__(self, "wheel_speeds_rad_s", _read_only(speeds.copy()))
        object.__setattr__(self, "desired_speeds_rad_s", _read_only(desired.copy()))
        return True

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading shape of the wheel arrays: ``()`` for one rover, ``(n,)`` for n rovers."""
        return self.wheel_speeds_rad_s.shape[:-1]

    @property
    def speed_errors_rad_s(self) -> np.ndarray:
        """Measured minus desired wheel speed, rad/s, shape (..., 6)."""
        return self.wheel_speeds_rad_s - self.desired_speeds_rad_s


class TractionController(abc.ABC):
    """A stateful wheel torque controller, for one rover or a batch in lockstep.

    Subclasses set :attr:`name`, keep their state in plain attributes and
    implement :meth:`reset` and :meth:`step`; :meth:`_validated_reset` and
    :meth:`_start_step` do the shared checks and keep :attr:`batch_shape`.

    Attributes
    ----------
    name : str
        Factory name (class attribute), one of :data:`CONTROLLER_NAMES`.
    params : frozen dataclass or None
        The controller's parameters.
    torques_nm : numpy.ndarray, shape (..., 6)
        Last commanded torques, N m (zeros of shape (6,) before the first
        step; the given torques after :meth:`reset`, zeros for the "off"
        controller).  Read it to hand over to another controller.
    batch_shape : tuple of int or None
        Leading shape of the state, set by the last :meth:`reset` or by the
        first step after construction; None before either.
    """

    #: Name under which :func:`make_controller` builds this controller.
    name: ClassVar[str]

    def __init__(self) -> None:
        self.torques_nm = np.zeros(WHEEL_COUNT)
        self.batch_shape: tuple[int, ...] | None = None
        self._params_checked: tuple[Any, tuple[int, ...]] | None = None

    @abc.abstractmethod
    def reset(self, initial_torques_nm: ArrayLike) -> None:
        """Restart from given wheel torques so the next output continues from them.

        Parameters
        ----------
        initial_torques_nm : array_like, shape (6,) or (..., 6)
            Torques currently applied to the wheels, N m, e.g. the last output
            of the controller being replaced.  Its leading shape becomes the
            controller's batch shape.
        """

    @abc.abstractmethod
    def step(self, measurements: WheelMeasurements, dt_s: float) -> np.ndarray:
        """Advance one control period and return the new torque commands.

        Parameters
        ----------
        measurements : WheelMeasurements
            Speeds measured at this instant, with the controller's batch shape
            (any batch shape if neither :meth:`reset` nor a step came before).
        dt_s : float
            Time since the previous step, s (> 0).

        Returns
        -------
        numpy.ndarray, shape (..., 6)
            Wheel torques, N m, within the controller's saturation limits.
        """

    @staticmethod
    def _check_measurements(measurements: WheelMeasurements) -> WheelMeasurements:
        if not isinstance(measurements, WheelMeasurements):
            raise ControllerError(f"measurements must be a WheelMeasurements, got {type(measurements).__name__}")
        return measurements

    def _check_params_fit(self, batch_shape: tuple[int, ...]) -> None:
        """Check that array-valued parameters broadcast to ``batch_shape + (6,)`` without enlarging it."""
        params = getattr(self, "params", None)
        state = tuple(batch_shape) + (WHEEL_COUNT,)
        if self._params_checked is not None and self._params_checked[0] is params and self._params_checked[1] == state:
            return
        shape = parameter_shape(params)
        try:
            fits = np.broadcast_shapes(shape, state) == state
        except ValueError:
            fits = False
        if not fits:
            raise ControllerError(
                f"{type(params).__name__} arrays of shape {shape} do not fit a batch of wheel arrays of shape "
                f"{state}: per-rover parameters must broadcast to the state's shape without enlarging it"
            )
        self._params_checked = (params, state)

    def _validated_reset(self, initial_torques_nm: ArrayLike) -> np.ndarray:
        """Validate reset torques of shape (..., 6), adopt their batch shape and return them (a copy)."""
        torques = as_wheel_array(initial_torques_nm, "initial_torques_nm")
        self._check_params_fit(torques.shape[:-1])
        self.batch_shape = torques.shape[:-1]
        return torques

    def _start_step(self, measurements: WheelMeasurements, dt_s: float) -> tuple[float, bool]:
        """Validate a step's arguments against the state.

        Returns
        -------
        dt : float
            The period, s.
        fresh : bool
            True when neither a reset nor a step came before: the caller
            starts its state from zeros of the measurements' shape.

        Raises
        ------
        ControllerError
            If an argument is invalid or the measurements' batch shape is not
            the state's.
        """
        self._check_measurements(measurements)
        dt = check_period_s(dt_s)
        batch = measurements.wheel_speeds_rad_s.shape[:-1]
        if self.batch_shape is None:
            self._check_params_fit(batch)
            self.batch_shape = batch
            return dt, True
        if batch != self.batch_shape:
            raise ControllerError(
                f"measurements have wheel arrays of shape {batch + (WHEEL_COUNT,)}, but the controller's state "
                f"has shape {self.batch_shape + (WHEEL_COUNT,)} (set by the last reset or first step); "
                f"call reset with torques of the new shape to change the batch"
            )
        self._check_params_fit(batch)
        return dt, False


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
        """Validate the torques and adopt their batch shape; the next output is zero regardless."""
        self.torques_nm = np.zeros_like(self._validated_reset(initial_torques_nm))

    def step(self, measurements: WheelMeasurements, dt_s: float) -> np.ndarray:
        """Return zero torques, N m, shape (..., 6)."""
        self._start_step(measurements, dt_s)
        self.torques_nm = np.zeros(measurements.wheel_speeds_rad_s.shape)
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
        (must be None for ``"off"``).  For a batch of rovers, the numeric
        fields may be arrays that override them per rover or per wheel:
        shape ``(n, 1)`` gives each of ``n`` rovers its own value, ``(6,)``
        each wheel (of every rover), ``(n, 6)`` each wheel of each rover, e.g.
        ``PIParams(kp_nm_s_per_rad=np.full((200, 1), 0.4))``.  They must
        broadcast to the batch the controller is reset or stepped with,
        without enlarging it.  Parameters holding arrays are not hashable and
        cannot be compared with ``==``.

    Returns
    -------
    TractionController
        A fresh controller with zero initial torques, for any batch shape
        (fixed by its first reset or step).

    Raises
    ------
    ControllerError
        If the name is unknown or ``params`` is of the wrong type.

    Examples
    --------
    Two hundred rovers, each with its own proportional gain:

    >>> import numpy as np
    >>> from rover_traction.pi import PIParams
    >>> gains = np.linspace(0.2, 0.8, 200)[:, None]
    >>> controller = make_controller("pi", PIParams(kp_nm_s_per_rad=gains))
    >>> controller.reset(np.zeros((200, 6)))
    >>> torques = controller.step(WheelMeasurements(np.zeros((200, 6)), np.full((200, 6), 0.5)), 0.05)
    >>> torques.shape
    (200, 6)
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
