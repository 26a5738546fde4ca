"""The shared argument checks: conversions, bounds, shapes, and the sentences their errors say."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from rover_model import validation
from rover_model.errors import RoverModelError, StaticsError


@pytest.mark.parametrize("value, expected", [(1, 1.0), (np.float32(0.5), 0.5), (np.int64(-3), -3.0), (2.5, 2.5)])
def test_real_converts_numbers(value, expected):
    out = validation.real(value, "x")
    assert out == expected and type(out) is float


@pytest.mark.parametrize("value, message", [
    (True, "x must be a real number (m), not a boolean; got True."),
    ("1.0", "x must be a number (m); got '1.0'."),
    (None, "x must be a number (m); got None."),
    ([1.0], "x must be a number (m); got [1.0]."),
    (math.nan, "x must be finite (m); got nan."),
    (-math.inf, "x must be finite (m); got -inf."),
])
def test_real_refuses_with_a_sentence(value, message):
    with pytest.raises(RoverModelError) as info:
        validation.real(value, "x", unit="m")
    assert str(info.value) == message


def test_text_is_read_only_when_asked():
    assert validation.real(" 0.025 ", "spacing_m in the file", text=True) == 0.025
    with pytest.raises(RoverModelError, match="must be a number"):
        validation.real("abc", "spacing_m", text=True)


@pytest.mark.parametrize("kwargs, good, bad, message", [
    (dict(low=0, low_open=True), 1e-300, 0.0, "v must be > 0; got 0.0."),
    (dict(low=1.0), 1.0, 0.999, "v must be >= 1.0; got 0.999."),
    (dict(high=2.0, high_open=True), 1.999, 2.0, "v must be < 2.0; got 2.0."),
    (dict(high=2.0), 2.0, 2.5, "v must be <= 2.0; got 2.5."),
    (dict(low=0.001, high=1.0, low_open=True), 1.0, 0.001, "v must be in (0.001, 1.0]; got 0.001."),
    (dict(low=0.0, high=1.0, high_open=True), 0.0, 1.0, "v must be in [0.0, 1.0); got 1.0."),
])
def test_bounded(kwargs, good, bad, message):
    assert validation.bounded(good, "v", **kwargs) == good
    with pytest.raises(StaticsError) as info:
        validation.bounded(bad, "v", error=StaticsError, **kwargs)
    assert str(info.value) == message


def test_positive_and_non_negative():
    assert validation.positive(0.1, "h") == 0.1 and validation.non_negative(0, "d") == 0.0
    with pytest.raises(RoverModelError, match=r"^h must be > 0 \(m\); got -1.$"):
        validation.positive(-1, "h", unit="m")
    with pytest.raises(RoverModelError, match=r"^d must be >= 0; got -0.5.$"):
        validation.non_negative(-0.5, "d")
    with pytest.raises(RoverModelError, match="must be finite"):
        validation.positive(math.inf, "h")


def test_integer():
    assert validation.integer(np.int32(7), "seed", low=0) == 7
    for value, message in [(-1, "seed must be an integer in [0, 10]; got -1."),
                           (11, "seed must be an integer in [0, 10]; got 11."),
                           (2.0, "seed must be an integer in [0, 10]; got 2.0."),
                           (True, "seed must be an integer in [0, 10]; got True.")]:
        with pytest.raises(RoverModelError) as info:
            validation.integer(value, "seed", low=0, high=10)
        assert str(info.value) == message
    with pytest.raises(RoverModelError, match=r"^n must be an integer >= 0; got -2.$"):
        validation.integer(-2, "n", low=0)
    with pytest.raises(RoverModelError, match=r"^n must be an integer; got '3'.$"):
        validation.integer("3", "n")


def test_real_array_shapes_and_finiteness():
    arr = np.zeros((4, 6, 3))
    assert validation.real_array(arr, "p", tail=(None, 3)) is arr           # no copy of a float64 array
    assert_array_equal(validation.real_array([1, 2], "p", shape=(2,)), [1.0, 2.0])
    assert validation.real_array([1.0, np.nan], "p", finite=False).shape == (2,)
    for kwargs, value, message in [
            (dict(tail=(3,)), [[1, 2]], "p must have shape (..., 3); got shape (1, 2)."),
            (dict(tail=(None, 3)), [1, 2, 3], "p must have shape (..., n, 3); got shape (3,)."),
            (dict(shape=(2,)), [1, 2, 3], "p must have shape (2,); got shape (3,)."),
            (dict(), [1.0, np.inf], "p must be finite everywhere; it holds non-finite values (NaN or inf)."),
            (dict(), ["a"], "p must be an array of real numbers; got ['a'].")]:
        with pytest.raises(RoverModelError) as info:
            validation.real_array(value, "p", **kwargs)
        assert str(info.value) == message


def test_real_vector_and_tuple():
    assert_array_equal(validation.real_vector([1, 2, 3], "the position", 3, unit="m"), [1.0, 2.0, 3.0])
    assert validation.real_tuple(np.array([0.5, 1.5]), "q", 2) == (0.5, 1.5)
    with pytest.raises(RoverModelError, match=r"^the position must be 3 values \(m\); got shape \(2,\).$"):
        validation.real_vector([1, 2], "the position", 3, unit="m")
    with pytest.raises(RoverModelError, match=r"^the position must be finite \(m\); element 1 is nan.$"):
        validation.real_vector([1, np.nan, 3], "the position", 3, unit="m")


def test_real_or_sequence():
    assert validation.real_or_sequence(0.5, "mu", 3) == (0.5, 0.5, 0.5)
    assert validation.real_or_sequence([0.4], "mu", 3) == (0.4, 0.4, 0.4)
    assert validation.real_or_sequence((1, 2, 3), "mu", 3) == (1.0, 2.0, 3.0)
    with pytest.raises(RoverModelError, match="mu must be a number or a sequence of 1 or 3 numbers; got 2 numbers"):
        validation.real_or_sequence([1, 2], "mu", 3)
    with pytest.raises(RoverModelError, match="mu must be a number or a sequence of 1 or 3 numbers; got 'x'"):
        validation.real_or_sequence("x", "mu", 3)


def test_required():
    assert validation.required(0, "com_m") == 0
    with pytest.raises(RoverModelError, match=r"^com_m is required; got None.$"):
        validation.required(None, "com_m")


def test_argument_types_for_argparse():
    parser = argparse.ArgumentParser(exit_on_error=False)
    parser.add_argument("--rate", type=validation.argument(float, low=0, low_open=True))
    parser.add_argument("--trials", type=validation.argument(int, low=1))
    parser.add_argument("--x", type=validation.argument(float))
    args = parser.parse_args(["--rate", "2.5", "--trials", "3", "--x=-1e3"])
    assert (args.rate, args.trials, args.x) == (2.5, 3, -1000.0)
    for text, message in [("0", "expected a number > 0, got '0'"), ("nan", "expected a finite number, got 'nan'"),
                          ("fast", "expected a number > 0, got 'fast'")]:
        with pytest.raises(argparse.ArgumentTypeError, match=f"^{message}$"):
            validation.argument(float, low=0, low_open=True)(text)
    with pytest.raises(argparse.ArgumentTypeError, match="^expected a whole number >= 1, got '1.5'$"):
        validation.argument(int, low=1)("1.5")
    with pytest.raises(argparse.ArgumentTypeError, match="^expected a number, got 'x'$"):
        validation.argument(float)("x")
