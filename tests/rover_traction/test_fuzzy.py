"""Tests of the fuzzy traction controller (thesis section 4.4, tables 4-1 and 4-2, appendix C)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
from numpy.testing import assert_allclose

from rover_traction.controller import ControllerError, WheelMeasurements
from rover_traction.fuzzy import (
    COMMAND_SET_NAMES,
    MEASUREMENT_SET_NAMES,
    THESIS_RULES,
    FuzzyParams,
    FuzzyRule,
    FuzzyTractionController,
    centroid_of_clipped_triangles,
    command_heights,
    infer_torque_changes,
    measurement_memberships,
)

# ----------------------------------------------------------------------------------------------
# Independent transcription of tables 4-1 and 4-2 as the thesis prints them.  Rows: state of the
# middle wheel (2); columns: state of the front wheel (3); cells: commands for wheels 1, 2, 3.
# The single cell printed "S" (row NG2, column ZR3, middle command) is entered as "PS".
TABLE_4_1_TEXT = """
SB  NS PB PB | NS PB P  | NS P  Z  | NS P  NS | N  P  NB
NG  NS PS PB | -  P  PS | -  PS Z  | -  P  NS | -  PS NB
ZR  NS NS PB | -  Z  P  | -  Z  Z  | -  Z  NS | -  NB N
PS  NS N  PB | -  NS PS | -  NS Z  | -  NS Z  | -  NB N
SF  NS NB P  | NS NB P  | NS NB PS | NS NB Z  | NS NB N
"""
TABLE_4_2 = {"SB": "PB", "NG": "P", "ZR": "Z", "PS": "N", "SF": "NB"}
LABELS = ("SB", "NG", "ZR", "PS", "SF")  # table labels, in the order of the MPDFs SB, SL, ZR, FA, SF
PEAK = {label: float(x) for label, x in zip(LABELS, (-2, -1, 0, 1, 2))}  # MPDF peaks, units of omega_0


def table_4_1() -> dict[tuple[str, str], list[str]]:
    cells = {}
    for line in TABLE_4_1_TEXT.strip().splitlines():
        row, rest = line.split(maxsplit=1)
        for column, cell in zip(LABELS, rest.split("|")):
            cells[(row, column)] = cell.split()
    return cells


def one_hot(*commands: str) -> np.ndarray:
    heights = np.zeros(len(COMMAND_SET_NAMES))
    for command in commands:
        heights[COMMAND_SET_NAMES.index(command)] = 1.0
    return heights


# Exact binary spacings so that states at MPDF peaks are exact.
PARAMS = FuzzyParams(tau_0_nm=0.0625, omega_0_rad_s=0.25, max_torque_nm=2.0)


def side_speeds(x_rear: float, x_middle: float, x_front: float, left: bool = False) -> np.ndarray:
    """Six wheel speeds (desired 0) with one side at the given normalised errors, the other on target."""
    speeds = np.zeros(6)
    offset = 3 if left else 0
    speeds[offset : offset + 3] = np.array([x_rear, x_middle, x_front]) * PARAMS.omega_0_rad_s
    return speeds


# ----------------------------------------------------------------------------------------------
# Measurement sets


def test_memberships_are_one_hot_at_the_peaks() -> None:
    peaks = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    assert_allclose(measurement_memberships(peaks), np.eye(5), atol=0.0)


@pytest.mark.parametrize(
    ("x", "expected"),
    [
        (-7.0, [1, 0, 0, 0, 0]),
        (-1.5, [0.5, 0.5, 0, 0, 0]),
        (-0.25, [0, 0.25, 0.75, 0, 0]),
        (0.25, [0, 0, 0.75, 0.25, 0]),
        (1.75, [0, 0, 0, 0.25, 0.75]),
        (30.0, [0, 0, 0, 0, 1]),
    ],
)
def test_membership_values(x: float, expected: list[float]) -> None:
    assert_allclose(measurement_memberships(x), expected, atol=1e-15)


def test_memberships_partition_unity_and_batch() -> None:
    x = np.random.default_rng(3).uniform(-4.0, 4.0, size=(50, 6))
    memberships = measurement_memberships(x)
    assert memberships.shape == (50, 6, 5)
    assert_allclose(memberships.sum(axis=-1), 1.0, atol=1e-15)
    assert np.all(memberships >= 0.0)
    assert MEASUREMENT_SET_NAMES == ("SB", "SL", "ZR", "FA", "SF")


def test_memberships_reject_non_finite() -> None:
    with pytest.raises(ControllerError, match="finite"):
        measurement_memberships([0.0, math.nan])


# ----------------------------------------------------------------------------------------------
# Rules, checked one by one against the tables


@pytest.mark.parametrize("left", [False, True], ids=["right", "left"])
@pytest.mark.parametrize("rear", LABELS)
@pytest.mark.parametrize(("row", "column"), list(table_4_1()))
def test_rule_firing_matches_tables(row: str, column: str, rear: str, left: bool) -> None:
    rear_cell, middle_cell, front_cell = table_4_1()[(row, column)]
    speeds = side_speeds(PEAK[rear], PEAK[row], PEAK[column], left=left)
    heights = infer_torque_changes(speeds, np.zeros(6), PARAMS).command_heights
    side = slice(3, 6) if left else slice(0, 3)
    rear_commands = [TABLE_4_2[rear]] + ([] if rear_cell == "-" else [rear_cell])
    assert_allclose(heights[side][0], one_hot(*rear_commands), atol=0.0)
    assert_allclose(heights[side][1], one_hot(middle_cell), atol=0.0)
    assert_allclose(heights[side][2], one_hot(front_cell), atol=0.0)
    # The other side is on target: Z for each of its wheels.
    other = slice(0, 3) if left else slice(3, 6)
    assert_allclose(heights[other], np.tile(one_hot("Z"), (3, 1)), atol=0.0)


def test_rule_set_size_and_dash_cells() -> None:
    assert len(THESIS_RULES) == 30
    dashes = sum(cell.count("-") for cell in (" ".join(c) for c in table_4_1().values()))
    commands = sum(len(rule.commands) for rule in THESIS_RULES)
    assert commands == 25 * 3 - dashes + 5


def test_min_and_max_inference_on_fractional_states() -> None:
    # Middle half SL / half ZR (x = -0.5), front 0.75 ZR / 0.25 FA (x = 0.25), rear on target.
    heights = infer_torque_changes(side_speeds(0.0, -0.5, 0.25), np.zeros(6), PARAMS).command_heights
    # Fired: (NG,ZR)=min(.5,.75)=.5: -,PS,Z  (NG,PS)=.25: -,P,NS  (ZR,ZR)=.5: -,Z,Z  (ZR,PS)=.25: -,Z,NS.
    expected_middle = np.zeros(7)
    expected_middle[[COMMAND_SET_NAMES.index(c) for c in ("PS", "P", "Z")]] = [0.5, 0.25, 0.5]
    expected_front = np.zeros(7)
    expected_front[[COMMAND_SET_NAMES.index(c) for c in ("Z", "NS")]] = [0.5, 0.25]
    assert_allclose(heights[1], expected_middle, atol=0.0)
    assert_allclose(heights[2], expected_front, atol=0.0)
    assert_allclose(heights[0], one_hot("Z"), atol=0.0)


# ----------------------------------------------------------------------------------------------
# Defuzzification


def union_membership(torque: np.ndarray, heights: np.ndarray, spacing: float) -> np.ndarray:
    """Oracle: max over k of min(V_k, triangle_k(T)), triangles of half base ``spacing``."""
    centres = (np.arange(len(heights)) - (len(heights) - 1) / 2) * spacing
    triangles = np.maximum(0.0, 1.0 - np.abs(np.asarray(torque)[..., None] - centres) / spacing)
    return np.max(np.minimum(heights, triangles), axis=-1)


def kinks(heights: np.ndarray, spacing: float) -> np.ndarray:
    centres = (np.arange(len(heights)) - (len(heights) - 1) / 2) * spacing
    points = [centres, centres - spacing, centres + spacing, centres[:-1] + spacing / 2]
    for sign in (-1.0, 1.0):
        points += [centres + sign * (1.0 - heights) * spacing, centres + sign * heights * spacing]
    return np.unique(np.concatenate(points))


@pytest.mark.parametrize(
    ("heights", "expected"),
    [
        ([0, 0, 0, 1, 0.25, 0, 0], 0.275),  # hand integration of the union of Z and PS clipped at 1/4
        ([0, 0, 0, 1, 0.75, 0, 0], 13.0 / 27.0),  # case 2 of appendix C: overlap area T0/4
        ([0, 0, 0.5, 0.5, 0, 0, 0], -0.5),  # symmetric pair
        ([0, 0, 0, 0, 0, 0, 0.3], 3.0),  # a single set: its peak
        ([0.2, 0, 0, 0, 0, 0, 0.2], 0.0),
        ([0, 0, 0, 0, 0, 0, 0], 0.0),  # empty set
    ],
)
def test_centroid_hand_values(heights: list[float], expected: float) -> None:
    assert_allclose(centroid_of_clipped_triangles(heights), expected, rtol=1e-14, atol=1e-15)


def test_centroid_scales_with_spacing_and_batches() -> None:
    heights = np.random.default_rng(5).uniform(0.0, 1.0, size=(8, 3, 7))
    unit = centroid_of_clipped_triangles(heights)
    assert unit.shape == (8, 3)
    assert_allclose(centroid_of_clipped_triangles(heights, 0.04), 0.04 * unit, rtol=1e-13)
    for index in np.ndindex(8, 3):
        assert_allclose(centroid_of_clipped_triangles(heights[index]), unit[index], rtol=0, atol=0)


def test_centroid_against_scikit_fuzzy_on_a_grid_holding_every_kink() -> None:
    skfuzzy = pytest.importorskip("skfuzzy")
    rng = np.random.default_rng(2024)
    spacing = 1.0
    grid = np.arange(-4.0 * 64, 4.0 * 64 + 1) / 64.0  # step 1/64: all kinks at multiples of 1/32
    for _ in range(60):
        heights = rng.integers(0, 17, size=7) / 16.0
        heights[rng.integers(0, 7)] = max(heights.max(), 1.0 / 16.0)  # never empty
        assert np.all(np.isin(kinks(heights, spacing), grid))
        expected = skfuzzy.defuzz(grid, union_membership(grid, heights, spacing), "centroid")
        assert_allclose(centroid_of_clipped_triangles(heights, spacing), expected, rtol=1e-9, atol=1e-12)


def test_centroid_against_quadrature_with_breakpoints() -> None:
    rng = np.random.default_rng(17)
    spacing = 0.3
    for n in (1, 3, 7, 9):
        for _ in range(10):
            heights = rng.uniform(0.0, 1.0, size=n) * (rng.uniform(size=n) < 0.7)
            if not np.any(heights):
                heights[0] = 0.4
            half_width = (n + 1) / 2 * spacing
            points = kinks(heights, spacing)

            def integral(weight):
                value, _ = scipy.integrate.quad(
                    lambda t: weight(t) * union_membership(t, heights, spacing),
                    -half_width, half_width, points=points[np.abs(points) < half_width],
                    limit=400, epsabs=1e-14, epsrel=1e-13,
                )
                return value

            expected = integral(lambda t: t) / integral(lambda t: 1.0)
            assert_allclose(centroid_of_clipped_triangles(heights, spacing), expected, rtol=1e-9, atol=1e-12)


def test_centroid_against_dense_trapezoid_integration() -> None:
    rng = np.random.default_rng(99)
    grid = np.linspace(-4.0, 4.0, 400_001)
    for _ in range(10):
        heights = rng.uniform(0.0, 1.0, size=7)
        mu = union_membership(grid, heights, 1.0)
        expected = np.trapezoid(mu * grid, grid) / np.trapezoid(mu, grid)
        assert_allclose(centroid_of_clipped_triangles(heights), expected, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(
    ("heights", "spacing", "match"),
    [
        (np.zeros(6), 1.0, "odd number"),
        ([0.0, 1.2, 0.0], 1.0, r"within \[0, 1\]"),
        ([0.0, -0.1, 0.0], 1.0, r"within \[0, 1\]"),
        ([0.0, math.nan, 0.0], 1.0, "finite"),
        ([0.0, 1.0, 0.0], 0.0, "spacing"),
    ],
)
def test_centroid_rejects_bad_input(heights, spacing: float, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        centroid_of_clipped_triangles(heights, spacing)


# ----------------------------------------------------------------------------------------------
# Symmetries


def test_rear_wheel_response_is_odd_when_the_others_are_on_target() -> None:
    for x in np.linspace(-3.0, 3.0, 25):
        plus = infer_torque_changes(side_speeds(x, 0.0, 0.0), np.zeros(6), PARAMS).torque_changes_nm
        minus = infer_torque_changes(side_speeds(-x, 0.0, 0.0), np.zeros(6), PARAMS).torque_changes_nm
        assert_allclose(plus, -minus, atol=1e-15)
        assert_allclose(plus[1:], 0.0, atol=1e-15)


def test_middle_wheel_response_is_odd_within_omega_0() -> None:
    # Depends on reading the printed "S" (NG2, ZR3) as PS, mirror of NS in (PS2, ZR3).
    for x in np.linspace(-1.0, 1.0, 17):
        plus = infer_torque_changes(side_speeds(0.0, x, 0.0), np.zeros(6), PARAMS).torque_changes_nm
        minus = infer_torque_changes(side_speeds(0.0, -x, 0.0), np.zeros(6), PARAMS).torque_changes_nm
        assert_allclose(plus, -minus, atol=1e-15)
        assert_allclose(plus[[0, 2, 3, 4, 5]], 0.0, atol=1e-15)
        assert plus[1] * x <= 0.0  # too fast -> less torque, too slow -> more


def test_swapping_sides_swaps_outputs_and_sides_are_independent() -> None:
    rng = np.random.default_rng(8)
    desired = rng.uniform(-0.5, 0.8, size=(40, 6))
    measured = desired + rng.uniform(-3.0, 3.0, size=(40, 6)) * PARAMS.omega_0_rad_s
    swap = [3, 4, 5, 0, 1, 2]
    changes = infer_torque_changes(measured, desired, PARAMS).torque_changes_nm
    swapped = infer_torque_changes(measured[:, swap], desired[:, swap], PARAMS).torque_changes_nm
    assert_allclose(swapped, changes[:, swap], atol=0.0)
    scrambled = measured.copy()
    scrambled[:, 3:] = rng.uniform(-1.0, 1.0, size=(40, 3))
    again = infer_torque_changes(scrambled, desired, PARAMS).torque_changes_nm
    assert_allclose(again[:, :3], changes[:, :3], atol=0.0)


def test_batch_inference_matches_single_inference() -> None:
    rng = np.random.default_rng(4)
    measured = rng.uniform(-1.0, 1.0, size=(3, 4, 6))
    batch = infer_torque_changes(measured, 0.2, PARAMS)
    assert batch.torque_changes_nm.shape == (3, 4, 6)
    assert batch.command_heights.shape == (3, 4, 6, 7)
    for index in np.ndindex(3, 4):
        single = infer_torque_changes(measured[index], np.full(6, 0.2), PARAMS)
        assert_allclose(batch.torque_changes_nm[index], single.torque_changes_nm, atol=0.0)


# ----------------------------------------------------------------------------------------------
# The controller


def measurements(speeds: np.ndarray, desired: float = 0.0) -> WheelMeasurements:
    return WheelMeasurements(wheel_speeds_rad_s=speeds, desired_speeds_rad_s=np.full(6, desired))


@pytest.mark.parametrize("wheel", range(6))
@pytest.mark.parametrize("x", [0.5, 1.5, 2.5])
def test_torque_falls_for_a_fast_wheel_and_rises_for_a_slow_one(wheel: int, x: float) -> None:
    initial = np.full(6, 0.3)
    for sign in (1.0, -1.0):
        controller = FuzzyTractionController(PARAMS)
        controller.reset(initial)
        speeds = np.full(6, 0.4)
        speeds[wheel] += sign * x * PARAMS.omega_0_rad_s
        torques = controller.step(measurements(speeds, desired=0.4), 0.05)
        if sign > 0:
            assert torques[wheel] < initial[wheel] - 0.1 * PARAMS.tau_0_nm
        else:
            assert torques[wheel] > initial[wheel] + 0.1 * PARAMS.tau_0_nm


def test_bumpless_reset_on_target_keeps_the_torques() -> None:
    controller = FuzzyTractionController(PARAMS)
    initial = np.array([0.1, -0.2, 0.35, 0.0, 0.5, -0.6])
    controller.reset(initial)
    out = controller.step(measurements(np.full(6, 0.4), desired=0.4), 0.05)
    assert_allclose(out, initial, atol=0.0)


def test_bumpless_reset_continues_with_one_change() -> None:
    controller = FuzzyTractionController(PARAMS)
    for _ in range(5):
        controller.step(measurements(np.full(6, 0.9), desired=0.4), 0.05)
    initial = np.array([0.1, -0.2, 0.35, 0.0, 0.5, -0.6])
    controller.reset(initial)
    speeds = np.array([0.3, 0.45, 0.8, 0.4, 0.0, 0.5])
    out = controller.step(measurements(speeds, desired=0.4), 0.05)
    expected = initial + infer_torque_changes(speeds, 0.4, PARAMS).torque_changes_nm
    assert_allclose(out, expected, atol=1e-15)
    assert np.all(np.abs(out - initial) <= 3.0 * PARAMS.tau_0_nm + 1e-15)
    assert controller.last_inference is not None


def test_torques_saturate() -> None:
    controller = FuzzyTractionController(FuzzyParams(tau_0_nm=0.05, omega_0_rad_s=0.1, max_torque_nm=0.7))
    speeds = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])  # right side stalled, left side racing
    for _ in range(40):
        out = controller.step(measurements(speeds, desired=0.5), 0.05)
    assert_allclose(out, [0.7, 0.7, 0.7, -0.7, -0.7, -0.7], atol=0.0)
    controller.reset([2.0, -2.0, 0.1, 0.0, 0.0, 0.0])
    assert_allclose(controller.torques_nm, [0.7, -0.7, 0.1, 0.0, 0.0, 0.0], atol=0.0)


def test_closed_loop_settles_near_the_desired_speeds() -> None:
    # Six first-order wheels with different gains, T d(omega)/dt = g tau - omega; 20 Hz control.
    gains = np.array([2.0, 1.5, 3.0, 2.5, 1.0, 2.0])
    params = FuzzyParams(tau_0_nm=0.01, omega_0_rad_s=0.1)
    controller = FuzzyTractionController(params)
    dt, time_constant, desired = 0.05, 0.3, 0.5
    decay = math.exp(-dt / time_constant)
    omega = np.zeros(6)
    history = []
    for _ in range(400):
        tau = controller.step(measurements(omega, desired=desired), dt)
        omega = omega * decay + gains * tau * (1.0 - decay)
        history.append(omega.copy())
    tail = np.array(history[-100:])
    assert np.all(np.abs(tail - desired) < params.omega_0_rad_s)
    assert_allclose(tail.mean(axis=0), desired, atol=0.3 * params.omega_0_rad_s)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tau_0_nm": 0.0}, "tau_0_nm must be finite and > 0"),
        ({"omega_0_rad_s": -1.0}, "omega_0_rad_s must be finite and > 0"),
        ({"max_torque_nm": math.inf}, "max_torque_nm must be finite"),
        ({"tau_0_nm": 1.0, "max_torque_nm": 0.5}, "must not exceed"),
        ({"tau_0_nm": "0.1"}, "real number"),
    ],
)
def test_invalid_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        FuzzyParams(**kwargs)


def test_invalid_rules_and_inputs() -> None:
    with pytest.raises(ControllerError, match="condition"):
        FuzzyRule(conditions=(("middle", "NG"),), commands=(("rear", "Z"),))
    with pytest.raises(ControllerError, match="at most once"):
        FuzzyRule(conditions=(("rear", "ZR"),), commands=(("rear", "Z"), ("rear", "P")))
    with pytest.raises(ControllerError, match=r"shape \(\.\.\., 3, 5\)"):
        command_heights(np.zeros((2, 5)))
    with pytest.raises(ControllerError, match="finite"):
        infer_torque_changes(np.array([0, 0, 0, 0, 0, math.nan]), 0.0, PARAMS)
    with pytest.raises(ControllerError, match=r"shape \(\.\.\., 6\)"):
        infer_torque_changes(np.zeros(5), 0.0, PARAMS)
    with pytest.raises(ControllerError, match="WheelMeasurements"):
        FuzzyTractionController().step(np.zeros(6), 0.05)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------------------------
# Batches and per-rover parameters


def heights_oracle(memberships: np.ndarray, rules: tuple[FuzzyRule, ...]) -> np.ndarray:
    """Eq. 4-6 rule by rule: V[wheel, command] = max over the rules commanding it of min over their conditions."""
    heights = np.zeros((3, 7))
    for rule in rules:
        strength = min(memberships[SIDE_WHEELS.index(w), MEASUREMENT_SET_NAMES.index(s)] for w, s in rule.conditions)
        for wheel, command in rule.commands:
            k = (SIDE_WHEELS.index(wheel), COMMAND_SET_NAMES.index(command))
            heights[k] = max(heights[k], strength)
    return heights


SIDE_WHEELS = ("rear", "middle", "front")


def random_rules(rng: np.random.Generator, count: int) -> tuple[FuzzyRule, ...]:
    rules = []
    for _ in range(count):
        wheels = rng.permutation(SIDE_WHEELS)
        conditions = tuple(
            (str(w), str(rng.choice(MEASUREMENT_SET_NAMES))) for w in wheels[: rng.integers(1, 4)]
        )
        commanded = rng.permutation(SIDE_WHEELS)[: rng.integers(1, 4)]
        commands = tuple((str(w), str(rng.choice(COMMAND_SET_NAMES))) for w in commanded)
        rules.append(FuzzyRule(conditions=conditions, commands=commands))
    return tuple(rules)


@pytest.mark.parametrize("rule_count", [1, 7, 40])
def test_command_heights_of_random_rule_sets_against_rule_by_rule_oracle(rule_count: int) -> None:
    rng = np.random.default_rng(rule_count)
    for _ in range(5):
        rules = random_rules(rng, rule_count)
        memberships = rng.uniform(0.0, 1.0, size=(4, 2, 3, 5)) * (rng.uniform(size=(4, 2, 3, 5)) < 0.7)
        heights = command_heights(memberships, rules)
        assert heights.shape == (4, 2, 3, 7)
        for index in np.ndindex(4, 2):
            assert_allclose(heights[index], heights_oracle(memberships[index], rules), atol=0.0)
    assert_allclose(command_heights(memberships[0, 0], THESIS_RULES),
                    heights_oracle(memberships[0, 0], THESIS_RULES), atol=0.0)


def test_inference_of_an_empty_batch() -> None:
    inference = infer_torque_changes(np.zeros((0, 6)), np.zeros((0, 6)), PARAMS)
    assert inference.torque_changes_nm.shape == (0, 6)
    assert inference.command_heights.shape == (0, 6, 7)


def test_per_wheel_spacings_equal_scalar_spacings_wheel_by_wheel() -> None:
    rng = np.random.default_rng(12)
    tau_0 = np.array([0.01, 0.02, 0.03, 0.04, 0.05, 0.06])
    omega_0 = np.array([0.05, 0.1, 0.2, 0.1, 0.05, 0.4])
    params = FuzzyParams(tau_0_nm=tau_0, omega_0_rad_s=omega_0)
    desired = rng.uniform(-0.5, 0.8, size=(30, 6))
    measured = desired + rng.uniform(-3.0, 3.0, size=(30, 6)) * omega_0
    batch = infer_torque_changes(measured, desired, params)
    x = (measured - desired) / omega_0
    assert_allclose(batch.normalised_errors, x, atol=0.0)
    for j in range(6):
        # The same normalised errors with omega_0 = 1, and wheel j's tau_0.
        single = infer_torque_changes(x, np.zeros(6), FuzzyParams(tau_0_nm=tau_0[j], omega_0_rad_s=1.0))
        assert_allclose(batch.torque_changes_nm[:, j], single.torque_changes_nm[:, j], rtol=0.0, atol=0.0)


def test_batch_controller_with_per_rover_limits_saturates_each_rover_at_its_own_limit() -> None:
    limits = np.array([[0.2], [0.5], [0.7]])
    controller = FuzzyTractionController(FuzzyParams(tau_0_nm=0.05, omega_0_rad_s=0.1, max_torque_nm=limits))
    speeds = np.tile([0.0, 0.0, 0.0, 1.0, 1.0, 1.0], (3, 1))  # right sides stalled, left sides racing
    for _ in range(40):
        out = controller.step(WheelMeasurements(speeds, np.full((3, 6), 0.5)), 0.05)
    assert_allclose(out, limits * np.array([1, 1, 1, -1, -1, -1]), atol=0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tau_0_nm": np.array([[0.01], [0.0]])}, "tau_0_nm must be finite and > 0"),
        ({"omega_0_rad_s": np.array([[0.1], [math.nan]])}, "omega_0_rad_s must be finite"),
        ({"tau_0_nm": np.array([[0.01], [0.6]]), "max_torque_nm": 0.5}, r"\(an array of shape \(2, 1\) from 0.01 "
                                                                          r"to 0.6\) must not exceed"),
        ({"tau_0_nm": np.full((2, 1), 0.01), "max_torque_nm": np.full((3, 6), 0.5)}, "must broadcast together"),
        ({"omega_0_rad_s": np.ones(5)}, r"got shape \(5,\)"),
    ],
)
def test_invalid_array_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ControllerError, match=match):
        FuzzyParams(**kwargs)
