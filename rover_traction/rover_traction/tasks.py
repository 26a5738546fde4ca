"""Named tasks of the closed-loop simulator: a straight drive over a course, with friction and goal (thesis 5.3.2).

:func:`make_task` builds the thesis's experiments (the 18 degree slope of 5.3.2.1, the step then slope of 5.3.2.2 and
figure 5-7), a flat drive, a Mars-platform traverse (5.2.2) and custom courses (any slope angle, step height,
friction, geometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rover_model import validation
from rover_model.courses import THESIS_SLOPE_RAD, course, custom_course
from rover_model.errors import RoverModelError
from rover_model.geometry import RoverGeometry, preset
from rover_model.motor import FSRL_MOTORS, MotorParams
from rover_model.stability import EARTH_GRAVITY_M_S2
from rover_model.terrain import Terrain

__all__ = ["Task", "TASK_NAMES", "make_task", "friction_requirement"]


@dataclass(frozen=True)
class Task:
    """A straight drive over a terrain.

    Attributes
    ----------
    name : str
    terrain : Terrain
    geometry : RoverGeometry
    start_x_m, start_y_m, heading_rad : float
        Start of the right middle wheel's centre and the heading.
    goal_distance_m : float
        Distance along the heading to reach, m.
    time_limit_s : float
        Time allowed, s.
    mu_static, mu_dynamic : float
        Nominal wheel-ground friction (``0 < mu_dynamic <= mu_static``).
    desired_wheel_speed_rad_s : float
        Wheel speed asked of the controller, rad/s (0.5 rad/s is 2.5 cm/s for the lab rover's wheels).
    gravity_m_s2 : float
    stall_time_s : float
        A trial that advances less than 1 mm in this time has stalled, s.
    slide_back_m : float
        A trial this far behind its start has slid back, m.
    motors : tuple of 6 MotorParams
        Nominal wheel motors (wheel order).
    """

    name: str
    terrain: Terrain
    geometry: RoverGeometry
    start_x_m: float
    start_y_m: float
    heading_rad: float
    goal_distance_m: float
    time_limit_s: float
    mu_static: float = 0.6
    mu_dynamic: float = 0.5
    desired_wheel_speed_rad_s: float = 0.5
    gravity_m_s2: float = EARTH_GRAVITY_M_S2
    stall_time_s: float = 8.0
    slide_back_m: float = 0.02
    motors: tuple = FSRL_MOTORS

    def __post_init__(self) -> None:
        for name in ("goal_distance_m", "time_limit_s", "mu_static", "mu_dynamic", "gravity_m_s2", "stall_time_s",
                     "slide_back_m"):
            validation.positive(getattr(self, name), f"Task.{name}")
        if self.mu_dynamic > self.mu_static:
            raise RoverModelError(f"Task.mu_dynamic ({self.mu_dynamic}) must not exceed mu_static ({self.mu_static})")
        for name in ("start_x_m", "start_y_m", "heading_rad", "desired_wheel_speed_rad_s"):
            validation.real(getattr(self, name), f"Task.{name}")
        if len(self.motors) != 6 or not all(isinstance(m, MotorParams) for m in self.motors):
            raise RoverModelError("Task.motors must be six MotorParams in wheel order")



# ---------------------------------------------------------------------------------------------------- tasks
# The thesis's friction on its 18 degree slope (5.3.2.1).
_THESIS_MU_STATIC, _THESIS_MU_DYNAMIC = 0.33, 0.28
#: The thesis's margin of friction over need on its 18 degree slope (5.3.2.1: mu_s = 0.33 against tan 18 deg =
#: 0.325, "the rover is on the verge of slipping"): mu_s / mu_required = 1.016.
THESIS_FRICTION_MARGIN = _THESIS_MU_STATIC / math.tan(THESIS_SLOPE_RAD)


@dataclass(frozen=True)
class _TaskSpec:
    """What a task adds to its course (None: :func:`rover_model.courses.custom_course`): a time limit, a goal
    (None: the end of the course's path) and friction (None: the :class:`Task` default)."""

    course: str | None
    time_limit_s: float
    goal_distance_m: float | None = None
    mu_static: float | None = None
    mu_dynamic: float | None = None
    friction_margin: float | None = None


_SLOPE18 = _TaskSpec("slope18", 120.0, mu_static=_THESIS_MU_STATIC, mu_dynamic=_THESIS_MU_DYNAMIC)
_TASKS = {
    "flat": _TaskSpec("flat", 60.0, goal_distance_m=1.0),
    "slope18": _SLOPE18,
    "slope18_verge": replace(_SLOPE18, friction_margin=THESIS_FRICTION_MARGIN),
    "step_then_slope": _TaskSpec("step_then_slope", 120.0),
    "mars": _TaskSpec("mars", 120.0, goal_distance_m=1.5),
    "custom": _TaskSpec(None, 120.0),
}
#: The task names, in order.
TASK_NAMES = tuple(_TASKS)


def make_task(name: str, *, geometry: RoverGeometry | None = None, slope_deg: float | None = None,
              step_height_m: float | None = None, friction_margin: float | None = None, **overrides) -> Task:
    """A named task: a course of :mod:`rover_model.courses` with friction, a time limit and a goal.

    Parameters
    ----------
    name : str
        ``flat`` (1 m on the ``flat`` course); ``slope18`` (5.3.2.1: the ``slope18`` course, from level ground up
        an 18 degree slope, with the thesis's mu_s = 0.33 and mu_d = 0.28); ``slope18_verge`` (the same course
        with the friction "on the verge of slipping" as the thesis describes it for its rover: mu_s =
        :data:`THESIS_FRICTION_MARGIN` times what this rover needs to stand on the slope,
        :func:`friction_requirement`); ``step_then_slope`` (5.3.2.2, figure 5-7: the ``step_then_slope`` course,
        mu_s = 0.6); ``mars`` (1.5 m of the ``mars`` course, north across the ditch); ``custom``
        (:func:`rover_model.courses.custom_course`: a step of ``step_height_m`` then a slope of ``slope_deg``; a
        zero step or slope leaves it out).  Unless a goal is given, the goal is the end of the course's path (the
        rear wheel past the obstacle).
    geometry : RoverGeometry, optional
        The rover (default the lab rover, ``preset("fsrl")``).
    slope_deg, step_height_m : float, optional
        The ``custom`` course, degrees and m (default: those of the ``step_then_slope`` course's layout).
    friction_margin : float, optional
        If given, the static friction is this multiple of the most the rover needs anywhere along the path
        (:func:`friction_requirement`), the dynamic one scaled with it; it replaces the task's own friction.
    **overrides
        Task fields to replace (applied last).

    Returns
    -------
    Task
    """
    if name not in _TASKS:
        raise RoverModelError(f"unknown task {name!r}; choose one of {', '.join(TASK_NAMES)}")
    spec = _TASKS[name]
    g = geometry or preset("fsrl")
    if spec.course is None:
        chosen = custom_course(step_height_m, None if slope_deg is None else math.radians(
            validation.bounded(slope_deg, "slope_deg", low=0.0, high=90.0, high_open=True, unit="deg")))
    else:
        chosen = course(spec.course)
    drive = chosen.build(g)
    base = dict(name=name, start_x_m=drive.start_x_m, start_y_m=drive.start_y_m, heading_rad=drive.heading_rad,
                goal_distance_m=drive.path_length_m if spec.goal_distance_m is None else spec.goal_distance_m,
                time_limit_s=spec.time_limit_s)
    base.update({f: getattr(spec, f) for f in ("mu_static", "mu_dynamic") if getattr(spec, f) is not None})
    task = Task(terrain=drive.terrain, geometry=g, **{**base, **overrides})
    if friction_margin is None:
        friction_margin = spec.friction_margin
    if friction_margin is not None:
        margin = validation.positive(friction_margin, "friction_margin")
        _, need = friction_requirement(task)
        if not np.all(np.isfinite(need)):
            raise RoverModelError(f"task {task.name!r}: no static equilibrium at some point of the path at any "
                                  "friction, so no friction margin can be set")
        mu_s = margin * float(need.max())
        ratio = task.mu_dynamic / task.mu_static
        task = replace(task, mu_static=mu_s, mu_dynamic=mu_s * ratio)
        if overrides:
            task = replace(task, **overrides)
    return task


def friction_requirement(task: Task, *, spacing_m: float = 0.005, contact: str = "exact"):
    """The least friction coefficient with which the rover can stand still at each point of a task's path.

    At each pose the static torque distribution of least largest slip ratio (3.4, objective ``"traction"`` of
    :func:`rover_model.statics.solve_statics`, solved with a friction coefficient so large that it never binds)
    gives ``max_i |T_i| / N_i``: the rover can hold (and creep forward from) that pose exactly when the wheel-ground
    friction is at least that.

    Parameters
    ----------
    task : Task
    spacing_m : float
        Spacing of the poses along the path, m (from the start to the goal).
    contact : {"exact", "plane"}
        Contact model of the inverse kinematics.

    Returns
    -------
    distance_m : ndarray (S,)
        Distance of each pose from the start along the heading, m.
    mu_required : ndarray (S,)
        Least static friction coefficient, ``inf`` where no equilibrium exists at any friction (a wheel lifts or
        a motor saturates) or no posture exists.
    """
    from rover_model.kinematics import solve_posture_batch
    from rover_model.statics import solve_statics

    spacing_m = validation.positive(spacing_m, "spacing_m", unit="m")
    d = np.arange(0.0, task.goal_distance_m + 0.5 * spacing_m, spacing_m)
    c, s = math.cos(task.heading_rad), math.sin(task.heading_rad)
    batch = solve_posture_batch(task.terrain, task.geometry, task.start_x_m + d * c, task.start_y_m + d * s,
                                np.full(d.shape, task.heading_rad), contact=contact)
    mu = np.full(d.shape, np.inf)
    ok = np.flatnonzero(batch.ok)
    if ok.size == 0:
        return d, mu
    sub = batch[ok]
    big_mu = 50.0
    res = solve_statics(task.terrain, task.geometry, sub, mu=big_mu, objective="traction",
                        gravity_m_s2=task.gravity_m_s2, motors=task.motors)
    feasible = np.asarray(res.feasible)
    mu[ok[feasible]] = np.asarray(res.max_slip_ratio)[feasible] * big_mu
    return d, mu
