"""Inverse kinematics (thesis 2.4): reference postures, geometric invariants and an independent contact check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.errors import OffMapError, PostureError
from rover_model.geometry import preset
from rover_model.kinematics import (PostureStatus, rotation_matrix, quaternion_xyzw, solve_posture,
                                    solve_posture_batch)
from rover_model.terrain import Terrain

CONTACTS = ("exact", "plane")


@pytest.fixture(scope="module", params=["fsrl", "lsr1"])
def geometry(request):
    return preset(request.param)


def _map_size(geometry):
    return 8.0 * geometry.wheelbase_m + 1.0


def rim_points(geometry, posture, phi):
    """Rim points of the three circles of every wheel at angles phi (6, 3, n), from the wheel centres and body axes.

    Independent of the solver: each circle lies in a plane normal to the body's y axis, centred on the axle at
    -w/2, 0, +w/2.
    """
    y_axis = posture.rotation[:, 1]
    e1 = np.cross(y_axis, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(e1, y_axis)
    phi = np.asarray(phi)
    ring = np.cos(phi)[..., None] * e1 + np.sin(phi)[..., None] * e2
    offsets = np.array([-0.5, 0.0, 0.5]) * geometry.wheel_width_m
    centres = posture.wheel_centers_m[:, None, :] + offsets[None, :, None] * y_axis        # (6, 3, 3)
    return centres[:, :, None, :] + geometry.wheel_radius_m * ring[..., None, :, :] if phi.ndim == 1 else \
        centres[:, :, None, :] + geometry.wheel_radius_m * ring[:, None, :, :]


def rim_gaps(terrain: Terrain, geometry, posture, n_samples: int = 1441):
    """Vertical gap between sampled rim points of every wheel circle and the terrain, (6, 3, n_samples), m."""
    pts = rim_points(geometry, posture, np.linspace(0.0, 2.0 * np.pi, n_samples, endpoint=False))
    return pts[..., 2] - terrain.height(pts[..., 0], pts[..., 1])


def check_contacts(terrain, geometry, posture, *, penetration_tol=1e-9, touch_tol=1e-8):
    gaps = rim_gaps(terrain, geometry, posture)
    assert gaps.min() >= -penetration_tol, f"rim below the ground by {-gaps.min():.3e} m"
    cp = posture.contact_points_m
    assert_allclose(cp[:, 2], terrain.height(cp[:, 0], cp[:, 1]), atol=1e-9)
    # Each contact point is on its wheel's rim (distance r from the touching circle's centre) ...
    offsets = (np.array([-0.5, 0.0, 0.5]) * geometry.wheel_width_m)[posture.contact_circle]
    centres = posture.wheel_centers_m + offsets[:, None] * posture.rotation[:, 1]
    assert_allclose(np.linalg.norm(cp - centres, axis=1), geometry.wheel_radius_m, atol=1e-9)
    # ... and a fine sampling of the rim around it touches the ground without crossing it.
    y_axis = posture.rotation[:, 1]
    e1 = np.cross(y_axis, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(e1, y_axis)
    rel = cp - centres
    phi_c = np.arctan2(rel @ e2, rel @ e1)                                   # (6,)
    fine = phi_c[:, None] + np.linspace(-0.05, 0.05, 2001)                   # (6, n)
    pts = rim_points(geometry, posture, fine)                                 # (6, 3, n, 3)
    idx = np.arange(6)
    touching = pts[idx, posture.contact_circle]                               # (6, n, 3)
    gap = touching[..., 2] - terrain.height(touching[..., 0], touching[..., 1])
    assert gap.min() >= -penetration_tol
    assert gap.min(-1).max() <= touch_tol, f"a wheel floats {gap.min(-1).max():.3e} m above the ground"


def check_links(geometry, p):
    """Rigid link lengths and the rigid body axle."""
    piv, wc = p.pivot_positions_m, p.wheel_centers_m
    for side, (rp, bp, rear, mid, front) in enumerate([(piv[0], piv[1], wc[0], wc[1], wc[2]),
                                                       (piv[2], piv[3], wc[3], wc[4], wc[5])]):
        assert_allclose(np.linalg.norm(rp - rear), geometry.l1_m, atol=1e-10)
        assert_allclose(np.linalg.norm(rp - bp), geometry.l2_m, atol=1e-10)
        assert_allclose(np.linalg.norm(bp - mid), geometry.l3_m, atol=1e-10)
        assert_allclose(np.linalg.norm(bp - front), geometry.l4_m, atol=1e-10)
        # Included angles of the rocker and the bogie.
        u, v = rear - rp, bp - rp
        assert_allclose(math.acos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)), geometry.alpha_rad, atol=1e-9)
        u, v = mid - bp, front - bp
        assert_allclose(math.acos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)), geometry.beta_rad, atol=1e-9)
    y_axis = p.rotation[:, 1]
    assert_allclose(piv[2] - piv[0], geometry.track_width_m * y_axis, atol=1e-9)
    assert_allclose(p.body_position_m, (piv[0] + piv[2]) / 2.0, atol=1e-12)
    # Every point of a side lies in that side's plane, normal to the body y axis.
    right = np.concatenate([piv[:2], wc[:3]])
    left = np.concatenate([piv[2:], wc[3:]])
    assert np.ptp(right @ y_axis) < 1e-9 and np.ptp(left @ y_axis) < 1e-9
    assert_allclose(p.rotation @ p.rotation.T, np.eye(3), atol=1e-12)


# ------------------------------------------------------------------------------------------------------ flat
@pytest.mark.parametrize("contact", CONTACTS)
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.4, math.pi])
def test_flat_ground_nominal_posture(geometry, contact, yaw):
    size = _map_size(geometry)
    t = terrain_mod.flat(size, size, height_m=0.3, spacing_m=geometry.wheel_radius_m / 2)
    p = solve_posture(t, geometry, size / 2, size / 2, yaw, contact=contact)
    assert abs(p.roll_rad) < 1e-12 and abs(p.pitch_rad) < 1e-12
    nom = geometry.nominal
    assert_allclose(p.joint_angles_rad, [nom.theta1_rad, nom.theta2_rad, nom.theta1_rad, nom.theta2_rad],
                    atol=1e-10)
    assert_allclose(p.suspension_angles_rad, 0.0, atol=1e-10)
    assert_allclose(p.wheel_centers_m[:, 2], 0.3 + geometry.wheel_radius_m, atol=1e-12)
    assert_allclose(p.contact_normals, np.tile([0.0, 0.0, 1.0], (6, 1)), atol=1e-12)
    assert_allclose(p.ground_normals, np.tile([0.0, 0.0, 1.0], (6, 1)), atol=1e-12)
    assert_allclose(p.contact_angles_rad, 0.0, atol=1e-12)
    assert_allclose(p.wheel_centers_m[1, :2], [size / 2, size / 2], atol=1e-12)
    # Wheel layout of the flat-ground configuration, rotated by the heading.
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    expected = []
    for lateral in (0.0, geometry.track_width_m):
        for a in (nom.rear_axle_m[0], 0.0, nom.front_axle_m[0]):
            expected.append(p.wheel_centers_m[1] + a * heading + lateral * left)
    assert_allclose(p.wheel_centers_m, np.array(expected), atol=1e-10)
    body = p.wheel_centers_m[1] + nom.rocker_pivot_m[0] * heading + geometry.track_width_m / 2 * left
    assert_allclose(p.body_position_m, body + [0.0, 0.0, nom.rocker_pivot_m[1]], atol=1e-10)
    assert p.residual_m < 1e-12
    check_links(geometry, p)
    check_contacts(t, geometry, p)


# ------------------------------------------------------------------------------------------------------ slopes
def expected_roll_pitch(slope_rad, azimuth_rad, yaw_rad):
    """Roll and pitch (REP 103) of any rigid body resting on a plane rising at slope_rad towards azimuth_rad.

    With R = Rz(yaw) Rx(roll) Ry(pitch) the body's y axis and x axis must lie in the plane:
    tan(roll) = tan(s) sin(A - yaw) and tan(pitch) = -tan(s) cos(yaw - A) cos(roll).
    """
    ts = math.tan(slope_rad)
    roll = math.atan(ts * math.sin(azimuth_rad - yaw_rad))
    pitch = math.atan(-ts * math.cos(yaw_rad - azimuth_rad) * math.cos(roll))
    return roll, pitch


@pytest.mark.parametrize("contact", CONTACTS)
@pytest.mark.parametrize("slope_deg, azimuth_deg, yaw_deg", [
    (10.0, 0.0, 0.0),      # uphill along the heading: pitch = -10 deg (nose up)
    (-15.0, 0.0, 0.0),     # downhill
    (20.0, 90.0, 0.0),     # across the heading, rising to the left: roll = +20 deg
    (12.0, -90.0, 0.0),    # rising to the right
    (18.0, 30.0, 75.0),    # oblique
    (25.0, 200.0, -40.0),
])
def test_uniform_slope_roll_and_pitch(geometry, contact, slope_deg, azimuth_deg, yaw_deg):
    size = _map_size(geometry)
    t = terrain_mod.slope(math.radians(slope_deg), azimuth_rad=math.radians(azimuth_deg), length_m=size,
                          width_m=size, spacing_m=geometry.wheel_radius_m / 2)
    p = solve_posture(t, geometry, size / 2, size / 2, math.radians(yaw_deg), contact=contact)
    roll, pitch = expected_roll_pitch(math.radians(slope_deg), math.radians(azimuth_deg), math.radians(yaw_deg))
    assert_allclose([p.roll_rad, p.pitch_rad], [roll, pitch], atol=1e-9)
    # On a plane the linkage keeps its flat-ground shape.
    assert_allclose(p.suspension_angles_rad, 0.0, atol=1e-9)
    if slope_deg > 0 and azimuth_deg == 0.0 and yaw_deg == 0.0:
        assert_allclose(p.pitch_rad, -math.radians(slope_deg), atol=1e-9)
    if azimuth_deg == 90.0 and yaw_deg == 0.0:
        assert_allclose(p.roll_rad, math.radians(slope_deg), atol=1e-9)
    # Every contact normal is the plane's normal.
    n = t.normal(size / 2, size / 2)
    assert_allclose(p.contact_normals, np.tile(n, (6, 1)), atol=1e-9)
    check_links(geometry, p)
    check_contacts(t, geometry, p)


# ------------------------------------------------------------------------------------------------------ step
def _block_terrain(geometry, height_m, x_range, y_range, spacing):
    size = _map_size(geometry)
    n = int(round(size / spacing)) + 1
    heights = np.zeros((n, n))
    xs = np.arange(n) * spacing
    cols = (xs >= x_range[0]) & (xs <= x_range[1])
    rows = (xs >= y_range[0]) & (xs <= y_range[1])
    heights[np.ix_(rows, cols)] = height_m
    return Terrain(heights, spacing, name="block")


@pytest.mark.parametrize("contact", CONTACTS)
def test_step_under_front_wheel_gives_bogie_angle_of_plane_geometry(geometry, contact):
    """The right front wheel stands on a raised block, the other five on flat ground."""
    r = geometry.wheel_radius_m
    h = r / 2
    size = _map_size(geometry)
    x_mid, y_mid = size / 2, size / 2
    front_x = x_mid + geometry.bogie_wheelbase_m
    step = 0.6 * r
    # A block wide enough that the front wheel's footprint is on its top whatever the bogie angle.
    t = _block_terrain(geometry, step, (front_x - 1.5 * r, front_x + 2 * r),
                       (y_mid - geometry.wheel_width_m, y_mid + geometry.wheel_width_m), h)
    p = solve_posture(t, geometry, x_mid, y_mid, 0.0, contact=contact)
    # A wheel tilted by the roll rests on its lower edge circle: its centre is r cos(roll) + (w/2) |sin(roll)|
    # above level ground (thesis equation 2-5 with a level ground angle).
    above = r * math.cos(p.roll_rad) + geometry.wheel_width_m / 2 * abs(math.sin(p.roll_rad))
    assert_allclose(p.wheel_centers_m[2, 2], step + above, atol=1e-9)
    for k in (0, 1, 3, 4, 5):
        assert_allclose(p.wheel_centers_m[k, 2], above, atol=1e-9)
    # In the right side plane the front wheel centre is step / cos(roll) above the middle one (x'' is horizontal),
    # so the bogie has turned by asin(step / (cos(roll) L_bogie)) from its flat-ground angle.
    lift = math.asin(step / (math.cos(p.roll_rad) * geometry.bogie_wheelbase_m))
    assert_allclose(p.joint_angles_rad[1], geometry.nominal.theta2_rad + lift, atol=1e-9)
    # The left side stays in its flat-ground shape; the right bogie pivot rises, so the rover rolls right-down.
    assert p.roll_rad < 0.0
    assert_allclose(p.suspension_angles_rad[3], 0.0, atol=1e-9)
    check_links(geometry, p)
    check_contacts(t, geometry, p)


def test_wheel_against_a_step_face_rests_on_it_without_sinking(geometry, solve_path):
    """Exact contact: a front wheel pushed against a step touches its face or edge; it never sinks into it."""
    r = geometry.wheel_radius_m
    size = _map_size(geometry)
    h = r / 2
    x_mid = size / 2
    x_step = round((x_mid + geometry.bogie_wheelbase_m + 0.6 * r) / h) * h
    t = terrain_mod.step(0.8 * r, x_step_m=x_step, length_m=size, width_m=size, spacing_m=h)
    for dx in np.linspace(-0.3 * r, 1.2 * r, 7):
        p = solve_posture(t, geometry, x_mid + dx, size / 2, 0.0)
        check_links(geometry, p)
        check_contacts(t, geometry, p)


# ------------------------------------------------------------------------------------------------------ symmetry
@pytest.mark.parametrize("contact", ["exact"])
def test_mirror_terrain_gives_mirrored_posture(geometry, contact):
    # Only the exact contact is continuous in the pose; the single-plane model jumps between facets and may settle
    # on another of its (facet-dependent) solutions, so mirror symmetry is a property of the exact model.
    size = _map_size(geometry)
    h = geometry.wheel_radius_m / 2
    # A rough ground of the form f(x) + g(y): every grid cell is then planar, so the surface does not depend on
    # which diagonal splits the cells and its mirror image is again a grid terrain.
    n = int(size / h) + 1
    rng = np.random.default_rng(3)
    f = np.cumsum(rng.normal(0.0, 0.004, n)) * geometry.wheel_radius_m / 0.05
    g = np.cumsum(rng.normal(0.0, 0.004, n)) * geometry.wheel_radius_m / 0.05
    t = Terrain(f[None, :] + g[:, None], h)
    # Mirror about the grid's middle row: y -> y_min + y_max - y.
    mirrored = Terrain(t.heights_m[::-1].copy(), t.spacing_m, t.origin_m)
    y_sum = t.y_min_m + t.y_max_m
    x0, y0 = size / 2, size / 2 - geometry.track_width_m / 2
    p = solve_posture(t, geometry, x0, y0, 0.0, contact=contact)
    left_mid = p.wheel_centers_m[4]
    q = solve_posture(mirrored, geometry, left_mid[0], y_sum - left_mid[1], 0.0, contact=contact)
    flip = np.array([1.0, -1.0, 1.0])
    swap_wheels = [3, 4, 5, 0, 1, 2]
    atol = 1e-9 if contact == "exact" else 1e-7
    assert_allclose(q.wheel_centers_m, (p.wheel_centers_m * flip + [0, y_sum, 0])[swap_wheels], atol=atol)
    assert_allclose(q.roll_rad, -p.roll_rad, atol=atol)
    assert_allclose(q.pitch_rad, p.pitch_rad, atol=atol)
    assert_allclose(q.joint_angles_rad, p.joint_angles_rad[[2, 3, 0, 1]], atol=atol)
    assert_allclose(q.body_position_m, p.body_position_m * flip + [0, y_sum, 0], atol=atol)


# ------------------------------------------------------------------------------------------------------ random
@pytest.fixture(scope="module")
def rough_cases():
    geometry = preset("fsrl")
    t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=0.12, seed=11, length_m=3.0,
                                 width_m=3.0, spacing_m=0.025)
    rng = np.random.default_rng(2026)
    n = 1000
    x = rng.uniform(0.6, 2.4, n)
    y = rng.uniform(0.6, 2.4, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    return geometry, t, x, y, yaw


def test_thousand_random_poses_on_rough_terrain(rough_cases, solve_path):
    geometry, t, x, y, yaw = rough_cases
    batch = solve_posture_batch(t, geometry, x, y, yaw)
    assert np.all(batch.status == PostureStatus.OK), np.bincount(batch.status)
    # Closure: far below the thesis's accepted 2 % of the wheel diameter and well under 0.1 %.
    assert batch.residual_m.max() < 1e-8
    assert batch.residual_m.max() / (2 * geometry.wheel_radius_m) < 1e-6
    for i in range(0, 1000, 50):
        p = batch.posture(i)
        check_links(geometry, p)
        check_contacts(t, geometry, p)


def test_batch_matches_scalar_solutions(rough_cases):
    geometry, t, x, y, yaw = rough_cases
    batch = solve_posture_batch(t, geometry, x[:40], y[:40], yaw[:40], chunk_size=7)
    for i in range(0, 40, 9):
        p = solve_posture(t, geometry, x[i], y[i], yaw[i])
        q = batch.posture(i)
        assert_allclose(q.wheel_centers_m, p.wheel_centers_m, atol=1e-9)
        assert_allclose(q.joint_angles_rad, p.joint_angles_rad, atol=1e-9)


def test_plane_model_agrees_with_exact_where_ground_is_smooth(rough_cases):
    """The thesis's single local plane is close to the exact contact on gently varying ground."""
    geometry, _, x, y, yaw = rough_cases
    t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=0.4, seed=5, length_m=3.0, width_m=3.0,
                                 spacing_m=0.025)
    exact = solve_posture_batch(t, geometry, x[:200], y[:200], yaw[:200])
    plane = solve_posture_batch(t, geometry, x[:200], y[:200], yaw[:200], contact="plane")
    assert np.all(exact.ok) and np.all(plane.ok)
    # Within 2 % of the wheel diameter (the thesis's accepted error), and in fact much closer.
    err = np.abs(plane.wheel_centers_m - exact.wheel_centers_m).max()
    assert err < 0.02 * 2 * geometry.wheel_radius_m
    assert np.degrees(np.abs(plane.roll_rad - exact.roll_rad).max()) < 0.5


# ------------------------------------------------------------------------------------------------------ errors
def test_off_map_pose_raises_off_map_error():
    g = preset("fsrl")
    t = terrain_mod.flat(1.0, 1.0)
    with pytest.raises(OffMapError, match="does not fit"):
        solve_posture(t, g, 5.0, 0.5, 0.0)
    # The middle wheel is on the map but the left side or the rear wheels are not.
    with pytest.raises(OffMapError):
        solve_posture(t, g, 0.5, 0.9, 0.0)
    with pytest.raises(OffMapError):
        solve_posture(t, g, 0.05, 0.3, 0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1.0", None])
def test_non_finite_pose_rejected(bad):
    g = preset("fsrl")
    t = terrain_mod.flat(1.0, 1.0)
    with pytest.raises(PostureError):
        solve_posture(t, g, bad, 0.5, 0.0)
    with pytest.raises(PostureError):
        solve_posture_batch(t, g, [0.5, bad if isinstance(bad, float) else math.nan], [0.5, 0.5], 0.0)


def test_invalid_contact_model_and_tolerance_rejected():
    g = preset("fsrl")
    t = terrain_mod.flat(1.0, 1.0)
    with pytest.raises(PostureError, match="contact"):
        solve_posture(t, g, 0.5, 0.3, 0.0, contact="sphere")
    with pytest.raises(PostureError, match="tolerance"):
        solve_posture(t, g, 0.5, 0.3, 0.0, tolerance_m=-1.0)


def test_wall_too_high_for_the_linkage_is_reported():
    """A wall the front wheel cannot climb onto within the bogie's range: no posture, a clear error."""
    g = preset("fsrl")
    size = 2.0
    t = terrain_mod.step(0.5, x_step_m=1.1, length_m=size, width_m=size, spacing_m=0.025)
    with pytest.raises(PostureError, match="no posture"):
        solve_posture(t, g, 1.0, 0.8, 0.0)
    batch = solve_posture_batch(t, g, [1.0, 0.5], [0.8, 0.8], [0.0, 0.0])
    assert batch.status[0] != PostureStatus.OK and batch.status[1] == PostureStatus.OK
    assert np.isnan(batch.wheel_centers_m[0]).all() and np.isfinite(batch.wheel_centers_m[1]).all()


def test_rotation_helpers():
    rng = np.random.default_rng(1)
    for _ in range(20):
        yaw, roll, pitch = rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-1, 1)
        rot = rotation_matrix(yaw, roll, pitch)
        rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        rx = np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)], [0, math.sin(roll), math.cos(roll)]])
        ry = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]])
        assert_allclose(rot, rz @ rx @ ry, atol=1e-12)
        x, y, z, w = quaternion_xyzw(rot)
        q_rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert_allclose(q_rot, rot, atol=1e-12)


@pytest.mark.parametrize("course", ["step_then_slope", "ditch", "mars"])
def test_traverse_of_named_courses_touches_without_sinking(course, solve_path):
    """Along the thesis's courses every solved posture rests on the ground (exact contact)."""
    g = preset("fsrl")
    if course == "step_then_slope":
        t = terrain_mod.step_then_slope(width_m=1.0)
        x = np.linspace(0.25, 1.3, 36)
        y, yaw = 0.3, 0.0
        batch = solve_posture_batch(t, g, x, np.full_like(x, y), yaw)
    elif course == "ditch":
        t = terrain_mod.ditch(0.06, 0.1, x_center_m=1.0, length_m=2.0, width_m=1.0)
        x = np.linspace(0.5, 1.5, 36)
        batch = solve_posture_batch(t, g, x, np.full_like(x, 0.3), 0.0)
    else:
        t = terrain_mod.mars_platform()
        y = np.linspace(0.3, 2.1, 36)
        batch = solve_posture_batch(t, g, np.full_like(y, 0.65), y, math.pi / 2)
    assert batch.ok.all(), np.bincount(batch.status)
    for i in range(len(batch)):
        p = batch.posture(i)
        check_links(g, p)
        check_contacts(t, g, p)


def test_joint_limit_is_reported():
    """A bogie that would have to fold beyond its limit gives JOINT_LIMIT, not a posture."""
    g = preset("fsrl")
    from dataclasses import replace

    tight = replace(g, bogie_limit_rad=math.radians(5.0))
    t = terrain_mod.step(0.04, x_step_m=1.15, length_m=2.0, width_m=1.0)
    batch = solve_posture_batch(t, tight, [1.0, 0.5], [0.3, 0.3], [0.0, 0.0])
    assert batch.status[0] == PostureStatus.JOINT_LIMIT and batch.status[1] == PostureStatus.OK
    with pytest.raises(PostureError, match="joint limits"):
        solve_posture(t, tight, 1.0, 0.3, 0.0)


def test_quaternion_of_one_rotation_is_the_batch_value_bit_for_bit():
    """quaternion_xyzw takes one rotation with Python floats: the same arithmetic as the numpy batch."""
    from scipy.spatial.transform import Rotation

    from rover_model.kinematics import quaternion_xyzw

    rotations = np.concatenate([Rotation.random(5000, random_state=7).as_matrix(),
                                np.diag([1.0, -1.0, -1.0])[None], np.diag([-1.0, 1.0, -1.0])[None],
                                np.diag([-1.0, -1.0, 1.0])[None], np.eye(3)[None]])
    batch = quaternion_xyzw(rotations)
    one = np.array([quaternion_xyzw(r) for r in rotations])
    assert np.array_equal(one, batch)
    assert quaternion_xyzw(rotations[:1]).shape == (1, 4)
    # scipy as the independent oracle (its sign convention: w >= 0 here as well).
    expected = Rotation.from_matrix(rotations[:5000]).as_quat()
    expected *= np.where(expected[:, 3:] < 0, -1.0, 1.0)
    assert_allclose(batch[:5000], expected, atol=1e-12)
    # A non-finite rotation takes the batch path (nan out, as before).
    bad = np.eye(3)
    bad[0, 0] = np.nan
    assert np.isnan(quaternion_xyzw(bad)).any()
