"""Named tasks and the static friction requirement along a path."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import RoverModelError
from rover_model import terrain as terrain_mod
from rover_model.geometry import preset
from rover_traction.tasks import THESIS_FRICTION_MARGIN, TASK_NAMES, friction_requirement, make_task


def test_flat_ground_needs_no_friction():
    d, need = friction_requirement(make_task("flat", goal_distance_m=0.1), spacing_m=0.02)
    assert d[0] == 0.0 and d[-1] == pytest.approx(0.1)
    assert_allclose(need, 0.0, atol=1e-9)


@pytest.mark.parametrize("slope_deg", [10.0, 18.0, 25.0])
def test_a_uniform_slope_needs_at_least_its_tangent(slope_deg):
    """Sum of tractions = W sin(theta), sum of normals = W cos(theta): some wheel has |T|/N >= tan(theta).
    Exactly tan(theta) on a gentle slope, where equal slip ratios on all wheels are reachable; more on steep
    ones, where the lab rover's front wheel unloads."""
    base = make_task("slope18", goal_distance_m=0.05)
    terrain = terrain_mod.slope(math.radians(slope_deg), length_m=2.0, width_m=base.terrain.y_max_m - base.terrain.y_min_m,
                                spacing_m=base.terrain.spacing_m)
    task = dataclasses.replace(base, terrain=terrain)
    _, need = friction_requirement(task, spacing_m=0.01)
    tan = math.tan(math.radians(slope_deg))
    assert np.all(need >= tan - 1e-9)
    assert np.all(need <= 1.5 * tan)
    assert_allclose(need, need[0], rtol=1e-6)       # the same everywhere on a uniform slope
    if slope_deg == 10.0:
        assert_allclose(need, tan, rtol=1e-9)


def test_slope18_verge_has_the_thesis_margin_over_this_rover_s_need():
    task = make_task("slope18_verge")
    _, need = friction_requirement(task)
    assert_allclose(task.mu_static, THESIS_FRICTION_MARGIN * need.max(), rtol=1e-12)
    assert THESIS_FRICTION_MARGIN == pytest.approx(0.33 / math.tan(math.radians(18.0)))
    nominal = make_task("slope18")
    assert nominal.mu_static == 0.33
    assert_allclose(task.mu_dynamic / task.mu_static, nominal.mu_dynamic / nominal.mu_static, rtol=1e-12)
    # The lab rover needs more than tan(18 deg) (its front wheel unloads), so mu_s = 0.33 cannot hold it.
    assert need.max() > 0.33


def test_friction_margin_and_overrides():
    task = make_task("step_then_slope", friction_margin=1.2)
    _, need = friction_requirement(task)
    assert_allclose(task.mu_static, 1.2 * need.max(), rtol=1e-12)
    # Explicit overrides win over the margin.
    assert make_task("step_then_slope", friction_margin=1.2, mu_static=0.9, mu_dynamic=0.8).mu_static == 0.9
    with pytest.raises(RoverModelError, match="friction_margin"):
        make_task("flat", friction_margin=-1.0)
    with pytest.raises(RoverModelError, match="spacing_m"):
        friction_requirement(make_task("flat"), spacing_m=0.0)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_every_named_task_has_a_posture_and_an_equilibrium_all_along(name):
    """The named courses are sized for the lab rover; flat ground also fits LSR-1."""
    for geometry in (preset("fsrl"), preset("lsr1")) if name == "flat" else (preset("fsrl"),):
        task = make_task(name, geometry=geometry)
        assert task.goal_distance_m > 0 and task.mu_dynamic <= task.mu_static
        _, need = friction_requirement(task, spacing_m=0.05)
        assert np.all(np.isfinite(need)), f"{name} on {geometry.name}: a pose without posture or equilibrium"
