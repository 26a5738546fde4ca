"""``terrain_server``: publish the terrain map on ``/terrain`` and its status on ``/diagnostics``.

The node loads a terrain (a named course of :mod:`rover_model.courses`, sized for
the laboratory rover, or a terrain file), publishes
it once as an organized ``sensor_msgs/PointCloud2`` with the latched
``TERRAIN_QOS`` (transient local: a subscriber that joins later still gets it),
and publishes it again whenever a terrain parameter is set.  Once a second it
publishes one ``diagnostic_msgs/DiagnosticStatus`` named ``"<node>: terrain"``.

Parameters
----------
``terrain`` (string, default ``"step_then_slope"``)
    A named terrain (:data:`NAMED_TERRAINS`) or the path of a terrain file
    (``.npz``, ``.npy``, ``.csv``, ``.yaml``; formats in :mod:`rover_model.terrain`).
    Setting it, even to the same value, rebuilds (reloads) and republishes the terrain.
``spacing_m`` (double, m, in (0.001, 1.0], default 0.025)
    Grid spacing of the named terrains and of files that do not state their own.
``seed`` (integer, >= 0, default 0)
    Seed of the ``rough`` terrain.
``frame_id`` (string, read-only, default ``"map"``)
    Header frame of the cloud.

A value that cannot give a terrain (an unknown name, a missing or malformed file,
a spacing out of range or one at which a course does not fit, a map of more than
:data:`MAX_TERRAIN_POINTS` points) is refused with a reason and changes nothing:
the previous terrain stays published.  At start-up, a value invalid on its own
stops the node with the reason (exit status 1); a combination that cannot be
built leaves the node running without a terrain, with an ERROR status, until a
valid terrain is set.

Run with ``ros2 run rover_nodes terrain_server`` (or the colcon-installed
executable), e.g. ``terrain_server --ros-args -p terrain:=mars -p spacing_m:=0.05``.
Unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (or the older ``ROS_LOCALHOST_ONLY``) is
set, discovery is kept to this machine (``LOCALHOST``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from rover_model import terrain as terrain_mod
from rover_model import validation
from rover_model.courses import COURSE_NAMES, course
from rover_model.errors import RoverModelError
from rover_model.geometry import preset
from rover_model.terrain import Terrain
from rover_msgs_py.conversions import diagnostic_array, diagnostic_status, terrain_to_pointcloud
from rover_msgs_py.errors import MessageError
from rover_msgs_py.inputs import InputGate
from rover_msgs_py.interface import DIAGNOSTICS_TOPIC, MAP_FRAME, TERRAIN_TOPIC, create_publisher
from rover_msgs_py.node_runtime import run_node
from rover_msgs_py.parameters import ParameterSpec, ParameterTable

__all__ = ["NAMED_TERRAINS", "MAX_TERRAIN_POINTS", "SPACING_MIN_M", "SPACING_MAX_M", "DIAGNOSTICS_PERIOD_S",
           "named_terrain", "load_terrain", "PARAMETERS", "TerrainServer", "main"]

#: Terrains known by name: the courses of :mod:`rover_model.courses`, each sized for the laboratory rover.
NAMED_TERRAINS = COURSE_NAMES
#: Largest terrain published, in grid points (12 bytes each in the cloud: 24 MB).
MAX_TERRAIN_POINTS = 2_000_000
#: ``spacing_m`` must be greater than this, metres.
SPACING_MIN_M = 0.001
#: ``spacing_m`` must be at most this, metres.
SPACING_MAX_M = 1.0
#: Period of the ``/diagnostics`` status, seconds.
DIAGNOSTICS_PERIOD_S = 1.0

_TERRAIN_PARAMETERS = ("terrain", "spacing_m", "seed")
_SEED_MAX = 2**31 - 1

# The rover the named terrains are sized for.
_LAB = preset("fsrl")


def _check_size(points: int, what: str, spacing_m: float) -> None:
    if points > MAX_TERRAIN_POINTS:
        raise RoverModelError(
            f"{what} at spacing_m={spacing_m!r} m has {points:,} grid points; at most {MAX_TERRAIN_POINTS:,} are "
            "published, so choose a larger spacing_m.")


def named_terrain(name: str, spacing_m: float, seed: int = 0) -> Terrain:
    """Build a named terrain at a given grid spacing.

    Parameters
    ----------
    name : str
        One of :data:`NAMED_TERRAINS`: the course of :data:`rover_model.courses.COURSES` for the laboratory rover
        (``preset("fsrl")``), the map ``posture_demo`` and the tasks of that name drive on at their spacing.
    spacing_m : float
        Grid spacing, metres, in (SPACING_MIN_M, SPACING_MAX_M].
    seed : int, optional
        Seed of ``rough`` (ignored by the others), >= 0.

    Returns
    -------
    rover_model.terrain.Terrain

    Raises
    ------
    RoverModelError
        For an unknown name, a spacing out of range, a map of more than :data:`MAX_TERRAIN_POINTS` points,
        or a course that does not fit its grid (``TerrainError``).
    """
    if name not in NAMED_TERRAINS:
        raise RoverModelError(f"unknown terrain {name!r}; the named terrains are {', '.join(NAMED_TERRAINS)}, "
                              "anything else must be the path of an existing terrain file.")
    h = _spacing(spacing_m)
    chosen = course(name)
    _check_size(chosen.grid_points(_LAB, h), f"terrain {name!r}", h)
    return chosen.terrain(_LAB, h, _seed(seed))


def load_terrain(source: str, spacing_m: float, seed: int = 0) -> Terrain:
    """The terrain a ``terrain`` parameter value names: a named terrain or a terrain file.

    Parameters
    ----------
    source : str
        One of :data:`NAMED_TERRAINS`, else the path of a terrain file (``~`` expanded; relative to the
        working directory).
    spacing_m : float
        Grid spacing of named terrains and of files that do not state one (``.npy``, ``.csv`` without
        header), metres, in (SPACING_MIN_M, SPACING_MAX_M].  A file that states its spacing keeps it.
    seed : int, optional
        Seed of ``rough``, >= 0.

    Returns
    -------
    rover_model.terrain.Terrain

    Raises
    ------
    RoverModelError
        If ``source`` is neither a named terrain nor an existing file, the file cannot be read as a terrain,
        or the terrain cannot be built or is too large (see :func:`named_terrain`).
    """
    if source in NAMED_TERRAINS:
        return named_terrain(source, spacing_m, seed)
    h = _spacing(spacing_m)
    path = _existing_file(source)
    try:
        terrain = terrain_mod.from_file(path)
    except RoverModelError as first:
        try:  # a file without its own spacing takes spacing_m
            terrain = terrain_mod.from_file(path, spacing_m=h)
        except RoverModelError:
            raise first from None
    _check_size(terrain.heights_m.size, f"terrain file {source!r}", terrain.spacing_m)
    return terrain


def _spacing(spacing_m: float) -> float:
    return validation.bounded(spacing_m, "spacing_m", low=SPACING_MIN_M, high=SPACING_MAX_M, low_open=True, unit="m")


def _seed(seed: int) -> int:
    return validation.integer(seed, "seed", low=0, high=_SEED_MAX)


def _existing_file(source: str) -> Path:
    if not isinstance(source, str) or not source.strip():
        raise RoverModelError(f"terrain must be a named terrain ({', '.join(NAMED_TERRAINS)}) or a file path; "
                              f"got {source!r}.")
    path = Path(source).expanduser()
    if not path.is_file():
        raise RoverModelError(
            f"terrain {source!r} is neither a named terrain ({', '.join(NAMED_TERRAINS)}) nor an existing file"
            + (f" (looked for {str(path.resolve())!r})" if not path.is_absolute() else "") + ".")
    return path


def _terrain_source(value: str) -> None:
    """Raise RoverModelError unless ``value`` is a named terrain or an existing file."""
    if value not in NAMED_TERRAINS:
        _existing_file(value)


def _frame_name(value: str) -> None:
    if not value.strip():
        raise RoverModelError("frame_id must be a non-empty frame name.")


#: The node's parameters.
PARAMETERS = ParameterTable([
    ParameterSpec("terrain", "step_then_slope",
                  "named terrain (" + ", ".join(NAMED_TERRAINS) + ") or terrain file path (.npz .npy .csv .yaml); "
                  "setting it reloads and republishes the terrain", check=_terrain_source),
    ParameterSpec("spacing_m", terrain_mod.DEFAULT_SPACING_M, "grid spacing of named terrains and of files without "
                  "one", unit="m", range=(SPACING_MIN_M, SPACING_MAX_M), low_exclusive=True),
    ParameterSpec("seed", 0, "seed of the rough terrain", range=(0, _SEED_MAX)),
    ParameterSpec("frame_id", MAP_FRAME, "frame of the terrain cloud (fixed world frame, REP 105)", read_only=True,
                  check=_frame_name),
])


class TerrainServer(Node):
    """Publishes the terrain (latched) on ``/terrain`` and its status on ``/diagnostics``."""

    def __init__(self, node_name: str = "terrain_server", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._inputs = InputGate(self)            # the node's only input is /clock, on sim time
        self._terrain: Terrain | None = None      # the terrain published last
        self._source: str = ""                    # the ``terrain`` value it came from
        self._pending: Terrain | None = None      # built by the validation, adopted once the values are set
        self._error: str = ""                     # why there is no terrain (start-up only)
        self._published = 0
        self._declared = False

        # Registered before declaring, so that launch-time values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        PARAMETERS.declare(self)
        self._declared = True
        self._frame_id = self.get_parameter("frame_id").value

        self._terrain_pub = create_publisher(self, TERRAIN_TOPIC)
        self._diagnostics_pub = create_publisher(self, DIAGNOSTICS_TOPIC)
        values = self._values()
        try:
            self._adopt(load_terrain(values["terrain"], values["spacing_m"], values["seed"]), values["terrain"])
        except RoverModelError as error:
            self._error = str(error)
            self.get_logger().error(f"no terrain: {error}")
        self._diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._publish_diagnostics()

    # ------------------------------------------------------------------------------------------ parameters
    def _values(self, parameters: list[Parameter] = ()) -> dict:
        """The terrain parameters as they would be after setting ``parameters``."""
        return PARAMETERS.values(self, parameters)

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse values that cannot give a terrain; build the new terrain before accepting."""
        self._pending = None
        reason = PARAMETERS.refusal(parameters)
        if not reason and self._declared and PARAMETERS.changed(parameters) & set(_TERRAIN_PARAMETERS):
            values = self._values(parameters)
            try:
                self._pending = load_terrain(values["terrain"], values["spacing_m"], values["seed"])
            except (RoverModelError, MessageError) as error:
                reason = str(error)
        return SetParametersResult(successful=not reason, reason=reason)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """Publish the terrain built by the validation once its parameters are set."""
        if self._pending is not None:
            terrain, self._pending = self._pending, None
            self._adopt(terrain, self.get_parameter("terrain").value)
            self._publish_diagnostics()

    # ------------------------------------------------------------------------------------------ publishing
    def _adopt(self, terrain: Terrain, source: str) -> None:
        """Publish ``terrain`` and make it the current one."""
        self._terrain_pub.publish(terrain_to_pointcloud(terrain, self.get_clock().now(), self._frame_id))
        self._terrain, self._source, self._error = terrain, source, ""
        self._published += 1
        n_rows, n_cols = terrain.shape
        self.get_logger().info(
            f"published terrain {terrain.name!r} from {source!r}: {n_rows} x {n_cols} points, spacing "
            f"{terrain.spacing_m} m, frame {self._frame_id!r}")

    def _publish_diagnostics(self) -> None:
        name = f"{self.get_name()}: terrain"
        t = self._terrain
        if t is None:
            status = (DiagnosticStatus.ERROR, f"no terrain: {self._error}",
                      {"source": self.get_parameter("terrain").value, "frame_id": self._frame_id,
                       "published": self._published})
        else:
            n_rows, n_cols = t.shape
            heights = t.heights_m
            status = (DiagnosticStatus.OK, f"publishing {t.name}", {
                "source": self._source, "name": t.name, "rows": n_rows, "cols": n_cols,
                "spacing_m": t.spacing_m, "x_min_m": t.x_min_m, "x_max_m": t.x_max_m,
                "y_min_m": t.y_min_m, "y_max_m": t.y_max_m, "z_min_m": float(heights.min()),
                "z_max_m": float(heights.max()), "frame_id": self._frame_id, "published": self._published})
        status = diagnostic_status(name, *self._inputs.annotate(*status))
        self._diagnostics_pub.publish(diagnostic_array([status], self.get_clock().now()))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit status (0, or 1 for an invalid parameter)."""
    return run_node(TerrainServer, "terrain_server", args=args)


if __name__ == "__main__":
    sys.exit(main())
