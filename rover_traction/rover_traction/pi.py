"""Wheel angular velocity PI controller, the baseline of thesis section 5.3.2.

Each wheel is controlled on its own: with the speed error
``e = desired - measured`` (rad/s; positive when the wheel is too slow),

.. code-block:: text

    tau = Kp e + I,   I = Ki * integral(e dt),   tau saturated to [-tau_max, tau_max].

The integral is stored as the torque ``I`` (N m) rather than as the
integral of the error, so bumpless transfer only has to set ``I``.

Discretisation: at each step ``I`` first advances by ``Ki e dt`` (rectangle
rule with the current error), then the output ``Kp e + I`` is saturated.

Anti-windup (``PIParams.anti_windup``):

``"conditional"`` (default)
    Conditional integration (clamping): the step's integration is skipped,
    wheel by wheel, when the unsaturated output is beyond a limit and the
    error would push it further out.  The output is then recomputed with the
    unchanged integral.  No tuning parameter.
``"back_calculation"``
    The integral is corrected by ``(dt / T_t) (tau_sat - tau_unsat)`` after each
    step, bleeding off the excess with tracking time ``T_t``
    (``tracking_time_s``, default ``Kp / Ki``, the integral time).  The factor
    ``dt / T_t`` is capped at 1 so a long period cannot over-correct.
``"none"``
    Plain PI whose integral winds up while saturated; for comparison only.

Bumpless reset: after :meth:`PIController.reset`, the first step outputs exactly
the given torques (saturated) and sets ``I = tau_0 - Kp e`` with that step's
error, so the following steps continue from them without a jump.

The thesis gives no gains for its PI controller; the defaults below are
starting points for the FSRL rover's motors (0.706 N m rated, 0.84 rad/s rated
speed), not published values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from rover_model.units import OZ_IN_TO_NM
from rover_traction.controller import (
    WHEEL_COUNT,
    ControllerError,
    TractionController,
    WheelMeasurements,
    as_parameter,
    format_parameter,
    gain,
    parameter_shape,
)

__all__ = ["ANTI_WINDUP_MODES", "PIParams", "PIController"]

#: Accepted values of :attr:`PIParams.anti_windup`.
ANTI_WINDUP_MODES: tuple[str, ...] = ("conditional", "back_calculation", "none")


@dataclass(frozen=True)
class PIParams:
    """Gains and limits of the wheel speed PI controller.

    Each numeric field is a number, the same for every wheel, or, for a
    batch of rovers, an array of shape ``(..., 1)`` (one value per rover) or
    ``(..., 6)`` (one per wheel); see :func:`~rover_traction.controller.make_controller`.

    Parameters
    ----------
    kp_nm_s_per_rad : float or numpy.ndarray
        Proportional gain ``Kp``, N m per rad/s (>= 0).
    ki_nm_per_rad : float or numpy.ndarray
        Integral gain ``Ki``, N m per rad of accumulated speed error (>= 0).
        ``Kp`` and ``Ki`` may not both be 0 (on any wheel).
    max_torque_nm : float or numpy.ndarray
        Saturation ``tau_max`` of every wheel torque, N m (> 0); default the
        FSRL motors' 100 oz-in.
    anti_windup : str
        One of :data:`ANTI_WINDUP_MODES`, shared by every wheel and rover.
    tracking_time_s : float, numpy.ndarray or None
        Tracking time ``T_t`` of back-calculation, s (> 0); None means
        ``Kp / Ki`` (and 1 s where ``Kp`` or ``Ki`` is 0).  Ignored by the
        other modes.

    Raises
    ------
    ControllerError
        If a value is non-finite or out of range, or the array fields do not
        broadcast together.
    """

    kp_nm_s_per_rad: float | np.ndarray = gain(
        0.5, unit="N m s/rad", range=(0.0, 100.0),
        description="PI proportional gain Kp, N m per rad/s of speed error (>= 0; Kp and Ki not both 0)")
    ki_nm_per_rad: float | np.ndarray = gain(
        1.0, unit="N m/rad", range=(0.0, 1000.0),
        description="PI integral gain Ki, N m per rad of integrated speed error (>= 0)")
    max_torque_nm: float | np.ndarray = gain(
        100.0 * OZ_IN_TO_NM, unit="N m", range=(0.0, 100.0),
        description="PI torque saturation of every wheel (> 0)")
    anti_windup: str = gain("conditional", description="PI anti-windup: " + ", ".join(ANTI_WINDUP_MODES))
    tracking_time_s: float | np.ndarray | None = gain(
        None, unit="s", range=(0.0, 1000.0), none_value=0.0,
        description="PI back-calculation tracking time T_t (> 0; 0 means Kp / Ki)")

    def __post_init__(self) -> None:
        for name in ("kp_nm_s_per_rad", "ki_nm_per_rad", "max_torque_nm"):
            object.__setattr__(self, name, as_parameter(getattr(self, name), f"PIParams.{name}"))
        if self.tracking_time_s is not None:
            object.__setattr__(self, "tracking_time_s", as_parameter(self.tracking_time_s, "PIParams.tracking_time_s"))
        parameter_shape(self)  # the array fields must broadcast together
        kp, ki = self.kp_nm_s_per_rad, self.ki_nm_per_rad
        if np.any(np.less(kp, 0.0)) or np.any(np.less(ki, 0.0)):
            raise ControllerError(f"PI gains must be >= 0, got Kp={format_parameter(kp)}, Ki={format_parameter(ki)}")
        if np.any(np.equal(kp, 0.0) & np.equal(ki, 0.0)):
            raise ControllerError("PI gains Kp and Ki cannot both be 0")
        if np.any(np.less_equal(self.max_torque_nm, 0.0)):
            raise ControllerError(f"PIParams.max_torque_nm must be > 0, got {format_parameter(self.max_torque_nm)}")
        if self.anti_windup not in ANTI_WINDUP_MODES:
            raise ControllerError(
                f"PIParams.anti_windup must be one of {', '.join(map(repr, ANTI_WINDUP_MODES))}, "
                f"got {self.anti_windup!r}"
            )
        if self.tracking_time_s is not None and np.any(np.less_equal(self.tracking_time_s, 0.0)):
            raise ControllerError(
                f"PIParams.tracking_time_s must be > 0 s or None, got {format_parameter(self.tracking_time_s)}"
            )

    @property
    def effective_tracking_time_s(self) -> float | np.ndarray:
        """Tracking time used by back-calculation, s (an array if a gain or ``tracking_time_s`` is one)."""
        if self.tracking_time_s is not None:
            return self.tracking_time_s
        kp, ki = self.kp_nm_s_per_rad, self.ki_nm_per_rad
        if isinstance(kp, float) and isinstance(ki, float):
            if ki == 0.0:
                return 1.0
            return kp / ki if kp > 0.0 else 1.0
        defined = np.greater(kp, 0.0) & np.greater(ki, 0.0)
        return np.where(defined, np.divide(kp, np.where(defined, ki, 1.0)), 1.0)


class PIController(TractionController):
    """Per-wheel PI speed controller with saturation, anti-windup and bumpless reset.

    Works on one rover (arrays of shape (6,)) or a batch in lockstep
    (``(..., 6)``); see :mod:`rover_traction.controller`.

    Parameters
    ----------
    params : PIParams
        Gains and limits.

    Attributes
    ----------
    integral_nm : numpy.ndarray, shape (..., 6)
        Integral term ``I`` per wheel, N m.
    torques_nm : numpy.ndarray, shape (..., 6)
        Last commanded torques, N m.
    """

    name: ClassVar[str] = "pi"

    def __init__(self, params: PIParams | None = None) -> None:
        if params is None:
            params = PIParams()
        if not isinstance(params, PIParams):
            raise ControllerError(f"PIController needs PIParams, got {type(params).__name__}")
        super().__init__()
        self.params = params
        self.integral_nm = np.zeros(WHEEL_COUNT)
        self._pending_torques_nm: np.ndarray | None = None
        # One rover with number-valued parameters takes the scalar path of step().
        self._scalar_params = all(
            isinstance(getattr(params, name), float) for name in ("kp_nm_s_per_rad", "ki_nm_per_rad", "max_torque_nm")
        ) and isinstance(params.effective_tracking_time_s, float)

    def reset(self, initial_torques_nm: ArrayLike) -> None:
        """Make the next output equal ``initial_torques_nm`` (clipped to ``+-max_torque_nm``).

        The torques, shape (6,) or (..., 6), set the batch shape.  The
        integral is set on that next step, from its error, to ``initial - Kp e``.
        """
        limit = self.params.max_torque_nm
        initial = np.clip(self._validated_reset(initial_torques_nm), -limit, limit)
        self._pending_torques_nm = initial
        self.torques_nm = initial.copy()

    def step(self, measurements: WheelMeasurements, dt_s: float) -> np.ndarray:
        """Advance one period; see the module notes for the discretisation.

        Returns the torques, N m, with the shape of the measurements' wheel arrays.

        One rover (shape (6,) or (1, 6)) with number-valued parameters is computed in Python floats, the same
        operations in the same order as the batch path (so the same torques to the last bit).
        """
        dt, fresh = self._start_step(measurements, dt_s)
        if fresh:
            self.integral_nm = np.zeros(measurements.wheel_speeds_rad_s.shape)
        p = self.params
        limit = p.max_torque_nm
        one_rover = measurements.wheel_speeds_rad_s.size == WHEEL_COUNT
        if one_rover and self._scalar_params and self._pending_torques_nm is None:
            return self._step_one(measurements, dt)
        error = measurements.desired_speeds_rad_s - measurements.wheel_speeds_rad_s
        proportional = p.kp_nm_s_per_rad * error
        if self._pending_torques_nm is not None:
            output = self._pending_torques_nm
            self.integral_nm = output - proportional
            self._pending_torques_nm = None
            self.torques_nm = output.copy()
            return output.copy()
        candidate = self.integral_nm + p.ki_nm_per_rad * error * dt
        unsaturated = proportional + candidate
        # np.minimum(np.maximum(...)) is np.clip (finite values, non-zero limits) at lower cost on small arrays.
        output = np.minimum(np.maximum(unsaturated, -limit), limit)
        if p.anti_windup == "none":
            self.integral_nm = candidate
        elif p.anti_windup == "conditional":
            winding = ((unsaturated > limit) & (error > 0.0)) | ((unsaturated < -limit) & (error < 0.0))
            self.integral_nm = np.where(winding, self.integral_nm, candidate)
            output = np.minimum(np.maximum(proportional + self.integral_nm, -limit), limit)
        else:
            gain = np.minimum(dt / p.effective_tracking_time_s, 1.0)
            self.integral_nm = candidate + gain * (output - unsaturated)
        self.torques_nm = output
        return output.copy()

    def _step_one(self, measurements: WheelMeasurements, dt: float) -> np.ndarray:
        """:meth:`step` after the first one for one rover and number-valued gains, in Python floats."""
        p = self.params
        kp, ki, limit, mode = p.kp_nm_s_per_rad, p.ki_nm_per_rad, p.max_torque_nm, p.anti_windup
        low = -limit
        gain = 0.0
        if mode == "back_calculation":
            gain = dt / p.effective_tracking_time_s
            gain = gain if gain <= 1.0 else 1.0
        shape = measurements.wheel_speeds_rad_s.shape
        integrals, outputs = [], []
        for measured, desired, integral in zip(measurements.wheel_speeds_rad_s.ravel().tolist(),
                                               measurements.desired_speeds_rad_s.ravel().tolist(),
                                               self.integral_nm.ravel().tolist()):
            error = desired - measured
            proportional = kp * error
            candidate = integral + ki * error * dt
            unsaturated = proportional + candidate
            output = unsaturated if unsaturated >= low else low
            output = output if output <= limit else limit
            if mode == "none":
                integral = candidate
            elif mode == "conditional":
                if not ((unsaturated > limit and error > 0.0) or (unsaturated < low and error < 0.0)):
                    integral = candidate
                output = proportional + integral
                output = output if output >= low else low
                output = output if output <= limit else limit
            else:
                integral = candidate + gain * (output - unsaturated)
            integrals.append(integral)
            outputs.append(output)
        self.integral_nm = np.array(integrals).reshape(shape)
        self.torques_nm = np.array(outputs).reshape(shape)
        return self.torques_nm.copy()
