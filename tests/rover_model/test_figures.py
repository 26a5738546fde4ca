"""Tests of the section 4.3 torque sweeps (thesis figures 4-2, 4-4, 4-6) and the ``statics_figures`` command."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import GeometryError, StaticsError
from rover_model.figures import (COM_PLACEMENTS, FRONT_SLOPE_ANGLE_RAD, MOTOR_TORQUE_LIMIT_NM,
                                 SLOPE_MIDDLE_TORQUE_NM, STEP_HEIGHT_M, figure_curves, flat_ground_case,
                                 flat_ground_side, front_slope_case, front_slope_side, main, middle_step_case,
                                 middle_step_side, side_load, thesis_figures, torque_sweep)
from rover_model.geometry import preset
from rover_model.mass import MassDistribution
from rover_model.planar import WheelState, lever_arms_m, planar_response
from rover_model.units import STANDARD_GRAVITY_M_S2, inch_to_m

REPO_ROOT = Path(__file__).resolve().parents[2]
GEOMETRY = preset("fsrl")
R = GEOMETRY.wheel_radius_m
HALF_WEIGHT_N = GEOMETRY.total_mass_kg * STANDARD_GRAVITY_M_S2 / 2.0
MU_S, MU_D = 0.6, 0.5
POINTS = 401                       # 0.5 oz-in steps over +-100 oz-in
#: thesis 4.3.4 (flat ground): sign of dN_i / dtau_k for k = rear, middle, front.
FLAT_TRENDS = {0: [1, -1, -1], 1: [1, 1, -1], 2: [1, 1, -1]}


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@pytest.fixture(scope="module")
def figures():
    flat, step, slope = thesis_figures(GEOMETRY, points=POINTS, mu_static=MU_S, mu_dynamic=MU_D)
    return {"flat": flat, "middle_step": step, "front_slope": slope}


def dense_stick_oracle(case, torques_nm, weight_at_com=True):
    """[Fx, N1, N2, N3] with every wheel sticking, from the four balances solved densely (numpy.linalg.solve).

    The weight ``-force_z_n`` is applied at the centre of mass itself (no body moment), the body force Fx at
    the rocker pivot: an independent statement of the load convention.
    """
    side = case.side
    t, n = side.tangents, side.normals
    q = side.bogie_pivot_m
    rel = side.contact_points_m - q
    pr = side.rocker_pivot_m - q
    com = case.load.center_of_mass_m - q
    fz = case.load.force_z_n
    out = []
    for tau in np.atleast_2d(torques_nm):
        traction = tau / side.wheel_radius_m
        ft = traction[:, None] * t                     # traction forces on the wheels (3, 2)
        a = np.zeros((4, 4))
        b = np.zeros(4)
        a[0, 0], a[0, 1:] = 1.0, n[:, 0]               # x: Fx + sum(N n_x) = -sum(T t_x)
        b[0] = -ft[:, 0].sum()
        a[1, 1:] = n[:, 1]                             # z: sum(N n_z) = -Fz - sum(T t_z)
        b[1] = -fz - ft[:, 1].sum()
        a[2, 0] = -pr[1]                               # rocker about q: rear wheel, Fx at the pivot, weight at com
        a[2, 1] = _cross(rel[0], n[0])
        b[2] = -_cross(rel[0], ft[0]) - com[0] * fz
        a[3, 2] = _cross(rel[1], n[1])                 # bogie about q
        a[3, 3] = _cross(rel[2], n[2])
        b[3] = -_cross(rel[1], ft[1]) - _cross(rel[2], ft[2])
        out.append(np.linalg.solve(a, b))
    return np.array(out)


def slopes(sweep, base_nm=0.0):
    """dN/dtau (N per N m) in the sticking run around ``base_nm``, from a straight-line fit."""
    ok = sweep.all_stick
    base = int(np.argmin(np.abs(sweep.swept_torque_nm - base_nm)))
    assert ok[base]
    lo = hi = base
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(ok) - 1 and ok[hi + 1]:
        hi += 1
    idx = np.arange(lo, hi + 1)
    assert idx.size >= 5
    fit = np.polyfit(sweep.swept_torque_nm[idx], sweep.normal_forces_n[idx], 1)
    return fit[0], idx


# ---------------------------------------------------------------------------------------------------- postures
def test_flat_side_is_the_nominal_layout_on_the_ground():
    side = flat_ground_side(GEOMETRY)
    nom = GEOMETRY.nominal
    assert_allclose(side.contact_points_m, [[nom.rear_axle_m[0], 0.0], [0.0, 0.0], [nom.front_axle_m[0], 0.0]],
                    atol=1e-15)
    assert_allclose(side.bogie_pivot_m, np.array(nom.bogie_pivot_m) + [0.0, R], atol=1e-15)
    assert_allclose(side.rocker_pivot_m, np.array(nom.rocker_pivot_m) + [0.0, R], atol=1e-15)
    assert_allclose(side.contact_angles_rad, 0.0, atol=0.0)


@pytest.mark.parametrize("height_in", [0.5, 1.5, 3.0, 3.5])
def test_step_posture_keeps_the_links_rigid_and_the_wheels_on_their_levels(height_in):
    h = inch_to_m(height_in)
    flat = flat_ground_side(GEOMETRY)
    step = middle_step_side(GEOMETRY, h)
    centres = step.contact_points_m + [0.0, R]          # contact angles are zero: centres straight above
    assert_allclose(step.contact_angles_rad, 0.0, atol=0.0)
    assert_allclose(step.contact_points_m[:, 1], [0.0, h, 0.0], atol=1e-14)
    flat_c = flat.contact_points_m + [0.0, R]
    pairs_flat = {"rear-q": (flat_c[0], flat.bogie_pivot_m), "rear-pr": (flat_c[0], flat.rocker_pivot_m),
                  "q-pr": (flat.bogie_pivot_m, flat.rocker_pivot_m), "mid-q": (flat_c[1], flat.bogie_pivot_m),
                  "front-q": (flat_c[2], flat.bogie_pivot_m), "mid-front": (flat_c[1], flat_c[2])}
    pairs_step = {"rear-q": (centres[0], step.bogie_pivot_m), "rear-pr": (centres[0], step.rocker_pivot_m),
                  "q-pr": (step.bogie_pivot_m, step.rocker_pivot_m), "mid-q": (centres[1], step.bogie_pivot_m),
                  "front-q": (centres[2], step.bogie_pivot_m), "mid-front": (centres[1], centres[2])}
    for name, (a, b) in pairs_flat.items():
        c, d = pairs_step[name]
        assert_allclose(np.linalg.norm(c - d), np.linalg.norm(a - b), rtol=1e-12, err_msg=name)
    # Rigid motions, not mirror images: the links keep their orientation.
    assert np.sign(_cross(flat.bogie_pivot_m - flat_c[1], flat_c[2] - flat_c[1])) == \
        np.sign(_cross(step.bogie_pivot_m - centres[1], centres[2] - centres[1]))
    assert np.sign(_cross(flat.rocker_pivot_m - flat_c[0], flat.bogie_pivot_m - flat_c[0])) == \
        np.sign(_cross(step.rocker_pivot_m - centres[0], step.bogie_pivot_m - centres[0]))
    # Middle wheel on the step; front below it, ahead, at the rear wheel's altitude.
    assert centres[0, 0] < centres[1, 0] < centres[2, 0]
    bogie_turn = math.atan2(centres[2, 1] - centres[1, 1], centres[2, 0] - centres[1, 0])
    assert_allclose(bogie_turn, -math.asin(h / GEOMETRY.bogie_wheelbase_m), rtol=1e-12)


@pytest.mark.parametrize("height_m, match", [(0.2, "wheelbase"), (0.12, "limit"), (0.0, "> 0"),
                                             (float("nan"), "finite")])
def test_impossible_steps_are_rejected(height_m, match):
    with pytest.raises((GeometryError, StaticsError), match=match):
        middle_step_side(GEOMETRY, height_m)


def test_front_slope_side_has_equal_centre_altitudes_and_a_70_degree_front_contact():
    side = front_slope_side(GEOMETRY)
    assert_allclose(side.contact_angles_rad, [0.0, 0.0, math.radians(70.0)], atol=1e-15)
    centres = side.contact_points_m + R * side.normals
    assert_allclose(centres[:, 1], R, atol=1e-15)
    assert_allclose(centres[:, 0], flat_ground_side(GEOMETRY).contact_points_m[:, 0], atol=1e-15)
    # The front contact is ahead of and below the axle, on the rising face.
    assert side.contact_points_m[2, 0] > centres[2, 0] and side.contact_points_m[2, 1] > 0.0
    with pytest.raises(StaticsError, match="pi/2"):
        front_slope_side(GEOMETRY, math.radians(95.0))


# ---------------------------------------------------------------------------------------------------- load
def test_load_is_half_the_weight_at_the_rocker_pivot_with_the_com_moment():
    load = side_load(GEOMETRY)
    assert_allclose(load.force_z_n, -HALF_WEIGHT_N, rtol=1e-15)
    assert_allclose(load.force_z_n, -5.3 * 9.80665 / 2, rtol=1e-15)
    assert load.moment_y_nm == 0.0
    pre = side_load(GEOMETRY, com="preset")
    com = GEOMETRY.flat_ground_com_m()
    assert_allclose(pre.center_of_mass_m, [com[0], com[2] + R], atol=1e-15)
    # Centre of mass ahead of the pivot: nose-down (positive) moment, weight times the lever arm.
    arm = com[0] - GEOMETRY.nominal.rocker_pivot_m[0]
    assert arm > 0
    assert_allclose(pre.moment_y_nm, HALF_WEIGHT_N * arm, rtol=1e-13)
    with pytest.raises(StaticsError, match="com must be one of"):
        side_load(GEOMETRY, com="body")
    with pytest.raises(StaticsError, match="ground must be one of"):
        side_load(GEOMETRY, ground="ditch")


@pytest.mark.parametrize("height_in", [1.0, 3.0])
def test_preset_com_on_the_step_turns_with_the_body(height_in):
    # Only a body mass: the centre of mass is the pivot plus the body's offset turned by the rocker rotation.
    offset = np.array([0.05, 0.0, 0.03])
    geometry = GEOMETRY.with_mass(MassDistribution(body_mass_kg=4.0, body_com_m=tuple(offset)))
    h = inch_to_m(height_in)
    flat, step = flat_ground_side(geometry), middle_step_side(geometry, h)
    turn = (math.atan2(*(step.rocker_pivot_m - step.bogie_pivot_m)[::-1])
            - math.atan2(*(flat.rocker_pivot_m - flat.bogie_pivot_m)[::-1]))
    c, s = math.cos(turn), math.sin(turn)
    expected = step.rocker_pivot_m + [c * offset[0] - s * offset[2], s * offset[0] + c * offset[2]]
    load = side_load(geometry, ground="middle_step", step_height_m=h, com="preset")
    assert_allclose(load.center_of_mass_m, expected, atol=1e-14)
    assert_allclose(load.moment_y_nm, 4.0 * STANDARD_GRAVITY_M_S2 / 2 * (expected[0] - step.rocker_pivot_m[0]),
                    rtol=1e-12)


# ---------------------------------------------------------------------------------------------------- 4.3.1
def test_flat_ground_load_split_is_60_30_10_with_the_com_on_the_rocker_pivot(figures):
    # fsrl: rocker pivot midway between rear and middle axles, bogie pivot a quarter of the bogie ahead of the
    # middle axle, so a load at the pivot splits 0.75/1.25 = 0.6 onto the rear, 0.4 x (0.75, 0.25) onto the bogie.
    case = figures["flat"].case
    res = planar_response(case.side, np.zeros(3), case.load.force_z_n, case.load.moment_y_nm,
                          mu_static=MU_S, mu_dynamic=MU_D)
    assert_allclose(res.normal_forces_n / HALF_WEIGHT_N, [0.6, 0.3, 0.1], atol=1e-12)
    for sweep in figures["flat"].sweeps:
        mid = POINTS // 2
        assert sweep.swept_torque_nm[mid] == 0.0
        assert_allclose(sweep.normal_forces_n[mid] / HALF_WEIGHT_N, [0.6, 0.3, 0.1], atol=1e-12)


def test_preset_com_above_the_middle_axle_shares_front_and_rear_equally():
    case = flat_ground_case(GEOMETRY, com="preset")
    res = planar_response(case.side, np.zeros(3), case.load.force_z_n, case.load.moment_y_nm,
                          mu_static=MU_S, mu_dynamic=MU_D)
    # The preset's centre of mass is 0.075 mm behind the middle axle: front and rear differ by 0.015 N.
    n1, n2, n3 = res.normal_forces_n
    xc = case.load.center_of_mass_m[0]
    s = GEOMETRY.bogie_wheelbase_m
    assert_allclose(n1 - n3, -HALF_WEIGHT_N * xc / s, rtol=1e-9)
    assert_allclose(n1, n3, atol=0.02)


@pytest.mark.parametrize("wheel", [0, 1, 2])
def test_flat_ground_influences_follow_the_thesis(figures, wheel):
    k, _ = slopes(figures["flat"].sweeps[wheel])
    assert np.all(np.sign(k) == FLAT_TRENDS[wheel]), k


@pytest.mark.parametrize("name", ["flat", "middle_step", "front_slope"])
@pytest.mark.parametrize("wheel", [0, 1, 2])
def test_curves_are_linear_and_exact_while_every_wheel_sticks(figures, name, wheel):
    curves = figures[name]
    sweep = curves.sweeps[wheel]
    base = curves.case.base_torques_nm[wheel]
    _, idx = slopes(sweep, base)
    n = sweep.normal_forces_n[idx]
    # Linear: constant first differences on the uniform grid.
    assert_allclose(np.diff(n, 2, axis=0), 0.0, atol=1e-9)
    # Exact: the dense solve of the four balances with the weight at the centre of mass.
    oracle = dense_stick_oracle(curves.case, sweep.torques_nm[idx])
    assert_allclose(n, oracle[:, 1:], atol=1e-9)
    assert_allclose(sweep.body_force_x_n[idx], oracle[:, 0], atol=1e-9)
    assert_allclose(sweep.traction_forces_n[idx], sweep.torques_nm[idx] / R, atol=1e-12)


@pytest.mark.parametrize("sign, state", [(1, WheelState.SLIP_FORWARD), (-1, WheelState.SLIP_BACKWARD)])
def test_front_wheel_slip_gives_the_plateau_of_figure_4_2(figures, sign, state):
    curves = figures["flat"]
    sweep = curves.sweeps[2]
    tau = sweep.swept_torque_nm
    slipping = sweep.wheel_states[:, 2] == state
    # The plateau: past the slip onset, nothing changes with the front torque; T3 = +-mu_d N3.
    beyond = np.flatnonzero(slipping & (np.sign(tau) == sign))
    assert beyond.size > 50
    assert np.all(sweep.wheel_states[beyond][:, :2] == WheelState.STICK)
    assert_allclose(np.ptp(sweep.normal_forces_n[beyond], axis=0), 0.0, atol=1e-9)
    assert_allclose(sweep.traction_forces_n[beyond, 2], sign * MU_D * sweep.normal_forces_n[beyond, 2],
                    atol=1e-12)
    # Onset where the sticking solution reaches the static limit: |tau| / r = mu_s N3(tau), N3 = a + b tau.
    a, b = dense_stick_oracle(curves.case, [[0, 0, 0.0], [0, 0, 1.0]])[:, 3]
    b = b - a
    onset = sign * MU_S * R * a / (1.0 - sign * MU_S * R * b)
    first = beyond[0] if sign > 0 else beyond[-1]
    step = tau[1] - tau[0]
    assert 0.0 <= sign * (tau[first] - onset) <= step + 1e-12
    assert np.all(sweep.all_stick[(np.sign(tau) * sign >= 0) & (np.abs(tau) < abs(onset) - 1e-12)])


# ---------------------------------------------------------------------------------------------------- 4.3.2
@pytest.mark.parametrize("com", COM_PLACEMENTS)
@pytest.mark.parametrize("height_in", [1.0, 2.0, 3.0])
def test_rear_wheel_carries_more_with_the_middle_wheel_on_a_step(com, height_in):
    flat = flat_ground_case(GEOMETRY, com=com)
    step = middle_step_case(GEOMETRY, step_height_m=inch_to_m(height_in), com=com)
    n = [planar_response(c.side, np.zeros(3), c.load.force_z_n, c.load.moment_y_nm, mu_static=MU_S,
                         mu_dynamic=MU_D).normal_forces_n for c in (flat, step)]
    assert n[1][0] > n[0][0] + 1.0
    assert_allclose(n[1].sum(), HALF_WEIGHT_N, rtol=1e-12)     # level contacts: normals carry the weight


@pytest.mark.parametrize("wheel", [0, 1, 2])
def test_step_influences_have_the_flat_ground_signs(figures, wheel):
    k, _ = slopes(figures["middle_step"].sweeps[wheel])
    assert np.all(np.sign(k) == FLAT_TRENDS[wheel]), k


# ---------------------------------------------------------------------------------------------------- 4.3.3
def test_bogie_cannot_hold_by_itself_on_the_70_degree_slope():
    # Both bogie normal forces turn the bogie the same way about its pivot (they do not meet in the stability
    # region of figure 4-5); on flat ground they turn it opposite ways.
    def bogie_arms(side):
        rel = side.contact_points_m - side.bogie_pivot_m
        return _cross(rel[1:], side.normals[1:])

    assert np.prod(np.sign(bogie_arms(flat_ground_side(GEOMETRY)))) < 0
    assert np.prod(np.sign(bogie_arms(front_slope_side(GEOMETRY)))) > 0
    assert all(abs(d) > 1e-3 for d in lever_arms_m(front_slope_side(GEOMETRY)))
    # Without the middle torque the front wheel cannot stay on the slope; with 30 oz-in all three touch.
    for tau2, lifted in ((0.0, True), (SLOPE_MIDDLE_TORQUE_NM, False)):
        case = front_slope_case(GEOMETRY, middle_torque_nm=tau2)
        res = planar_response(case.side, case.base_torques_nm, case.load.force_z_n, case.load.moment_y_nm,
                              mu_static=MU_S, mu_dynamic=MU_D)
        assert res.consistent
        assert (res.wheel_states[2] == WheelState.LIFTED) == lifted
        if not lifted:
            assert np.all(res.normal_forces_n > 1.0)


def test_front_wheel_influence_is_reversed_on_the_70_degree_slope(figures):
    flat, _ = slopes(figures["flat"].sweeps[2])
    slope, _ = slopes(figures["front_slope"].sweeps[2])
    assert np.all(np.sign(slope) == -np.sign(flat)), (flat, slope)
    assert np.all(np.sign(slope) == [-1, -1, 1])


def test_rear_wheel_influence_on_the_middle_wheel_is_accentuated_on_the_slope(figures):
    flat, _ = slopes(figures["flat"].sweeps[0])
    slope, _ = slopes(figures["front_slope"].sweeps[0])
    assert slope[1] < flat[1] < 0.0


def test_middle_torque_of_figure_4_6_is_held_in_the_other_panels(figures):
    curves = figures["front_slope"]
    assert_allclose(SLOPE_MIDDLE_TORQUE_NM, 30.0 * 7.0615518142e-3, rtol=1e-10)
    for sweep in curves.sweeps:
        k = sweep.swept_wheel
        assert_allclose(sweep.swept_torque_nm[[0, -1]], [-MOTOR_TORQUE_LIMIT_NM, MOTOR_TORQUE_LIMIT_NM],
                        rtol=1e-15)
        held = [j for j in range(3) if j != k]
        assert_allclose(sweep.torques_nm[:, held], np.broadcast_to(curves.case.base_torques_nm[held],
                                                                   (POINTS, 2)), atol=0.0)
        assert_allclose(sweep.torques_nm[:, k], sweep.swept_torque_nm, atol=0.0)


# ---------------------------------------------------------------------------------------------------- balances
@pytest.mark.parametrize("name", ["flat", "middle_step", "front_slope"])
def test_contact_forces_balance_the_load(figures, name):
    curves = figures[name]
    side, load = curves.case.side, curves.case.load
    for sweep in curves.sweeps:
        ok = sweep.consistent
        assert ok.mean() > 0.75
        f = (sweep.traction_forces_n[..., None] * side.tangents + sweep.normal_forces_n[..., None] * side.normals)
        # Vertical: normal-force and traction components carry half the weight.
        assert_allclose(f[ok, :, 1].sum(axis=1) + load.force_z_n, 0.0, atol=1e-9)
        # Horizontal: the body holds the side with body_force_x_n.
        assert_allclose(f[ok, :, 0].sum(axis=1) + sweep.body_force_x_n[ok], 0.0, atol=1e-9)
        # Both links balanced about the bogie pivot while every wheel touches.
        touching = ok & np.all(sweep.wheel_states != WheelState.LIFTED, axis=1)
        rel = side.contact_points_m - side.bogie_pivot_m
        moments = _cross(rel, f)                                            # (P, 3)
        pr = side.rocker_pivot_m - side.bogie_pivot_m
        com = load.center_of_mass_m - side.bogie_pivot_m
        rocker = moments[:, 0] + com[0] * load.force_z_n - pr[1] * sweep.body_force_x_n
        assert_allclose(rocker[touching], 0.0, atol=1e-9)
        assert_allclose(moments[touching, 1] + moments[touching, 2], 0.0, atol=1e-9)
        # Friction: sticking wheels inside the static cone, slipping ones on the kinetic one.
        st = sweep.wheel_states[ok]
        t, n = sweep.traction_forces_n[ok], sweep.normal_forces_n[ok]
        assert np.all(np.abs(t[st == WheelState.STICK]) <= MU_S * n[st == WheelState.STICK] + 1e-9)
        slip = (st == WheelState.SLIP_FORWARD) | (st == WheelState.SLIP_BACKWARD)
        assert_allclose(np.abs(t[slip]), MU_D * n[slip], atol=1e-9)
        assert np.all(n >= -1e-9)


def test_friction_coefficients_are_options():
    case = flat_ground_case(GEOMETRY)
    low = torque_sweep(case, 2, points=201, mu_static=0.3, mu_dynamic=0.3)
    high = torque_sweep(case, 2, points=201, mu_static=0.9, mu_dynamic=0.8)
    assert high.all_stick.sum() > low.all_stick.sum()
    with pytest.raises(ValueError):
        low.normal_forces_n[0, 0] = 1.0
    plateau = low.wheel_states[:, 2] == WheelState.SLIP_FORWARD
    assert_allclose(low.traction_forces_n[plateau, 2], 0.3 * low.normal_forces_n[plateau, 2], atol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(wheel=3), "wheel must be"), (dict(wheel=True), "wheel must be"), (dict(points=1), "points"),
    (dict(mu_static=0.4, mu_dynamic=0.5), "must not exceed"), (dict(mu_static=-0.1, mu_dynamic=-0.2), ">= 0"),
    (dict(torque_limit_nm=0.0), "> 0"), (dict(torque_limit_nm=float("inf")), "finite")])
def test_sweep_arguments_are_validated(kwargs, match):
    args = dict(wheel=0)
    args.update(kwargs)
    wheel = args.pop("wheel")
    with pytest.raises(StaticsError, match=match):
        torque_sweep(flat_ground_case(GEOMETRY), wheel, **args)


def test_file_names_and_figure_numbers(figures):
    assert [figures[k].file_name for k in ("flat", "middle_step", "front_slope")] == [
        "fig_4_2_flat.png", "fig_4_4_middle_step.png", "fig_4_6_front_70deg.png"]
    assert figures["front_slope"].case.side.contact_angles_rad[2] == FRONT_SLOPE_ANGLE_RAD
    assert_allclose(STEP_HEIGHT_M, 0.0762, rtol=1e-15)
    other = figure_curves(middle_step_case(GEOMETRY, step_height_m=0.03), points=11)
    assert other.file_name == "fig_4_4_middle_step.png" and len(other.sweeps) == 3


# ---------------------------------------------------------------------------------------------------- command
def test_module_imports_and_computes_without_matplotlib():
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "import rover_model.figures as f\n"
            "curves = f.thesis_figures(points=5)\n"
            "assert len(curves) == 3 and 'matplotlib' not in [m for m in sys.modules if sys.modules[m]]\n"
            "sys.exit(f.main(['--out-dir', sys.argv[1]]))\n")
    completed = subprocess.run([sys.executable, "-c", code, "/nonexistent-dir-for-figures"], capture_output=True,
                               text=True, timeout=60, env={"PYTHONPATH": str(REPO_ROOT / "rover_model"),
                                                           "PATH": "/usr/bin:/bin"})
    assert completed.returncode == 2, completed.stderr
    assert "matplotlib is needed" in completed.stderr


def test_help_lists_the_options(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for option in ("--out-dir", "--mu-static", "--mu-dynamic", "--points"):
        assert option in out


@pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None, reason="matplotlib is not installed")
def test_command_writes_the_three_figures(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["--out-dir", str(out), "--points", "81", "--mu-static", "0.7", "--mu-dynamic", "0.6"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["fig_4_2_flat.png", "fig_4_4_middle_step.png", "fig_4_6_front_70deg.png"]
    for name in names:
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000
    printed = capsys.readouterr().out
    assert "60.0 / 30.0 / 10.0 %" in printed


@pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None, reason="matplotlib is not installed")
@pytest.mark.parametrize("argv, message", [
    (["--mu-static", "0.4", "--mu-dynamic", "0.5"], "must not exceed"), (["--points", "1"], "points"),
    (["--step-height-m", "0.5"], "wheelbase"), (["--torque-limit-oz-in", "-1"], "> 0")])
def test_command_reports_bad_options(tmp_path, capsys, argv, message):
    assert main(["--out-dir", str(tmp_path)] + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("statics_figures: error:") and message in err


@pytest.mark.parametrize("make", [flat_ground_case, middle_step_case, front_slope_case])
def test_preset_com_load_matches_the_weight_applied_at_the_centre_of_mass(make):
    # The body moment (m g / 2)(x_com - x_pivot) must act as the weight at the centre of mass itself.
    case = make(GEOMETRY, com="preset")
    torques = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.02]]) + case.base_torques_nm
    res = planar_response(case.side, torques, case.load.force_z_n, case.load.moment_y_nm,
                          mu_static=5.0, mu_dynamic=5.0)
    touching = np.all(res.wheel_states == WheelState.STICK, axis=1)
    assert touching[0] or make is front_slope_case      # with the preset's load the front lifts at rest there
    assert touching.sum() >= 1
    oracle = dense_stick_oracle(case, torques)
    assert_allclose(res.normal_forces_n[touching], oracle[touching, 1:], atol=1e-9)
    assert_allclose(res.body_force_x_n[touching], oracle[touching, 0], atol=1e-9)
