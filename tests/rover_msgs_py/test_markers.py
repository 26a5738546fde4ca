"""RViz markers of rover_msgs_py.markers: types, counts, stable ids, frames, geometry, arrows, terrain decimation.

No ROS graph is needed: the markers are built from postures solved here and checked against the posture's own
points; every array also goes through CDR serialisation.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ros_helpers import ros_modules

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    from rover_model import terrain as terrain_mod
    from rover_model.geometry import preset
    from rover_model.kinematics import solve_posture
    from rover_msgs_py import markers
    from rover_msgs_py.errors import MessageError

    return ros_modules(Marker=Marker, MarkerArray=MarkerArray, serialize=serialize_message,
                       deserialize=deserialize_message, terrain=terrain_mod, preset=preset,
                       solve_posture=solve_posture, markers=markers, MessageError=MessageError)


@pytest.fixture(scope="module")
def case(ros):
    """The lab rover on an 18 degree slope, turned across it (every link and force direction non-trivial)."""
    g = ros.preset("fsrl")
    t = ros.terrain.slope(math.radians(18.0), length_m=1.5, width_m=1.2, spacing_m=0.05)
    return g, t, ros.solve_posture(t, g, 0.6, 0.5, 0.3)


NORMAL = np.array([4.9, 15.8, 1.9, 8.5, 17.7, 2.3])
TRACTION = np.array([0.6, 1.0, -0.2, 0.6, 1.0, 0.0])


def _xyz(points):
    return np.array([(p.x, p.y, p.z) for p in points])


def _round_trip(ros, array):
    copy = ros.deserialize(ros.serialize(array), ros.MarkerArray)
    assert len(copy.markers) == len(array.markers)
    return copy


def _by_key(array):
    return {(m.ns, m.id): m for m in array.markers}


def test_rover_markers_types_counts_ids_and_frames(ros, case):
    g, _, p = case
    array = ros.markers.rover_markers(g, p, 12.5, normal_forces_n=NORMAL, traction_forces_n=TRACTION)
    _round_trip(ros, array)
    m = ros.markers
    expected = [(ns, i) for ns, ids in m.ROVER_MARKER_IDS.items() for i in ids]
    assert [(k.ns, k.id) for k in array.markers] == expected
    assert len(expected) == 1 + 2 + 2 + 6 + 6 + 6
    types = {m.BODY_NS: ros.Marker.LINE_LIST, m.ROCKERS_NS: ros.Marker.LINE_LIST, m.BOGIES_NS: ros.Marker.LINE_LIST,
             m.WHEELS_NS: ros.Marker.CYLINDER, m.NORMAL_FORCES_NS: ros.Marker.ARROW,
             m.TRACTION_FORCES_NS: ros.Marker.ARROW}
    zero_traction = {i for i, t in enumerate(TRACTION) if t == 0.0}
    for k in array.markers:
        assert k.header.frame_id == "map"
        assert (k.header.stamp.sec, k.header.stamp.nanosec) == (12, 500_000_000)
        assert k.lifetime.sec == 0 and k.lifetime.nanosec == 0     # forever, replaced by the next update
        if k.ns == m.TRACTION_FORCES_NS and k.id in zero_traction:
            assert k.action == ros.Marker.DELETE                   # no degenerate arrow
        else:
            assert k.action == ros.Marker.ADD and k.type == types[k.ns]
    # Another posture and other forces: the same (ns, id) in the same order, so RViz replaces in place.
    q = ros.solve_posture(case[1], g, 0.9, 0.6, -0.5)
    other = ros.markers.rover_markers(g, q, 13.0, normal_forces_n=NORMAL[::-1], traction_forces_n=TRACTION + 1.0)
    assert [(k.ns, k.id) for k in other.markers] == expected
    assert all(k.action == ros.Marker.ADD for k in other.markers)


def test_links_and_wheels_sit_on_the_posture(ros, case):
    g, _, p = case
    by = _by_key(ros.markers.rover_markers(g, p, 0.0))
    piv, centers = p.pivot_positions_m, p.wheel_centers_m
    for side in (0, 1):
        rocker = _xyz(by[("rockers", side)].points)
        assert_allclose(rocker, [piv[2 * side], centers[3 * side], piv[2 * side], piv[2 * side + 1]], atol=1e-12)
        bogie = _xyz(by[("bogies", side)].points)
        assert_allclose(bogie, [piv[2 * side + 1], centers[3 * side + 1], piv[2 * side + 1], centers[3 * side + 2]],
                        atol=1e-12)
    body = _xyz(by[("body", 0)].points)
    assert body.shape == (10, 3)                                    # rectangle (4 segments) and the axle
    assert_allclose(body[-2:], [piv[0], piv[2]], atol=1e-12)
    x_body = p.rotation[:, 0]
    assert_allclose(np.linalg.norm(body[1] - body[0]), g.wheelbase_m / 2.0, rtol=1e-12)
    assert_allclose(np.cross(body[1] - body[0], x_body), 0.0, atol=1e-12)
    for link in (("body", 0), ("rockers", 0), ("bogies", 1)):
        assert by[link].scale.x == pytest.approx(0.1 * g.wheel_radius_m)
    for i in range(6):
        w = by[("wheels", i)]
        assert_allclose([w.pose.position.x, w.pose.position.y, w.pose.position.z], centers[i], atol=1e-12)
        assert (w.scale.x, w.scale.y, w.scale.z) == pytest.approx((2 * g.wheel_radius_m, 2 * g.wheel_radius_m,
                                                                   g.wheel_width_m))
        o = w.pose.orientation
        x, y, z, s = o.x, o.y, o.z, o.w
        axis = np.array([2 * (x * z + y * s), 2 * (y * z - x * s), 1 - 2 * (x * x + y * y)])   # marker z in map
        assert_allclose(axis, p.rotation[:, 1], atol=1e-12)        # along the axle (body y)
        assert math.isclose(x * x + y * y + z * z + s * s, 1.0, rel_tol=1e-12)


def test_force_arrows_start_at_the_contacts_and_scale_with_the_force(ros, case):
    g, _, p = case
    for scale in (0.01, 0.003):
        by = _by_key(ros.markers.rover_markers(g, p, 0.0, normal_forces_n=NORMAL, traction_forces_n=TRACTION,
                                               force_arrow_scale_m_per_n=scale))
        for i in range(6):
            n = _xyz(by[("normal_forces", i)].points)
            assert_allclose(n[0], p.contact_points_m[i], atol=1e-12)
            # Along the posture's contact normal (the planar model's normal force direction), scale N long.
            assert_allclose(n[1] - n[0], scale * NORMAL[i] * p.contact_normals[i], atol=1e-12)
            if TRACTION[i] == 0.0:
                continue
            t = _xyz(by[("traction_forces", i)].points)
            assert_allclose(t[0], p.contact_points_m[i], atol=1e-12)
            d = t[1] - t[0]
            assert_allclose(np.linalg.norm(d), scale * abs(TRACTION[i]), rtol=1e-12)
            assert abs(d @ p.contact_normals[i]) < 1e-12            # in the ground plane
            assert abs(d @ p.rotation[:, 1]) < 1e-12                # in the wheel plane
            heading = np.array([math.cos(p.yaw_rad), math.sin(p.yaw_rad), 0.0])
            assert np.sign(d @ heading) == np.sign(TRACTION[i])    # backwards when T < 0
        assert by[("normal_forces", 0)].scale.x == pytest.approx(0.12 * g.wheel_radius_m)
    # Without forces every arrow is deleted.
    bare = ros.markers.rover_markers(g, p, 0.0)
    assert all(k.action == ros.Marker.DELETE for k in bare.markers if k.type == ros.Marker.ARROW or
               k.ns in ("normal_forces", "traction_forces"))


def test_wheel_colours_follow_the_levels(ros, case):
    g, _, p = case
    S = ros.DiagnosticStatus
    levels = [S.OK, S.WARN, S.ERROR, S.STALE, S.OK, None]
    by = _by_key(ros.markers.rover_markers(g, p, 0.0, wheel_levels=levels))
    colours = [(c.r, c.g, c.b, c.a) for c in (by[("wheels", i)].color for i in range(6))]
    assert colours[0] == colours[4]
    assert len({colours[i] for i in range(4)} | {colours[5]}) == 5   # OK, WARN, ERROR, STALE, none: all distinct
    red, green = colours[2], colours[0]
    assert red[0] > 0.8 and red[1] < 0.2 and green[1] > 0.6 and green[0] < 0.3
    assert all(c[3] == 1.0 for c in colours)
    with pytest.raises(ros.MessageError, match="6 levels"):
        ros.markers.rover_markers(g, p, 0.0, wheel_levels=[S.OK] * 5)
    with pytest.raises(ros.MessageError, match="level"):
        ros.markers.level_color(b"\x07")


def test_invalid_inputs_are_refused(ros, case):
    g, _, p = case
    for kwargs, words in [({"normal_forces_n": [1.0] * 5}, "normal forces"),
                          ({"traction_forces_n": [0.0, math.nan, 0, 0, 0, 0]}, "traction forces"),
                          ({"force_arrow_scale_m_per_n": 0.0}, "force_arrow_scale_m_per_n"),
                          ({"force_arrow_scale_m_per_n": math.inf}, "force_arrow_scale_m_per_n")]:
        with pytest.raises(ros.MessageError, match=words):
            ros.markers.rover_markers(g, p, 0.0, **kwargs)
    with pytest.raises(ros.MessageError, match="stamp"):
        ros.markers.rover_markers(g, p, -1.0)


def test_delete_markers(ros):
    m = ros.markers
    array = _round_trip(ros, m.delete_rover_markers(3.0))
    assert [(k.ns, k.id) for k in array.markers] == [(ns, i) for ns, ids in m.ROVER_MARKER_IDS.items() for i in ids]
    assert all(k.action == ros.Marker.DELETE and k.header.frame_id == "map" for k in array.markers)
    assert all(k.ns != m.TERRAIN_NS for k in array.markers)        # the terrain stays
    terrain = m.delete_terrain_marker()
    assert (terrain.ns, terrain.id, terrain.action) == (m.TERRAIN_NS, 0, ros.Marker.DELETE)
    assert m.delete_all_marker().action == ros.Marker.DELETEALL


@pytest.mark.parametrize("shape, budget, step", [
    ((25, 31), 10**6, 1),            # the whole grid: 6 * 24 * 30 = 4320 points
    ((25, 31), 4320, 1),
    ((25, 31), 4319, 2),
    ((25, 31), 1100, 2),             # step 2: 12 x 15 cells = 1080 points
    ((25, 31), 1079, 3),
    ((99, 123), 20_000, 2),          # the Mars platform at 0.025 m
    ((2, 2), 6, 1),
    ((5, 400), 6, 399),              # one cell left, spanning the whole map
])
def test_terrain_decimation_step_is_the_smallest_within_budget(ros, shape, budget, step):
    m = ros.markers

    def points(k):
        cells = [math.ceil((n - 1) / k) for n in shape]
        return 6 * cells[0] * cells[1]

    got = m.terrain_decimation_step(shape, budget)
    assert got == step
    assert points(got) <= budget
    assert got == 1 or points(got - 1) > budget


def test_terrain_decimation_refuses_impossible_budgets(ros):
    for shape, budget in [((10, 10), 5), ((10, 10), 6.5), ((10, 10), True), ((1, 10), 100)]:
        with pytest.raises(ros.MessageError):
            ros.markers.terrain_decimation_step(shape, budget)


def test_terrain_mesh_is_the_terrain_surface(ros):
    t = ros.terrain.random_rough(rms_height_m=0.01, correlation_length_m=0.1, seed=4, length_m=0.6, width_m=0.4,
                                 spacing_m=0.05)
    n_rows, n_cols = t.shape
    full = ros.markers.terrain_mesh_vertices(t, 10**6)
    assert full.shape == (6 * (n_rows - 1) * (n_cols - 1), 3)
    # Every vertex is a grid point; every triangle's centroid lies on the terrain's own facet there.
    assert_allclose(full[:, 2], t.height(full[:, 0], full[:, 1]), atol=1e-15)
    tri = full.reshape(-1, 3, 3)
    centroid = tri.mean(axis=1)
    assert_allclose(centroid[:, 2], t.height(centroid[:, 0], centroid[:, 1]), atol=1e-12)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(normals[:, 2] > 0.0)                              # counter-clockwise from above
    # Decimated: within the budget, still covering the whole map, vertices still on grid points of the terrain.
    budget = 200
    coarse = ros.markers.terrain_mesh_vertices(t, budget)
    assert 0 < coarse.shape[0] <= budget and coarse.shape[0] % 6 == 0
    assert_allclose([coarse[:, 0].min(), coarse[:, 0].max(), coarse[:, 1].min(), coarse[:, 1].max()],
                    [t.x_min_m, t.x_max_m, t.y_min_m, t.y_max_m], atol=1e-12)
    assert_allclose(coarse[:, 2], t.height(coarse[:, 0], coarse[:, 1]), atol=1e-15)
    assert np.all(np.cross(coarse.reshape(-1, 3, 3)[:, 1] - coarse.reshape(-1, 3, 3)[:, 0],
                           coarse.reshape(-1, 3, 3)[:, 2] - coarse.reshape(-1, 3, 3)[:, 0])[:, 2] > 0.0)


def test_terrain_marker(ros):
    t = ros.terrain.step_then_slope(width_m=1.2)
    marker = ros.markers.terrain_marker(t, 2.0, max_points=5000)
    copy = _round_trip(ros, ros.MarkerArray(markers=[marker])).markers[0]
    assert (copy.ns, copy.id, copy.type, copy.action) == ("terrain", 0, ros.Marker.TRIANGLE_LIST, ros.Marker.ADD)
    assert copy.header.frame_id == "map" and copy.header.stamp.sec == 2
    assert 0 < len(copy.points) <= 5000 and len(copy.colors) == len(copy.points)
    assert (copy.scale.x, copy.scale.y, copy.scale.z) == (1.0, 1.0, 1.0)
    assert_allclose(_xyz(copy.points), ros.markers.terrain_mesh_vertices(t, 5000), atol=0)
    # Colours by height: the lowest and highest vertices take the two ends of the ramp, all opaque.
    z = _xyz(copy.points)[:, 2]
    low, high = copy.colors[int(np.argmin(z))], copy.colors[int(np.argmax(z))]
    assert high.r > low.r and high.g > low.g and high.b > low.b
    assert all(c.a == 1.0 for c in copy.colors)
    flat = ros.markers.terrain_marker(ros.terrain.flat(0.3, 0.3, spacing_m=0.1), 0.0)
    assert len({(c.r, c.g, c.b) for c in flat.colors}) == 1
