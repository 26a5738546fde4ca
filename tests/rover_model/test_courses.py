"""The course catalogue: maps, starts and paths for the lab rover against hand-computed values; the README's table."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import courses, terrain as terrain_mod
from rover_model.errors import RoverModelError, TerrainError
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture_batch

README = Path(__file__).resolve().parents[2] / "README.md"

# The lab rover: wheel radius 0.05 m, wheelbase 0.2556 m, middle-to-front and middle-to-rear axle 0.1278 m,
# track 0.2902 m; the map is max(1, 4 x 0.2902) = 1.1608 m wide, its grid 0.025 m.
BACK = 0.2556 + 3 * 0.05                   # middle wheel from the entry edge at the start
LANE_Y = 1.1608 / 2 - 0.2902 / 2           # the rover centred on the map
FRONT_REACH = 0.1278 + 0.05 + 0.05         # middle wheel to the front wheel's footprint plus the 5 cm gap
REAR_REACH = 0.1278 + 2 * 0.05 + 0.02      # middle wheel at the end, from the obstacle's far edge

# name: (grid shape, start x, start y, heading, path length), by hand from the layouts.
REFERENCE = {
    "step_then_slope": ((48, 68), BACK, LANE_Y, 0.0, 0.75 + 0.15 / math.tan(math.radians(20)) + REAR_REACH - BACK),
    "slope18": ((48, 70), BACK, LANE_Y, 0.0, 0.75 + 0.15 / math.tan(math.radians(18)) + REAR_REACH - BACK),
    "flat": ((48, 121), BACK, LANE_Y, 0.0, 3.0 - 2 * BACK),
    "slope": ((48, 121), BACK, LANE_Y, 0.0, 3.0 - 2 * BACK),
    "side_slope": ((48, 121), BACK, LANE_Y, 0.0, 3.0 - 2 * BACK),
    "step": ((48, 101), 1.0 - FRONT_REACH, LANE_Y, 0.0, 1.0 + REAR_REACH - (1.0 - FRONT_REACH)),
    # floor 0.1 m centred at 1.2 m, each wall one 0.025 m cell outside it: rims at 1.125 and 1.275 m
    "ditch": ((48, 101), 1.125 - FRONT_REACH, LANE_Y, 0.0, 1.275 + REAR_REACH - (1.125 - FRONT_REACH)),
    # north across the first crossing (x 0.25..0.75 m), the rover centred on it; 2.45 m of grid along y
    "mars": ((99, 123), 0.5 + 0.2902 / 2, BACK, math.pi / 2, 2.45 - 2 * BACK),
    "rough": ((48, 121), BACK, LANE_Y, 0.0, 3.0 - 2 * BACK),
}


def test_the_catalogue_is_the_reference_list():
    assert courses.COURSE_NAMES == tuple(REFERENCE)
    assert courses.COURSE_NAMES[0] == "step_then_slope"
    with pytest.raises(TypeError):
        courses.COURSES["moon"] = courses.FlatCourse(1.0)       # read-only
    with pytest.raises(RoverModelError, match="unknown course 'moon'.*step_then_slope, slope18, flat"):
        courses.course("moon")


@pytest.mark.parametrize("name", list(REFERENCE))
def test_each_course_for_the_lab_rover(name):
    shape, x0, y0, heading, length = REFERENCE[name]
    g = preset("fsrl")
    drive = courses.course(name).build(g, seed=4)
    assert drive.terrain.shape == shape and drive.terrain.spacing_m == 0.025
    assert_allclose([drive.start_x_m, drive.start_y_m, drive.heading_rad, drive.path_length_m],
                    [x0, y0, heading, length], atol=1e-12)
    # The size check's bound holds the map, and the whole path has a posture.
    assert courses.course(name).grid_points(g, 0.025) >= drive.terrain.heights_m.size
    s = np.linspace(0.0, drive.path_length_m, 200)
    x = drive.start_x_m + s * math.cos(heading)
    y = drive.start_y_m + s * math.sin(heading)
    assert solve_posture_batch(drive.terrain, g, x, y, np.full(s.shape, heading)).ok.all()


def test_courses_follow_their_layouts_and_features_snap_to_the_grid():
    g = preset("fsrl")
    t = courses.course("step_then_slope").build(g).terrain
    assert np.array_equal(t.heights_m, terrain_mod.step_then_slope(width_m=1.1608, spacing_m=0.025).heights_m)
    assert_allclose(t.heights_m.max(), 0.0762 + 0.15, atol=1e-12)
    # At a spacing that does not divide 0.6 m the step edge moves to the nearest grid line (0.585 m at 0.045 m),
    # and the path's end moves with the crest.
    coarse = courses.course("step_then_slope").build(g, 0.045)
    profile = coarse.terrain.heights_m[0]
    assert profile[12] == 0.0 and profile[13] == pytest.approx(0.0762)
    fine = courses.course("step_then_slope").build(g)
    assert_allclose(coarse.path_length_m - fine.path_length_m, 0.585 - 0.6, atol=1e-12)
    ditch = courses.course("ditch").build(g, 0.04).terrain   # floor 0.08 m, edges on grid lines near 1.2 m
    floor = np.flatnonzero(ditch.heights_m[0] < 0)
    assert_allclose(floor[[0, -1]] * 0.04, [1.16, 1.24], atol=1e-12)
    assert courses.course("rough").build(g, seed=1).terrain.name.endswith("seed 1)")


def test_custom_course():
    g = preset("fsrl")
    default = courses.custom_course().build(g)
    assert np.array_equal(default.terrain.heights_m, courses.course("step_then_slope").build(g).terrain.heights_m)
    gentle = courses.custom_course(0.03, math.radians(10.0)).build(g)
    assert_allclose(gentle.terrain.heights_m.max(), 0.03 + 0.15, atol=1e-12)
    assert_allclose(gentle.path_length_m, 0.75 + 0.15 / math.tan(math.radians(10)) + REAR_REACH - BACK, atol=1e-12)
    step_only = courses.custom_course(0.05, 0.0).build(g)       # the step alone, at 0.6 m, on a 2.5 m map
    assert step_only.terrain.shape == (48, 101)
    assert_allclose(step_only.path_length_m, 0.6 + REAR_REACH - BACK, atol=1e-12)
    assert np.array_equal(courses.custom_course(0.0, 0.0).build(g).terrain.heights_m, np.zeros((48, 101)))
    with pytest.raises(RoverModelError, match=r"step_height_m must be >= 0 \(m\)"):
        courses.custom_course(-0.01, 0.2)
    with pytest.raises(RoverModelError, match=r"slope_angle_rad must be in \[0.0, 1.57"):
        courses.custom_course(0.0, math.pi / 2)


def test_build_checks_the_spacing_and_the_grid():
    g = preset("fsrl")
    with pytest.raises(RoverModelError, match=r"spacing_m must be > 0 \(m\)"):
        courses.course("flat").build(g, 0.0)
    with pytest.raises(TerrainError, match="correlation_length_m"):          # 0.2 m cannot be resolved at 0.3 m
        courses.course("rough").build(g, 0.3)


def test_drive_across_a_terrain_file_follows_the_same_rule(tmp_path):
    g = preset("fsrl")
    path = terrain_mod.flat(3.0, 1.175, spacing_m=0.025).save(tmp_path / "flat.npz")
    drive = courses.drive_across(terrain_mod.from_file(path), g)
    named = courses.course("flat").build(g)
    assert (drive.start_x_m, drive.heading_rad, drive.path_length_m) == (
        named.start_x_m, named.heading_rad, named.path_length_m)
    assert_allclose(drive.start_y_m, 1.175 / 2 - 0.2902 / 2, atol=1e-12)


def test_readme_course_table_is_the_catalogue_s():
    text = README.read_text()
    found = re.search(r"<!-- courses:begin -->\n(.*?)<!-- courses:end -->", text, re.S)
    assert found, "README.md has no <!-- courses:begin --> ... <!-- courses:end --> block"
    assert found.group(1) == courses.course_table(), "paste rover_model.courses.course_table() into the README"
