"""The catalogue of named courses: each builds its terrain, start pose, heading and path for a rover and a grid.

``posture_demo``, the ``terrain_server`` node and :mod:`rover_traction.tasks` take their named courses from
:data:`COURSES` and nowhere else, so a name gives the same map, bit for bit, to each of them (the tasks add
friction, time limits and goals).  A course is a frozen dataclass of its dimensions (metres, radians, or wheel
radii where a feature scales with the rover) whose :meth:`Course.build` sizes it for a
:class:`~rover_model.geometry.RoverGeometry` at a grid spacing (default a quarter of the wheel diameter, the
thesis's ``h = D / 4``).  Every course is as wide as ``max(1 m, 4 x track width)`` and is driven along its
centre line.

The drive follows one rule for every course.  It starts with the right middle wheel ``wheelbase + 3 wheel
radii`` from the map's entry edge (room for the rear wheel), or later if the course has an obstacle: then the
front wheel's footprint stops :data:`FRONT_GAP_M` before the obstacle's near edge.  It ends with the rear wheel's
footprint :data:`REAR_CLEARANCE_M` past the obstacle's far edge, or, without an obstacle, as far from the exit
edge as it started from the entry edge.  Replacing a course (a thesis-faithful step, say) is one entry of
:data:`COURSES`; a new kind of course is a subclass giving its terrain, extent and obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

from rover_model import terrain as terrain_mod
from rover_model import validation
from rover_model.errors import RoverModelError
from rover_model.geometry import RoverGeometry
from rover_model.terrain import MarsPlatformLayout, StepThenSlopeLayout, Terrain

__all__ = ["CourseMap", "Course", "FlatCourse", "SlopeCourse", "StepCourse", "DitchCourse", "StepThenSlopeCourse",
           "MarsCourse", "RoughCourse", "COURSES", "COURSE_NAMES", "course", "custom_course", "drive_across",
           "default_spacing_m", "course_table", "FRONT_GAP_M", "REAR_CLEARANCE_M", "THESIS_SLOPE_RAD",
           "CUSTOM_LENGTH_M"]

#: Gap between the front wheel's footprint and an obstacle's near edge at the start, metres.
FRONT_GAP_M = 0.05
#: Distance of the rear wheel's footprint past an obstacle's far edge at the end of the path, metres.
REAR_CLEARANCE_M = 0.02
#: Inclination of the thesis's slope experiment (5.3.2.1), radians.
THESIS_SLOPE_RAD = math.radians(18.0)

# Grid rounding: a dimension within this fraction of a spacing of a grid line is kept as it is.
_GRID_TOL = 1e-9


@dataclass(frozen=True)
class CourseMap:
    """A course built for one rover and grid.

    Attributes
    ----------
    terrain : Terrain
    start_x_m, start_y_m : float
        Start of the right middle wheel's centre, m.
    heading_rad : float
        Heading of the drive, rad (0 = +x).
    path_length_m : float
        Distance to drive along the heading, m.
    """

    terrain: Terrain
    start_x_m: float
    start_y_m: float
    heading_rad: float
    path_length_m: float


def default_spacing_m(geometry: RoverGeometry) -> float:
    """The thesis's grid spacing ``h = D / 4`` for a rover's wheels, m."""
    return geometry.wheel_radius_m / 2.0


def _map_width_m(geometry: RoverGeometry) -> float:
    return max(1.0, 4.0 * geometry.track_width_m)


def _rear_room_m(geometry: RoverGeometry) -> float:
    """Distance of the middle wheel from the map's entry edge at the start (the rear wheel's room), m."""
    return geometry.wheelbase_m + 3.0 * geometry.wheel_radius_m


def _centred_y_m(y_min_m: float, width_m: float, geometry: RoverGeometry) -> float:
    """The right middle wheel's y that centres the rover on a map ``width_m`` wide from ``y_min_m``, m."""
    return y_min_m + (width_m / 2.0 - geometry.track_width_m / 2.0)


def _on_grid(length_m: float, spacing_m: float) -> float:
    """``length_m`` rounded to a whole number (>= 1) of spacings (kept as it is when already on one), m."""
    n = length_m / spacing_m
    if abs(n - round(n)) <= _GRID_TOL and round(n) >= 1:
        return length_m
    return max(1, round(n)) * spacing_m


def _drive(terrain: Terrain, geometry: RoverGeometry, width_m: float,
           obstacle_m: tuple[float, float] | None) -> CourseMap:
    """The drive along +x of the module's rule; ``obstacle_m`` is the obstacle's (near, far) map x, or None."""
    back = _rear_room_m(geometry)
    start_y = _centred_y_m(terrain.y_min_m, width_m, geometry)
    if obstacle_m is None:
        start = terrain.x_min_m + back
        return CourseMap(terrain, start, start_y, 0.0, terrain.x_max_m - terrain.x_min_m - 2 * back)
    near, far = obstacle_m
    r = geometry.wheel_radius_m
    start = max(near - FRONT_GAP_M - geometry.nominal.front_axle_m[0] - r, terrain.x_min_m + back)
    length = far - geometry.nominal.rear_axle_m[0] + 2.0 * r + REAR_CLEARANCE_M - start
    return CourseMap(terrain, start, start_y, 0.0, length)


def drive_across(terrain: Terrain, geometry: RoverGeometry) -> CourseMap:
    """The module's drive along +x across any terrain (a terrain file, say), centred on the map."""
    return _drive(terrain, geometry, terrain.y_max_m - terrain.y_min_m, None)


class Course:
    """A named course's recipe; subclasses give its terrain, its extent and its obstacle (if any)."""

    def extent_m(self, geometry: RoverGeometry) -> tuple[float, float]:
        """The map's extent asked of the grid (along x, along y), m, before rounding up to whole cells.

        By default the course's ``length_m`` on a map ``max(1 m, 4 x track width)`` wide.
        """
        return self.length_m, _map_width_m(geometry)

    def terrain(self, geometry: RoverGeometry, spacing_m: float, seed: int = 0) -> Terrain:
        """The course's terrain for ``geometry`` at ``spacing_m`` (``seed`` for random courses)."""
        raise NotImplementedError

    def obstacle_m(self, geometry: RoverGeometry, spacing_m: float) -> tuple[float, float] | None:
        """The obstacle's near and far x on the grid (the drive starts before it and ends past it), or None."""
        return None

    def describe(self) -> str:
        """One line on the course for the README's table."""
        raise NotImplementedError

    def grid_points(self, geometry: RoverGeometry, spacing_m: float) -> int:
        """The most grid points the course's map can have at ``spacing_m`` (a bound known before building it)."""
        length, width = self.extent_m(geometry)
        return (math.ceil(length / spacing_m) + 1) * (math.ceil(width / spacing_m) + 1)

    def build(self, geometry: RoverGeometry, spacing_m: float | None = None, *, seed: int = 0) -> CourseMap:
        """The course for ``geometry``: terrain, start, heading and path.

        Parameters
        ----------
        geometry : RoverGeometry
        spacing_m : float, optional
            Grid spacing, m (default :func:`default_spacing_m`).
        seed : int, optional
            Seed of a random course (ignored by the others).

        Returns
        -------
        CourseMap
        """
        h = default_spacing_m(geometry) if spacing_m is None else validation.positive(spacing_m, "spacing_m",
                                                                                       unit="m")
        return self.drive(self.terrain(geometry, h, seed), geometry, h)

    def drive(self, terrain: Terrain, geometry: RoverGeometry, spacing_m: float) -> CourseMap:
        """The drive on the course's ``terrain``: along +x, by the module's rule."""
        return _drive(terrain, geometry, self.extent_m(geometry)[1], self.obstacle_m(geometry, spacing_m))


@dataclass(frozen=True)
class FlatCourse(Course):
    """Level ground ``length_m`` long."""

    length_m: float

    def terrain(self, geometry, spacing_m, seed=0):
        return terrain_mod.flat(self.length_m, _map_width_m(geometry), spacing_m=spacing_m)

    def describe(self):
        return f"level ground, {self.length_m:g} m"


@dataclass(frozen=True)
class SlopeCourse(Course):
    """A uniform slope of ``angle_rad`` rising towards ``azimuth_rad`` (0: along the drive, pi/2: to its left)."""

    angle_rad: float
    length_m: float
    azimuth_rad: float = 0.0

    def terrain(self, geometry, spacing_m, seed=0):
        return terrain_mod.slope(self.angle_rad, azimuth_rad=self.azimuth_rad, length_m=self.length_m,
                                 width_m=_map_width_m(geometry), spacing_m=spacing_m)

    def describe(self):
        way = "up along the drive" if self.azimuth_rad == 0.0 else \
            f"rising towards {math.degrees(self.azimuth_rad):g} deg left of the drive"
        return f"a uniform {math.degrees(self.angle_rad):g} deg slope {way}, {self.length_m:g} m"


@dataclass(frozen=True)
class StepCourse(Course):
    """Level ground with a step up at ``x_step_m``, ``height_m`` plus ``height_wheel_radii`` wheel radii high."""

    x_step_m: float
    length_m: float
    height_m: float = 0.0
    height_wheel_radii: float = 0.0

    def _height_m(self, geometry):
        return self.height_m + self.height_wheel_radii * geometry.wheel_radius_m

    def terrain(self, geometry, spacing_m, seed=0):
        return terrain_mod.step(self._height_m(geometry), x_step_m=_on_grid(self.x_step_m, spacing_m),
                                length_m=self.length_m, width_m=_map_width_m(geometry), spacing_m=spacing_m)

    def obstacle_m(self, geometry, spacing_m):
        x = _on_grid(self.x_step_m, spacing_m)
        return x, x

    def describe(self):
        height = " + ".join(([f"{self.height_m:g} m"] if self.height_m else [])
                            + ([f"{self.height_wheel_radii:g} wheel radii"] if self.height_wheel_radii else [])) \
            or "0 m"
        return f"a step {height} high at x = {self.x_step_m:g} m, {self.length_m:g} m"


@dataclass(frozen=True)
class DitchCourse(Course):
    """A steep-walled ditch across the drive, ``depth_wheel_radii`` deep, ``floor_wheel_radii`` wide at the floor."""

    depth_wheel_radii: float
    floor_wheel_radii: float
    x_center_m: float
    length_m: float

    def _floor_m(self, geometry, spacing_m):
        return _on_grid(self.floor_wheel_radii * geometry.wheel_radius_m, spacing_m)

    def _center_m(self, geometry, spacing_m):
        """The centre nearest ``x_center_m`` with both floor edges on grid lines, m."""
        half = self._floor_m(geometry, spacing_m) / 2.0
        return _on_grid(self.x_center_m - half, spacing_m) + half

    def terrain(self, geometry, spacing_m, seed=0):
        return terrain_mod.ditch(self.depth_wheel_radii * geometry.wheel_radius_m,
                                 self._floor_m(geometry, spacing_m), x_center_m=self._center_m(geometry, spacing_m),
                                 length_m=self.length_m, width_m=_map_width_m(geometry), spacing_m=spacing_m)

    def obstacle_m(self, geometry, spacing_m):
        # Each wall is a one-cell ramp just outside the floor (terrain.ditch).
        half = self._floor_m(geometry, spacing_m) / 2.0 + spacing_m
        centre = self._center_m(geometry, spacing_m)
        return centre - half, centre + half

    def describe(self):
        return (f"a ditch {self.depth_wheel_radii:.3g} wheel radii deep, {self.floor_wheel_radii:g} wheel radii wide "
                f"at the floor, centred at x = {self.x_center_m:g} m, {self.length_m:g} m")


@dataclass(frozen=True)
class StepThenSlopeCourse(Course):
    """Level approach, a step, a landing, a slope and a plateau (:func:`rover_model.terrain.step_then_slope`).

    The obstacle runs from the step edge (even a step of 0 m) to the slope's crest.
    """

    layout: StepThenSlopeLayout = field(default_factory=StepThenSlopeLayout)

    def _approach_m(self, spacing_m):
        return _on_grid(self.layout.approach_length_m, spacing_m)

    def extent_m(self, geometry):
        return self.layout.length_m, _map_width_m(geometry)

    def terrain(self, geometry, spacing_m, seed=0):
        lay = self.layout
        return terrain_mod.step_then_slope(
            step_height_m=lay.step_height_m, approach_length_m=self._approach_m(spacing_m),
            landing_length_m=lay.landing_length_m, slope_angle_rad=lay.slope_angle_rad,
            slope_rise_m=lay.slope_rise_m, plateau_length_m=lay.plateau_length_m,
            width_m=_map_width_m(geometry), spacing_m=spacing_m)

    def obstacle_m(self, geometry, spacing_m):
        near = self._approach_m(spacing_m)      # the layout's crest moves with the approach rounded to the grid
        return near, self.layout.crest_m + (near - self.layout.approach_length_m)

    def describe(self):
        lay = self.layout
        level = (f"{lay.approach_length_m:g} m level, a {lay.step_height_m * 100:.3g} cm step, "
                 f"{lay.landing_length_m:g} m level" if lay.step_height_m > 0 else f"{lay.slope_foot_m:g} m level")
        return (f"{level}, a slope of {math.degrees(lay.slope_angle_rad):g} deg rising {lay.slope_rise_m:g} m, "
                f"{lay.plateau_length_m:g} m level at the top")


@dataclass(frozen=True)
class MarsCourse(Course):
    """The 5.2.2 "Mars" platform (:func:`rover_model.terrain.mars_platform`), driven north across the ditch.

    The drive is centred on the first of the layout's ditch crossings.
    """

    layout: MarsPlatformLayout = field(default_factory=MarsPlatformLayout)

    def extent_m(self, geometry):
        return self.layout.length_m, self.layout.width_m

    def terrain(self, geometry, spacing_m, seed=0):
        return terrain_mod.mars_platform(layout=self.layout, spacing_m=spacing_m)

    def drive(self, terrain, geometry, spacing_m):
        """Along +y, by the module's rule for a course without an obstacle."""
        x_start, x_end, _ = self.layout.ditch_crossings[0]
        back = _rear_room_m(geometry)
        return CourseMap(terrain, (x_start + x_end) / 2 + geometry.track_width_m / 2, terrain.y_min_m + back,
                         math.pi / 2, terrain.y_max_m - terrain.y_min_m - 2 * back)

    def describe(self):
        x_start, x_end, wall = self.layout.ditch_crossings[0]
        return (f"the 5.2.2 platform ({self.layout.length_m:.3g} m x {self.layout.width_m:.3g} m), north across "
                f"the ditch where its walls are {math.degrees(wall):g} deg")


@dataclass(frozen=True)
class RoughCourse(Course):
    """Seeded Gaussian rough ground (:func:`rover_model.terrain.random_rough`), sized in wheel radii."""

    rms_wheel_radii: float
    correlation_wheel_radii: float
    length_m: float

    def terrain(self, geometry, spacing_m, seed=0):
        r = geometry.wheel_radius_m
        return terrain_mod.random_rough(rms_height_m=self.rms_wheel_radii * r,
                                        correlation_length_m=self.correlation_wheel_radii * r, seed=seed,
                                        length_m=self.length_m, width_m=_map_width_m(geometry),
                                        spacing_m=spacing_m)

    def describe(self):
        return (f"random rough ground, rms {self.rms_wheel_radii:g} wheel radius, correlation length "
                f"{self.correlation_wheel_radii:g} wheel radii (`seed`), {self.length_m:g} m")


#: The named courses, the default (``step_then_slope``) first.
COURSES: Mapping[str, Course] = MappingProxyType({
    # Thesis figures 4-12 / 5-7 (5.3.2.2): a 3 in step, a landing, a 20 deg slope.
    "step_then_slope": StepThenSlopeCourse(StepThenSlopeLayout()),
    # Thesis 5.3.2.1: from level ground up the 18 deg slope of the step-then-slope course, without its step.
    "slope18": StepThenSlopeCourse(StepThenSlopeLayout(step_height_m=0.0, slope_angle_rad=THESIS_SLOPE_RAD)),
    "flat": FlatCourse(length_m=3.0),
    "slope": SlopeCourse(THESIS_SLOPE_RAD, length_m=3.0),
    "side_slope": SlopeCourse(math.radians(15.0), length_m=3.0, azimuth_rad=math.pi / 2),
    "step": StepCourse(x_step_m=1.0, length_m=2.5, height_wheel_radii=1.2),
    "ditch": DitchCourse(depth_wheel_radii=4.0 / 3.0, floor_wheel_radii=2.0, x_center_m=1.2, length_m=2.5),
    "mars": MarsCourse(MarsPlatformLayout()),
    "rough": RoughCourse(rms_wheel_radii=0.2, correlation_wheel_radii=4.0, length_m=3.0),
})
#: The names of :data:`COURSES`, in order.
COURSE_NAMES: tuple[str, ...] = tuple(COURSES)

#: Map length of a :func:`custom_course` without a slope, m.
CUSTOM_LENGTH_M = 2.5


def course(name: str) -> Course:
    """The course named ``name``; :class:`RoverModelError` naming the courses for another name."""
    try:
        return COURSES[name]
    except (KeyError, TypeError):
        raise RoverModelError(f"unknown course {name!r}; the named courses are {', '.join(COURSE_NAMES)}.") from None


def custom_course(step_height_m: float | None = None, slope_angle_rad: float | None = None) -> Course:
    """The step-then-slope layout (:class:`~rover_model.terrain.StepThenSlopeLayout`) with another step height (m)
    and slope angle (rad), each by default the layout's; a zero step or slope leaves it out (without a slope: the
    step alone, of 0 m level ground, at the same place, on a map :data:`CUSTOM_LENGTH_M` long)."""
    layout = StepThenSlopeLayout()
    if step_height_m is not None:
        layout = replace(layout, step_height_m=validation.non_negative(step_height_m, "step_height_m", unit="m"))
    if slope_angle_rad is not None:
        angle = validation.bounded(slope_angle_rad, "slope_angle_rad", low=0.0, high=math.pi / 2, high_open=True,
                                   unit="rad")
        if angle == 0.0:
            return StepCourse(x_step_m=layout.approach_length_m, length_m=CUSTOM_LENGTH_M,
                              height_m=layout.step_height_m)
        layout = replace(layout, slope_angle_rad=angle)
    return StepThenSlopeCourse(layout)


def course_table() -> str:
    """The README's table of :data:`COURSES` (Markdown)."""
    rows = ["| course | layout (along the drive) |", "|---|---|"]
    rows += [f"| `{name}` | {c.describe()} |" for name, c in COURSES.items()]
    return "\n".join(rows) + "\n"
