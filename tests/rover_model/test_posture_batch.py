"""PostureBatch indexing: ``batch[i]`` a Posture, ``batch[mask]`` / ``batch[slice]`` / ``batch[indices]`` a sub-batch."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.errors import PostureError
from rover_model.geometry import preset
from rover_model.kinematics import Posture, PostureBatch, PostureStatus, solve_posture_batch

# Lab rover on level ground: wheel radius 0.05 m, the rear and front axles 0.1278 m behind and ahead of the middle
# one, the left wheels 0.2902 m to the left.  Pose k is at x = 0.5 + 0.1 k; pose 3 is off the 2 m map.
G = preset("fsrl")
X = np.array([0.5, 0.6, 0.7, 2.5, 0.9])


@pytest.fixture(scope="module")
def batch():
    return solve_posture_batch(terrain_mod.flat(2.0, 1.0), G, X, np.full(5, 0.3), np.zeros(5))


def _wheel_x(x):
    return np.array([x - 0.1278, x, x + 0.1278] * 2)


def test_length_and_one_pose(batch):
    assert len(batch) == 5
    assert list(batch.status) == [PostureStatus.OK] * 3 + [PostureStatus.OFF_MAP, PostureStatus.OK]
    p = batch[1]
    assert isinstance(p, Posture)
    assert (p.x_m, p.y_m, p.yaw_rad) == (0.6, 0.3, 0.0)
    assert_allclose(p.wheel_centers_m[:, 0], _wheel_x(0.6), atol=1e-9)
    assert_allclose(p.wheel_centers_m[:, 1], [0.3] * 3 + [0.3 + 0.2902] * 3, atol=1e-9)
    assert_allclose(p.wheel_centers_m[:, 2], 0.05, atol=1e-9)
    assert_allclose([p.roll_rad, p.pitch_rad], 0.0, atol=1e-12)
    assert batch[-1].x_m == 0.9 and batch[np.int64(2)].x_m == 0.7
    with pytest.raises(PostureError, match="x=2.5000 m"):
        batch[3]
    with pytest.raises(IndexError):
        batch[5]


@pytest.mark.parametrize("index, rows", [
    (np.array([True, False, True, False, True]), [0, 2, 4]),
    (slice(1, 3), [1, 2]),
    (slice(None, None, -2), [4, 2, 0]),
    (np.array([4, 0, 3]), [4, 0, 3]),
    ([2, 2], [2, 2]),
    ([], []),
])
def test_sub_batches(batch, index, rows):
    sub = batch[index]
    assert isinstance(sub, PostureBatch) and len(sub) == len(rows)
    assert_allclose(sub.x_m, X[rows])
    assert list(sub.status) == list(batch.status[rows])
    assert sub.wheel_centers_m.shape == (len(rows), 6, 3) and sub.rotation.shape == (len(rows), 3, 3)
    assert sub.exact_fallback.shape == (len(rows),) and sub.terrain_fingerprint == batch.terrain_fingerprint
    for k, row in enumerate(rows):
        if batch.status[row] == PostureStatus.OK:
            assert_allclose(sub.wheel_centers_m[k, :, 0], _wheel_x(X[row]), atol=1e-9)
            assert_allclose(sub[k].joint_angles_rad, batch[row].joint_angles_rad, atol=0)
        else:
            assert np.isnan(sub.wheel_centers_m[k]).all()


def test_the_solved_poses_as_a_batch(batch):
    ok = batch[batch.ok]
    assert len(ok) == 4 and ok.ok.all()
    assert_allclose(ok.x_m, [0.5, 0.6, 0.7, 0.9])


def test_wrong_indices_are_refused(batch):
    with pytest.raises(IndexError, match=r"shape \(5,\)"):
        batch[np.array([True, False])]
    with pytest.raises(TypeError, match="integer, a slice"):
        batch[np.zeros((2, 2), dtype=int)]
    with pytest.raises(TypeError, match="integer, a slice"):
        batch[1.0]
    with pytest.raises(TypeError, match="integer, a slice"):
        batch["x_m"]
