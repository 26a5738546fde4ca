r"""Fuzzy logic traction controller of thesis section 4.4, with the centroid of appendix C.

The controller tracks the desired wheel speeds while limiting slip.  It does
not compute torques but torque *changes*, like an integral controller: each
control period every wheel torque becomes ``previous + delta``, saturated to
``+-max_torque_nm``.  A wheel turning too fast is probably slipping: its
torque is reduced and the other wheels of its side are driven so as to load
it (heuristics of section 4.3.4).  Figures 4-9 to 4-11 are missing from the
available text; the readings below are the ones implemented.

Measurements
------------
For wheel ``i`` the input is the normalised speed error

.. math:: x_i = (\omega_i - \omega_{d,i}) / \omega_0,

measured minus desired, so ``x > 0`` means too fast.  Five measurement
probability distribution functions (MPDFs) of ``x`` are spaced one ``omega_0``
apart and sum to 1 everywhere:

* SB (slipping backwards): left shoulder, 1 for ``x <= -2``, 0 for ``x >= -1``;
* SL (too slow): triangle with peak at ``x = -1``, support ``[-2, 0]``;
* ZR (correct speed): triangle with peak at 0, support ``[-1, 1]``;
* FA (too fast): triangle with peak at 1, support ``[0, 2]``;
* SF (slipping forward): right shoulder, 0 for ``x <= 1``, 1 for ``x >= 2``.

Tables 4-1 and 4-2 label SL as ``NG`` and FA as ``PS`` (negative, positive
speed error); the mapping is ``NG -> SL`` and ``PS -> FA`` (this measurement
``PS`` is unrelated to the command set PS).

Commands
--------
Seven command probability distribution functions (CPDFs) NB, N, NS, Z, PS, P,
PB are triangles of base ``2 tau_0`` with peaks at -3, -2, -1, 0, 1, 2, 3 times
``tau_0``.  Appendix C confirms this reading.  Its CPDFs are triangles of
base ``2 T_0`` bounded by lines ``mu = a_j T + b_j`` of slope
``a_j = (-1)^(j+1) / T_0`` (C-2); with ``j`` the line index (odd ``j``: rising
side of triangle ``(j+1)/2``, even ``j``: falling side of triangle ``j/2``)
the intercepts ``b_j = (2 + n - j)/2`` for odd ``j`` (C-4) and
``(1 - n + j)/2`` for even ``j`` (C-3) put the peak of triangle ``k`` at
``(k - (n+1)/2) T_0``: -3, ..., 3 ``T_0`` for ``n = 7``.  Its intersection
cases (C.2.3) split at height 0.5, where neighbours ``T_0`` apart cross.  The
end sets NB and PB are full triangles, as in appendix C, so one step changes
a torque by at most ``3 tau_0``.

Rules
-----
The rules act on each side separately (rear, middle, front wheels of the
right side; the same rules for the left side), as the thesis's conclusion
states ("the controller does only consider the action of the wheels on one
side").  Table 4-1 has a row per state of the middle wheel (wheel 2) and a
column per state of the front wheel (wheel 3); each cell gives the commands
for the rear, middle and front wheels in that order, "-" meaning that the rule
does not command that wheel.  Table 4-2 maps the state of the rear wheel
(wheel 1) to a command for the rear wheel alone.  As transcribed here
(rows: middle state; columns SB, NG, ZR, PS, SF of the front wheel; cells:
rear middle front)::

          SB3        NG3       ZR3       PS3       SF3
    SB2   NS PB PB   NS PB P   NS P  Z   NS P  NS  N  P  NB
    NG2   NS PS PB   -  P  PS  -  PS Z   -  P  NS  -  PS NB
    ZR2   NS NS PB   -  Z  P   -  Z  Z   -  Z  NS  -  NB N
    PS2   NS N  PB   -  NS PS  -  NS Z   -  NS Z   -  NB N
    SF2   NS NB P    NS NB P   NS NB PS  NS NB Z   NS NB N

    rear: SB1 -> PB, NG1 -> P, ZR1 -> Z, PS1 -> N, SF1 -> NB

One cell (row NG2, column ZR3, middle command) is printed "S", which names no
set.  It is read as PS, the only reading consistent with the table: down the
ZR3 column the middle wheel's own command runs P, ?, Z, NS, NB, which
decreases strictly only for ``? = PS``; the mirrored cell (PS2, ZR3) is NS, so PS
makes the middle wheel's response to its own error odd-symmetric while the
front wheel is on target, as the rear wheel's table 4-2 is; and a too slow
wheel must receive a positive change (Z would leave it uncorrected, NS would
slow it further).  "S" is PS with the P lost.

Table 4-1 is not mirror-symmetric as a whole (for example SB2/SB3 gives
NS PB PB but SF2/SF3 gives NS NB N): the thesis treats backward and forward
slip differently, so mirrored inputs give mirrored outputs only where the
fired rules are mirror images: the rear wheel off target with the middle and
front wheels on target, or the middle wheel within ``omega_0`` of its target
with the rear and front wheels on target.  The two sides are exact mirror
images of each other: swapping the sides' inputs swaps their outputs.

The rules are the thesis's rules for forward driving.  With a negative desired
speed the error keeps its sign convention, so each wheel's own correction
still reduces its speed error, but the cross-wheel heuristics, derived for
forward travel, are applied unchanged.

Inference and defuzzification
-----------------------------
A rule fires with the minimum of its conditions' memberships (AND as min);
each CPDF's height ``V_k`` is the maximum over the rules that command it
(eq. 4-6).  The command fuzzy set is the union (max) of the CPDFs clipped at
their heights, and the torque change is its centroid (C-1).

Appendix C evaluates the centroid piecewise from the feet, clip points and
crossings of the trapezoids; its printed formulas are garbled (line
subscripts such as ``a_{2i-1}`` appear as ``a 2^(i-1)`` in C-6 to C-10 and
C-12, or as ``(2i+1)/2`` in C-20, C-21 and C-23, and the plateau terms lose
their subscripts).  Only neighbouring triangles overlap with positive area,
and each clipped triangle and each neighbour overlap is symmetric about its
centre, so inclusion-exclusion gives a closed form; with ``s = tau_0``,
centres ``c_k`` and ``q_k = min(V_k, V_{k+1}, 1/2)``:

* clipped triangle (a trapezoid of height ``V``): area ``A_k = s V_k (2 - V_k)``,
  first moment ``c_k A_k``;
* overlap of neighbours ``k, k+1``: the region under both the falling side of
  ``k`` and the rising side of ``k+1`` (a tent of height 1/2 over
  ``[c_k, c_{k+1}]``) and under ``min(V_k, V_{k+1})``, a trapezoid of area
  ``I_k = s q_k (1 - q_k)``
  (``s/4`` when both heights exceed 1/2, appendix C's case 2), first moment
  ``(c_k + c_{k+1})/2 * I_k``;

.. math::

    \Delta\tau = \frac{\sum_k c_k A_k - \sum_k \tfrac{c_k + c_{k+1}}{2} I_k}
                      {\sum_k A_k - \sum_k I_k},

and 0 for an empty set (all heights 0).  This is (C-24) with the pieces
integrated exactly.

Rates
-----
``tau_0`` is a change per control step, as in the thesis: the controller does
not scale it with ``dt_s``, so its effective rate is ``tau_0`` per period and
must be tuned with the loop rate.  The thesis gives no numbers for ``tau_0``
and ``omega_0``; the defaults are starting points for the FSRL rover (rated
0.706 N m, 0.84 rad/s), not published values.
"""

from __future__ import annotations

import functools
import math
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

__all__ = [
    "MEASUREMENT_SET_NAMES",
    "COMMAND_SET_NAMES",
    "TABLE_MEASUREMENT_LABELS",
    "SIDE_WHEEL_NAMES",
    "FuzzyRule",
    "THESIS_RULES",
    "FuzzyParams",
    "FuzzyInference",
    "measurement_memberships",
    "command_heights",
    "centroid_of_clipped_triangles",
    "infer_torque_changes",
    "FuzzyTractionController",
]

#: MPDF names in order of increasing speed error.
MEASUREMENT_SET_NAMES: tuple[str, ...] = ("SB", "SL", "ZR", "FA", "SF")
#: CPDF names in order of increasing torque change (peaks at -3..3 tau_0).
COMMAND_SET_NAMES: tuple[str, ...] = ("NB", "N", "NS", "Z", "PS", "P", "PB")
#: Labels used by tables 4-1 and 4-2 for the measurement sets.
TABLE_MEASUREMENT_LABELS: dict[str, str] = {"SB": "SB", "NG": "SL", "ZR": "ZR", "PS": "FA", "SF": "SF"}
#: Wheels of one side, thesis subscripts 1, 2, 3.
SIDE_WHEEL_NAMES: tuple[str, ...] = ("rear", "middle", "front")


@dataclass(frozen=True)
class FuzzyRule:
    """One rule: if every condition holds, command the listed CPDFs.

    Parameters
    ----------
    conditions : tuple of (wheel, state)
        ``wheel`` in :data:`SIDE_WHEEL_NAMES`, ``state`` in
        :data:`MEASUREMENT_SET_NAMES`; combined with min.
    commands : tuple of (wheel, command)
        ``command`` in :data:`COMMAND_SET_NAMES`; at most one per wheel.
    """

    conditions: tuple[tuple[str, str], ...]
    commands: tuple[tuple[str, str], ...]

    def __post_init__(self) -> None:
        if not self.conditions or not self.commands:
            raise ControllerError("a fuzzy rule needs at least one condition and one command")
        for wheel, state in self.conditions:
            if wheel not in SIDE_WHEEL_NAMES or state not in MEASUREMENT_SET_NAMES:
                raise ControllerError(
                    f"rule condition ({wheel!r}, {state!r}) must name a wheel of {SIDE_WHEEL_NAMES} "
                    f"and a state of {MEASUREMENT_SET_NAMES}"
                )
        wheels = [wheel for wheel, _ in self.commands]
        if len(set(wheels)) != len(wheels):
            raise ControllerError(f"a fuzzy rule commands each wheel at most once, got {self.commands}")
        for wheel, command in self.commands:
            if wheel not in SIDE_WHEEL_NAMES or command not in COMMAND_SET_NAMES:
                raise ControllerError(
                    f"rule command ({wheel!r}, {command!r}) must name a wheel of {SIDE_WHEEL_NAMES} "
                    f"and a command of {COMMAND_SET_NAMES}"
                )


# Table 4-1 as printed, with "S" (row NG, column ZR, middle output) read as "PS".
_TABLE_COLUMNS = ("SB", "NG", "ZR", "PS", "SF")
_TABLE_4_1: dict[str, tuple[str, ...]] = {
    "SB": ("NS PB PB", "NS PB P", "NS P Z", "NS P NS", "N P NB"),
    "NG": ("NS PS PB", "- P PS", "- PS Z", "- P NS", "- PS NB"),
    "ZR": ("NS NS PB", "- Z P", "- Z Z", "- Z NS", "- NB N"),
    "PS": ("NS N PB", "- NS PS", "- NS Z", "- NS Z", "- NB N"),
    "SF": ("NS NB P", "NS NB P", "NS NB PS", "NS NB Z", "NS NB N"),
}
_TABLE_4_2: dict[str, str] = {"SB": "PB", "NG": "P", "ZR": "Z", "PS": "N", "SF": "NB"}


def _thesis_rules() -> tuple[FuzzyRule, ...]:
    rules = []
    for row, cells in _TABLE_4_1.items():
        for column, cell in zip(_TABLE_COLUMNS, cells):
            outputs = cell.split()
            commands = tuple(
                (wheel, command) for wheel, command in zip(SIDE_WHEEL_NAMES, outputs) if command != "-"
            )
            conditions = (("middle", TABLE_MEASUREMENT_LABELS[row]), ("front", TABLE_MEASUREMENT_LABELS[column]))
            rules.append(FuzzyRule(conditions=conditions, commands=commands))
    for label, command in _TABLE_4_2.items():
        rules.append(FuzzyRule(conditions=(("rear", TABLE_MEASUREMENT_LABELS[label]),), commands=(("rear", command),)))
    return tuple(rules)


#: The 25 rules of table 4-1 followed by the 5 rules of table 4-2.
THESIS_RULES: tuple[FuzzyRule, ...] = _thesis_rules()


@dataclass(frozen=True)
class FuzzyParams:
    """Parameters of the fuzzy traction controller.

    Each field is a number, the same for every wheel, or, for a batch of
    rovers, an array of shape ``(..., 1)`` (one value per rover) or
    ``(..., 6)`` (one per wheel); see :func:`~rover_traction.controller.make_controller`.

    Parameters
    ----------
    tau_0_nm : float or numpy.ndarray
        CPDF spacing ``tau_0``, N m (> 0, at most ``max_torque_nm``): the
        torque change per control step of a fully fired PS rule.
    omega_0_rad_s : float or numpy.ndarray
        MPDF spacing ``omega_0``, rad/s (> 0): the speed error at which a
        wheel is fully "too fast"; at ``2 omega_0`` it is fully "slipping".
    max_torque_nm : float or numpy.ndarray
        Saturation of every wheel torque, N m (> 0); default the FSRL
        motors' 100 oz-in.

    Raises
    ------
    ControllerError
        If a value is non-finite or out of range, or the array fields do not
        broadcast together.
    """

    tau_0_nm: float | np.ndarray = gain(
        0.01, unit="N m", range=(0.0, 100.0),
        description="fuzzy command set spacing tau_0: torque change per step of a full PS rule (> 0, at most "
                    "max_torque_nm)")
    omega_0_rad_s: float | np.ndarray = gain(
        0.1, unit="rad/s", range=(0.0, 100.0),
        description="fuzzy measurement set spacing omega_0: speed error of a fully 'too fast' wheel (> 0)")
    max_torque_nm: float | np.ndarray = gain(
        100.0 * OZ_IN_TO_NM, unit="N m", range=(0.0, 100.0),
        description="fuzzy torque saturation of every wheel (> 0)")

    def __post_init__(self) -> None:
        for name in ("tau_0_nm", "omega_0_rad_s", "max_torque_nm"):
            value = as_parameter(getattr(self, name), f"FuzzyParams.{name}")
            if not np.all(np.greater(value, 0.0)):
                raise ControllerError(f"FuzzyParams.{name} must be finite and > 0, got {format_parameter(value)}")
            object.__setattr__(self, name, value)
        parameter_shape(self)  # the array fields must broadcast together
        if np.any(np.greater(self.tau_0_nm, self.max_torque_nm)):
            raise ControllerError(
                f"FuzzyParams.tau_0_nm ({format_parameter(self.tau_0_nm)}) must not exceed "
                f"max_torque_nm ({format_parameter(self.max_torque_nm)})"
            )


@dataclass(frozen=True)
class FuzzyInference:
    """Intermediate and final results of one fuzzy inference.

    Attributes
    ----------
    normalised_errors : numpy.ndarray, shape (..., 6)
        ``(measured - desired) / omega_0`` per wheel.
    memberships : numpy.ndarray, shape (..., 6, 5)
        MPDF values in :data:`MEASUREMENT_SET_NAMES` order.
    command_heights : numpy.ndarray, shape (..., 6, 7)
        CPDF heights in :data:`COMMAND_SET_NAMES` order.
    torque_changes_nm : numpy.ndarray, shape (..., 6)
        Centroid torque change per wheel, N m.
    """

    normalised_errors: np.ndarray
    memberships: np.ndarray
    command_heights: np.ndarray
    torque_changes_nm: np.ndarray


def measurement_memberships(normalised_error: ArrayLike) -> np.ndarray:
    """Evaluate the five MPDFs at normalised speed errors.

    Parameters
    ----------
    normalised_error : float or array_like, shape (...)
        ``(measured - desired) / omega_0``, dimensionless.

    Returns
    -------
    numpy.ndarray, shape (..., 5)
        SB, SL, ZR, FA, SF memberships in [0, 1], summing to 1.

    Raises
    ------
    ControllerError
        If an error is non-finite.
    """
    x = np.asarray(normalised_error, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ControllerError("normalised speed errors must be finite")
    return _memberships(x)


# Peaks of the triangular MPDFs SL, ZR, FA, units of omega_0.
_TRIANGLE_PEAKS = np.array([-1.0, 0.0, 1.0])


def _memberships(x: np.ndarray) -> np.ndarray:
    """:func:`measurement_memberships` without the checks; ``x`` a finite float array.

    ``np.minimum(np.maximum(...))`` rather than ``np.clip``, which costs more on small arrays.
    """
    memberships = np.empty(x.shape + (len(MEASUREMENT_SET_NAMES),))
    offsets = np.subtract(x[..., None], _TRIANGLE_PEAKS)  # x + 1, x, x - 1
    np.maximum(0.0, 1.0 - np.abs(offsets), out=memberships[..., 1:4])
    np.minimum(np.maximum(-1.0 - x, 0.0), 1.0, out=memberships[..., 0])
    np.minimum(np.maximum(offsets[..., 2], 0.0), 1.0, out=memberships[..., 4])
    return memberships


@dataclass(frozen=True)
class _RuleIndex:
    """A rule set compiled to flat index arrays over one side of the rover.

    ``conditions[c * R + r]`` is condition ``c`` of rule ``r`` (of ``R``) as
    an index ``wheel * 5 + state`` into a side's flattened (3, 5)
    memberships; rules with fewer conditions repeat one.
    ``sources[j * 21 + wheel * 7 + command]`` is the ``j``-th rule that
    commands that CPDF of that wheel, padded with ``R``, the index of an
    extra strength that is always 0 (so a set that no rule commands has
    height 0; strengths are >= 0, so the padding never changes a maximum).
    """

    rule_count: int
    condition_count: int
    conditions: np.ndarray
    sources_per_set: int
    sources: np.ndarray


@functools.lru_cache(maxsize=8)
def _compiled(rules: tuple[FuzzyRule, ...]) -> _RuleIndex:
    """Compile a rule set (cached)."""
    state_count, command_count = len(MEASUREMENT_SET_NAMES), len(COMMAND_SET_NAMES)
    width = max(len(rule.conditions) for rule in rules)
    conditions = np.zeros((width, len(rules)), dtype=np.intp)
    commanding: list[list[int]] = [[] for _ in range(len(SIDE_WHEEL_NAMES) * command_count)]
    for r, rule in enumerate(rules):
        padded = rule.conditions + (rule.conditions[0],) * (width - len(rule.conditions))
        for c, (wheel, state) in enumerate(padded):
            conditions[c, r] = SIDE_WHEEL_NAMES.index(wheel) * state_count + MEASUREMENT_SET_NAMES.index(state)
        for wheel, command in rule.commands:
            commanding[SIDE_WHEEL_NAMES.index(wheel) * command_count + COMMAND_SET_NAMES.index(command)].append(r)
    depth = max(len(rule_indices) for rule_indices in commanding)
    sources = np.full((depth, len(commanding)), len(rules), dtype=np.intp)
    for k, rule_indices in enumerate(commanding):
        sources[: len(rule_indices), k] = rule_indices
    conditions, sources = conditions.ravel(), sources.ravel()
    conditions.setflags(write=False)
    sources.setflags(write=False)
    return _RuleIndex(len(rules), width, conditions, depth, sources)


def _side_heights(memberships: np.ndarray, index: _RuleIndex) -> np.ndarray:
    """CPDF heights, shape (..., 3 * 7), from one side's flattened memberships, shape (..., 3 * 5).

    The work is done on the transpose, one row per membership, rule or set
    and one column per side of a rover, so that every gather and every
    min/max runs along contiguous rows whatever the batch size.
    """
    batch = memberships.shape[:-1]
    columns = memberships.reshape(-1, memberships.shape[-1]).T
    n = columns.shape[1]
    conditions = columns.take(index.conditions, axis=0).reshape(index.condition_count, index.rule_count, n)
    strengths = np.zeros((index.rule_count + 1, n))  # the last row stays 0
    np.minimum.reduce(conditions, axis=0, out=strengths[: index.rule_count])
    set_count = index.sources.size // index.sources_per_set
    candidates = strengths.take(index.sources, axis=0).reshape(index.sources_per_set, set_count, n)
    return np.maximum.reduce(candidates, axis=0).T.reshape(batch + (set_count,))


def command_heights(memberships: ArrayLike, rules: tuple[FuzzyRule, ...] = THESIS_RULES) -> np.ndarray:
    """Fire a rule set on one side's memberships (min for AND, max aggregation, eq. 4-6).

    Parameters
    ----------
    memberships : array_like, shape (..., 3, 5)
        MPDF values of the rear, middle and front wheels of a side.
    rules : tuple of FuzzyRule
        Rule set, default :data:`THESIS_RULES`.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 7)
        CPDF heights for the rear, middle and front wheels; 0 where no rule
        commands a set.
    """
    m = np.asarray(memberships, dtype=float)
    if m.shape[-2:] != (len(SIDE_WHEEL_NAMES), len(MEASUREMENT_SET_NAMES)):
        raise ControllerError(f"memberships must have shape (..., 3, 5), got {m.shape}")
    _check_rules(rules)
    batch = m.shape[:-2]
    flat = m.reshape(batch + (len(SIDE_WHEEL_NAMES) * len(MEASUREMENT_SET_NAMES),))
    return _side_heights(flat, _compiled(rules)).reshape(batch + (len(SIDE_WHEEL_NAMES), len(COMMAND_SET_NAMES)))


def _check_rules(rules: tuple[FuzzyRule, ...]) -> None:
    if not isinstance(rules, tuple) or not rules or not all(isinstance(rule, FuzzyRule) for rule in rules):
        raise ControllerError("rules must be a non-empty tuple of FuzzyRule")


def centroid_of_clipped_triangles(heights: ArrayLike, spacing: float = 1.0) -> np.ndarray:
    """Centroid of the union of clipped, evenly spaced triangles (appendix C, closed form).

    Triangle ``k`` (of ``n``, ``n`` odd) has its peak at ``(k - (n - 1)/2) *
    spacing`` and a base of ``2 * spacing``; it is clipped at ``heights[k]``.
    See the module notes for the formula.

    Parameters
    ----------
    heights : array_like, shape (..., n)
        Clip heights in [0, 1], ``n`` odd.
    spacing : float
        Distance between neighbouring peaks, the half base (> 0); the
        result is in the same unit.

    Returns
    -------
    numpy.ndarray, shape (...)
        Centroid; 0 where every height is 0.

    Raises
    ------
    ControllerError
        If ``n`` is even, a height is outside [0, 1] or non-finite, or the
        spacing is not a finite positive number.
    """
    v = np.asarray(heights, dtype=float)
    if v.ndim == 0 or v.shape[-1] % 2 != 1:
        raise ControllerError(f"heights must have an odd number of sets on the last axis, got shape {v.shape}")
    if not np.all(np.isfinite(v)) or np.any(v < 0.0) or np.any(v > 1.0):
        raise ControllerError("heights must be finite and within [0, 1]")
    if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0.0):
        raise ControllerError(f"spacing must be a finite number > 0, got {spacing!r}")
    return _centroid(v, float(spacing))


def _centroid(v: np.ndarray, spacing: float | np.ndarray) -> np.ndarray:
    """:func:`centroid_of_clipped_triangles` without the checks.

    ``spacing`` is a number or an array with a last axis of length 1 (one
    spacing per centroid) that broadcasts against ``v``.
    """
    if isinstance(spacing, float):
        centres, midpoints = _centres(v.shape[-1], spacing)
    else:
        centres = (np.arange(v.shape[-1]) - (v.shape[-1] - 1) / 2.0) * spacing
        midpoints = 0.5 * (centres[..., :-1] + centres[..., 1:])
    areas = spacing * v * (2.0 - v)
    overlap = np.minimum(np.minimum(v[..., :-1], v[..., 1:]), 0.5)
    overlap_areas = spacing * overlap * (1.0 - overlap)
    area = np.add.reduce(areas, axis=-1) - np.add.reduce(overlap_areas, axis=-1)
    moment = np.add.reduce(centres * areas, axis=-1) - np.add.reduce(midpoints * overlap_areas, axis=-1)
    return np.divide(moment, area, out=np.zeros(area.shape), where=area > 0.0)


@functools.lru_cache(maxsize=32)
def _centres(n: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Peaks of ``n`` triangles ``spacing`` apart, centred on 0, and the midpoints between neighbours."""
    centres = (np.arange(n) - (n - 1) / 2.0) * spacing
    midpoints = 0.5 * (centres[:-1] + centres[1:])
    centres.setflags(write=False)
    midpoints.setflags(write=False)
    return centres, midpoints


def infer_torque_changes(
    wheel_speeds_rad_s: ArrayLike,
    desired_speeds_rad_s: ArrayLike,
    params: FuzzyParams,
    rules: tuple[FuzzyRule, ...] = THESIS_RULES,
) -> FuzzyInference:
    """Run the fuzzy controller's inference for the six wheels.

    Parameters
    ----------
    wheel_speeds_rad_s : array_like, shape (..., 6)
        Measured wheel speeds, rad/s, in ``WHEEL_NAMES`` order (right rear,
        middle, front, then left rear, middle, front).
    desired_speeds_rad_s : array_like, broadcastable to shape (..., 6)
        Desired wheel speeds, rad/s.
    params : FuzzyParams
        Spacings ``tau_0`` and ``omega_0``; array fields broadcast against
        the wheel arrays.
    rules : tuple of FuzzyRule
        Rule set applied to each side, default :data:`THESIS_RULES`.

    Returns
    -------
    FuzzyInference
        Memberships, CPDF heights and torque changes (N m) per wheel.
    """
    if not isinstance(params, FuzzyParams):
        raise ControllerError(f"params must be a FuzzyParams, got {type(params).__name__}")
    _check_rules(rules)
    measured = np.asarray(wheel_speeds_rad_s, dtype=float)
    desired = np.asarray(desired_speeds_rad_s, dtype=float)
    try:
        measured, desired = np.broadcast_arrays(measured, desired)
    except ValueError as error:
        raise ControllerError(
            f"wheel and desired speeds do not broadcast: shapes {measured.shape} and {desired.shape}"
        ) from error
    if measured.ndim == 0 or measured.shape[-1] != WHEEL_COUNT:
        raise ControllerError(f"wheel speeds must have shape (..., {WHEEL_COUNT}), got {measured.shape}")
    if not (np.all(np.isfinite(measured)) and np.all(np.isfinite(desired))):
        raise ControllerError("wheel and desired speeds must be finite")
    return _infer(measured, desired, params, _compiled(rules))


def _infer(measured: np.ndarray, desired: np.ndarray, params: FuzzyParams, index: _RuleIndex) -> FuzzyInference:
    """:func:`infer_torque_changes` on checked finite float arrays of shape (..., 6)."""
    errors = (measured - desired) / params.omega_0_rad_s
    memberships = _memberships(errors)
    batch = errors.shape[:-1]
    per_side = memberships.reshape(batch + (2, len(SIDE_WHEEL_NAMES) * len(MEASUREMENT_SET_NAMES)))
    heights = _side_heights(per_side, index).reshape(batch + (WHEEL_COUNT, len(COMMAND_SET_NAMES)))
    spacing = params.tau_0_nm
    if isinstance(spacing, np.ndarray):
        spacing = spacing[..., None]  # one spacing for each wheel's seven CPDFs
    return FuzzyInference(
        normalised_errors=errors,
        memberships=memberships,
        command_heights=heights,
        torque_changes_nm=_centroid(heights, spacing),
    )


@functools.lru_cache(maxsize=8)
def _scalar_rules(rules: tuple[FuzzyRule, ...]) -> tuple[tuple[tuple[tuple[int, ...], tuple[int, ...]], ...], ...]:
    """A rule set for :func:`_one_rover_changes`, indexed by the first condition of each rule.

    Entry ``i`` (a membership of one side, ``wheel * 5 + state``) lists, in rule order, the rules whose first
    condition is ``i``: their other conditions (membership indices) and the CPDFs they command
    (``wheel * 7 + command``).
    """
    index = _compiled(rules)
    count, sets = index.rule_count, index.sources.size // index.sources_per_set
    commanded: list[list[int]] = [[] for _ in range(count)]
    for j in range(index.sources_per_set):
        for k in range(sets):
            r = int(index.sources[j * sets + k])
            if r != count:
                commanded[r].append(k)
    by_first: list[list] = [[] for _ in range(len(SIDE_WHEEL_NAMES) * len(MEASUREMENT_SET_NAMES))]
    for r in range(count):
        conditions = [int(index.conditions[c * count + r]) for c in range(index.condition_count)]
        others = tuple(c for c in conditions[1:] if c != conditions[0])    # a repeated condition changes no minimum
        by_first[conditions[0]].append((others, tuple(sorted(commanded[r]))))
    return tuple(tuple(entry) for entry in by_first)


def _one_rover_changes(measured: list, desired: list, omega_0: float, spacing: float, rules) -> list:
    """The six torque changes of :func:`_infer` for one rover, in Python floats, identical to the array path's.

    The memberships, the minima over a rule's conditions, the maxima over the rules commanding a CPDF and the
    centroid are the array path's operations in its order, restricted to the terms that are not zero: a rule
    with a zero membership has strength 0, which cannot raise a maximum of memberships, and a zero area adds
    nothing to numpy's left-to-right sums (of fewer than eight terms) of the centroid.
    """
    centres, midpoints = _centre_lists(spacing)
    changes = []
    for side in range(2):
        # Memberships: at most two neighbours are not zero (the others are exactly 0 by the same formulas).
        memberships = [0.0] * 15
        fired = []
        for wheel in range(3):
            x = (measured[3 * side + wheel] - desired[3 * side + wheel]) / omega_0
            base = 5 * wheel
            if x <= -1.0:
                sb = -1.0 - x
                sb = sb if sb >= 0.0 else 0.0
                sl = 1.0 - abs(x - -1.0)
                pair = (base, sb if sb <= 1.0 else 1.0, base + 1, 0.0 if 0.0 >= sl else sl)
            elif x <= 0.0:
                sl = 1.0 - abs(x - -1.0)
                zr = 1.0 - abs(x - 0.0)
                pair = (base + 1, 0.0 if 0.0 >= sl else sl, base + 2, 0.0 if 0.0 >= zr else zr)
            elif x <= 1.0:
                zr = 1.0 - abs(x - 0.0)
                fa = 1.0 - abs(x - 1.0)
                pair = (base + 2, 0.0 if 0.0 >= zr else zr, base + 3, 0.0 if 0.0 >= fa else fa)
            else:
                fa = 1.0 - abs(x - 1.0)
                sf = x - 1.0
                sf = sf if sf >= 0.0 else 0.0
                pair = (base + 3, 0.0 if 0.0 >= fa else fa, base + 4, sf if sf <= 1.0 else 1.0)
            i, a, j, b = pair
            memberships[i] = a
            memberships[j] = b
            if a != 0.0:
                fired.append(i)
            if b != 0.0:
                fired.append(j)
        heights = [0.0] * 21
        for i in fired:
            value = memberships[i]
            for others, commanded in rules[i]:
                strength = value
                for c in others:
                    other = memberships[c]
                    if other < strength:
                        strength = other
                if strength != 0.0:
                    for k in commanded:
                        if strength > heights[k]:
                            heights[k] = strength
        for base in (0, 7, 14):
            area = moment = lost = lost_moment = 0.0
            previous = 0.0
            for k, height in enumerate(heights[base:base + 7]):
                if height != 0.0:
                    a = spacing * height * (2.0 - height)
                    area += a
                    moment += centres[k] * a
                    if previous != 0.0:
                        low = previous if previous <= height else height
                        low = low if low <= 0.5 else 0.5
                        o = spacing * low * (1.0 - low)
                        lost += o
                        lost_moment += midpoints[k - 1] * o
                previous = height
            area -= lost
            changes.append((moment - lost_moment) / area if area > 0.0 else 0.0)
    return changes


@functools.lru_cache(maxsize=32)
def _centre_lists(spacing: float) -> tuple[list, list]:
    """:func:`_centres` of the seven CPDFs as Python lists."""
    centres, midpoints = _centres(len(COMMAND_SET_NAMES), spacing)
    return centres.tolist(), midpoints.tolist()


class FuzzyTractionController(TractionController):
    """Fuzzy logic traction controller (integral action on the wheel torques).

    Works on one rover (arrays of shape (6,)) or a batch in lockstep
    (``(..., 6)``); see :mod:`rover_traction.controller`.

    Parameters
    ----------
    params : FuzzyParams
        Spacings and saturation.

    Attributes
    ----------
    torques_nm : numpy.ndarray, shape (..., 6)
        Last commanded torques, N m; the next step adds to them.
    last_inference : FuzzyInference or None
        Inference of the last step, for diagnostics.
    """

    name: ClassVar[str] = "fuzzy"

    def __init__(self, params: FuzzyParams | None = None) -> None:
        if params is None:
            params = FuzzyParams()
        if not isinstance(params, FuzzyParams):
            raise ControllerError(f"FuzzyTractionController needs FuzzyParams, got {type(params).__name__}")
        super().__init__()
        self.params = params
        self._inference: FuzzyInference | None = None
        self._inputs: tuple[np.ndarray, np.ndarray] | None = None
        self._rules = _compiled(THESIS_RULES)
        self._scalar_rules = _scalar_rules(THESIS_RULES)
        # One rover with number-valued parameters takes the scalar path of step().
        self._scalar_params = all(
            isinstance(getattr(params, name), float) for name in ("tau_0_nm", "omega_0_rad_s", "max_torque_nm")
        )

    @property
    def last_inference(self) -> FuzzyInference | None:
        """Inference of the last step (None before the first step after a reset), for diagnostics.

        After a step of the scalar path it is evaluated when first read, by the batch path on the same
        measurements (the same numbers).
        """
        if self._inference is None and self._inputs is not None:
            self._inference = _infer(*self._inputs, self.params, self._rules)
        return self._inference

    def reset(self, initial_torques_nm: ArrayLike) -> None:
        """Continue from ``initial_torques_nm`` (clipped to ``+-max_torque_nm``): next output = initial + delta.

        The torques, shape (6,) or (..., 6), set the batch shape.
        """
        limit = self.params.max_torque_nm
        self.torques_nm = np.clip(self._validated_reset(initial_torques_nm), -limit, limit)
        self._inference = self._inputs = None

    def step(self, measurements: WheelMeasurements, dt_s: float) -> np.ndarray:
        """Add one fuzzy torque change per wheel and saturate; ``dt_s`` is checked, not used.

        Returns the torques, N m, with the shape of the measurements' wheel arrays.

        One rover (shape (6,) or (1, 6)) with number-valued parameters is computed in Python floats, the same
        operations in the same order as the batch path (so the same torques to the last bit), at a fraction of
        its cost on so small an array.
        """
        _, fresh = self._start_step(measurements, dt_s)
        speeds, desired = measurements.wheel_speeds_rad_s, measurements.desired_speeds_rad_s
        if fresh:
            self.torques_nm = np.zeros(speeds.shape)
        p = self.params
        limit = p.max_torque_nm
        if self._scalar_params and speeds.size == WHEEL_COUNT:
            changes = _one_rover_changes(speeds.ravel().tolist(), desired.ravel().tolist(), p.omega_0_rad_s,
                                         p.tau_0_nm, self._scalar_rules)
            low = -limit
            torques = []
            for torque, change in zip(self.torques_nm.ravel().tolist(), changes):
                value = torque + change
                value = value if value >= low else low
                torques.append(value if value <= limit else limit)
            self.torques_nm = np.array(torques).reshape(speeds.shape)
            self._inference, self._inputs = None, (speeds, desired)
            return self.torques_nm.copy()
        inference = _infer(speeds, desired, p, self._rules)
        self.torques_nm = np.minimum(np.maximum(self.torques_nm + inference.torque_changes_nm, -limit), limit)
        self._inference, self._inputs = inference, None
        return self.torques_nm.copy()
