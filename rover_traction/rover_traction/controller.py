"""The interface shared by every traction controller.

A traction controller turns wheel speed measurements into six wheel torque
commands, once per control period.  All controllers implement
:class:`TractionController`, so a controller node can swap them while the
rover drives: it reads the torques the running controller last commanded and
hands them to the new one with :meth:`TractionController.reset`, and the new
controller continues from them (bumpless transfer).  The controllers are
built by name from :mod:`rover_traction.registry`, which imports them; this
module imports none of them.

Wheel order everywhere (the rover's six motors, the thesis's subscripts
1 = rear, 2 = middle, 3 = front, r/l = side): rear right, middle right, front
right, rear left, middle left, front left; see :data:`WHEEL_NAMES`.  Torques
are at the wheel axle (gearhead output), N m, positive driving the rover
forward (+x of the REP 103 base frame); speeds are wheel angular speeds,
rad/s, with the same sign convention.

Controllers are stateful objects with plain attributes; their parameters are
frozen dataclasses validated on construction, whose tunable fields say their
unit, range and meaning in their metadata (:func:`gain`), from which the
controller node derives its gain parameters.  A controller that uses the
rover model (posture, geometry, friction, normal forces) sets
:attr:`TractionController.uses_model_context` and reads the
:class:`ModelContext` of its measurements.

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
:func:`rover_traction.registry.make_controller`.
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
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import SUSPENSION_NAMES
from rover_model.kinematics import WHEEL_NAMES as _CORE_WHEEL_NAMES
from rover_model.kinematics import Posture

__all__ = [
    "WHEEL_NAMES",
    "WHEEL_COUNT",
    "SUSPENSION_ANGLE_NAMES",
    "GAIN_METADATA_KEY",
    "ControllerError",
    "ModelContext",
    "WheelMeasurements",
    "TractionController",
    "ZeroController",
    "gain",
    "as_wheel_vector",
    "as_wheel_array",
    "as_parameter",
    "parameter_shape",
    "format_parameter",
    "check_period_s",
]

#: Wheel order of every six-vector (thesis wheels 1r, 2r, 3r, 1l, 2l, 3l): :data:`rover_model.kinematics.WHEEL_NAMES`.
WHEEL_NAMES: tuple[str, ...] = _CORE_WHEEL_NAMES
#: Number of driven wheels.
WHEEL_COUNT: int = len(WHEEL_NAMES)
#: Order of the optional suspension angles (the four joint potentiometers of MOD 1.1, appendix D):
#: :data:`rover_model.kinematics.SUSPENSION_NAMES`.
SUSPENSION_ANGLE_NAMES: tuple[str, ...] = SUSPENSION_NAMES
#: Key of a parameter dataclass field's metadata that holds its :func:`gain` description.
GAIN_METADATA_KEY = "rover_traction.gain"


def gain(default: Any, *, description: str, unit: str = "", range: tuple[float, float] | None = None,
         none_value: float | None = None) -> Any:
    """A tunable field of a controller's parameter dataclass: its default with its unit, range and meaning.

    Parameters
    ----------
    default : float, str or None
        The field's default.
    description : str
        Meaning of the field, with its rules (``"> 0"``), for the node's parameter description.
    unit : str, optional
        SI unit (``"N m"``, ``"rad/s"``); empty for a dimensionless number or a string.
    range : (float, float), optional
        Inclusive range a controller node accepts for a number (the dataclass checks its own rules).
    none_value : float, optional
        The number that stands for a default of None where a number must be given (a ROS parameter).

    Returns
    -------
    dataclasses.Field
    """
    return dataclasses.field(default=default, metadata={GAIN_METADATA_KEY: {
        "description": description, "unit": unit, "range": range, "none_value": none_value}})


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
class ModelContext:
    """What the rover model says about the rover at a control instant, for controllers that use it.

    Every field is optional (None: not known).  A controller node fills what its graph provides (see
    :mod:`rover_nodes.traction_controller_node`); an offline caller, what it has.

    Parameters
    ----------
    geometry : rover_model.geometry.RoverGeometry, optional
        The rover's geometry.
    posture : rover_model.kinematics.Posture, optional
        The estimated posture of the rover (one rover).
    mu_static : float, optional
        Estimated static friction coefficient under the wheels (> 0).
    normal_forces_n : array_like, shape (6,) or (..., 6), optional
        Estimated normal force of each wheel, N, :data:`WHEEL_NAMES` order (a read-only ``float64`` copy).

    Raises
    ------
    ControllerError
        If a field has the wrong type, shape or a non-finite value.
    """

    geometry: RoverGeometry | None = None
    posture: Posture | None = None
    mu_static: float | None = None
    normal_forces_n: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, kind in (("geometry", RoverGeometry), ("posture", Posture)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise ControllerError(f"ModelContext.{name} must be a {kind.__name__} or None, got "
                                      f"{type(value).__name__}")
        if self.mu_static is not None:
            mu = self.mu_static
            if isinstance(mu, bool) or not isinstance(mu, (int, float, np.integer, np.floating)) \
                    or not (math.isfinite(mu) and mu > 0.0):
                raise ControllerError(f"ModelContext.mu_static must be a finite number > 0 or None, got {mu!r}")
            object.__setattr__(self, "mu_static", float(mu))
        if self.normal_forces_n is not None:
            forces = as_wheel_array(self.normal_forces_n, "ModelContext.normal_forces_n")
            object.__setattr__(self, "normal_forces_n", _read_only(forces))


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
    context : ModelContext, optional
        What the rover model says at this instant, for controllers that use
        it (:attr:`TractionController.uses_model_context`).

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
    context: ModelContext | None = None

    def __post_init__(self) -> None:
        if self.context is not None and not isinstance(self.context, ModelContext):
            raise ControllerError(f"context must be a ModelContext or None, got {type(self.context).__name__}")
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
        Factory name (class attribute), one of
        :data:`rover_traction.registry.CONTROLLER_NAMES`.
    uses_model_context : bool
        Class attribute: whether :meth:`step` reads ``measurements.context``
        (a controller node then fills it).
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

    #: Name under which :func:`rover_traction.registry.make_controller` builds this controller.
    name: ClassVar[str]
    #: Whether :meth:`step` reads the measurements' :class:`ModelContext`.
    uses_model_context: ClassVar[bool] = False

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
