"""Argument checks shared by every package: what "a finite number > 0" means, and how its error reads, in one place.

In the spirit of spatialmath's ``argcheck``: each check converts its argument (to a ``float``, an ``int``, a
float64 array or a tuple of floats), raises the caller's error class (default
:class:`~rover_model.errors.RoverModelError`) with a sentence naming the argument, what it must be and what it
got, and returns the converted value.  ``what`` is the argument's name as the caller's user knows it
(``"RoverGeometry.l1_m"``, ``"--step-m"``); ``unit`` an optional unit appended to the requirement
(``"m"`` gives "a finite number > 0 m").  Booleans are refused wherever a number is asked.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rover_model.errors import RoverModelError

__all__ = ["real", "positive", "non_negative", "in_range", "integer", "real_array", "real_vector",
           "real_tuple", "per_wheel", "nonempty_text"]

Error = type[Exception]


def _with_unit(requirement: str, unit: str) -> str:
    return f"{requirement} {unit}" if unit else requirement


def _float(value: Any, what: str, requirement: str, error: Error) -> float:
    """``value`` as a float, or ``error`` saying it must meet ``requirement``."""
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{what} must be {requirement}; got the boolean {value!r}.")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise error(f"{what} must be {requirement}; got {value!r}.") from None
    if not math.isfinite(out):
        raise error(f"{what} must be {requirement}; got {value!r}.")
    return out


def real(value: Any, what: str, *, error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float."""
    return _float(value, what, _with_unit("a finite real number", unit), error)


def positive(value: Any, what: str, *, error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float > 0."""
    requirement = _with_unit("a finite number > 0", unit)
    out = _float(value, what, requirement, error)
    if out <= 0.0:
        raise error(f"{what} must be {requirement}; got {value!r}.")
    return out


def non_negative(value: Any, what: str, *, error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float >= 0."""
    requirement = _with_unit("a finite number >= 0", unit)
    out = _float(value, what, requirement, error)
    if out < 0.0:
        raise error(f"{what} must be {requirement}; got {value!r}.")
    return out


def in_range(value: Any, what: str, low: float, high: float, *, low_open: bool = False, high_open: bool = False,
             error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float in the interval from ``low`` to ``high`` (each end closed unless open)."""
    interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
    requirement = _with_unit(f"a finite number in {interval}", unit)
    out = _float(value, what, requirement, error)
    if out < low or out > high or (low_open and out == low) or (high_open and out == high):
        raise error(f"{what} must be {requirement}; got {value!r}.")
    return out


def integer(value: Any, what: str, *, low: int | None = None, high: int | None = None,
            error: Error = RoverModelError) -> int:
    """``value`` as an int (Python or numpy integer, not a bool or a float) in ``low..high`` where given."""
    bounds = (f" >= {low}" if high is None else "") if low is not None else (f" <= {high}" if high is not None else "")
    if low is not None and high is not None:
        bounds = f" in {low}..{high}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise error(f"{what} must be an integer{bounds}; got {value!r}.")
    out = int(value)
    if (low is not None and out < low) or (high is not None and out > high):
        raise error(f"{what} must be an integer{bounds}; got {value!r}.")
    return out


def real_array(value: Any, what: str, *, shape: tuple[int, ...] | None = None,
               tail: tuple[int, ...] | None = None, error: Error = RoverModelError, unit: str = "") -> np.ndarray:
    """``value`` as a float64 array of finite values (a view when it already is one).

    ``shape`` asks an exact shape, ``tail`` the trailing dimensions (``(3,)`` is ``(..., 3)``).
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{what} must be an array of real numbers{' in ' + unit if unit else ''}; got {value!r}.") \
            from None
    if shape is not None and arr.shape != tuple(shape):
        raise error(f"{what} must have shape {tuple(shape)}; got shape {arr.shape}.")
    if tail is not None and (arr.ndim < len(tail) or arr.shape[arr.ndim - len(tail):] != tuple(tail)):
        raise error(f"{what} must have shape (..., {', '.join(map(str, tail))}); got shape {arr.shape}.")
    if not np.isfinite(arr).all():
        raise error(f"{what} must be finite everywhere; it holds NaN or infinite values.")
    return arr


def real_vector(value: Any, n: int, what: str, *, error: Error = RoverModelError, unit: str = "") -> np.ndarray:
    """``value`` as a float64 array of ``n`` finite values, shape ``(n,)``; a wrong shape names what is asked."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (n,) or not np.isfinite(arr).all():
        shown = arr.shape if arr is not None and arr.shape != (n,) else value
        got = f"shape {shown}" if arr is not None and arr.shape != (n,) else f"{shown!r}"
        raise error(f"{what} must be {n} finite numbers{' in ' + unit if unit else ''}; got {got}.")
    return arr


def real_tuple(value: Any, n: int, what: str, *, error: Error = RoverModelError, unit: str = "") -> tuple:
    """``value`` as a tuple of ``n`` finite floats."""
    return tuple(float(v) for v in real_vector(value, n, what, error=error, unit=unit))


def per_wheel(value: Any, n: int, what: str, *, error: Error = RoverModelError) -> tuple[float, ...]:
    """A number, or a sequence of 1 or ``n`` numbers, as ``n`` floats (one per wheel)."""
    try:
        v = float(value)
        return (v,) * n
    except TypeError:
        seq = None
    except ValueError:
        raise error(f"{what} must be a number or a sequence of 1 or {n} numbers; got {value!r}") from None
    try:
        seq = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise error(f"{what} must be a number or a sequence of 1 or {n} numbers; got {value!r}") from None
    if len(seq) == 1:
        return seq * n
    if len(seq) != n:
        raise error(f"{what} must be a number or a sequence of 1 or {n} numbers; got {len(seq)} numbers")
    return seq


def nonempty_text(value: Any, what: str, *, error: Error = RoverModelError) -> str:
    """``value`` as a string that is not blank."""
    if not isinstance(value, str) or not value.strip():
        raise error(f"{what} must be a non-empty string; got {value!r}.")
    return value

