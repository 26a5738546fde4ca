"""Named tasks of the closed-loop simulator: a straight drive over a course, with friction and goal (thesis 5.3.2).

:func:`make_task` builds the thesis's experiments (the 18 degree slope of 5.3.2.1, the step then slope of 5.3.2.2 and
figure 5-7), a flat drive, a Mars-platform traverse (5.2.2) and custom courses (any slope angle, step height,
friction, geometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from rover_model import terrain as terrain_mod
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
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise RoverModelError(f"Task.{name} must be a finite number > 0; got {value!r}")
        if self.mu_dynamic > self.mu_static:
            raise RoverModelError(f"Task.mu_dynamic ({self.mu_dynamic}) must not exceed mu_static ({self.mu_static})")
        for name in ("start_x_m", "start_y_m", "heading_rad", "desired_wheel_speed_rad_s"):
            if not math.isfinite(float(getattr(self, name))):
                raise RoverModelError(f"Task.{name} must be finite")
        if len(self.motors) != 6 or not all(isinstance(m, MotorParams) for m in self.motors):
            raise RoverModelError("Task.motors must be six MotorParams in wheel order")



# ---------------------------------------------------------------------------------------------------- tasks
TASK_NAMES = ("flat", "slope18", "slope18_verge", "step_then_slope", "mars", "custom")

#: The thesis's margin of friction over need on its 18 degree slope (5.3.2.1: mu_s = 0.33 against tan 18 deg =
#: 0.325, "the rover is on the verge of slipping"): mu_s / mu_required = 1.016.
THESIS_FRICTION_MARGIN = 0.33 / math.tan(math.radians(18.0))


def make_task(name: str, *, geometry: RoverGeometry | None = None, slope_deg: float = 20.0,
              step_height_m: float = 0.0762, friction_margin: float | None = None, **overrides) -> Task:
    """A named task.

    Parameters
    ----------
    name : str
        ``flat`` (1 m on level ground); ``slope18`` (5.3.2.1: from level ground up an 18 degree slope rising
        0.15 m, with the thesis's mu_s = 0.33 and mu_d = 0.28);
        ``slope18_verge`` (the same slope with the friction "on the verge of slipping" as the thesis describes it
        for its rover: mu_s = :data:`THESIS_FRICTION_MARGIN` times what this rover needs to stand on the slope,
        :func:`friction_requirement`); ``step_then_slope`` (5.3.2.2, figure 5-7: a 3 in step then a 20 degree slope,
        mu_s = 0.6); ``mars`` (the 5.2.2 platform, north across the ditch); ``custom`` (a step of
        ``step_height_m`` then a slope of ``slope_deg``; a zero step or slope leaves it out).
    geometry : RoverGeometry, optional
        The rover (default the lab rover, ``preset("fsrl")``).
    slope_deg, step_height_m : float
        The ``custom`` course, degrees and m.
    friction_margin : float, optional
        If given, the static friction is this multiple of the most the rover needs anywhere along the path
        (:func:`friction_requirement`), the dynamic one scaled with it; it replaces the task's own friction.
    **overrides
        Task fields to replace (applied last).

    Returns
    -------
    Task
    """
    g = geometry or preset("fsrl")
    h = g.wheel_radius_m / 2.0
    width = max(1.0, 4.0 * g.track_width_m)
    y0 = width / 2.0 - g.track_width_m / 2.0
    back = g.wheelbase_m + 3.0 * g.wheel_radius_m            # room behind the middle wheel for the rear wheel
    if name == "flat":
        length = max(2.5, h * math.ceil((back + 1.0 + g.wheelbase_m + 4.0 * g.wheel_radius_m) / h))
        t = terrain_mod.flat(length, width, spacing_m=h)
        base = dict(start_x_m=back, start_y_m=y0, heading_rad=0.0, goal_distance_m=1.0, time_limit_s=60.0)
    elif name in ("slope18", "slope18_verge", "step_then_slope", "custom"):
        friction = {}
        if name in ("slope18", "slope18_verge"):
            # 5.3.2.1: from level ground up an 18 degree slope to a plateau 0.15 m higher.
            slope_deg, step_height_m = 18.0, 0.0
            friction = dict(mu_static=0.33, mu_dynamic=0.28)
            if name == "slope18_verge" and friction_margin is None:
                friction_margin = THESIS_FRICTION_MARGIN
        if name == "step_then_slope":
            t = terrain_mod.step_then_slope(width_m=width, spacing_m=h)
            slope_end = 0.6 + 0.15 + 0.15 / math.tan(math.radians(20.0))
        else:
            if slope_deg < 0 or step_height_m < 0:
                raise RoverModelError("custom tasks take slope_deg >= 0 and step_height_m >= 0")
            if slope_deg > 0:
                t = terrain_mod.step_then_slope(step_height_m=step_height_m,
                                                slope_angle_rad=math.radians(slope_deg), slope_rise_m=0.15,
                                                width_m=width, spacing_m=h)
                slope_end = 0.6 + 0.15 + 0.15 / math.tan(math.radians(slope_deg))
            elif step_height_m > 0:
                x_step = round(0.6 / h) * h
                t = terrain_mod.step(step_height_m, x_step_m=x_step, length_m=2.5, width_m=width, spacing_m=h)
                slope_end = x_step
            else:
                t = terrain_mod.flat(2.5, width, spacing_m=h)
                slope_end = 0.6
        start = 0.6 - 0.05 - g.nominal.front_axle_m[0] - g.wheel_radius_m     # front wheel just before the step
        start = max(start, back)
        # Goal: the rear wheel's footprint past the top of the slope (or the step).
        goal = slope_end - g.nominal.rear_axle_m[0] + 2.0 * g.wheel_radius_m + 0.02 - start
        base = dict(start_x_m=start, start_y_m=y0, heading_rad=0.0, goal_distance_m=goal, time_limit_s=120.0,
                    **friction)
    elif name == "mars":
        t = terrain_mod.mars_platform(spacing_m=h)
        base = dict(start_x_m=0.5 + g.track_width_m / 2, start_y_m=back, heading_rad=math.pi / 2,
                    goal_distance_m=1.5, time_limit_s=120.0)
    else:
        raise RoverModelError(f"unknown task {name!r}; choose one of {', '.join(TASK_NAMES)}")
    base.setdefault("name", name)
    task = Task(terrain=t, geometry=g, **{**base, **overrides})
    if friction_margin is not None:
        if not (math.isfinite(friction_margin) and friction_margin > 0):
            raise RoverModelError(f"friction_margin must be a finite number > 0; got {friction_margin!r}")
        _, need = friction_requirement(task)
        if not np.all(np.isfinite(need)):
            raise RoverModelError(f"task {task.name!r}: no static equilibrium at some point of the path at any "
                                  "friction, so no friction margin can be set")
        mu_s = friction_margin * float(need.max())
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

    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise RoverModelError(f"spacing_m must be > 0 m; got {spacing_m!r}")
    d = np.arange(0.0, task.goal_distance_m + 0.5 * spacing_m, spacing_m)
    c, s = math.cos(task.heading_rad), math.sin(task.heading_rad)
    batch = solve_posture_batch(task.terrain, task.geometry, task.start_x_m + d * c, task.start_y_m + d * s,
                                np.full(d.shape, task.heading_rad), contact=contact)
    mu = np.full(d.shape, np.inf)
    ok = np.flatnonzero(batch.ok)
    if ok.size == 0:
        return d, mu
    sub = replace(batch, **{f.name: getattr(batch, f.name)[ok] for f in fields(batch)
                            if isinstance(getattr(batch, f.name), np.ndarray)
                            and getattr(batch, f.name).shape[:1] == d.shape})
    big_mu = 50.0
    res = solve_statics(task.terrain, task.geometry, sub, mu=big_mu, objective="traction",
                        gravity_m_s2=task.gravity_m_s2, motors=task.motors)
    feasible = np.asarray(res.feasible)
    mu[ok[feasible]] = np.asarray(res.max_slip_ratio)[feasible] * big_mu
    return d, mu
