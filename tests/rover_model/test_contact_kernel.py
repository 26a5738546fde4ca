"""The compiled exact-contact kernel (rover_model.contact_kernel) against the numpy reference, warm starts, and
the fallback of both compiled kernels (contact, torque distribution) to the reference."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import contact_kernel
from rover_model import terrain as terrain_mod
from rover_model.errors import PostureError
from rover_model.geometry import preset
from rover_model.kinematics import PostureStatus, solve_posture, solve_posture_batch
from rover_model.terrain import Terrain

GEOMETRY = preset("fsrl")
SPACING_M = GEOMETRY.wheel_radius_m / 2
#: Poses compared per terrain (10,002 over the three).
POSES = 3334
LENGTH_FIELDS = ("wheel_centers_m", "contact_points_m", "pivot_positions_m", "body_position_m")
ANGLE_FIELDS = ("roll_rad", "pitch_rad", "joint_angles_rad", "suspension_angles_rad", "contact_angles_rad")


def _stepped() -> Terrain:
    """Flat ground cut by random straight steps up and down (0.1 to 0.9 wheel radius each) crossing everywhere,
    and two walls (3 wheel radii) where the closure finds no posture."""
    n = int(3.0 / SPACING_M) + 1
    x, y = np.meshgrid(np.arange(n) * SPACING_M, np.arange(n) * SPACING_M)
    rng = np.random.default_rng(5)
    z = np.zeros_like(x)
    for k in range(16):
        angle, offset = rng.uniform(0.0, np.pi), rng.uniform(0.0, 3.0)
        height = (3.0 if k < 2 else rng.uniform(0.1, 0.9)) * GEOMETRY.wheel_radius_m
        z += rng.choice([-1.0, 1.0]) * height * (x * np.cos(angle) + y * np.sin(angle) > offset)
    return Terrain(z, SPACING_M, name="stepped")


TERRAINS = {
    "smooth": lambda: terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=0.4, seed=3, length_m=3.0,
                                               width_m=3.0, spacing_m=SPACING_M),
    "rough": lambda: terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=0.1, seed=4, length_m=3.0,
                                              width_m=3.0, spacing_m=SPACING_M),
    "stepped": _stepped,
}


def _facets(terrain: Terrain, points):
    """Facet index under map points (..., 3) (lower-left 2k, upper-right 2k + 1 of cell k)."""
    u = np.clip((points[..., 0] - terrain.x_min_m) / terrain.spacing_m, 0.0, terrain.n_cols - 1.0)
    v = np.clip((points[..., 1] - terrain.y_min_m) / terrain.spacing_m, 0.0, terrain.n_rows - 1.0)
    c = np.minimum(u.astype(int), terrain.n_cols - 2)
    r = np.minimum(v.astype(int), terrain.n_rows - 2)
    return 2 * (r * (terrain.n_cols - 1) + c) + ((u - c) + (v - r) > 1.0)


@pytest.mark.parametrize("name", sorted(TERRAINS))
def test_compiled_postures_equal_the_reference(name, monkeypatch):
    t = TERRAINS[name]()
    rng = np.random.default_rng(11)
    # Some poses near the map's border: their footprint leaves it (OFF_MAP) on both paths.
    x = rng.uniform(t.x_min_m + 0.15, t.x_max_m - 0.15, POSES)
    y = rng.uniform(t.y_min_m + 0.15, t.y_max_m - 0.15, POSES)
    yaw = rng.uniform(-math.pi, math.pi, POSES)
    assert contact_kernel.compiled() is not None
    fast = solve_posture_batch(t, GEOMETRY, x, y, yaw)
    with monkeypatch.context() as m:
        m.setattr(contact_kernel, "compiled", lambda: None)
        ref = solve_posture_batch(t, GEOMETRY, x, y, yaw)
    assert_allclose(fast.status, ref.status, atol=0)
    ok = ref.ok
    counts = np.bincount(ref.status, minlength=len(PostureStatus))
    assert counts[PostureStatus.OK] > 0.8 * POSES and counts[PostureStatus.OFF_MAP] > 0, counts
    if name == "stepped":
        assert counts[PostureStatus.OFF_MAP + 1:].sum() > 50, counts      # the walls: no posture
    for field in LENGTH_FIELDS + ANGLE_FIELDS:
        assert_allclose(getattr(fast, field)[ok], getattr(ref, field)[ok], rtol=0, atol=1e-9, err_msg=field)
    assert np.array_equal(fast.contact_circle[ok], ref.contact_circle[ok])
    for field in ("residual_m",) + LENGTH_FIELDS + ANGLE_FIELDS:
        assert np.isnan(getattr(fast, field)[~ok]).all(), field
    # Ground normals: the facet's under the contact point; a contact on a facet edge may take either facet's.
    same = _facets(t, fast.contact_points_m[ok]) == _facets(t, ref.contact_points_m[ok])
    assert same.mean() > 0.9
    assert_allclose(fast.ground_normals[ok][same], ref.ground_normals[ok][same], rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def rough_path():
    """A rough terrain and a drive along it: 0.25 mm between poses (2.5 cm/s at 100 Hz), a slow turn."""
    t = TERRAINS["rough"]()
    s = np.arange(120) * 2.5e-4
    yaw = 0.3 + 2.0 * s
    return t, 1.0 + s * np.cos(yaw), 1.2 + s * np.sin(yaw), yaw


def test_warm_start_finds_the_cold_posture_in_fewer_iterations(rough_path, solve_path):
    """The compiled kernel starts from the nearby solution's unknowns, sweep angles and Jacobian estimate; the
    reference from its unknowns only (every third pose here: it is slow)."""
    t, x, y, yaw = rough_path
    every = 1 if solve_path == "compiled" else 3
    previous = None
    warm_iterations, cold_iterations = [], []
    for xi, yi, yi_aw in zip(x[::every], y[::every], yaw[::every]):
        cold = solve_posture(t, GEOMETRY, xi, yi, yi_aw)
        warm = solve_posture(t, GEOMETRY, xi, yi, yi_aw, previous=previous)
        # Both close the linkage to the tolerance (1e-9 m): the same posture to within a few times that (the
        # contact angle at a facet edge turns with the wheel centre, 1e-9 m over a wheel radius).
        for field in LENGTH_FIELDS + ANGLE_FIELDS:
            atol = 2e-7 if field == "contact_angles_rad" else 2e-8
            assert_allclose(getattr(warm, field), getattr(cold, field), rtol=0, atol=atol, err_msg=field)
        assert warm.residual_m < 1e-9
        warm_iterations.append(warm.iterations)
        cold_iterations.append(cold.iterations)
        previous = warm
    gain = 0.7 if solve_path == "compiled" else 1.0
    assert np.mean(warm_iterations[1:]) < gain * np.mean(cold_iterations[1:])


def test_warm_start_is_checked():
    t = terrain_mod.flat(1.0, 1.0)
    other = terrain_mod.flat(1.0, 1.0, height_m=0.1)
    p = solve_posture(other, GEOMETRY, 0.5, 0.3, 0.0)
    with pytest.raises(PostureError, match="another terrain"):
        solve_posture(t, GEOMETRY, 0.5, 0.3, 0.0, previous=p)
    with pytest.raises(PostureError, match="previous must be a Posture"):
        solve_posture(t, GEOMETRY, 0.5, 0.3, 0.0, previous="nearby")


def test_far_warm_start_still_finds_the_posture():
    """A warm start from another place (its sweep angles miss the contacts) falls back to the full searches."""
    t = TERRAINS["stepped"]()
    far = solve_posture(t, GEOMETRY, 0.6, 0.6, 0.0)
    for x, y, yaw in ((1.4, 1.7, 2.0), (2.1, 0.9, -1.0)):
        cold = solve_posture(t, GEOMETRY, x, y, yaw)
        warm = solve_posture(t, GEOMETRY, x, y, yaw, previous=far)
        assert_allclose(warm.wheel_centers_m, cold.wheel_centers_m, rtol=0, atol=2e-8)


def _run(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=120)


def test_environment_switch_selects_the_reference():
    out = _run("""
        from rover_model import contact_kernel, jit, statics_kernel, terrain
        from rover_model.geometry import preset
        from rover_model.kinematics import solve_posture
        assert not jit.ENABLED and contact_kernel.compiled() is None and statics_kernel.compiled() is None
        p = solve_posture(terrain.flat(1.0, 1.0), preset("fsrl"), 0.5, 0.3, 0.0)
        print(p.closure_state is None, abs(p.roll_rad) < 1e-12)
    """, ROVER_MODEL_COMPILED="0")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True"]


def test_numba_failing_falls_back_to_the_reference(tmp_path):
    """A numba that cannot compile: a warning, and the numpy reference answers."""
    stub = tmp_path / "numba"
    stub.mkdir()
    (stub / "__init__.py").write_text("def njit(*args, **kwargs):\n    raise RuntimeError('no compiler here')\n")
    out = _run("""
        import warnings
        from rover_model import contact_kernel, statics_kernel, terrain
        from rover_model.geometry import preset
        from rover_model.kinematics import solve_posture_batch
        from rover_model.statics import solve_statics
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert contact_kernel.compiled() is None and statics_kernel.compiled() is None
        assert sum("numpy reference" in str(w.message) for w in caught) == 2, caught
        t, g = terrain.flat(1.0, 1.0), preset("fsrl")
        b = solve_posture_batch(t, g, [0.5, 0.6], [0.3, 0.3], 0.0)
        print(b.ok.all(), solve_statics(t, g, b, objective="traction").feasible.all())
    """, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True"]
