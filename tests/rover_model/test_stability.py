"""Tests of rover_model.stability: support polygon, support margin, force-angle and thesis angle margin."""

from __future__ import annotations


import math
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.optimize import brentq
from scipy.spatial import ConvexHull, Delaunay, QhullError
from scipy.spatial.transform import Rotation

from rover_model.errors import RoverModelError, StaticsError
from rover_model.kinematics import WHEEL_NAMES
from rover_model.stability import (
    ROCKER_BOGIE_CYCLIC_ORDER,
    force_angle_stability,
    normalised_margin,
    support_polygon,
    support_polygon_margin,
    thesis_angle_margin,
)

RR, MR, FR, RL, ML, FL = range(6)  # the project's wheel order (rover_model.kinematics.WHEEL_NAMES)
GRAVITY_N = np.array([0.0, 0.0, -9.81 * 7.0])  # a 7 kg rover


def rectangle(length_m, width_m, z_m=0.0):
    """Four corners rear right, front right, front left, rear left (counter-clockwise from above)."""
    hl, hw = length_m / 2.0, width_m / 2.0
    return np.array([[-hl, -hw, z_m], [hl, -hw, z_m], [hl, hw, z_m], [-hl, hw, z_m]])


def rocker_bogie(length_m=1.0, width_m=0.6, middle_x_m=0.0, middle_half_track_m=None):
    """Six contacts in the project's wheel order: rear, middle, front right, then rear, middle, front left."""
    hl, hw = length_m / 2.0, width_m / 2.0
    mw = hw if middle_half_track_m is None else middle_half_track_m
    return np.array([[-hl, -hw, 0.0], [middle_x_m, -mw, 0.0], [hl, -hw, 0.0],
                     [-hl, hw, 0.0], [middle_x_m, mw, 0.0], [hl, hw, 0.0]])


def tilt_about_x(angle_rad):
    """Gravity direction of a scene on a side slope: positive angle means the right side (-y) is downhill."""
    return np.array([0.0, -np.sin(angle_rad), -np.cos(angle_rad)])


def random_rocker_bogie(rng, count, noise_m=0.04):
    base = rocker_bogie(1.0, 0.6, middle_x_m=0.05)
    pts = base + rng.normal(scale=noise_m, size=(count, 6, 3))
    com = np.array([0.0, 0.0, 0.35]) + rng.normal(scale=0.06, size=(count, 3))
    return pts, com


# --------------------------------------------------------------------------- support polygon


class TestSupportPolygon:
    def test_rectangle_vertices_counter_clockwise(self):
        poly = support_polygon(rectangle(1.0, 0.6))
        assert_array_equal(poly.is_vertex, [True, True, True, True])
        assert_array_equal(poly.next_vertex, [1, 2, 3, 0])
        assert_array_equal(poly.order, [0, 1, 2, 3])
        assert poly.n_vertices == 4 and not poly.degenerate
        assert_allclose(poly.area_m2, 0.6, atol=1e-12)
        assert_allclose(poly.basis, np.eye(3), atol=0.0)

    def test_clockwise_input_is_reordered(self):
        poly = support_polygon(rectangle(1.0, 0.6)[::-1])  # rear left, front left, front right, rear right
        assert_array_equal(poly.next_vertex, [3, 0, 1, 2])
        assert_array_equal(poly.order, [0, 3, 2, 1])

    @pytest.mark.parametrize("cyclic_order", [None, ROCKER_BOGIE_CYCLIC_ORDER])
    def test_middle_wheels_on_the_side_edges_are_not_vertices(self, cyclic_order):
        poly = support_polygon(rocker_bogie(), cyclic_order=cyclic_order)
        assert_array_equal(poly.is_vertex, [True, False, True, True, False, True])
        expected_next = np.full(6, -1)
        expected_next[[RR, FR, FL, RL]] = [FR, FL, RL, RR]
        assert_array_equal(poly.next_vertex, expected_next)
        expected_span = np.empty(6, dtype=int)
        expected_span[[RR, MR, FR, FL, ML, RL]] = [RR, RR, FR, FL, FL, RL]  # a middle wheel: its edge's start
        assert_array_equal(poly.spanning_vertex, expected_span)
        assert_array_equal(poly.order, [RR, FR, FL, RL, -1, -1])
        assert_allclose(poly.area_m2, 0.6, atol=1e-12)

    @pytest.mark.parametrize("cyclic_order", [None, ROCKER_BOGIE_CYCLIC_ORDER])
    @pytest.mark.parametrize("half_track_m, middle_is_vertex", [
        (0.2, False), (0.3 - 1e-10, False), (0.3 + 1e-10, False), (0.3 + 1e-8, True), (0.4, True)])
    def test_middle_wheels_inside_or_outside(self, cyclic_order, half_track_m, middle_is_vertex):
        poly = support_polygon(rocker_bogie(middle_half_track_m=half_track_m), cyclic_order=cyclic_order)
        assert_array_equal(poly.is_vertex, [True, middle_is_vertex, True, True, middle_is_vertex, True])
        expected_area = 0.6 + (2 * 0.5 * 1.0 * (half_track_m - 0.3) if middle_is_vertex else 0.0)
        assert_allclose(poly.area_m2, expected_area, atol=1e-9)

    @pytest.mark.parametrize("tolerance_m, middle_is_vertex", [(1e-9, False), (1e-11, True)])
    def test_tolerance_sets_what_counts_as_on_an_edge(self, tolerance_m, middle_is_vertex):
        poly = support_polygon(rocker_bogie(middle_half_track_m=0.3 + 1e-10), tolerance_m=tolerance_m)
        assert poly.is_vertex[MR] == middle_is_vertex and poly.is_vertex[ML] == middle_is_vertex

    @pytest.mark.parametrize("cyclic_order", [None, (0, 1, 2, 3)])
    @pytest.mark.parametrize("pts", [
        np.zeros((4, 3)),  # every contact at one point
        np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [1.0, 0.5, 0.0]]),  # two doubled points
        np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.5, 0.0]]),
        np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]]),  # collinear
        np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0 + 1e-10, 1e-10, 0.0], [2.0, 0.0, 0.0]]),
    ])
    def test_coincident_or_collinear_contacts_are_degenerate(self, pts, cyclic_order):
        poly = support_polygon(pts, cyclic_order=cyclic_order)
        assert poly.degenerate and poly.n_vertices == 0 and poly.area_m2 == 0.0
        assert not poly.is_vertex.any()
        assert_array_equal(poly.next_vertex, [-1] * 4)
        assert_array_equal(poly.spanning_vertex, [-1] * 4)
        res = support_polygon_margin(pts, [0.5, 0.0, 1.0], cyclic_order=cyclic_order)
        assert res.margin_m == 0.0 and res.signed_margin_m == 0.0 and np.isposinf(res.distances_m).all()

    def test_duplicate_and_interior_points_are_dropped(self):
        pts = np.vstack([rectangle(1.0, 0.6), rectangle(1.0, 0.6)[:2], [[0.1, 0.05, 0.0], [0.5, 0.0, 0.0]]])
        poly = support_polygon(pts)
        assert poly.n_vertices == 4
        assert np.count_nonzero(poly.is_vertex[[0, 4]]) == 1 and np.count_nonzero(poly.is_vertex[[1, 5]]) == 1
        assert not poly.is_vertex[6] and not poly.is_vertex[7]
        assert_allclose(poly.area_m2, 0.6, atol=1e-12)

    @pytest.mark.parametrize("seed", range(6))
    @pytest.mark.parametrize("n", [3, 4, 6, 9])
    def test_matches_scipy_convex_hull(self, seed, n):
        rng = np.random.default_rng(100 * seed + n)
        pts = rng.uniform(-1.0, 1.0, size=(200, n, 3))
        # Put some points exactly on segments and some duplicates, as wheels on straight edges do.
        pts[::3, -1] = 0.5 * (pts[::3, 0] + pts[::3, 1])
        pts[1::5, -2] = pts[1::5, 0]
        poly = support_polygon(pts)
        checked = 0
        for b in range(pts.shape[0]):
            try:
                hull = ConvexHull(pts[b, :, :2])
            except QhullError:  # all points collinear
                assert poly.degenerate[b] and poly.n_vertices[b] == 0
                continue
            checked += 1
            kept = set(np.nonzero(poly.is_vertex[b])[0])
            # One of each pair of coincident contacts is kept; compare positions.
            assert_allclose(np.sort(pts[b, sorted(kept), :2], axis=0),
                            np.sort(hull.points[hull.vertices], axis=0), atol=1e-12)
            assert_allclose(poly.area_m2[b], hull.volume, rtol=1e-12, atol=1e-14)
            # counter-clockwise walk: every edge has the other vertices on its left
            order = poly.order[b, : poly.n_vertices[b]]
            ring = pts[b, order, :2]
            edges = np.roll(ring, -1, axis=0) - ring
            to_all = pts[b, None, :, :2] - ring[:, None, :]
            cross = edges[:, None, 0] * to_all[..., 1] - edges[:, None, 1] * to_all[..., 0]
            assert (cross >= -1e-12).all()
            assert order[0] == min(order)
        assert checked >= 100

    def test_tilted_up_projects_on_the_normal_plane(self):
        rot = Rotation.from_euler("xyz", [0.4, -0.3, 1.1])
        pts = rot.apply(rocker_bogie(middle_half_track_m=0.35))
        up = rot.apply([0.0, 0.0, 1.0])
        poly = support_polygon(pts, up=up)
        assert_array_equal(poly.is_vertex, [True, True, True, True, True, True])
        assert_allclose(poly.area_m2, 0.6 + 0.05, atol=1e-12)
        assert_allclose(poly.basis @ poly.basis.T, np.eye(3), atol=1e-12)
        assert_allclose(np.linalg.det(poly.basis), 1.0, atol=1e-12)

    def test_rocker_bogie_cyclic_order_follows_the_wheel_names(self):
        x_of = {"rear": -0.5, "middle": 0.0, "front": 0.5}
        y_of = {"right": -0.3, "left": 0.3}
        footprint = np.array([[x_of[name.split("_")[0]], y_of[name.split("_")[1]]] for name in WHEEL_NAMES])
        ring = footprint[list(ROCKER_BOGIE_CYCLIC_ORDER)]
        heading = np.unwrap(np.arctan2(ring[:, 1], ring[:, 0]))
        assert (np.diff(heading) > 0.0).all() and heading[-1] - heading[0] < 2.0 * np.pi

    def test_results_are_read_only(self):
        poly = support_polygon(np.stack([rectangle(1.0, 0.6)] * 2))
        with pytest.raises(ValueError):
            poly.is_vertex[0, 0] = False


# --------------------------------------------------------------------------- support margin


class TestSupportMargin:
    @pytest.mark.parametrize("length_m, width_m", [(1.0, 0.6), (0.97, 0.70), (0.355, 0.33)])
    @pytest.mark.parametrize("com_xy", [(0.0, 0.0), (0.1, -0.05), (-0.12, 0.1)])
    def test_rectangle_hand_values(self, length_m, width_m, com_xy):
        x, y = com_xy
        res = support_polygon_margin(rectangle(length_m, width_m), [x, y, 0.4])
        expected = [width_m / 2 + y, length_m / 2 - x, width_m / 2 - y, length_m / 2 + x]
        assert_allclose(res.distances_m, expected, atol=1e-12)
        assert_allclose(res.margin_m, min(expected), atol=1e-12)
        assert_allclose(res.signed_margin_m, min(expected), atol=1e-12)
        assert res.edge_index == int(np.argmin(expected))
        assert res.inside and not res.degenerate

    def test_rocker_bogie_centred_margin_is_half_track(self):
        res = support_polygon_margin(rocker_bogie(), [0.0, 0.0, 0.3])
        expected = np.full(6, np.inf)
        expected[[RR, FR, FL, RL]] = [0.3, 0.5, 0.3, 0.5]  # right, front, left, rear edges
        assert_allclose(res.distances_m, expected, atol=1e-12)
        assert_allclose(res.margin_m, 0.3, atol=1e-12)
        assert res.edge_index == RR

    @pytest.mark.parametrize("com_xy, signed, edge", [
        ((0.6, 0.0), -0.1, 1),  # beyond the front edge (front right -> front left)
        ((0.0, -0.5), -0.2, 0),  # beyond the right edge
        ((0.8, 0.7), -np.hypot(0.3, 0.4), 1),  # beyond the front-left corner: distance to the corner
        ((0.5, 0.0), 0.0, 1),  # on the front edge
    ])
    def test_com_outside_gives_zero_margin_and_negative_signed(self, com_xy, signed, edge):
        res = support_polygon_margin(rectangle(1.0, 0.6), [*com_xy, 0.3])
        assert_allclose(res.signed_margin_m, signed, atol=1e-12)
        assert res.margin_m == 0.0
        assert res.inside == (signed == 0.0)
        assert res.edge_index == edge

    def test_thesis_eq_3_45_sign_convention(self):
        # eq. 3-45 with the origin at the centre of mass: d_i = (x_i dy - y_i dx) / |P_i P_i+1|
        pts = rectangle(1.0, 0.6)
        com = np.array([0.07, -0.04, 0.2])
        rel = pts[:, :2] - com[:2]
        nxt = np.roll(rel, -1, axis=0)
        edge = nxt - rel
        d = (rel[:, 0] * edge[:, 1] - rel[:, 1] * edge[:, 0]) / np.linalg.norm(edge, axis=1)
        assert_allclose(support_polygon_margin(pts, com).distances_m, d, atol=1e-12)

    def test_lost_front_right_wheel(self):
        mask = np.ones(6, dtype=bool)
        mask[FR] = False
        res = support_polygon_margin(rocker_bogie(), [0.0, 0.0, 0.3], in_contact=mask)
        assert_array_equal(np.nonzero(res.polygon.is_vertex)[0], sorted([RR, MR, FL, RL]))
        diagonal = 0.5 * 0.3 / np.hypot(0.5, 0.6)  # CoM to the line middle right -> front left
        expected = np.full(6, np.inf)
        expected[[RR, MR, FL, RL]] = [0.3, diagonal, 0.3, 0.5]
        assert_allclose(res.distances_m, expected, atol=1e-12)
        assert_allclose(res.margin_m, diagonal, atol=1e-12)
        assert res.edge_index == MR

    @pytest.mark.parametrize("wheels", [
        [RR, FL],  # two wheels left
        [RR, MR, FR],  # three collinear wheels (the right side)
        [],
    ])
    @pytest.mark.parametrize("cyclic_order", [None, ROCKER_BOGIE_CYCLIC_ORDER])
    def test_degenerate_polygon_is_flagged_not_nan(self, wheels, cyclic_order):
        mask = np.zeros(6, dtype=bool)
        mask[wheels] = True
        res = support_polygon_margin(rocker_bogie(), [0.0, 0.0, 0.3], in_contact=mask,
                                     cyclic_order=cyclic_order)
        assert res.degenerate and res.polygon.degenerate and not res.inside
        assert res.margin_m == 0.0 and res.signed_margin_m == 0.0 and res.edge_index == -1
        assert np.isposinf(res.distances_m).all()
        assert res.polygon.n_vertices == 0 and res.polygon.area_m2 == 0.0
        assert_array_equal(res.polygon.order, [-1] * 6)
        assert_array_equal(res.polygon.spanning_vertex, [-1] * 6)

    def test_rotation_and_translation_invariance(self):
        rng = np.random.default_rng(3)
        pts, com = random_rocker_bogie(rng, 50)
        base = support_polygon_margin(pts, com)
        angles = rng.uniform(-np.pi, np.pi, size=50)
        rot = Rotation.from_euler("z", angles[:, None])
        shift = rng.uniform(-5.0, 5.0, size=(50, 1, 3))
        moved_pts = np.stack([rot[i].apply(pts[i]) for i in range(50)]) + shift
        moved_com = rot.apply(com) + shift[:, 0]
        moved = support_polygon_margin(moved_pts, moved_com)
        assert_array_equal(moved.polygon.is_vertex, base.polygon.is_vertex)
        assert_allclose(moved.distances_m, base.distances_m, atol=1e-12)
        assert_allclose(moved.signed_margin_m, base.signed_margin_m, atol=1e-12)
        assert_array_equal(moved.edge_index, base.edge_index)

    def test_arbitrary_up_matches_rotated_scene(self):
        rng = np.random.default_rng(4)
        pts, com = random_rocker_bogie(rng, 40)
        rot = Rotation.random(40, random_state=5)
        moved_pts = np.stack([rot[i].apply(pts[i]) for i in range(40)])
        res = support_polygon_margin(moved_pts, rot.apply(com), up=rot.apply([0.0, 0.0, 1.0]))
        base = support_polygon_margin(pts, com)
        assert_allclose(res.distances_m, base.distances_m, atol=1e-12)
        assert_allclose(res.signed_margin_m, base.signed_margin_m, atol=1e-12)

    def test_oracle_dense_boundary_and_delaunay(self):
        rng = np.random.default_rng(7)
        n_pose, n = 60, 7
        pts = rng.uniform(-1.0, 1.0, size=(n_pose, n, 3))
        com = rng.uniform(-1.3, 1.3, size=(n_pose, 3))
        res = support_polygon_margin(pts, com)
        spacing = 2e-4
        for b in range(n_pose):
            hull = ConvexHull(pts[b, :, :2])
            ring = hull.points[hull.vertices]
            samples = []
            for p, q in zip(ring, np.roll(ring, -1, axis=0)):
                count = int(np.ceil(np.linalg.norm(q - p) / spacing)) + 1
                samples.append(p + np.linspace(0.0, 1.0, count)[:, None] * (q - p))
            boundary = np.concatenate(samples)
            nearest = np.min(np.linalg.norm(boundary - com[b, :2], axis=1))
            inside = Delaunay(ring).find_simplex(com[b, :2]) >= 0
            assert res.inside[b] == inside
            assert_allclose(abs(res.signed_margin_m[b]), nearest, atol=spacing / 2 + 1e-12)
            assert np.sign(res.signed_margin_m[b]) == (1 if inside else -1)
            assert_allclose(res.margin_m[b], nearest if inside else 0.0, atol=spacing / 2 + 1e-12)

    def test_batch_broadcasting_matches_single_calls(self):
        rng = np.random.default_rng(8)
        pts, com = random_rocker_bogie(rng, 6)
        pts = pts.reshape(2, 3, 6, 3)
        com_row = com[:3]  # (3, 3), broadcast against the (2, 3) batch
        mask = np.ones((2, 1, 6), dtype=bool)
        mask[1, 0, FL] = False
        res = support_polygon_margin(pts, com_row, in_contact=mask)
        assert res.distances_m.shape == (2, 3, 6) and res.margin_m.shape == (2, 3)
        assert res.polygon.plane_points_m.shape == (2, 3, 6, 2) and res.polygon.basis.shape == (2, 3, 3, 3)
        for i in range(2):
            for j in range(3):
                one = support_polygon_margin(pts[i, j], com_row[j], in_contact=mask[i, 0])
                assert_allclose(res.distances_m[i, j], one.distances_m, atol=0.0)
                assert res.margin_m[i, j] == one.margin_m and res.edge_index[i, j] == one.edge_index

    def test_single_pose_gives_scalars(self):
        res = support_polygon_margin(rectangle(1.0, 0.6), [0.0, 0.0, 0.4])
        assert np.ndim(res.margin_m) == 0 and np.ndim(res.edge_index) == 0 and np.ndim(res.inside) == 0

    @pytest.mark.parametrize("footprint, vertices", [
        # The middle wheel goes in the first pass, then the front right wheel in the second.
        ([[0.0, 0.0], [1.0, 0.5], [1.5, 0.1], [0.0, 1.0], [1.0, 2.0], [2.0, 0.0]], [RR, FL, ML, RL]),
        # Two neighbouring wheels go in the same pass.
        ([[0.0, 0.0], [0.7, 0.2], [1.4, 0.2], [0.0, 1.0], [1.0, 2.0], [2.0, 0.0]], [RR, FL, ML, RL]),
    ])
    @pytest.mark.parametrize("cyclic_order", [None, ROCKER_BOGIE_CYCLIC_ORDER])
    def test_vertices_removed_over_several_passes(self, footprint, vertices, cyclic_order):
        pts = np.hstack([np.array(footprint) + [0.3, -0.2], np.zeros((6, 1))])
        poly = support_polygon(pts, cyclic_order=cyclic_order)
        assert_array_equal(np.nonzero(poly.is_vertex)[0], sorted(vertices))
        assert_array_equal(poly.next_vertex[vertices], np.roll(vertices, -1))  # vertices listed CCW
        hull = ConvexHull(pts[:, :2])
        assert_array_equal(np.sort(hull.vertices), sorted(vertices))
        assert_allclose(poly.area_m2, hull.volume, atol=1e-12)

    @pytest.mark.parametrize("with_mask", [False, True])
    def test_cyclic_order_fast_path_matches_general_path(self, with_mask):
        rng = np.random.default_rng(9)
        pts, com = random_rocker_bogie(rng, 3000, noise_m=0.08)
        mask = rng.random((3000, 6)) > 0.1 if with_mask else np.ones((3000, 6), dtype=bool)
        # Some poses out of the declared order, to exercise the fall-back.
        pts[:40, :, 1] *= -1.0  # mirrored: the declared order runs clockwise
        pts[40:80, [MR, FL]] = pts[40:80, [FL, MR]]
        # Taken in the declared order, every step turns left but the ring winds twice round the centre.
        angles = np.deg2rad([0.0, 110.0, 230.0, 350.0, 100.0, 240.0])
        ring = np.stack([0.4 * np.cos(angles), 0.4 * np.sin(angles), np.zeros(6)], axis=-1)
        pts[80:90][:, list(ROCKER_BOGIE_CYCLIC_ORDER)] = ring
        mask[80:90] = True
        general = support_polygon_margin(pts, com, in_contact=mask)
        fast = support_polygon_margin(pts, com, in_contact=mask, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
        for field in ("is_vertex", "next_vertex", "order", "n_vertices", "degenerate"):
            assert_array_equal(getattr(fast.polygon, field), getattr(general.polygon, field), err_msg=field)
        assert_allclose(fast.distances_m, general.distances_m, atol=1e-12)
        assert_allclose(fast.signed_margin_m, general.signed_margin_m, atol=1e-12)
        assert_allclose(fast.polygon.area_m2, general.polygon.area_m2, atol=1e-12)
        assert (general.polygon.n_vertices == 6).any() and (general.polygon.n_vertices == 4).any()
        assert general.degenerate.any() == with_mask

    def test_many_poses_match_single_pose_calls(self):
        # Speed is measured by bench/bench_posture.py; here only that a large batch (several blocks) gives the
        # same answers as pose-by-pose calls.
        rng = np.random.default_rng(10)
        pts, com = random_rocker_bogie(rng, 30_000)
        res = support_polygon_margin(pts, com, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
        assert res.margin_m.shape == (30_000,)
        for i in (0, 9_999, 17_777, 29_999):
            one = support_polygon_margin(pts[i], com[i])
            assert_allclose(res.signed_margin_m[i], one.signed_margin_m, atol=1e-12)


# --------------------------------------------------------------------------- force angle


def tip_angle_oracle(p_start, p_end, com, force):
    """Rotation of the force about the axis, away from the support, at which its moment about the axis vanishes.

    Independent of the force-angle formulae: scipy rotations and a root finder on the moment
    ((c - p) x f) . a, negative (restoring) for a stable rover about a counter-clockwise axis.
    """
    axis = (p_end - p_start) / np.linalg.norm(p_end - p_start)

    def moment(phi):
        turned = Rotation.from_rotvec(-phi * axis).apply(force)
        return np.dot(np.cross(com - p_start, turned), axis)

    return brentq(moment, 0.0, np.pi - 1e-9, xtol=1e-14)


class TestForceAngle:
    @pytest.mark.parametrize("height_m", [0.1, 0.29, 0.5, 1.2])
    @pytest.mark.parametrize("length_m, width_m", [(1.0, 0.6), (0.97, 0.70)])
    def test_flat_ground_hand_values(self, height_m, length_m, width_m):
        res = force_angle_stability(rectangle(length_m, width_m), [0.0, 0.0, height_m], GRAVITY_N)
        side = np.arctan((width_m / 2) / height_m)
        end = np.arctan((length_m / 2) / height_m)
        assert_allclose(res.angles_rad, [side, end, side, end], atol=1e-12)
        assert_allclose(res.min_angle_rad, min(side, end), atol=1e-12)
        # theta |d| |f| with |d| the horizontal distance to the axis
        weight = np.linalg.norm(GRAVITY_N)
        assert_allclose(res.weighted_angles, [side * width_m / 2 * weight, end * length_m / 2 * weight,
                                              side * width_m / 2 * weight, end * length_m / 2 * weight], rtol=1e-12)
        assert res.stable and not res.degenerate

    @pytest.mark.parametrize("slope_rad", [0.0, 0.1, 0.3, 0.5, 1.0, 1.4])
    def test_side_slope_by_tilting_gravity(self, slope_rad):
        h, hw, hl = 0.35, 0.3, 0.5
        res = force_angle_stability(rectangle(2 * hl, 2 * hw), [0.0, 0.0, h], 68.67 * tilt_about_x(slope_rad))
        side = np.arctan(hw / h)
        assert_allclose(res.angles_rad[RR], side - slope_rad, atol=1e-12)  # downhill (right) edge
        assert_allclose(res.angles_rad[2], side + slope_rad, atol=1e-12)  # uphill (left) edge
        assert res.angle_edge_index == RR  # the downhill edge (on flat ground the first of the tied side edges)

    @pytest.mark.parametrize("slope_rad", [0.1, 0.4, 0.6])
    def test_side_slope_by_rotating_the_scene(self, slope_rad):
        h, hw = 0.35, 0.3
        pts = rectangle(1.0, 2 * hw)
        # The ground rolls about x so that the right side (-y) goes down; gravity stays vertical.
        rot = Rotation.from_euler("x", slope_rad)
        res = force_angle_stability(rot.apply(pts), rot.apply([0.0, 0.0, h]), GRAVITY_N)
        assert_allclose(res.angles_rad[RR], np.arctan(hw / h) - slope_rad, atol=1e-12)

    def test_tip_over_at_atan_half_track_over_height(self):
        h, hw = 0.35, 0.3
        tip = np.arctan(hw / h)
        below = force_angle_stability(rectangle(1.0, 2 * hw), [0.0, 0.0, h], tilt_about_x(tip - 1e-6))
        at = force_angle_stability(rectangle(1.0, 2 * hw), [0.0, 0.0, h], tilt_about_x(tip))
        beyond = force_angle_stability(rectangle(1.0, 2 * hw), [0.0, 0.0, h], tilt_about_x(tip + 1e-6))
        assert below.stable and below.min_angle_rad > 0.0
        assert_allclose(at.min_angle_rad, 0.0, atol=1e-12)
        assert not beyond.stable and beyond.min_angle_rad < 0.0 and beyond.measure < 0.0
        assert beyond.angle_edge_index == RR

    def test_raised_centre_of_mass_is_less_stable(self):
        heights = np.linspace(0.1, 1.5, 15)
        com = np.stack([np.zeros_like(heights), np.zeros_like(heights), heights], axis=-1)
        res = force_angle_stability(rocker_bogie(), com, GRAVITY_N)
        assert (np.diff(res.measure) < 0.0).all() and (np.diff(res.min_angle_rad) < 0.0).all()
        # The support-polygon margin cannot see the height (the thesis's point in 3.5.1).
        margin = support_polygon_margin(rocker_bogie(), com).margin_m
        assert_allclose(margin, 0.3, atol=1e-12)

    def test_matches_rotation_root_oracle_on_rough_footprints(self):
        rng = np.random.default_rng(11)
        pts, com = random_rocker_bogie(rng, 25, noise_m=0.06)
        force = GRAVITY_N + rng.normal(scale=8.0, size=(25, 3))
        res = force_angle_stability(pts, com, force)
        checked = 0
        for b in range(25):
            for k in np.nonzero(res.polygon.is_vertex[b])[0]:
                j = res.polygon.next_vertex[b, k]
                expected = tip_angle_oracle(pts[b, k], pts[b, j], com[b], force[b])
                assert_allclose(res.angles_rad[b, k], expected, atol=1e-9)
                checked += 1
        assert checked >= 100

    def test_moment_that_cancels_the_restoring_moment_gives_zero_angle(self):
        pts = rectangle(1.0, 0.6)
        com = np.array([0.05, 0.02, 0.3])
        # Right edge: axis +x through (-0.5, -0.3, 0).  Gravity's moment about it is -(0.32) * 68.67.
        restoring = np.dot(np.cross(com - pts[RR], GRAVITY_N), [1.0, 0.0, 0.0])
        res = force_angle_stability(pts, com, GRAVITY_N, moment_nm=[-restoring, 0.0, 0.0])
        assert_allclose(res.angles_rad[RR], 0.0, atol=1e-12)
        assert res.angle_edge_index == RR
        weaker = force_angle_stability(pts, com, GRAVITY_N, moment_nm=[-0.5 * restoring, 0.0, 0.0])
        stronger = force_angle_stability(pts, com, GRAVITY_N, moment_nm=[0.5 * restoring, 0.0, 0.0])
        plain = force_angle_stability(pts, com, GRAVITY_N)
        assert 0.0 < weaker.angles_rad[RR] < plain.angles_rad[RR] < stronger.angles_rad[RR]
        # A moment along the axis of another edge does not change this one.
        assert_allclose(weaker.angles_rad[1], plain.angles_rad[1], atol=1e-12)

    @pytest.mark.parametrize("seed", range(3))
    def test_moment_equivalent_to_total_moment_zero_crossing(self, seed):
        rng = np.random.default_rng(20 + seed)
        pts, com = random_rocker_bogie(rng, 1, noise_m=0.05)
        pts, com = pts[0], com[0]
        res = force_angle_stability(pts, com, GRAVITY_N)
        for k in np.nonzero(res.polygon.is_vertex)[0]:
            j = res.polygon.next_vertex[k]
            axis = (pts[j] - pts[k]) / np.linalg.norm(pts[j] - pts[k])
            gravity_moment = np.dot(np.cross(com - pts[k], GRAVITY_N), axis)
            balanced = force_angle_stability(pts, com, GRAVITY_N, moment_nm=-gravity_moment * axis)
            assert_allclose(balanced.angles_rad[k], 0.0, atol=1e-10)

    def test_force_along_an_axis_with_a_moment_about_it(self):
        # The force has no part normal to the side axes; the couple alone sets their angles.
        pts = rectangle(1.0, 0.6)
        res = force_angle_stability(pts, [0.0, 0.0, 0.3], [5.0, 0.0, 0.0], moment_nm=[2.0, 0.0, 0.0])
        assert_allclose(res.angles_rad[[0, 2]], [-np.pi / 2, np.pi / 2], atol=1e-12)  # right edge tips

    def test_moment_none_equals_zero_moment(self):
        rng = np.random.default_rng(12)
        pts, com = random_rocker_bogie(rng, 20)
        a = force_angle_stability(pts, com, GRAVITY_N)
        b = force_angle_stability(pts, com, GRAVITY_N, moment_nm=np.zeros(3))
        assert_allclose(a.angles_rad, b.angles_rad, atol=0.0)
        assert_allclose(a.weighted_angles, b.weighted_angles, atol=0.0)

    def test_scale_of_force_changes_measure_not_angle(self):
        a = force_angle_stability(rocker_bogie(), [0.0, 0.0, 0.3], GRAVITY_N)
        b = force_angle_stability(rocker_bogie(), [0.0, 0.0, 0.3], 2.0 * GRAVITY_N)
        assert_allclose(a.angles_rad, b.angles_rad, atol=1e-14)
        assert_allclose(b.measure, 2.0 * a.measure, rtol=1e-12)

    def test_lost_wheel_and_degenerate(self):
        mask = np.ones((2, 6), dtype=bool)
        mask[0, FR] = False
        mask[1, [MR, FR, RL, ML]] = False
        res = force_angle_stability(rocker_bogie(), [0.0, 0.0, 0.3], GRAVITY_N, in_contact=mask)
        diagonal = 0.5 * 0.3 / np.hypot(0.5, 0.6)
        assert_allclose(res.angles_rad[0, MR], np.arctan(diagonal / 0.3), atol=1e-12)
        assert_array_equal(res.degenerate, [False, True])
        assert res.min_angle_rad[1] == 0.0 and res.measure[1] == 0.0 and res.angle_edge_index[1] == -1
        assert not res.stable[1] and np.isposinf(res.angles_rad[1]).all()

    def test_batch_shapes_broadcast(self):
        rng = np.random.default_rng(13)
        pts, com = random_rocker_bogie(rng, 12)
        pts = pts.reshape(3, 4, 6, 3)
        force = np.array([GRAVITY_N, 1.5 * GRAVITY_N, GRAVITY_N + [5.0, 0.0, 0.0]])[:, None, :]  # (3, 1, 3)
        com = com.reshape(3, 4, 3)
        res = force_angle_stability(pts, com, force, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
        assert res.angles_rad.shape == (3, 4, 6) and res.measure.shape == (3, 4)
        for i in range(3):
            for j in range(4):
                one = force_angle_stability(pts[i, j], com[i, j], force[i, 0])
                assert_allclose(res.angles_rad[i, j], one.angles_rad, atol=1e-14)
                assert_allclose(res.measure[i, j], one.measure, atol=1e-12)

    def test_undefined_angles_raise(self):
        pts = rectangle(1.0, 0.6)
        with pytest.raises(StaticsError, match="zero"):
            force_angle_stability(pts, [0.0, 0.0, 0.3], [0.0, 0.0, 0.0])
        with pytest.raises(StaticsError, match="lies on the tip-over axis"):
            force_angle_stability(pts, [0.0, -0.3, 0.0], GRAVITY_N)
        with pytest.raises(StaticsError, match="parallel"):
            force_angle_stability(pts, [0.0, 0.0, 0.3], [1.0, 0.0, 0.0])
        with pytest.raises(StaticsError, match="parallel"):
            force_angle_stability(pts, [0.0, 0.0, 0.3], [1.0, 0.0, -1e-14])
        with pytest.raises(StaticsError, match="zero"):
            thesis_angle_margin(pts, [0.0, 0.0, 0.3], [0.0, 0.0, 0.0])


# --------------------------------------------------------------------------- thesis angle margin and normalisation


class TestThesisAngleMargin:
    def test_equals_angle_between_vertical_and_perpendicular_for_horizontal_edges(self):
        pts = rocker_bogie()
        com = np.array([0.1, -0.05, 0.3])
        res = thesis_angle_margin(pts, com, [0.0, 0.0, -1.0])
        for k in np.nonzero(res.polygon.is_vertex)[0]:
            j = res.polygon.next_vertex[k]
            axis = (pts[j] - pts[k]) / np.linalg.norm(pts[j] - pts[k])
            lever = (pts[k] - com) - np.dot(pts[k] - com, axis) * axis
            literal = np.arccos(np.dot(lever / np.linalg.norm(lever), [0.0, 0.0, -1.0]))
            assert_allclose(res.angles_rad[k], literal, atol=1e-12)

    def test_nominal_posture_gives_one_and_slope_gives_hand_ratio(self):
        pts = rocker_bogie()
        com = [0.0, 0.0, 0.35]
        nominal = thesis_angle_margin(pts, com, [0.0, 0.0, -9.81])
        side = np.arctan(0.3 / 0.35)
        end = np.arctan(0.5 / 0.35)
        expected = np.empty(6)
        expected[[RR, MR, FR, FL, ML, RL]] = [side, side, end, side, side, end]
        assert_allclose(nominal.contact_angles_rad, expected, atol=1e-12)
        flat = thesis_angle_margin(pts, com, [0.0, 0.0, -1.0], nominal_angles_rad=nominal.contact_angles_rad)
        assert_allclose(flat.margin, 1.0, atol=1e-12)
        slope = 0.25
        tilted = thesis_angle_margin(pts, com, tilt_about_x(slope), nominal_angles_rad=nominal.contact_angles_rad)
        assert_allclose(tilted.margin, (side - slope) / side, atol=1e-12)
        assert tilted.edge_index == RR
        assert_allclose(tilted.ratios[[RR, FL]], [(side - slope) / side, (side + slope) / side], atol=1e-12)

    def test_middle_wheel_edges_use_the_spanning_nominal(self):
        # On rough ground the right middle wheel sticks out and starts its own edge.
        nominal = thesis_angle_margin(rocker_bogie(), [0.0, 0.0, 0.35], [0.0, 0.0, -1.0]).contact_angles_rad
        rough = rocker_bogie(middle_half_track_m=0.33)
        res = thesis_angle_margin(rough, [0.0, 0.0, 0.35], [0.0, 0.0, -1.0], nominal_angles_rad=nominal)
        assert res.polygon.is_vertex[MR]
        assert_allclose(res.ratios[MR], res.angles_rad[MR] / nominal[RR], atol=1e-12)
        assert np.isfinite(res.margin)

    def test_degenerate_footprint(self):
        mask = np.zeros(6, dtype=bool)
        mask[[RR, MR, FR]] = True
        res = thesis_angle_margin(rocker_bogie(), [0.0, 0.0, 0.3], [0.0, 0.0, -1.0], in_contact=mask,
                                  nominal_angles_rad=np.ones(6))
        assert res.degenerate and res.margin == 0.0 and res.edge_index == -1
        assert_array_equal(res.contact_angles_rad, np.zeros(6))
        assert np.isposinf(res.angles_rad).all() and np.isposinf(res.ratios).all()

    def test_matches_force_angle_with_unit_gravity(self):
        rng = np.random.default_rng(14)
        pts, com = random_rocker_bogie(rng, 30)
        gravity = np.array([0.1, -0.2, -1.0])
        a = thesis_angle_margin(pts, com, gravity, up=[0.0, 0.0, 1.0])
        b = force_angle_stability(pts, com, 50.0 * gravity)
        assert_allclose(a.angles_rad, b.angles_rad, atol=1e-12)

    def test_missing_nominal_angle_is_rejected(self):
        nominal = np.array([0.7, np.nan, 0.9, 0.9, np.nan, 0.7])  # nothing for the middle wheels
        thesis_angle_margin(rocker_bogie(), [0.0, 0.0, 0.3], [0.0, 0.0, -1.0], nominal_angles_rad=nominal)
        with pytest.raises(RoverModelError, match="contact 1"):
            thesis_angle_margin(rocker_bogie(middle_half_track_m=0.4), [0.0, 0.0, 0.3], [0.0, 0.0, -1.0],
                                nominal_angles_rad=nominal)


class TestNormalisedMargin:
    def test_ratio_and_broadcast(self):
        assert_allclose(normalised_margin([0.15, 0.3, np.inf], 0.3), [0.5, 1.0, np.inf], atol=1e-15)
        assert_allclose(normalised_margin(np.ones((2, 3)), [1.0, 2.0, 4.0]), [[1.0, 0.5, 0.25]] * 2, atol=1e-15)

    def test_thesis_eq_3_43_on_a_slope(self):
        nominal = support_polygon_margin(rocker_bogie(), [0.0, 0.0, 0.3]).margin_m
        shifted = support_polygon_margin(rocker_bogie(), [0.0, -0.1, 0.3]).margin_m
        assert_allclose(normalised_margin(shifted, nominal), 0.2 / 0.3, atol=1e-12)

    @pytest.mark.parametrize("value, nominal", [(1.0, 0.0), (1.0, -1.0), (1.0, np.inf), (np.nan, 1.0),
                                                (-np.inf, 1.0), ([1.0, 2.0], [1.0, 2.0, 3.0])])
    def test_rejects_bad_input(self, value, nominal):
        with pytest.raises(RoverModelError):
            normalised_margin(value, nominal)


# --------------------------------------------------------------------------- reusing a polygon


class TestPolygonReuse:
    def test_measures_from_a_polygon_equal_measures_from_points(self):
        rng = np.random.default_rng(15)
        pts, com = random_rocker_bogie(rng, 200, noise_m=0.06)
        mask = rng.random((200, 6)) > 0.1
        up = np.array([0.05, -0.02, 1.0])
        poly = support_polygon(pts, up=up, in_contact=mask, cyclic_order=ROCKER_BOGIE_CYCLIC_ORDER)
        pairs = [
            (support_polygon_margin(poly, com), support_polygon_margin(pts, com, up=up, in_contact=mask),
             ("distances_m", "margin_m", "signed_margin_m", "edge_index")),
            (force_angle_stability(poly, com, GRAVITY_N),
             force_angle_stability(pts, com, GRAVITY_N, up=up, in_contact=mask),
             ("angles_rad", "weighted_angles", "measure", "angle_edge_index")),
            (thesis_angle_margin(poly, com, -up), thesis_angle_margin(pts, com, -up, in_contact=mask),
             ("angles_rad", "contact_angles_rad", "edge_index")),
        ]
        for reused, fresh, fields in pairs:
            assert_array_equal(reused.polygon.is_vertex, fresh.polygon.is_vertex)
            for field in fields:
                assert_allclose(getattr(reused, field), getattr(fresh, field), atol=1e-12, err_msg=field)

    def test_polygon_broadcasts_against_many_centres_of_mass(self):
        poly = support_polygon(rocker_bogie())
        heights = np.linspace(0.2, 0.6, 5)
        com = np.stack([np.zeros(5), np.zeros(5), heights], axis=-1)
        res = force_angle_stability(poly, com, GRAVITY_N)
        assert res.angles_rad.shape == (5, 6)
        assert_allclose(res.angles_rad[:, RR], np.arctan(0.3 / heights), atol=1e-12)

    @pytest.mark.parametrize("kwargs", [{"up": [0.0, 0.0, 1.0]}, {"in_contact": np.ones(6, dtype=bool)},
                                        {"cyclic_order": ROCKER_BOGIE_CYCLIC_ORDER}])
    def test_hull_options_with_a_polygon_are_rejected(self, kwargs):
        poly = support_polygon(rocker_bogie())
        with pytest.raises(RoverModelError, match="come with the SupportPolygon"):
            support_polygon_margin(poly, [0.0, 0.0, 0.3], **kwargs)


# --------------------------------------------------------------------------- input validation


GOOD = {"contact_points_m": rocker_bogie(), "com_m": np.array([0.0, 0.0, 0.3]), "force_n": GRAVITY_N}


@pytest.mark.parametrize("name", ["contact_points_m", "com_m", "force_n"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_are_rejected(name, bad):
    args = {key: value.copy() for key, value in GOOD.items()}
    args[name].reshape(-1)[1] = bad
    with pytest.raises(RoverModelError, match="finite"):
        force_angle_stability(args["contact_points_m"], args["com_m"], args["force_n"])
    if name != "force_n":
        with pytest.raises(RoverModelError, match="finite"):
            support_polygon_margin(args["contact_points_m"], args["com_m"])
        with pytest.raises(RoverModelError, match="finite"):
            thesis_angle_margin(args["contact_points_m"], args["com_m"], [0.0, 0.0, -1.0])


@pytest.mark.parametrize("kwargs, match", [
    ({"moment_nm": [0.0, np.nan, 0.0]}, "finite"),
    ({"up": [0.0, 0.0, np.inf]}, "finite"),
    ({"up": [0.0, 0.0, 0.0]}, "non-zero"),
    ({"in_contact": [1, 1, 1, 1, 1, 1]}, "boolean"),
    ({"in_contact": np.ones(5, dtype=bool)}, "shape"),
    ({"cyclic_order": [0, 1, 2, 3, 4, 4]}, "permutation"),
    ({"cyclic_order": [0, 1, 2]}, "permutation"),
    ({"tolerance_m": 0.0}, "tolerance_m"),
    ({"tolerance_m": float("nan")}, "tolerance_m"),
])
def test_bad_keywords_are_rejected(kwargs, match):
    with pytest.raises(RoverModelError, match=match):
        force_angle_stability(GOOD["contact_points_m"], GOOD["com_m"], GOOD["force_n"], **kwargs)


@pytest.mark.parametrize("points, com", [
    (np.zeros((6, 2)), np.zeros(3)),
    (np.zeros(3), np.zeros(3)),
    (np.zeros((6, 3)), np.zeros(2)),
    (np.zeros((2, 6, 3)), np.zeros((3, 3))),
    ("not numbers", np.zeros(3)),
    (np.zeros((6, 3)), None),
])
def test_bad_shapes_are_rejected(points, com):
    with pytest.raises(RoverModelError):
        support_polygon_margin(points, com)


# --------------------------------------------------------------------------- rover postures (stability_margin)


class TestRoverStabilityMargin:
    """stability_margin on solved postures: nominal on flat ground, tip-over on a side slope."""

    @staticmethod
    def _setup(name="fsrl"):
        from rover_model.geometry import preset

        return preset(name)

    @pytest.mark.parametrize("name", ["fsrl", "lsr1"])
    def test_flat_ground_gives_the_nominal_margins(self, name):
        from rover_model import terrain as terrain_mod
        from rover_model.kinematics import solve_posture
        from rover_model.stability import stability_margin

        g = self._setup(name)
        size = 8 * g.wheelbase_m
        t = terrain_mod.flat(size, size, spacing_m=g.wheel_radius_m / 2)
        for yaw in (0.0, 1.1, -2.5):
            m = stability_margin(solve_posture(t, g, size / 2, size / 2, yaw), g)
            assert_allclose(m.support_margin, 1.0, atol=1e-9)
            assert_allclose(m.force_angle_margin, 1.0, atol=1e-9)
            assert m.stable

    def test_side_slope_tips_at_the_rigid_rover_angle(self):
        """On a plane the linkage keeps its flat-ground shape, so the rover is a rigid body there: the force-angle
        margin reaches zero at atan(d / h), d the centre of mass's distance to the downhill edge and h its height,
        both measured on flat ground in the rover's frame."""
        from scipy.optimize import brentq

        from rover_model import terrain as terrain_mod
        from rover_model.kinematics import solve_posture
        from rover_model.stability import stability_margin

        g = self._setup("fsrl")
        flat = terrain_mod.flat(2.0, 2.0)
        p0 = solve_posture(flat, g, 1.0, 0.7, 0.0)
        m0 = stability_margin(p0, g)
        com = m0.center_of_mass_m
        right_edge_y = p0.contact_points_m[[0, 2], 1].mean()
        expected = math.atan((com[1] - right_edge_y) / com[2])

        def margin(angle):
            # The slope rises to the left (+y): the rover tips about its right edge.
            t = terrain_mod.slope(angle, azimuth_rad=math.pi / 2, length_m=2.0, width_m=2.0)
            return float(stability_margin(solve_posture(t, g, 1.0, 0.7, 0.0), g).force_angle_margin)

        assert margin(expected - 0.05) > 0 > margin(expected + 0.05)
        tip = brentq(margin, expected - 0.05, expected + 0.05, xtol=1e-12)
        assert_allclose(tip, expected, atol=1e-9)

    def test_batch_with_unsolved_rows_and_arm_configuration(self):
        from dataclasses import replace

        from rover_model import terrain as terrain_mod
        from rover_model.kinematics import solve_posture_batch
        from rover_model.stability import stability_margin

        g = self._setup("lsr1")
        t = terrain_mod.flat(4.0, 4.0, spacing_m=0.05)
        batch = solve_posture_batch(t, g, [2.0, 3.99], [1.7, 1.7], [0.0, 0.0])
        m = stability_margin(batch, g)
        assert np.isfinite(m.support_margin[0]) and np.isnan(m.support_margin[1])
        # Reaching far out to the right with the arm moves the centre of mass and lowers the margins there.
        arm = g.mass.manipulator.with_joint_angles((-math.pi / 2, 0.0, 0.0))
        reach = g.with_mass(replace(g.mass, manipulator=arm))
        m2 = stability_margin(solve_posture_batch(t, reach, [2.0], [1.7], [0.0]), reach)
        assert m2.center_of_mass_m[0, 1] < m.center_of_mass_m[0, 1]
        assert m2.force_angle_margin[0] < m.force_angle_margin[0]
        with pytest.raises(RoverModelError, match="gravity"):
            stability_margin(batch, g, gravity_m_s2=-1.0)
