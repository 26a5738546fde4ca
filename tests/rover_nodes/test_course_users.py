"""One map per course name for every user of the catalogue: posture_demo, terrain_server and the tasks, bit for bit."""

import numpy as np
import pytest

from rover_model import courses
from rover_model.demo import course_drive
from rover_model.geometry import preset
from rover_traction.tasks import TASK_NAMES, make_task

pytestmark = pytest.mark.ros      # the terrain server's module imports ROS messages

# The task of each course that a task drives (the others only posture_demo and the terrain server use).
TASK_OF_COURSE = {"step_then_slope": "step_then_slope", "slope18": "slope18", "flat": "flat", "mars": "mars"}


def _same_map(a, b):
    return (np.array_equal(a.heights_m, b.heights_m) and a.spacing_m == b.spacing_m and a.origin_m == b.origin_m
            and a.name == b.name)


@pytest.mark.parametrize("name", courses.COURSE_NAMES)
def test_every_user_gets_the_catalogue_s_map(name):
    from rover_nodes.terrain_server_node import NAMED_TERRAINS, load_terrain

    lab = preset("fsrl")
    reference = courses.course(name).build(lab, seed=7)
    # posture_demo: map, start, heading and path.
    drive = course_drive(name, lab, seed=7)
    assert _same_map(drive.terrain, reference.terrain)
    assert (drive.start_x_m, drive.start_y_m, drive.heading_rad, drive.path_length_m) == (
        reference.start_x_m, reference.start_y_m, reference.heading_rad, reference.path_length_m)
    # terrain_server at its default spacing (the lab rover's h = D / 4).
    assert name in NAMED_TERRAINS
    assert _same_map(load_terrain(name, 0.025, 7), reference.terrain)
    # The tasks: the map and the drive's start and heading; the goal is the path's end unless the task sets one.
    if name in TASK_OF_COURSE:
        task = make_task(TASK_OF_COURSE[name])
        assert _same_map(task.terrain, reference.terrain)
        assert (task.start_x_m, task.start_y_m, task.heading_rad) == (
            reference.start_x_m, reference.start_y_m, reference.heading_rad)
        if name in ("step_then_slope", "slope18"):
            assert task.goal_distance_m == reference.path_length_m


def test_tasks_use_only_catalogue_courses():
    used = {make_task(t).terrain.name for t in TASK_NAMES if t != "custom"}
    catalogue = {courses.course(n).build(preset("fsrl")).terrain.name for n in TASK_OF_COURSE}
    assert used == catalogue
    assert make_task("slope18_verge").terrain.name == make_task("slope18").terrain.name


def test_terrain_server_size_check_comes_from_the_catalogue():
    from rover_nodes.terrain_server_node import MAX_TERRAIN_POINTS, SPACING_MIN_M, named_terrain
    from rover_model.errors import RoverModelError

    lab = preset("fsrl")
    checked = []
    for name in courses.COURSE_NAMES:
        length, width = courses.course(name).extent_m(lab)
        # The spacing at which the course's map has MAX_TERRAIN_POINTS points (to first order), less 2 %.
        h = 0.98 * (length * width / MAX_TERRAIN_POINTS) ** 0.5
        if h > SPACING_MIN_M:
            with pytest.raises(RoverModelError, match=f"terrain '{name}' at spacing_m=.* grid points"):
                named_terrain(name, h)
            checked.append(name)
        else:      # small enough to be served at any spacing allowed
            assert courses.course(name).grid_points(lab, SPACING_MIN_M * 1.001) <= MAX_TERRAIN_POINTS
    assert {"flat", "mars", "rough"} <= set(checked)
