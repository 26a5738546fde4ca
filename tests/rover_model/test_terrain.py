"""Tests of the altitude-matrix terrain (thesis section 2.4.2) and its constructors."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rover_model.errors import OffMapError, RoverModelError, TerrainError
from rover_model.terrain import (
    DEFAULT_SPACING_M,
    LAB_WHEEL_DIAMETER_M,
    MarsPlatformLayout,
    Terrain,
    ditch,
    flat,
    from_file,
    mars_platform,
    random_rough,
    slope,
    step,
    step_then_slope,
)

DEG = math.pi / 180.0


def random_terrain(seed: int = 7, shape=(7, 9), spacing_m=0.3, origin_m=(-1.2, 0.7)) -> Terrain:
    rng = np.random.default_rng(seed)
    return Terrain(rng.normal(scale=0.2, size=shape), spacing_m, origin_m, name="random grid")


def facet_slopes_deg(terrain: Terrain, x_lo, x_hi, y_lo, y_hi) -> np.ndarray:
    """Slope angle of every facet whose cell lies inside the box, from facet centroids."""
    h = terrain.spacing_m
    x0, y0 = terrain.origin_m
    c = np.arange(terrain.n_cols - 1)
    r = np.arange(terrain.n_rows - 1)
    cx = x0 + c * h
    cy = y0 + r * h
    cx = cx[(cx >= x_lo - 1e-9) & (cx + h <= x_hi + 1e-9)]
    cy = cy[(cy >= y_lo - 1e-9) & (cy + h <= y_hi + 1e-9)]
    assert cx.size and cy.size, "box holds no whole cell"
    gx, gy = np.meshgrid(cx, cy)
    angles = []
    for fx, fy in ((1 / 3, 1 / 3), (2 / 3, 2 / 3)):  # lower-left, upper-right centroids
        _, dzdx, dzdy = terrain.height_and_gradient(gx + fx * h, gy + fy * h)
        angles.append(np.degrees(np.arctan(np.hypot(dzdx, dzdy))))
    return np.concatenate([a.ravel() for a in angles])


# --------------------------------------------------------------------------- #
# Equations 2-1 to 2-4 on a hand-computed grid
# --------------------------------------------------------------------------- #
# M[row, col], row <-> y, col <-> x; h = 0.5 m; origin (1.0, -2.0) m.
HAND_M = np.array([[0.0, 1.0, 3.0], [2.0, 4.0, 5.0], [1.0, 0.0, 2.0]])
HAND = Terrain(HAND_M, 0.5, (1.0, -2.0), name="hand")

# (x, y, z, dz/dx, dz/dy), worked by hand from equations 2-1..2-4.
HAND_CASES = [
    # cell (0,0), dx=dy=0.1: lower, z = 0 + 0.2*1 + 0.2*2
    (1.1, -1.9, 0.6, 2.0, 4.0),
    # cell (0,0), dx=dy=0.4: upper, z = 4 - 0.2*(4-2) - 0.2*(4-1)
    (1.4, -1.6, 3.0, 4.0, 6.0),
    # cell (0,0) on the anti-diagonal dx=0.3, dy=0.2 (rounding may pick either
    # facet, so no gradient): lower, z = 0 + 0.6*1 + 0.4*2 = upper 4 - 0.4*2 - 0.6*3
    (1.3, -1.8, 1.4, None, None),
    # cell (0,1), dx=0.4, dy=0.3: upper, z = 5 - 0.2*(5-4) - 0.4*(5-3)
    (1.9, -1.7, 4.0, 2.0, 4.0),
    # cell (1,1) on the diagonal dx=dy=0.25: lower, z = 4 + 0.5*(5-4) + 0.5*(0-4)
    (1.75, -1.25, 2.5, 2.0, -8.0),
    # grid points
    (1.0, -2.0, 0.0, 2.0, 4.0),
    (1.5, -1.5, 4.0, 2.0, -8.0),
    # last grid lines: corner (2,2), edge point (1,2), top edge x=1.2
    (2.0, -1.0, 2.0, 4.0, -6.0),
    (2.0, -1.5, 5.0, 2.0, -8.0),
    (1.2, -1.0, 0.6, -2.0, -8.0),
    # cell (1,0), dx=0.2, dy=0.1: lower, z = 2 + 0.4*(4-2) + 0.2*(1-2)
    (1.2, -1.4, 2.6, 4.0, -2.0),
]


@pytest.mark.parametrize("x, y, z, dzdx, dzdy", HAND_CASES)
def test_height_hand_computed(x, y, z, dzdx, dzdy):
    assert_allclose(HAND.height(x, y), z, atol=1e-12)
    zz, gx, gy = HAND.height_and_gradient(x, y)
    assert_allclose(zz, z, atol=1e-12)
    if dzdx is not None:
        assert_allclose([gx, gy], [dzdx, dzdy], atol=1e-11)


def test_height_hand_computed_vectorised_matches_scalar():
    cases = [c for c in HAND_CASES if c[3] is not None] * 3  # > 8 points: the array path
    xs = np.array([c[0] for c in cases])
    ys = np.array([c[1] for c in cases])
    z, gx, gy = HAND.height_and_gradient(xs, ys)
    assert_allclose(z, [c[2] for c in cases], atol=1e-12)
    assert_allclose(gx, [c[3] for c in cases], atol=1e-11)
    assert_allclose(gy, [c[4] for c in cases], atol=1e-11)
    assert_allclose(HAND.height([c[0] for c in HAND_CASES] * 2, [c[1] for c in HAND_CASES] * 2),
                    [c[2] for c in HAND_CASES] * 2, atol=1e-12)


def test_extent_and_indexing_convention():
    assert HAND.shape == (3, 3) and HAND.n_rows == 3 and HAND.n_cols == 3
    assert (HAND.x_min_m, HAND.x_max_m, HAND.y_min_m, HAND.y_max_m) == (1.0, 2.0, -2.0, -1.0)
    t = Terrain(np.arange(6.0).reshape(2, 3), 1.0, (10.0, 20.0))
    # Column c <-> x, row r <-> y: heights_m[1, 2] sits at (x0 + 2h, y0 + h).
    assert_allclose(t.height(12.0, 21.0), 5.0, atol=1e-15)
    assert_allclose(t.height(12.0, 20.0), 2.0, atol=1e-15)
    assert_allclose(t.height(10.0, 21.0), 3.0, atol=1e-15)


@pytest.mark.parametrize("seed", [0, 1])
def test_vertices_are_interpolated_exactly(seed):
    t = random_terrain(seed)
    r, c = np.mgrid[0 : t.n_rows, 0 : t.n_cols]
    x = t.origin_m[0] + c * t.spacing_m
    y = t.origin_m[1] + r * t.spacing_m
    assert_allclose(t.height(x, y), t.heights_m, atol=1e-12)


# --------------------------------------------------------------------------- #
# Independent oracle: scipy's Delaunay linear interpolation
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("seed", [3, 4])
def test_height_matches_scipy_triangulation(seed):
    """A shear x' = x + e (y - y0) makes Delaunay pick our anti-diagonal in every
    cell; linear interpolation is invariant under the affine shear."""
    from scipy.interpolate import LinearNDInterpolator

    t = random_terrain(seed, shape=(6, 8))
    r, c = np.mgrid[0 : t.n_rows, 0 : t.n_cols]
    x0, y0 = t.origin_m
    gx = x0 + c * t.spacing_m
    gy = y0 + r * t.spacing_m
    shear = 0.2
    oracle = LinearNDInterpolator(np.column_stack([(gx + shear * (gy - y0)).ravel(), gy.ravel()]), t.heights_m.ravel())
    rng = np.random.default_rng(seed)
    qx = rng.uniform(t.x_min_m + 1e-6, t.x_max_m - 1e-6, 5000)
    qy = rng.uniform(t.y_min_m + 1e-6, t.y_max_m - 1e-6, 5000)
    expected = oracle(qx + shear * (qy - y0), qy)
    assert not np.isnan(expected).any()
    assert_allclose(t.height(qx, qy), expected, atol=1e-12)


# --------------------------------------------------------------------------- #
# Continuity
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("seed", [11, 12])
def test_height_is_continuous_across_every_edge(seed):
    t = random_terrain(seed)
    h = t.spacing_m
    x0, y0 = t.origin_m
    eps = 1e-9
    lipschitz = 2.0 * np.abs(np.diff(t.heights_m, axis=0)).max() / h + 2.0 * np.abs(
        np.diff(t.heights_m, axis=1)
    ).max() / h
    tol = 4.0 * lipschitz * eps + 1e-12
    s = np.linspace(0.0, 1.0, 401)[1:-1]  # fractions along an edge, ends excluded
    # Vertical grid lines x = x0 + c h, all interior columns, dense y.
    for c in range(1, t.n_cols - 1):
        y = y0 + s * (t.y_max_m - y0)
        xl = np.full_like(y, x0 + c * h - eps)
        xr = np.full_like(y, x0 + c * h + eps)
        assert_allclose(t.height(xl, y), t.height(xr, y), atol=tol)
    # Horizontal grid lines.
    for r in range(1, t.n_rows - 1):
        x = x0 + s * (t.x_max_m - x0)
        yb = np.full_like(x, y0 + r * h - eps)
        ya = np.full_like(x, y0 + r * h + eps)
        assert_allclose(t.height(x, yb), t.height(x, ya), atol=tol)
    # Anti-diagonal of every cell, both sides.
    rr, cc = np.mgrid[0 : t.n_rows - 1, 0 : t.n_cols - 1]
    sd = np.linspace(0.02, 0.98, 25)
    xd = x0 + (cc[..., None] + sd) * h
    yd = y0 + (rr[..., None] + 1.0 - sd) * h
    d = eps / math.sqrt(2.0)
    assert_allclose(t.height(xd - d, yd - d), t.height(xd + d, yd + d), atol=tol)


def test_scalar_path_agrees_with_array_path():
    t = random_rough(seed=5)
    rng = np.random.default_rng(8)
    x = rng.uniform(t.x_min_m, t.x_max_m, 300)
    y = rng.uniform(t.y_min_m, t.y_max_m, 300)
    x[:4] = [t.x_min_m, t.x_max_m, t.x_max_m, t.x_min_m]
    y[:4] = [t.y_min_m, t.y_max_m, t.y_min_m, t.y_max_m]
    z_arr, gx_arr, gy_arr = t.height_and_gradient(x, y)
    singles = np.array([np.hstack(t.height_and_gradient(a, b)) for a, b in zip(x, y)])
    assert_allclose(singles[:, 0], z_arr, atol=1e-14)
    assert_allclose(singles[:, 1], gx_arr, atol=1e-12)
    assert_allclose(singles[:, 2], gy_arr, atol=1e-12)
    pairs = np.array([t.height(x[i : i + 6], y[i : i + 6]) for i in range(0, 300, 6)]).ravel()
    assert_allclose(pairs, z_arr, atol=1e-14)


def test_chunked_evaluation_is_seamless():
    from rover_model import terrain as terrain_module

    t = random_rough(seed=9)
    n = 2 * terrain_module._CHUNK + 17
    rng = np.random.default_rng(2)
    x = rng.uniform(t.x_min_m, t.x_max_m, n)
    y = rng.uniform(t.y_min_m, t.y_max_m, n)
    whole = t.height(x, y)
    parts = np.concatenate([t.height(x[i : i + 1000], y[i : i + 1000]) for i in range(0, n, 1000)])
    assert_array_equal(whole, parts)


# --------------------------------------------------------------------------- #
# Gradient and normal
# --------------------------------------------------------------------------- #
def interior_facet_points(t: Terrain, n: int, seed: int, margin: float = 0.05):
    """Random points at least ``margin`` h away from every facet edge."""
    rng = np.random.default_rng(seed)
    r = rng.integers(0, t.n_rows - 1, n)
    c = rng.integers(0, t.n_cols - 1, n)
    upper = rng.random(n) < 0.5
    a = rng.uniform(margin, 1 - 2 * margin, n)
    b = rng.uniform(margin, 1 - 2 * margin, n)
    swap = a + b > 1 - margin
    a, b = np.where(swap, 1 - margin - b, a), np.where(swap, 1 - margin - a, b)
    a = np.clip(a, margin, None)
    b = np.clip(b, margin, None)
    fx = np.where(upper, 1 - a, a)
    fy = np.where(upper, 1 - b, b)
    return t.origin_m[0] + (c + fx) * t.spacing_m, t.origin_m[1] + (r + fy) * t.spacing_m


@pytest.mark.parametrize("seed", [21, 22])
def test_gradient_and_normal_match_finite_differences(seed):
    t = random_rough(seed=seed, rms_height_m=0.02, correlation_length_m=0.1, origin_m=(3.0, -4.0))
    x, y = interior_facet_points(t, 2000, seed)
    step_m = 1e-4 * t.spacing_m  # stays inside the facet (margin 0.05 h)
    fd_x = (t.height(x + step_m, y) - t.height(x - step_m, y)) / (2 * step_m)
    fd_y = (t.height(x, y + step_m) - t.height(x, y - step_m)) / (2 * step_m)
    z, dzdx, dzdy = t.height_and_gradient(x, y)
    assert_allclose(z, t.height(x, y), atol=1e-15)
    assert_allclose(dzdx, fd_x, atol=1e-8)
    assert_allclose(dzdy, fd_y, atol=1e-8)
    n = t.normal(x, y)
    assert n.shape == (2000, 3)
    assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-14)
    assert (n[:, 2] > 0).all()
    # Orthogonal to the two facet tangents measured by finite differences.
    assert_allclose(n[:, 0] + n[:, 2] * fd_x, 0.0, atol=1e-8)
    assert_allclose(n[:, 1] + n[:, 2] * fd_y, 0.0, atol=1e-8)


def test_broadcasting_shapes():
    t = flat()
    x = np.linspace(0.1, 1.9, 5)[:, None]
    y = np.linspace(0.1, 0.9, 4)[None, :]
    assert t.height(x, y).shape == (5, 4)
    z, gx, gy = t.height_and_gradient(x, y)
    assert z.shape == gx.shape == gy.shape == (5, 4)
    assert t.normal(x, y).shape == (5, 4, 3)
    assert t.height(1.0, 0.5).shape == ()
    assert t.normal(1.0, 0.5).shape == (3,)
    assert t.height(np.zeros((0,)), np.zeros((0,))).shape == (0,)
    assert t.contains(x, y).shape == (5, 4)
    big = np.full((3, 7, 11), 0.5)
    assert t.height(big, 0.25).shape == (3, 7, 11)
    with pytest.raises(RoverModelError):
        t.height(np.zeros(3), np.zeros(4))


# --------------------------------------------------------------------------- #
# Validation of the terrain itself
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_heights_rejected_with_count_and_first_location(bad):
    m = np.zeros((4, 5))
    m[2, 3] = bad
    m[3, 1] = bad
    with pytest.raises(TerrainError, match=r"2 non-finite.*row 2, col 3"):
        Terrain(m, 0.1)


@pytest.mark.parametrize(
    "heights",
    [np.zeros((1, 5)), np.zeros((5, 1)), np.zeros(5), np.zeros((2, 2, 2)), np.zeros((0, 0)), 1.0],
)
def test_bad_grid_shapes_rejected(heights):
    with pytest.raises(TerrainError):
        Terrain(heights, 0.1)


@pytest.mark.parametrize("heights", [np.array([["a", "b"], ["c", "d"]]), np.ones((2, 2), dtype=complex)])
def test_non_real_heights_rejected(heights):
    with pytest.raises(TerrainError, match="real numeric"):
        Terrain(heights, 0.1)


@pytest.mark.parametrize("spacing", [0.0, -1.0, np.nan, np.inf, "abc", None, True])
def test_bad_spacing_rejected(spacing):
    with pytest.raises(TerrainError, match="spacing_m"):
        Terrain(np.zeros((3, 3)), spacing)


@pytest.mark.parametrize("origin", [(np.nan, 0.0), (0.0, np.inf), (1.0,), (1.0, 2.0, 3.0), 5.0])
def test_bad_origin_rejected(origin):
    with pytest.raises(TerrainError, match="origin_m"):
        Terrain(np.zeros((3, 3)), 0.1, origin)


def test_heights_are_a_read_only_private_copy():
    src = np.arange(12, dtype=np.int64).reshape(3, 4)
    t = Terrain(src, 0.5)
    assert t.heights_m.dtype == np.float64
    assert not t.heights_m.flags.writeable
    src[0, 0] = 99
    assert t.heights_m[0, 0] == 0.0
    with pytest.raises(ValueError):
        t.heights_m[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.spacing_m = 1.0  # type: ignore[misc]


def test_fingerprint_identifies_content_not_name():
    a = random_terrain(1)
    b = Terrain(a.heights_m, a.spacing_m, a.origin_m, name="other")
    assert a.fingerprint == b.fingerprint and len(a.fingerprint) == 16
    assert a != b and a == a  # identity equality
    m = np.array(a.heights_m)
    m[3, 4] = np.nextafter(m[3, 4], np.inf)
    assert Terrain(m, a.spacing_m, a.origin_m).fingerprint != a.fingerprint
    assert Terrain(a.heights_m, a.spacing_m * 2, a.origin_m).fingerprint != a.fingerprint
    assert Terrain(a.heights_m, a.spacing_m, (0.0, 0.0)).fingerprint != a.fingerprint
    assert Terrain(a.heights_m.T, a.spacing_m, a.origin_m).fingerprint != a.fingerprint
    # Stable across runs: a fixed grid has a fixed hash.
    assert Terrain(np.zeros((2, 2)), 1.0).fingerprint == Terrain(np.zeros((2, 2)), 1.0).fingerprint
    assert a.with_name("x").fingerprint == a.fingerprint and a.with_name("x").name == "x"


def test_pickle_and_copy_keep_terrain_valid_and_read_only():
    t = random_terrain(2)
    for other in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t), copy.copy(t)):
        assert other.fingerprint == t.fingerprint and other.name == t.name
        assert not other.heights_m.flags.writeable
        assert_allclose(other.height(0.0, 1.5), t.height(0.0, 1.5), atol=0)


def test_repr_is_short():
    text = repr(mars_platform())
    assert "mars_platform" in text and "fingerprint" in text and len(text) < 300


# --------------------------------------------------------------------------- #
# Off-map points
# --------------------------------------------------------------------------- #
OFF_MAP = [
    (np.nextafter(1.0, 0.0), -1.5),  # just west of x_min
    (np.nextafter(2.0, 3.0), -1.5),  # just east of x_max
    (1.5, np.nextafter(-2.0, -3.0)),  # just south of y_min
    (1.5, np.nextafter(-1.0, 0.0)),  # just north of y_max
    (np.nan, -1.5),
    (1.5, np.nan),
    (np.inf, -1.5),
    (1.5, -np.inf),
]


@pytest.mark.parametrize("x, y", OFF_MAP)
@pytest.mark.parametrize("n_points", [1, 50])  # scalar path and array path
@pytest.mark.parametrize("query", ["height", "height_and_gradient", "normal"])
def test_off_map_points_raise(x, y, n_points, query):
    xs = np.full(n_points, 1.5)
    ys = np.full(n_points, -1.5)
    xs[-1], ys[-1] = x, y
    with pytest.raises(OffMapError, match=r"x in \[1\.0, 2\.0\] m and y in \[-2\.0, -1\.0\]"):
        getattr(HAND, query)(xs, ys)
    assert not HAND.contains(x, y)


def test_off_map_message_names_first_offender_even_in_a_later_chunk():
    from rover_model import terrain as terrain_module

    t = flat()
    n = terrain_module._CHUNK + 100
    x = np.full(n, 1.0)
    y = np.full(n, 0.5)
    x[terrain_module._CHUNK + 10] = -0.5
    x[terrain_module._CHUNK + 20] = 7.0
    with pytest.raises(OffMapError, match=rf"2 of {n} points.*index \({terrain_module._CHUNK + 10},\).*x=-0\.5"):
        t.height(x, y)
    assert isinstance(OffMapError("x"), TerrainError)


def test_map_edges_are_inside():
    t = random_terrain(5)
    xs = [t.x_min_m, t.x_max_m, t.x_max_m, t.x_min_m]
    ys = [t.y_min_m, t.y_min_m, t.y_max_m, t.y_max_m]
    m = t.heights_m
    assert_allclose(t.height(xs, ys), [m[0, 0], m[0, -1], m[-1, -1], m[-1, 0]], atol=1e-12)
    assert t.contains(xs, ys).all()
    # Points along the last grid lines interpolate the last row / column.
    s = np.linspace(0, 1, 13)
    x_edge = t.x_min_m + s * (t.x_max_m - t.x_min_m)
    assert_allclose(
        t.height(x_edge, t.y_max_m),
        np.interp(x_edge, t.x_min_m + np.arange(t.n_cols) * t.spacing_m, m[-1]),
        atol=1e-12,
    )


# --------------------------------------------------------------------------- #
# Constructors
# --------------------------------------------------------------------------- #
def test_defaults_match_the_lab_rover():
    assert LAB_WHEEL_DIAMETER_M == 0.10
    assert DEFAULT_SPACING_M == pytest.approx(LAB_WHEEL_DIAMETER_M / 4, abs=1e-15)


@pytest.mark.parametrize(
    "length, width, shape, x_max",
    [(2.0, 1.0, (41, 81), 2.0), (0.51, 0.4, (17, 22), 0.525), (0.025, 0.025, (2, 2), 0.025),
     (0.01, 0.001, (2, 2), 0.025)],  # at least one cell each way
)
def test_flat_extent_rounds_up_to_whole_cells(length, width, shape, x_max):
    t = flat(length, width, height_m=0.3, origin_m=(1.0, 2.0))
    assert t.shape == shape
    assert t.x_max_m == pytest.approx(1.0 + x_max, abs=1e-12)
    assert t.x_max_m >= 1.0 + length - 1e-12 and t.y_max_m >= 2.0 + width - 1e-12
    assert_allclose(t.height([1.0, t.x_max_m, 1.01], [2.0, t.y_max_m, 2.02]), 0.3, atol=1e-15)
    assert "flat" in t.name


@pytest.mark.parametrize("kwargs", [{"length_m": 0.0}, {"width_m": -1.0}, {"length_m": np.nan}, {"spacing_m": 0.0},
                                    {"height_m": np.nan}, {"origin_m": (0.0, np.nan)}])
def test_flat_rejects_bad_arguments(kwargs):
    with pytest.raises(TerrainError):
        flat(**kwargs)


@pytest.mark.parametrize("angle_deg", [-20.0, 5.0, 15.0, 30.0, 45.0])
@pytest.mark.parametrize("azimuth_rad", [0.0, math.pi / 2, 2.0, -math.pi / 3])
def test_slope_is_exactly_planar(angle_deg, azimuth_rad):
    origin = (-3.0, 5.0)
    t = slope(angle_deg * DEG, azimuth_rad=azimuth_rad, length_m=1.5, width_m=1.2, origin_m=origin)
    rng = np.random.default_rng(1)
    x = rng.uniform(t.x_min_m, t.x_max_m, 3000)
    y = rng.uniform(t.y_min_m, t.y_max_m, 3000)
    tan_a = math.tan(angle_deg * DEG)
    plane = tan_a * ((x - origin[0]) * math.cos(azimuth_rad) + (y - origin[1]) * math.sin(azimuth_rad))
    z, gx, gy = t.height_and_gradient(x, y)
    assert_allclose(z, plane, atol=1e-12)
    assert_allclose(gx, tan_a * math.cos(azimuth_rad), atol=1e-12)
    assert_allclose(gy, tan_a * math.sin(azimuth_rad), atol=1e-12)
    tilt = np.degrees(np.arccos(t.normal(x, y)[:, 2]))
    assert_allclose(tilt, abs(angle_deg), atol=1e-9)
    assert t.height(*origin) == pytest.approx(0.0, abs=1e-15)


def test_slope_azimuth_convention():
    # Azimuth pi/2 rises towards +y (north), none along x.
    t = slope(10 * DEG, azimuth_rad=math.pi / 2)
    assert t.height(1.5, 0.5) > t.height(1.5, 0.2)
    assert_allclose(t.height(1.5, 0.5), t.height(0.3, 0.5), atol=1e-12)
    assert "slope(10 deg towards azimuth 90 deg)" == t.name


@pytest.mark.parametrize("angle", [math.pi / 2, -math.pi / 2, 2.0, np.nan])
def test_slope_rejects_bad_angles(angle):
    with pytest.raises(TerrainError, match="angle_rad"):
        slope(angle)


@pytest.mark.parametrize("origin", [(0.0, 0.0), (0.5, -0.25)])
def test_step_edge_on_a_grid_line(origin):
    h = 0.025
    x_step = origin[0] + 1.0
    t = step(0.05, x_step_m=x_step, origin_m=origin)
    y = origin[1] + 0.5
    assert_allclose(t.height([x_step - h - 0.1, x_step - h], y), 0.0, atol=1e-15)
    assert_allclose(t.height([x_step, x_step + 0.001, x_step + 0.5], y), 0.05, atol=1e-15)
    # One-cell ramp over [x_step - h, x_step]: mid-cell on a cell's bottom edge.
    assert_allclose(t.height(x_step - h / 2, origin[1] + 0.5), 0.025, atol=1e-12)
    _, gx, gy = t.height_and_gradient(x_step - 0.3 * h, origin[1] + 0.51)
    assert_allclose([gx, gy], [0.05 / h, 0.0], atol=1e-9)
    # Across the full width.
    ys = np.linspace(t.y_min_m, t.y_max_m, 17)
    assert_allclose(t.height(x_step + 0.2, ys), 0.05, atol=1e-15)
    assert_allclose(t.height(origin[0] + 0.2, ys), 0.0, atol=1e-15)


def test_step_defaults_and_step_down():
    t = step(0.0762)
    assert t.height(1.0, 0.5) == pytest.approx(0.0762, abs=1e-15)
    assert t.height(0.975, 0.5) == pytest.approx(0.0, abs=1e-15)
    assert "x=1 m" in t.name
    down = step(-0.03, x_step_m=0.5)
    assert down.height(0.8, 0.2) == pytest.approx(-0.03, abs=1e-15)


@pytest.mark.parametrize("x_step", [1.01, 0.0, -0.5, 2.5])
def test_step_rejects_off_grid_or_off_map_edges(x_step):
    with pytest.raises(TerrainError, match="x_step_m"):
        step(0.05, x_step_m=x_step)


def test_ditch_floor_and_walls():
    t = ditch(0.067, 0.1, x_center_m=1.0)
    y = 0.4
    assert_allclose(t.height([0.95, 0.975, 1.0, 1.05], y), -0.067, atol=1e-15)  # floor
    assert_allclose(t.height([0.925, 1.075, 0.3, 1.8], y), 0.0, atol=1e-15)  # rims and ground
    assert_allclose(t.height(0.9375, y), -0.0335, atol=1e-12)  # mid-wall
    assert_allclose(t.heights_m.min(), -0.067, atol=1e-15)
    assert_allclose(t.height(1.0, np.linspace(0, 1, 9)), -0.067, atol=1e-15)  # across the map
    slopes = facet_slopes_deg(t, 0.925, 0.95, 0.0, 1.0)
    assert_allclose(slopes, math.degrees(math.atan(0.067 / 0.025)), atol=1e-9)  # steep: ~70 deg
    centred = ditch(0.05, 0.2)
    assert_allclose(centred.height(1.0, 0.5), -0.05, atol=1e-15)


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((0.05, 0.11), {}, "whole number"),
        ((0.05, 0.1), {"x_center_m": 1.01}, "grid line"),
        ((0.05, 0.1), {"x_center_m": 0.05}, "fit"),
        ((0.05, 0.1), {"x_center_m": 1.95}, "fit"),
        ((0.0, 0.1), {}, "depth_m"),
        ((0.05, -0.1), {}, "width_ditch_m"),
    ],
)
def test_ditch_rejects_bad_geometry(args, kwargs, match):
    with pytest.raises(TerrainError, match=match):
        ditch(*args, **kwargs)


def test_step_then_slope_course():
    t = step_then_slope()
    tan20 = math.tan(20 * DEG)
    step_h = 0.0762
    x_slope = 0.6 + 0.15
    x_crest = x_slope + 0.15 / tan20
    y = 0.5
    assert_allclose(t.height([0.0, 0.3, 0.575], y), 0.0, atol=1e-15)  # approach
    assert_allclose(t.height([0.6, 0.65, 0.725, 0.75], y), step_h, atol=1e-15)  # landing
    assert_allclose(t.height([0.8, 0.9, 1.1], y), step_h + tan20 * (np.array([0.8, 0.9, 1.1]) - x_slope), atol=1e-12)
    assert_allclose(t.height([1.2, t.x_max_m], y), step_h + 0.15, atol=1e-15)  # plateau
    assert t.x_max_m >= x_crest + 0.5 - 1e-12
    assert_allclose(facet_slopes_deg(t, 0.775, 1.15, 0.0, 1.0), 20.0, atol=1e-9)
    assert "step_then_slope" in t.name


def test_step_then_slope_figure_4_12_configuration():
    # Rear wheel on flat ground, middle on the 20 deg face, front on the 3 in top.
    t = step_then_slope(step_height_m=0.0, slope_rise_m=0.0762, approach_length_m=0.5)
    run = 0.0762 / math.tan(20 * DEG)
    assert_allclose(t.height(0.3, 0.5), 0.0, atol=1e-15)
    assert_allclose(t.height(0.65 + run / 2, 0.5), 0.0381, atol=1e-12)
    assert_allclose(t.height(0.65 + run + 0.1, 0.5), 0.0762, atol=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [{"slope_angle_rad": 0.0}, {"slope_angle_rad": math.pi / 2}, {"step_height_m": -0.01},
     {"approach_length_m": 0.61}, {"plateau_length_m": 0.0}, {"slope_rise_m": np.nan}],
)
def test_step_then_slope_rejects_bad_arguments(kwargs):
    with pytest.raises(TerrainError):
        step_then_slope(**kwargs)


class TestMarsPlatform:
    t = mars_platform()
    lay = MarsPlatformLayout()

    def test_area_is_10_by_8_feet(self):
        assert self.lay.length_m == pytest.approx(3.048, abs=1e-12)
        assert self.lay.width_m == pytest.approx(2.4384, abs=1e-12)
        assert self.t.x_max_m >= 3.048 and self.t.y_max_m >= 2.4384
        assert self.t.x_max_m - 3.048 < self.t.spacing_m and self.t.y_max_m - 2.4384 < self.t.spacing_m

    @pytest.mark.parametrize(
        "box, angle_deg",
        [
            ((0.45, 1.2, 1.975, 2.425), 15.0),  # hill, west face
            ((1.8, 2.35, 1.975, 2.425), 20.0),  # hill, east face
            ((1.275, 1.725, 1.6, 1.925), 30.0),  # hill, south face
            ((1.65, 2.15, 0.1, 0.2), 45.0),  # plateau, south access
            ((1.5, 1.6, 0.225, 0.675), 45.0),  # plateau, west access
            ((0.25, 0.75, 0.775, 0.975), 15.0),  # ditch, west crossing, south wall
            ((2.35, 2.85, 1.125, 1.275), 20.0),  # ditch, east crossing, north wall
        ],
    )
    def test_slopes(self, box, angle_deg):
        slopes = facet_slopes_deg(self.t, *box)
        assert_allclose(slopes.max(), angle_deg, atol=1e-9)
        assert_allclose(slopes.min(), angle_deg, atol=1e-9)

    def test_hill_and_plateau_heights(self):
        assert_allclose(self.t.height([1.5, 1.3, 1.7], [2.2, 2.0, 2.43]), 0.2286, atol=1e-12)
        assert_allclose(self.t.heights_m.max(), 0.2286, atol=1e-12)
        assert_allclose(self.t.height([1.9, 1.6, 2.2], [0.45, 0.2, 0.7]), 0.1016, atol=1e-12)
        assert_allclose(self.t.height([0.2, 2.9, 0.2], [0.3, 0.3, 2.2]), 0.0, atol=1e-15)  # plain ground

    def test_ditch_separates_north_and_south(self):
        depth = 2 / 3 * LAB_WHEEL_DIAMETER_M
        xs = self.t.x_min_m + np.arange(self.t.n_cols) * self.t.spacing_m
        assert_allclose(self.t.height(xs, 1.05), -depth, atol=1e-12)  # the floor spans the full length
        assert_allclose(self.t.heights_m.min(), -depth, atol=1e-12)
        # Steep in places: a one-cell drop from ground to floor.
        walls = self.t.height([1.5, 1.5, 1.5, 1.5], [0.975, 1.0, 1.1, 1.125])
        assert_allclose(walls, [0, -depth, -depth, 0], atol=1e-12)
        assert facet_slopes_deg(self.t, 1.0, 2.0, 0.975, 1.0).min() > 65.0
        # Crossable in others: no facet of the crossing steeper than its wall.
        assert facet_slopes_deg(self.t, 0.25, 0.75, 0.7, 1.4).max() == pytest.approx(15.0, abs=1e-9)
        assert facet_slopes_deg(self.t, 2.35, 2.85, 0.7, 1.4).max() == pytest.approx(20.0, abs=1e-9)

    def test_origin_shifts_everything(self):
        moved = mars_platform(origin_m=(10.0, -5.0))
        assert_array_equal(moved.heights_m, self.t.heights_m)
        assert moved.height(11.5, -2.8) == pytest.approx(self.t.height(1.5, 2.2), abs=1e-15)

    def test_layout_is_configurable(self):
        lay = dataclasses.replace(self.lay, hill_height_m=0.1)
        assert_allclose(mars_platform(layout=lay).height(1.5, 2.2), 0.1, atol=1e-12)
        with pytest.raises(TerrainError):
            mars_platform(layout="flat")  # type: ignore[arg-type]


def lag_correlation(z: np.ndarray, lag: int, axis: int) -> float:
    z = z - z.mean()
    a = np.take(z, np.arange(z.shape[axis] - lag), axis=axis)
    b = np.take(z, np.arange(lag, z.shape[axis]), axis=axis)
    return float(np.mean(a * b) / np.mean(z * z))


class TestRandomRough:
    def test_rms_and_zero_mean(self):
        t = random_rough(rms_height_m=0.015, correlation_length_m=0.15, seed=3, origin_m=(1.0, 1.0))
        assert abs(t.heights_m.mean()) < 1e-15
        assert_allclose(np.sqrt(np.mean(t.heights_m**2)), 0.015, rtol=1e-12)
        assert "seed 3" in t.name

    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_gaussian_correlation(self, seed):
        ell = 0.2
        t = random_rough(rms_height_m=0.01, correlation_length_m=ell, seed=seed, length_m=8.0, width_m=8.0)
        lag = round(ell / t.spacing_m)
        for axis in (0, 1):
            assert_allclose(lag_correlation(t.heights_m, lag, axis), math.exp(-1.0), atol=0.05)
            assert_allclose(lag_correlation(t.heights_m, lag // 2, axis), math.exp(-0.25), atol=0.04)
            assert abs(lag_correlation(t.heights_m, 4 * lag, axis)) < 0.08
        # Heights are Gaussian: kurtosis about 3.
        z = t.heights_m / 0.01
        assert_allclose(np.mean(z**4), 3.0, atol=0.3)

    def test_deterministic_by_seed(self):
        a = random_rough(seed=42)
        b = random_rough(seed=42)
        c = random_rough(seed=43)
        assert a.fingerprint == b.fingerprint
        assert_array_equal(a.heights_m, b.heights_m)
        assert a.fingerprint != c.fingerprint

    def test_zero_rms_is_flat(self):
        assert_array_equal(random_rough(rms_height_m=0.0).heights_m, 0.0)

    @pytest.mark.parametrize(
        "kwargs",
        [{"rms_height_m": -0.01}, {"correlation_length_m": 0.0}, {"correlation_length_m": 0.01},
         {"seed": -1}, {"seed": 1.5}, {"seed": None}, {"rms_height_m": np.inf}],
    )
    def test_rejects_bad_arguments(self, kwargs):
        with pytest.raises(TerrainError):
            random_rough(**kwargs)


# --------------------------------------------------------------------------- #
# Files
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("suffix", [".npz", ".csv", ".yaml", ".yml"])
def test_file_round_trip(tmp_path, suffix):
    t = random_rough(seed=4, length_m=0.5, width_m=0.3, origin_m=(0.1, -0.7)).with_name("rough test, 1")
    path = t.save(tmp_path / f"terrain{suffix}")
    back = from_file(path)
    assert_array_equal(back.heights_m, t.heights_m)
    assert back.spacing_m == t.spacing_m and back.origin_m == t.origin_m
    assert back.fingerprint == t.fingerprint
    assert back.name == "rough test, 1"


def test_npy_round_trip_needs_spacing(tmp_path):
    t = random_terrain(3)
    path = t.save(tmp_path / "grid.npy")
    with pytest.raises(TerrainError, match="spacing_m"):
        from_file(path)
    back = from_file(path, spacing_m=t.spacing_m, origin_m=t.origin_m)
    assert back.fingerprint == t.fingerprint and back.name == "grid"
    assert from_file(path, spacing_m=0.3).origin_m == (0.0, 0.0)


def test_csv_layout_row_zero_is_lowest_y(tmp_path):
    path = tmp_path / "hand.csv"
    path.write_text("# spacing_m=0.5 origin_x_m=1 origin_y_m=-2\n0,1,3\n2,4,5\n1,0,2\n")
    t = from_file(path)
    assert_array_equal(t.heights_m, HAND_M)
    assert t.height(2.0, -2.0) == pytest.approx(3.0, abs=1e-15)  # first line, last value: south-east
    assert t.height(1.0, -1.0) == pytest.approx(1.0, abs=1e-15)  # last line, first value: north-west
    assert t.name == "hand"
    # No header: spacing must come from the caller.
    bare = tmp_path / "bare.csv"
    bare.write_text("0,1\n2,3\n")
    with pytest.raises(TerrainError, match="spacing_m"):
        from_file(bare)
    assert from_file(bare, spacing_m=0.1).height(0.1, 0.1) == pytest.approx(3.0, abs=1e-15)


def test_yaml_layout(tmp_path):
    path = tmp_path / "hand.yaml"
    path.write_text("spacing_m: 0.5\norigin_m: [1.0, -2.0]\nheights_m:\n  - [0, 1, 3]\n  - [2, 4, 5]\n  - [1, 0, 2]\n")
    t = from_file(path)
    assert_array_equal(t.heights_m, HAND_M)
    assert t.origin_m == (1.0, -2.0) and t.spacing_m == 0.5


def test_npz_layout(tmp_path):
    path = tmp_path / "hand.npz"
    np.savez(path, heights_m=HAND_M, spacing_m=0.5, origin_m=[1.0, -2.0])
    t = from_file(path)
    assert t.fingerprint == HAND.fingerprint and t.name == "hand"


HOLE_FILES = {
    ".csv": "# spacing_m=0.1 origin_x_m=0 origin_y_m=0\n0,1,2,3\n4,,6,7\n8,9,nan,11\n",
    ".yaml": (
        "spacing_m: 0.1\norigin_m: [0, 0]\nheights_m:\n"
        "  - [0, 1, 2, 3]\n  - [4, null, 6, 7]\n  - [8, 9, .nan, 11]\n"
    ),
}


def write_holes(tmp_path, suffix):
    path = tmp_path / f"holes{suffix}"
    if suffix in HOLE_FILES:
        path.write_text(HOLE_FILES[suffix])
    else:
        m = np.arange(12.0).reshape(3, 4)
        m[1, 1] = np.nan
        m[2, 2] = np.nan
        if suffix == ".npz":
            np.savez(path, heights_m=m, spacing_m=0.1, origin_m=[0.0, 0.0])
        else:
            np.save(path, m)
    return path


@pytest.mark.parametrize("suffix", [".csv", ".yaml", ".npz", ".npy"])
def test_holes_rejected(tmp_path, suffix):
    path = write_holes(tmp_path, suffix)
    with pytest.raises(TerrainError, match=r"2 missing height.*row 1, column 1.*fill_holes=True"):
        from_file(path, spacing_m=0.1)


@pytest.mark.parametrize("suffix", [".csv", ".yaml", ".npz", ".npy"])
def test_holes_filled_from_nearest_valid_cell(tmp_path, suffix):
    path = write_holes(tmp_path, suffix)
    t = from_file(path, spacing_m=0.1, fill_holes=True)
    # (1,1): nearest valid cells at distance 1 are 1, 4, 6 and 9 -> any of them;
    # (2,2): nearest valid 6 (above), 9 (left), 11 (right) -> any of them.
    assert t.heights_m[1, 1] in (1.0, 4.0, 6.0, 9.0)
    assert t.heights_m[2, 2] in (6.0, 9.0, 11.0)
    untouched = np.ones((3, 4), dtype=bool)
    untouched[1, 1] = untouched[2, 2] = False
    assert_array_equal(t.heights_m[untouched], np.arange(12.0).reshape(3, 4)[untouched])


def test_hole_filling_matches_brute_force_nearest(tmp_path):
    rng = np.random.default_rng(0)
    m = rng.normal(size=(15, 20))
    # Isolated holes, a corner, and a 3 x 3 block whose centre is two cells from valid ground.
    for r, c in [(0, 0), (14, 19), (3, 12)]:
        m[r, c] = np.nan
    m[6:9, 6:9] = np.nan
    path = tmp_path / "block.npz"
    np.savez(path, heights_m=m, spacing_m=0.05)
    t = from_file(path, fill_holes=True)
    valid = np.argwhere(~np.isnan(m))
    for r, c in np.argwhere(np.isnan(m)):
        d2 = ((valid - [r, c]) ** 2).sum(axis=1)
        nearest = valid[d2 == d2.min()]
        assert t.heights_m[r, c] in {m[a, b] for a, b in nearest}  # ties: any nearest cell
    assert np.isfinite(t.heights_m).all()


def test_file_errors(tmp_path):
    t = flat(0.1, 0.1)
    with pytest.raises(TerrainError, match="suffix"):
        t.save(tmp_path / "x.txt")
    (tmp_path / "x.tif").write_text("")
    with pytest.raises(TerrainError, match="suffix"):
        from_file(tmp_path / "x.tif")
    csv = t.save(tmp_path / "x.csv")
    with pytest.raises(TerrainError, match="states spacing_m"):
        from_file(csv, spacing_m=0.05)
    with pytest.raises(TerrainError, match="states origin_m"):
        from_file(csv, origin_m=(1.0, 0.0))
    assert from_file(csv, spacing_m=0.025, origin_m=(0.0, 0.0)).fingerprint == t.fingerprint
    bad = {
        "ragged.csv": "# spacing_m=0.1\n1,2,3\n4,5\n",
        "text.csv": "# spacing_m=0.1\n1,2\n3,x\n",
        "key.csv": "# spacing_m=0.1 colour=red\n1,2\n3,4\n",
        "one_origin.csv": "# spacing_m=0.1 origin_x_m=1\n1,2\n3,4\n",
        "inf.csv": "# spacing_m=0.1\n1,2\n3,inf\n",
        "row.csv": "# spacing_m=0.1\n1,2,3\n",
        "empty.csv": "# spacing_m=0.1\n",
        "all_holes.csv": "# spacing_m=0.1\n,\nnan,nan\n",
        "list.yaml": "- 1\n- 2\n",
        "ragged.yaml": "spacing_m: 0.1\nheights_m: [[1, 2], [3]]\n",
        "word.yaml": "spacing_m: 0.1\nheights_m: [[1, 2], [3, a]]\n",
        "broken.yaml": "spacing_m: [0.1\n",
        "nospacing.npz": None,
    }
    for name, text in bad.items():
        path = tmp_path / name
        if text is None:
            np.savez(path, heights_m=np.zeros((2, 2)))
        else:
            path.write_text(text)
        with pytest.raises(TerrainError):
            from_file(path, fill_holes=True)
    not_npy = tmp_path / "junk.npy"
    not_npy.write_bytes(b"not an array")
    with pytest.raises(TerrainError):
        from_file(not_npy, spacing_m=0.1)
