"""Argument checks shared by every package: what "a finite number > 0" means, and how its error reads, in one place.

In the spirit of spatialmath's ``argcheck``: each check converts its argument (to a ``float``, an ``int``, a
float64 array or a tuple of floats), raises the caller's error class (default
:class:`~rover_model.errors.RoverModelError`) with a sentence naming the argument, what it must be and what it
got, and returns the converted value.  ``what`` is the argument's name as the caller's user knows it
(``"RoverGeometry.l1_m"``, ``"--step-m"``, ``"linear acceleration"``); ``unit``, if given, follows the requirement
in parentheses ("spacing_m must be > 0 (m); got 0.0.").  The sentences keep to a few forms: "must be a number",
"must be finite", "must be > 0", "must be in [a, b]", "must have shape (..., 3)", "must be 3 values".  Booleans
and text are refused wherever a number is asked (:func:`argument` parses command-line text).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from rover_model.errors import RoverModelError

__all__ = ["required", "real", "bounded", "positive", "non_negative", "integer", "real_array", "real_vector",
           "real_tuple", "real_or_sequence", "argument"]

Error = type[Exception]


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def real(value: Any, what: str, *, error: Error = RoverModelError, unit: str = "", text: bool = False) -> float:
    """``value`` (a number, not a boolean; a numeric string too if ``text``, as read from a file) as a finite float."""
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{what} must be a real number{_unit(unit)}, not a boolean; got {value!r}.")
    try:
        if isinstance(value, (str, bytes)) and not text:
            raise TypeError
        out = float(value)
    except (TypeError, ValueError):
        raise error(f"{what} must be a number{_unit(unit)}; got {value!r}.") from None
    if not math.isfinite(out):
        raise error(f"{what} must be finite{_unit(unit)}; got {value!r}.")
    return out


def bounded(value: Any, what: str, *, low: float | None = None, high: float | None = None, low_open: bool = False,
            high_open: bool = False, error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float within the bounds given (each closed unless said open)."""
    out = real(value, what, error=error, unit=unit)
    if not _within(out, low, high, low_open, high_open):
        raise error(f"{what} must be {_bounds(low, high, low_open, high_open)}{_unit(unit)}; got {value!r}.")
    return out


def _within(value: float, low, high, low_open: bool, high_open: bool) -> bool:
    return not ((low is not None and (value < low or (low_open and value == low)))
                or (high is not None and (value > high or (high_open and value == high))))


def _bounds(low, high, low_open: bool, high_open: bool) -> str:
    """The bounds in words: ``"> 0"``, ``">= 1"``, ``"in (0.001, 1.0]"`` (empty without bounds)."""
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high}"
    return ""


def positive(value: Any, what: str, *, error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float > 0."""
    return bounded(value, what, low=0, low_open=True, error=error, unit=unit)


def non_negative(value: Any, what: str, *, error: Error = RoverModelError, unit: str = "") -> float:
    """``value`` as a finite float >= 0."""
    return bounded(value, what, low=0, error=error, unit=unit)


def integer(value: Any, what: str, *, low: int | None = None, high: int | None = None,
            error: Error = RoverModelError) -> int:
    """``value`` as an int (a Python or numpy integer, not a bool or a float) in ``low..high`` where given."""
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer))
            or not _within(value, low, high, False, False)):
        raise error(f"{what} must be an integer {_bounds(low, high, False, False)}".rstrip() + f"; got {value!r}.")
    return int(value)


def required(value: Any, what: str, *, error: Error = RoverModelError) -> Any:
    """``value`` itself, unless it is None."""
    if value is None:
        raise error(f"{what} is required; got None.")
    return value


def argument(kind: type = float, *, low: float | None = None, high: float | None = None, low_open: bool = False,
             high_open: bool = False):
    """An argparse ``type``: the text as a finite ``float`` (or an ``int``, ``kind=int``) within the bounds given.

    It raises :class:`argparse.ArgumentTypeError` ("expected a number > 0, got '-1'"), which argparse reports
    with the option's name.
    """
    noun = "whole number" if kind is int else "number"
    need = _bounds(low, high, low_open, high_open)
    expected = f"expected a {noun} {need}".rstrip()

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{expected}, got {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite {noun}, got {text!r}")
        if not _within(value, low, high, low_open, high_open):
            raise argparse.ArgumentTypeError(f"{expected}, got {text!r}")
        return value
    return parse


def _float_array(value: Any, what: str, error: Error, unit: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{what} must be an array of real numbers{_unit(unit)}; got {value!r}.") from None


def real_array(value: Any, what: str, *, shape: tuple[int, ...] | None = None,
               tail: tuple[int, ...] | None = None, finite: bool = True, error: Error = RoverModelError,
               unit: str = "") -> np.ndarray:
    """``value`` as a float64 array (a view when it already is one), finite unless ``finite=False``.

    ``shape`` asks an exact shape, ``tail`` the trailing dimensions (``(3,)`` is ``(..., 3)``; ``None`` in it
    takes any length: ``(None, 3)`` is ``(..., n, 3)``).
    """
    arr = _float_array(value, what, error, unit)
    if shape is not None and arr.shape != tuple(shape):
        raise error(f"{what} must have shape {tuple(shape)}; got shape {arr.shape}.")
    if tail is not None and (arr.ndim < len(tail) or any(
            t is not None and s != t for s, t in zip(arr.shape[arr.ndim - len(tail):], tail))):
        wanted = ", ".join("n" if t is None else str(t) for t in tail)
        raise error(f"{what} must have shape (..., {wanted}); got shape {arr.shape}.")
    if finite and not np.isfinite(arr).all():
        raise error(f"{what} must be finite everywhere{_unit(unit)}; it holds non-finite values (NaN or inf).")
    return arr


def real_vector(value: Any, what: str, n: int, *, error: Error = RoverModelError, unit: str = "") -> np.ndarray:
    """``value`` as a float64 array of ``n`` finite values, shape ``(n,)``; the error names the first bad element."""
    arr = _float_array(value, what, error, unit)
    if arr.shape != (n,):
        raise error(f"{what} must be {n} values{_unit(unit)}; got shape {arr.shape}.")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise error(f"{what} must be finite{_unit(unit)}; element {i} is {float(arr[i])!r}.")
    return arr


def real_tuple(value: Any, what: str, n: int, *, error: Error = RoverModelError, unit: str = "") -> tuple:
    """``value`` as a tuple of ``n`` finite floats (:func:`real_vector`)."""
    return tuple(real_vector(value, what, n, error=error, unit=unit).tolist())


def real_or_sequence(value: Any, what: str, n: int, *, error: Error = RoverModelError) -> tuple[float, ...]:
    """A number, or a sequence of 1 or ``n`` numbers, as ``n`` floats (not checked for finiteness)."""
    need = f"{what} must be a number or a sequence of 1 or {n} numbers"
    try:
        v = float(value)
        return (v,) * n
    except TypeError:
        pass
    except ValueError:
        raise error(f"{need}; got {value!r}") from None
    try:
        seq = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise error(f"{need}; got {value!r}") from None
    if len(seq) == 1:
        return seq * n
    if len(seq) != n:
        raise error(f"{need}; got {len(seq)} numbers")
    return seq
