"""Conversions between standard ROS 2 messages and the core's arrays and dataclasses.

Every function here is pure: no node, no graph, no clock.  Outgoing functions
build a message from numpy arrays or :mod:`rover_model` objects and refuse
values that would publish garbage (wrong shapes, NaN, infinities); incoming
functions turn a message into numpy arrays once, at the boundary, and raise
:class:`~rover_msgs_py.errors.MessageError` with a sentence that says what was
wrong when the message does not fit the interface of
:mod:`rover_msgs_py.interface`.

Stamps
------
Every ``stamp`` argument takes a ``builtin_interfaces.msg.Time``, an
``rclpy.time.Time`` (anything with ``to_msg()``), or a time in seconds
(a non-negative finite float, see :func:`stamp_from_seconds`).

Terrain clouds
--------------
:func:`terrain_to_pointcloud` writes a terrain as an *organized* cloud:
``height = n_rows`` (along ``y``), ``width = n_cols`` (along ``x``), three
little-endian float32 fields ``x y z`` at offsets 0, 4, 8 (``point_step`` 12).
Point ``(r, c)`` of the cloud is grid point ``(r, c)`` of the terrain, at
``x = x0 + c h``, ``y = y0 + r h``, ``z = heights_m[r, c]``; row 0 is therefore
the lowest ``y`` (the southern edge of the map), as in
:mod:`rover_model.terrain`, not the top row of an image.

float32 precision: a coordinate or height ``v`` is stored within half a float32
ulp, ``|dv| <= 6e-8 |v|``; for a map within 10 m of the origin that is below
0.6 um.  :func:`pointcloud_to_terrain` recovers the spacing and the origin by a
fit over all points, so they come back within about that error (the spacing
much closer: the fit averages the errors of a whole row), and the heights within
6e-8 of their magnitude.  The terrain's ``fingerprint`` (bit-exact) therefore
changes through a cloud; compare the arrays with a tolerance.  Incoming clouds
may also carry float64 fields, extra fields, padding, either byte order.
"""

from __future__ import annotations

import array
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from rover_model import validation
from rover_model.errors import TerrainError
from rover_model.kinematics import Posture
from rover_model.terrain import Terrain

from rover_msgs_py.errors import MessageError
from rover_msgs_py.interface import (BASE_FRAME, MAP_FRAME, N_SUSPENSION_JOINTS, N_WHEELS, ODOM_FRAME,
                                     SUSPENSION_JOINTS, WHEEL_JOINTS, contact_frame_id, wheel_index)

__all__ = [
    "stamp_from_seconds", "seconds_from_stamp", "clock_message",
    "terrain_to_pointcloud", "pointcloud_to_terrain",
    "posture_to_pose_stamped", "pose_stamped_to_arrays",
    "posture_to_joint_state", "joint_state_to_suspension",
    "wheel_joint_state", "rover_joint_state", "joint_values", "joint_state_to_wheels",
    "wheel_array_message", "wheel_array_values",
    "torques_to_command", "command_to_torques", "slip_to_message", "message_to_slip",
    "velocity_to_twist", "twist_to_velocity",
    "WheelContact", "contact_wrench", "wrench_to_contact",
    "diagnostic_status", "diagnostic_array", "status_values", "level_name", "worst_level",
    "odometry_message", "odometry_to_arrays", "imu_message", "imu_to_acceleration",
]

_NS_PER_S = 1_000_000_000
_INT32_MAX = 2**31 - 1
_FLOAT32_EPS = float(np.finfo(np.float32).eps)
# A terrain cloud's grid may deviate from a uniform square grid by this fraction of a spacing, on top of a few
# float32 ulps of the coordinates' magnitude.
_GRID_TOL_FRACTION = 1e-4
_GRID_TOL_ULPS = 4.0
# A quaternion is accepted when its norm is within this of 1 (it is then normalised).
_QUATERNION_NORM_TOL = 1e-3
_FIELD_TYPES = {PointField.FLOAT32: "f4", PointField.FLOAT64: "f8"}
_JOINT_FIELDS = ("position", "velocity", "effort")


# ------------------------------------------------------------------------------------------------------- helpers
# The argument checks, raising MessageError.
_vector = partial(validation.real_vector, error=MessageError)
_scalar = partial(validation.real, error=MessageError)


def _doubles(values: np.ndarray) -> array.array:
    """A ``float64[]`` field value from checked float64 values, shape (n,).

    The message stores an ``array.array('d')`` whatever it is given; given one, it skips its per-element Python
    check of a list (about 1 us a value), which the values passed here have had already.
    """
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _stamp(stamp: Any) -> Time:
    """A fresh ``builtin_interfaces.msg.Time`` from any accepted stamp form."""
    if isinstance(stamp, Time):
        seconds_from_stamp(stamp)  # validates nanosec
        return Time(sec=stamp.sec, nanosec=stamp.nanosec)
    to_msg = getattr(stamp, "to_msg", None)
    if callable(to_msg):
        msg = to_msg()
        if isinstance(msg, Time):
            return msg
    if isinstance(stamp, (int, float, np.integer, np.floating)) and not isinstance(stamp, bool):
        return stamp_from_seconds(stamp)
    raise MessageError(
        f"a stamp must be a builtin_interfaces.msg.Time, an rclpy.time.Time or seconds; got {stamp!r}.")


def _check_frame(header: Any, expected: str | None, what: str) -> None:
    if expected is not None and header.frame_id != expected:
        raise MessageError(f"{what} is in frame {header.frame_id!r}; frame {expected!r} is expected.")


# -------------------------------------------------------------------------------------------------------- stamps
def stamp_from_seconds(time_s: float) -> Time:
    """A ``builtin_interfaces.msg.Time`` from a time in seconds.

    Parameters
    ----------
    time_s : float
        Time, s; finite, ``0 <= time_s < 2**31``.  Rounded to the nearest nanosecond
        (the fractional part is taken separately, so large times keep nanosecond resolution).

    Returns
    -------
    builtin_interfaces.msg.Time

    Raises
    ------
    MessageError
        For a negative, non-finite or too large time.
    """
    t = _scalar(time_s, "a stamp", unit="s")
    if not 0.0 <= t < _INT32_MAX:
        raise MessageError(f"a stamp must lie in [0, 2**31 - 1) s; got {t!r} s.")
    sec = math.floor(t)
    nanosec = int(round((t - sec) * _NS_PER_S))
    if nanosec >= _NS_PER_S:
        sec, nanosec = sec + 1, nanosec - _NS_PER_S
    return Time(sec=int(sec), nanosec=nanosec)


def seconds_from_stamp(stamp: Time) -> float:
    """Seconds of a ``builtin_interfaces.msg.Time``, ``sec + 1e-9 nanosec``.

    Raises
    ------
    MessageError
        If ``nanosec`` is not below 1e9.
    """
    if not 0 <= stamp.nanosec < _NS_PER_S:
        raise MessageError(f"stamp nanosec must lie in [0, 1e9); got {stamp.nanosec}.")
    return stamp.sec + stamp.nanosec * 1e-9


def clock_message(stamp: Any) -> Clock:
    """A ``rosgraph_msgs/Clock`` for ``/clock`` (``stamp`` as in the module docstring)."""
    return Clock(clock=_stamp(stamp))


# ------------------------------------------------------------------------------------------------------- terrain
def terrain_to_pointcloud(terrain: Terrain, stamp: Any, frame_id: str = MAP_FRAME) -> PointCloud2:
    """The terrain as an organized point cloud (layout in the module docstring).

    Parameters
    ----------
    terrain : rover_model.terrain.Terrain
        The map; grid ``(n_rows, n_cols)``, spacing ``h`` and origin ``(x0, y0)`` in metres.
    stamp : Time, rclpy Time or float
        Header stamp.
    frame_id : str, optional
        Header frame; default ``"map"``.

    Returns
    -------
    sensor_msgs.msg.PointCloud2
        ``height = n_rows``, ``width = n_cols``, float32 ``x y z`` in metres, ``is_dense`` True.

    Raises
    ------
    MessageError
        If a coordinate or height does not fit in float32 (beyond about 3.4e38 m).
    """
    n_rows, n_cols = terrain.shape
    h = terrain.spacing_m
    x0, y0 = terrain.origin_m
    points = np.empty((n_rows, n_cols, 3), dtype="<f4")
    with np.errstate(over="ignore"):
        points[..., 0] = x0 + h * np.arange(n_cols)[None, :]
        points[..., 1] = y0 + h * np.arange(n_rows)[:, None]
        points[..., 2] = terrain.heights_m
    if not np.isfinite(points).all():
        raise MessageError(f"terrain {terrain.name!r} has coordinates or heights beyond the float32 range.")
    msg = PointCloud2()
    msg.header.stamp = _stamp(stamp)
    msg.header.frame_id = frame_id
    msg.height = n_rows
    msg.width = n_cols
    msg.fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, name in enumerate("xyz")]
    msg.is_bigendian = False
    msg.point_step = 12
    msg.row_step = 12 * n_cols
    msg.data = points.tobytes()
    msg.is_dense = True
    return msg


def _cloud_xyz(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The x, y, z fields of an organized cloud as float64 arrays (height, width)."""
    height, width = int(msg.height), int(msg.width)
    if height < 2 or width < 2:
        raise MessageError(
            f"a terrain cloud must be organized with height = n_rows >= 2 and width = n_cols >= 2; got "
            f"height {height}, width {width}" + (" (an unorganized cloud)" if height == 1 else "") + ".")
    fields = {}
    for field in msg.fields:
        if field.name in fields:
            raise MessageError(f"the cloud has two fields named {field.name!r}.")
        fields[field.name] = field
    missing = [name for name in "xyz" if name not in fields]
    if missing:
        raise MessageError(
            f"a terrain cloud needs fields x, y and z; fields {', '.join(missing)} are missing (it has "
            f"{', '.join(repr(f) for f in fields) or 'none'}).")
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    names, formats, offsets = [], [], []
    order = ">" if msg.is_bigendian else "<"
    for name in "xyz":
        field = fields[name]
        if field.datatype not in _FIELD_TYPES:
            raise MessageError(
                f"field {name!r} has datatype {field.datatype}; a terrain cloud's x, y, z must be FLOAT32 "
                f"({PointField.FLOAT32}) or FLOAT64 ({PointField.FLOAT64}).")
        if field.count != 1:
            raise MessageError(f"field {name!r} has count {field.count}; x, y and z must have count 1.")
        fmt = order + _FIELD_TYPES[field.datatype]
        if field.offset + np.dtype(fmt).itemsize > point_step:
            raise MessageError(
                f"field {name!r} at offset {field.offset} does not fit in point_step {point_step} bytes.")
        names.append(name)
        formats.append(fmt)
        offsets.append(int(field.offset))
    if row_step < width * point_step:
        raise MessageError(
            f"row_step {row_step} is smaller than width x point_step = {width} x {point_step} bytes.")
    size = len(msg.data)
    if size != height * row_step:
        raise MessageError(
            f"the cloud's data holds {size} bytes; height x row_step = {height} x {row_step} = "
            f"{height * row_step} bytes are required.")
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})
    points = np.ndarray(shape=(height, width), dtype=dtype, buffer=memoryview(msg.data).cast("B"),
                        strides=(row_step, point_step))
    return tuple(np.asarray(points[name], dtype=np.float64) for name in "xyz")


def pointcloud_to_terrain(msg: PointCloud2, *, frame_id: str | None = MAP_FRAME,
                          name: str = "terrain") -> Terrain:
    """The terrain of an organized cloud laid out as by :func:`terrain_to_pointcloud`.

    Parameters
    ----------
    msg : sensor_msgs.msg.PointCloud2
        Organized cloud, ``height = n_rows >= 2`` along ``y``, ``width = n_cols >= 2`` along ``x``, fields
        ``x y z`` (float32 or float64; other fields are ignored).  Its points must form a uniform square grid:
        ``x`` depending only on the column, ``y`` only on the row, both increasing by the same spacing.
    frame_id : str or None, optional
        Frame the cloud must be in; default ``"map"``; None accepts any.
    name : str, optional
        Name of the returned terrain.

    Returns
    -------
    rover_model.terrain.Terrain
        Heights (n_rows, n_cols) in metres; spacing and origin fitted over all points (least squares).

    Raises
    ------
    MessageError
        If the cloud is unorganized, lacks a field, has a field of another type, inconsistent sizes,
        non-finite points, or a grid that is not uniform and square to within 1e-4 of a spacing (plus a few
        float32 ulps), or is in another frame.
    """
    if frame_id is not None:
        _check_frame(msg.header, frame_id, "the terrain cloud")
    x, y, z = _cloud_xyz(msg)
    for label, values in (("x", x), ("y", y), ("z (height)", z)):
        bad = ~np.isfinite(values)
        if bad.any():
            r, c = (int(i) for i in np.argwhere(bad)[0])
            raise MessageError(
                f"the terrain cloud has {int(bad.sum())} non-finite {label} value(s); the first is "
                f"{values[r, c]!r} at row {r}, column {c}. A terrain needs every point finite.")
    n_rows, n_cols = z.shape
    # Spacing from the end-to-end spans of every row and column, weighted by their number of intervals.
    span_x = float(np.mean(x[:, -1] - x[:, 0]))
    span_y = float(np.mean(y[-1, :] - y[0, :]))
    h = (span_x + span_y) / ((n_cols - 1) + (n_rows - 1))
    if not h > 0.0:
        raise MessageError(
            f"the terrain cloud's x must increase along each row and y along each column; the fitted spacing "
            f"is {h!r} m.")
    cols = np.arange(n_cols)[None, :]
    rows = np.arange(n_rows)[:, None]
    x0 = float(np.mean(x - h * cols))
    y0 = float(np.mean(y - h * rows))
    magnitude = max(float(np.max(np.abs(x))), float(np.max(np.abs(y))))
    tol = _GRID_TOL_FRACTION * h + _GRID_TOL_ULPS * _FLOAT32_EPS * magnitude
    dev_x = np.abs(x - (x0 + h * cols))
    dev_y = np.abs(y - (y0 + h * rows))
    worst = max(float(dev_x.max()), float(dev_y.max()))
    if worst > tol:
        axis, dev = ("x", dev_x) if dev_x.max() >= dev_y.max() else ("y", dev_y)
        r, c = (int(i) for i in np.unravel_index(int(np.argmax(dev)), dev.shape))
        raise MessageError(
            f"the terrain cloud is not a uniform square grid: with spacing {h:.9g} m and origin "
            f"({x0:.9g}, {y0:.9g}) m, {axis} at row {r}, column {c} is off by {worst:.3g} m (allowed "
            f"{tol:.3g} m). Row r must lie at y = y0 + r h and column c at x = x0 + c h.")
    try:
        return Terrain(z, h, (x0, y0), name=name)
    except TerrainError as exc:
        raise MessageError(f"the terrain cloud does not make a terrain: {exc}") from exc


# ------------------------------------------------------------------------------------------------------- posture
def posture_to_pose_stamped(posture: Posture, stamp: Any, frame_id: str = MAP_FRAME) -> PoseStamped:
    """The body pose of a posture: position = ``body_position_m``, orientation = ``quaternion_xyzw``.

    Parameters
    ----------
    posture : rover_model.kinematics.Posture
    stamp : Time, rclpy Time or float
    frame_id : str, optional
        Default ``"map"`` (the posture's frame).

    Returns
    -------
    geometry_msgs.msg.PoseStamped
    """
    position = _vector(posture.body_position_m, "the body position", 3, unit="m")
    q = _vector(posture.quaternion_xyzw, "the body quaternion (x, y, z, w)", 4, unit="1")
    msg = PoseStamped()
    msg.header.stamp = _stamp(stamp)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


def pose_stamped_to_arrays(msg: PoseStamped, *, frame_id: str | None = MAP_FRAME) -> tuple[np.ndarray, np.ndarray]:
    """Position and orientation of a pose.

    Parameters
    ----------
    msg : geometry_msgs.msg.PoseStamped
    frame_id : str or None, optional
        Frame the pose must be in; default ``"map"``; None accepts any.

    Returns
    -------
    position_m : numpy.ndarray, shape (3,)
    quaternion_xyzw : numpy.ndarray, shape (4,)
        Unit quaternion (renormalised).

    Raises
    ------
    MessageError
        For non-finite values, a quaternion whose norm is not within 1e-3 of 1, or another frame.
    """
    _check_frame(msg.header, frame_id, "the pose")
    p, o = msg.pose.position, msg.pose.orientation
    position = _vector([p.x, p.y, p.z], "the pose position", 3, unit="m")
    q = _vector([o.x, o.y, o.z, o.w], "the pose quaternion (x, y, z, w)", 4, unit="1")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > _QUATERNION_NORM_TOL:
        raise MessageError(
            f"the pose quaternion has norm {norm:.6g}; a unit quaternion (norm within "
            f"{_QUATERNION_NORM_TOL} of 1) is required.")
    return position, q / norm


# -------------------------------------------------------------------------------------------------------- joints
def _joint_state(names: Sequence[str], stamp: Any, position: np.ndarray, velocity: np.ndarray | None = None,
                 effort: np.ndarray | None = None) -> JointState:
    msg = JointState()
    msg.header.stamp = _stamp(stamp)
    msg.name = list(names)
    msg.position = _doubles(position)
    if velocity is not None:
        msg.velocity = _doubles(velocity)
    if effort is not None:
        msg.effort = _doubles(effort)
    return msg


def posture_to_joint_state(posture: Posture, stamp: Any) -> JointState:
    """Suspension joint positions of a posture (``/posture/joint_states``).

    Returns
    -------
    sensor_msgs.msg.JointState
        ``name`` = ``SUSPENSION_JOINTS``, ``position`` = ``posture.suspension_angles_rad`` (rad); no velocity
        or effort.
    """
    angles = _vector(posture.suspension_angles_rad, "the suspension angles", N_SUSPENSION_JOINTS, unit="rad")
    return _joint_state(SUSPENSION_JOINTS, stamp, angles)


def wheel_joint_state(positions_rad: Any, velocities_rad_s: Any, efforts_nm: Any, stamp: Any) -> JointState:
    """Wheel joint states, in wheel order.

    Parameters
    ----------
    positions_rad, velocities_rad_s, efforts_nm : array_like, shape (6,)
        Wheel angles (rad), rates (rad/s) and torques (N m) in wheel order; finite.
    stamp : Time, rclpy Time or float

    Returns
    -------
    sensor_msgs.msg.JointState
        ``name`` = ``WHEEL_JOINTS``.
    """
    return _joint_state(WHEEL_JOINTS, stamp,
                        _vector(positions_rad, "the wheel positions", N_WHEELS, unit="rad"),
                        _vector(velocities_rad_s, "the wheel velocities", N_WHEELS, unit="rad/s"),
                        _vector(efforts_nm, "the wheel efforts", N_WHEELS, unit="N m"))


def rover_joint_state(positions_rad: Any, velocities_rad_s: Any, efforts_nm: Any, suspension_angles_rad: Any,
                      stamp: Any) -> JointState:
    """Every joint of the rover in one message (``/joint_states``): the wheels, then the suspension.

    The suspension joints carry NaN velocity and effort: they are not measured, and ``JointState`` asks for
    arrays as long as ``name`` (or empty).  :func:`joint_values` rejects NaN only in the joints it is asked for.

    Parameters
    ----------
    positions_rad, velocities_rad_s, efforts_nm : array_like, shape (6,)
        Wheel angles (rad), rates (rad/s), torques (N m), wheel order.
    suspension_angles_rad : array_like, shape (4,)
        Rocker and bogie angles, rad, in ``SUSPENSION_JOINTS`` order.
    stamp : Time, rclpy Time or float
    """
    unknown = np.full(N_SUSPENSION_JOINTS, np.nan)
    return _joint_state(
        WHEEL_JOINTS + SUSPENSION_JOINTS, stamp,
        np.concatenate([_vector(positions_rad, "the wheel positions", N_WHEELS, unit="rad"),
                        _vector(suspension_angles_rad, "the suspension angles", N_SUSPENSION_JOINTS,
                                unit="rad")]),
        np.concatenate([_vector(velocities_rad_s, "the wheel velocities", N_WHEELS, unit="rad/s"), unknown]),
        np.concatenate([_vector(efforts_nm, "the wheel efforts", N_WHEELS, unit="N m"), unknown]))


def joint_values(msg: JointState, joints: Sequence[str], field: str) -> np.ndarray:
    """One field of the named joints, reordered to ``joints``.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        Joints in any order; extra joints are ignored.
    joints : sequence of str
        Joint names wanted, in the order wanted (e.g. ``WHEEL_JOINTS``).
    field : {"position", "velocity", "effort"}

    Returns
    -------
    numpy.ndarray, shape (len(joints),)
        Finite values (rad, rad/s or N m for the rover's joints).

    Raises
    ------
    MessageError
        If a joint is missing or listed twice, the field's array is not as long as ``name``, or a wanted value
        is not finite.
    """
    if field not in _JOINT_FIELDS:
        raise MessageError(f"field must be one of {', '.join(_JOINT_FIELDS)}; got {field!r}.")
    names = list(msg.name)
    values = np.asarray(getattr(msg, field), dtype=np.float64)
    if values.shape != (len(names),):
        raise MessageError(
            f"the joint state has {len(names)} names but {values.size} {field} values; the {field} of "
            f"{', '.join(joints)} is required.")
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise MessageError(f"joint {name!r} is listed twice in the joint state.")
        index[name] = i
    missing = [j for j in joints if j not in index]
    if missing:
        raise MessageError(
            f"the joint state lacks joint(s) {', '.join(missing)}; it has {', '.join(names) or 'none'}.")
    out = values[[index[j] for j in joints]]
    bad = ~np.isfinite(out)
    if bad.any():
        j = joints[int(np.argmax(bad))]
        raise MessageError(f"the {field} of joint {j!r} is {out[int(np.argmax(bad))]!r}; it must be finite.")
    return out


def joint_state_to_wheels(msg: JointState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wheel positions, velocities and efforts of a joint state, in wheel order.

    Joints are matched by name: the message may list them in any order and carry other joints.

    Returns
    -------
    positions_rad, velocities_rad_s, efforts_nm : numpy.ndarray, shape (6,)

    Raises
    ------
    MessageError
        As :func:`joint_values`, for any of the three fields.
    """
    return tuple(joint_values(msg, WHEEL_JOINTS, field) for field in _JOINT_FIELDS)


def joint_state_to_suspension(msg: JointState) -> np.ndarray:
    """Suspension angles (rad, shape (4,), ``SUSPENSION_JOINTS`` order) of a joint state, matched by name."""
    return joint_values(msg, SUSPENSION_JOINTS, "position")


# -------------------------------------------------------------------------------------------------- wheel arrays
def wheel_array_message(values: Any, what: str = "wheel values", unit: str = "") -> Float64MultiArray:
    """Six per-wheel values as a ``Float64MultiArray`` in wheel order.

    The layout has one dimension, label ``"wheel"``, size 6, stride 6, ``data_offset`` 0.

    Parameters
    ----------
    values : array_like, shape (6,)
        Finite values in wheel order.
    what, unit : str, optional
        Used in error messages.
    """
    data = _vector(values, what, N_WHEELS, unit=unit or "1")
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="wheel", size=N_WHEELS, stride=N_WHEELS)]
    msg.layout.data_offset = 0
    msg.data = _doubles(data)
    return msg


def wheel_array_values(msg: Float64MultiArray, what: str = "wheel values", unit: str = "") -> np.ndarray:
    """The six values of a per-wheel ``Float64MultiArray`` (wheel order), shape (6,).

    The layout's dimensions are not read (``ros2_control``'s command controllers leave them empty), but a
    non-zero ``data_offset`` is refused.

    Raises
    ------
    MessageError
        Unless ``data`` holds exactly six finite values.
    """
    if msg.layout.data_offset != 0:
        raise MessageError(f"{what}: layout.data_offset is {msg.layout.data_offset}; only 0 is supported.")
    data = np.asarray(msg.data, dtype=np.float64)
    if data.shape != (N_WHEELS,):
        raise MessageError(
            f"{what}: exactly {N_WHEELS} values in wheel order ({', '.join(WHEEL_JOINTS)}) are required; got "
            f"{data.size}.")
    return _vector(data, what, N_WHEELS, unit=unit or "1")


def torques_to_command(torques_nm: Any) -> Float64MultiArray:
    """Wheel torque command (``/wheel_effort_controller/commands``) from six torques in N m, wheel order."""
    return wheel_array_message(torques_nm, "the wheel torque command", "N m")


def command_to_torques(msg: Float64MultiArray) -> np.ndarray:
    """The six wheel torques (N m, wheel order, shape (6,)) of a torque command; MessageError unless 6 finite."""
    return wheel_array_values(msg, "the wheel torque command", "N m")


def slip_to_message(slip_ratios: Any) -> Float64MultiArray:
    """``/wheel_slip`` message from six slip ratios (dimensionless, wheel order)."""
    return wheel_array_message(slip_ratios, "the wheel slip ratios", "1")


def message_to_slip(msg: Float64MultiArray) -> np.ndarray:
    """The six slip ratios (wheel order, shape (6,)) of a ``/wheel_slip`` message."""
    return wheel_array_values(msg, "the wheel slip ratios", "1")


# ------------------------------------------------------------------------------------------------------ velocity
def velocity_to_twist(speed_m_s: float, yaw_rate_rad_s: float) -> Twist:
    """A ``/cmd_vel`` twist: ``linear.x`` forward speed (m/s), ``angular.z`` yaw rate (rad/s), others zero."""
    msg = Twist()
    msg.linear.x = _scalar(speed_m_s, "the speed", unit="m/s")
    msg.angular.z = _scalar(yaw_rate_rad_s, "the yaw rate", unit="rad/s")
    return msg


def twist_to_velocity(msg: Twist) -> tuple[float, float]:
    """Forward speed (m/s) and yaw rate (rad/s) of a twist; the other components are ignored.

    Raises
    ------
    MessageError
        If either is not finite.
    """
    return (_scalar(msg.linear.x, "the twist's linear.x", unit="m/s"),
            _scalar(msg.angular.z, "the twist's angular.z", unit="rad/s"))


# ------------------------------------------------------------------------------------------------------ contacts
@dataclass(frozen=True)
class WheelContact:
    """The forces at one wheel's contact, in its contact frame.

    Attributes
    ----------
    normal_force_n : float
        Along the ground normal (``force.z``), N.
    traction_force_n : float
        Along the direction of travel in the ground plane (``force.x``), N.
    lateral_force_n : float
        Across it (``force.y``), N.
    drive_torque_nm : float
        Wheel drive torque (``torque.y``), N m.
    """

    normal_force_n: float
    traction_force_n: float
    lateral_force_n: float
    drive_torque_nm: float


def contact_wrench(wheel: int | str, normal_force_n: float, traction_force_n: float, lateral_force_n: float,
                   drive_torque_nm: float, stamp: Any, frame_id: str | None = None) -> WrenchStamped:
    """One wheel's contact as a ``WrenchStamped`` (``/wheel_contacts/<wheel joint>``).

    Parameters
    ----------
    wheel : int or str
        Wheel index 0..5 (wheel order) or wheel joint name.
    normal_force_n, traction_force_n, lateral_force_n : float
        Go to ``force.z``, ``force.x``, ``force.y``, N; finite.
    drive_torque_nm : float
        Goes to ``torque.y``, N m; finite.  ``torque.x`` and ``torque.z`` are zero.
    stamp : Time, rclpy Time or float
    frame_id : str or None, optional
        Default: the wheel's contact frame ``<wheel joint>_contact``.
    """
    index = wheel_index(wheel)
    msg = WrenchStamped()
    msg.header.stamp = _stamp(stamp)
    msg.header.frame_id = contact_frame_id(index) if frame_id is None else frame_id
    msg.wrench.force.z = _scalar(normal_force_n, "the normal force", unit="N")
    msg.wrench.force.x = _scalar(traction_force_n, "the traction force", unit="N")
    msg.wrench.force.y = _scalar(lateral_force_n, "the lateral force", unit="N")
    msg.wrench.torque.y = _scalar(drive_torque_nm, "the drive torque", unit="N m")
    return msg


def wrench_to_contact(msg: WrenchStamped) -> WheelContact:
    """The :class:`WheelContact` of a contact wrench; MessageError if a component read is not finite."""
    w = msg.wrench
    return WheelContact(normal_force_n=_scalar(w.force.z, "the wrench's force.z", unit="N"),
                        traction_force_n=_scalar(w.force.x, "the wrench's force.x", unit="N"),
                        lateral_force_n=_scalar(w.force.y, "the wrench's force.y", unit="N"),
                        drive_torque_nm=_scalar(w.torque.y, "the wrench's torque.y", unit="N m"))


# --------------------------------------------------------------------------------------------------- diagnostics
_LEVELS = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN", DiagnosticStatus.ERROR: "ERROR",
           DiagnosticStatus.STALE: "STALE"}


def _level(level: Any) -> bytes:
    """``level`` as one of the DiagnosticStatus constants."""
    if isinstance(level, (bytes, bytearray)) and bytes(level) in _LEVELS:
        return bytes(level)
    if isinstance(level, (int, np.integer)) and not isinstance(level, bool) and 0 <= int(level) <= 3:
        return bytes([int(level)])
    if isinstance(level, str) and level.upper() in _LEVELS.values():
        return next(k for k, v in _LEVELS.items() if v == level.upper())
    raise MessageError(
        f"a diagnostic level must be DiagnosticStatus.OK, WARN, ERROR or STALE (or 0..3, or their names); "
        f"got {level!r}.")


def _value_text(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # shortest text that reads back to the same float
    return str(value)


def diagnostic_status(name: str, level: Any, message: str, values: Mapping[str, Any] | None = None,
                      hardware_id: str = "") -> DiagnosticStatus:
    """A ``DiagnosticStatus`` with its key/value pairs.

    Parameters
    ----------
    name : str
        Status name (for a wheel, it contains the wheel joint name).
    level : bytes, int or str
        ``DiagnosticStatus.OK``, ``WARN``, ``ERROR``, ``STALE`` (or 0..3, or ``"OK"`` ...); the message always
        carries the class constant.
    message : str
        One-line summary.
    values : mapping of str to object, optional
        Key/value pairs in their order.  Floats are written with ``repr`` (reads back to the same float; NaN and
        infinities as ``nan``/``inf``, so a status can report a fault), ints in decimal, bools as
        ``true``/``false``, anything else with ``str``.
    hardware_id : str, optional

    Raises
    ------
    MessageError
        For an unknown level or a key that is not a string.
    """
    status = DiagnosticStatus()
    status.level = _level(level)
    status.name = str(name)
    status.message = str(message)
    status.hardware_id = str(hardware_id)
    pairs = []
    for key, value in (values or {}).items():
        if not isinstance(key, str):
            raise MessageError(f"diagnostic keys must be strings; got {key!r}.")
        pairs.append(KeyValue(key=key, value=_value_text(value)))
    status.values = pairs
    return status


def diagnostic_array(statuses: Iterable[DiagnosticStatus], stamp: Any) -> DiagnosticArray:
    """A ``/diagnostics`` message from statuses (header frame empty, as diagnostic_updater does)."""
    msg = DiagnosticArray()
    msg.header.stamp = _stamp(stamp)
    msg.status = list(statuses)
    return msg


def status_values(status: DiagnosticStatus) -> dict[str, str]:
    """The key/value pairs of a status as a dict (text values; later duplicates win)."""
    return {kv.key: kv.value for kv in status.values}


def level_name(level: Any) -> str:
    """``"OK"``, ``"WARN"``, ``"ERROR"`` or ``"STALE"`` for a level (constant, 0..3 or name)."""
    return _LEVELS[_level(level)]


def worst_level(levels: Iterable[Any]) -> bytes:
    """The most severe of some levels (OK < WARN < ERROR < STALE, by value); OK for none."""
    return max((_level(level) for level in levels), default=DiagnosticStatus.OK)


# ------------------------------------------------------------------------------------------------- odometry, IMU

def _unit_quaternion(values: Any, what: str) -> np.ndarray:
    """``values`` as a finite (x, y, z, w) quaternion of norm within 1e-3 of 1, renormalised; else MessageError."""
    q = _vector(values, what + " (x, y, z, w)", 4, unit="1")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > _QUATERNION_NORM_TOL:
        raise MessageError(
            f"{what} has norm {norm:.6g}; a unit quaternion (norm within {_QUATERNION_NORM_TOL} of 1) is required.")
    return q / norm


def _covariance(values: Any, n: int, what: str) -> np.ndarray:
    """A row-major ``n x n`` covariance (given as (n, n) or (n*n,), or None for zeros) as a new float64 array (n*n,).

    A float64 array of the right size is what a fixed-size ``float64[n*n]`` field stores; given one, the message
    skips its per-element check of a list.
    """
    if values is None:
        return np.zeros(n * n)
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"{what} must be {n} x {n} real numbers; got {values!r}.") from exc
    if arr.shape not in ((n, n), (n * n,)):
        raise MessageError(f"{what} must have shape ({n}, {n}) or ({n * n},) (row-major); got shape {arr.shape}.")
    flat = arr.reshape(n * n)
    bad = ~np.isfinite(flat)
    if bad.any():
        i = int(np.argmax(bad))
        raise MessageError(f"{what} must be finite; element {i} (row-major) is {flat[i]!r}.")
    return flat.copy()


def _vector3(msg_vector: Any, what: str, unit: str) -> np.ndarray:
    return _vector([msg_vector.x, msg_vector.y, msg_vector.z], what, 3, unit=unit)


def odometry_message(position_m: Any, orientation_xyzw: Any, linear_velocity_m_s: Any, angular_velocity_rad_s: Any,
                     stamp: Any, frame_id: str = ODOM_FRAME, child_frame_id: str = BASE_FRAME,
                     pose_covariance: Any = None, twist_covariance: Any = None) -> Odometry:
    """An ``/odom`` message: the body pose in ``frame_id`` and its velocity in ``child_frame_id``.

    Parameters
    ----------
    position_m : array_like, shape (3,)
        Body position in ``frame_id``, m; finite.
    orientation_xyzw : array_like, shape (4,)
        Body orientation in ``frame_id``, quaternion (x, y, z, w); finite, norm within 1e-3 of 1 (renormalised).
    linear_velocity_m_s : array_like, shape (3,)
        Body velocity expressed in the body frame ``child_frame_id`` (as ``nav_msgs/Odometry`` specifies), m/s.
    angular_velocity_rad_s : array_like, shape (3,)
        Body angular velocity expressed in the body frame, rad/s.
    stamp : Time, rclpy Time or float
    frame_id : str, optional
        Pose frame; default ``"odom"``.
    child_frame_id : str, optional
        Body frame; default ``"base_link"``.
    pose_covariance, twist_covariance : array_like, shape (6, 6) or (36,), optional
        Row-major covariances over (x, y, z, rotation about x, y, z), m^2, m rad, rad^2 (twist: per s^2); finite.
        Default all zeros (not estimated).

    Returns
    -------
    nav_msgs.msg.Odometry

    Raises
    ------
    MessageError
        For a wrong shape, a non-finite value or a quaternion that is not of unit norm.
    """
    position = _vector(position_m, "the odometry position", 3, unit="m")
    q = _unit_quaternion(orientation_xyzw, "the odometry orientation")
    linear = _vector(linear_velocity_m_s, "the odometry linear velocity", 3, unit="m/s")
    angular = _vector(angular_velocity_rad_s, "the odometry angular velocity", 3, unit="rad/s")
    msg = Odometry()
    msg.header.stamp = _stamp(stamp)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
    twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in linear)
    twist.angular.x, twist.angular.y, twist.angular.z = (float(v) for v in angular)
    msg.pose.covariance = _covariance(pose_covariance, 6, "the pose covariance")
    msg.twist.covariance = _covariance(twist_covariance, 6, "the twist covariance")
    return msg


def odometry_to_arrays(msg: Odometry, frame_id: str | None = ODOM_FRAME, *,
                       child_frame_id: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pose and velocity of an odometry message.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
    frame_id : str or None, optional
        Frame the pose must be in; default ``"odom"``; None accepts any.
    child_frame_id : str or None, optional
        Body frame the message must name; default None (any).

    Returns
    -------
    position_m : numpy.ndarray, shape (3,)
        Body position in ``frame_id``, m.
    orientation_xyzw : numpy.ndarray, shape (4,)
        Unit quaternion (renormalised).
    linear_velocity_m_s, angular_velocity_rad_s : numpy.ndarray, shape (3,)
        Body velocity in the body frame, m/s and rad/s.  The covariances are not read.

    Raises
    ------
    MessageError
        For a non-finite value, a quaternion whose norm is not within 1e-3 of 1, or another frame.
    """
    _check_frame(msg.header, frame_id, "the odometry")
    if child_frame_id is not None and msg.child_frame_id != child_frame_id:
        raise MessageError(
            f"the odometry is of child frame {msg.child_frame_id!r}; child frame {child_frame_id!r} is expected.")
    pose, twist = msg.pose.pose, msg.twist.twist
    o = pose.orientation
    return (_vector3(pose.position, "the odometry position", "m"),
            _unit_quaternion([o.x, o.y, o.z, o.w], "the odometry orientation"),
            _vector3(twist.linear, "the odometry linear velocity", "m/s"),
            _vector3(twist.angular, "the odometry angular velocity", "rad/s"))


def imu_message(linear_acceleration_m_s2: Any, stamp: Any, angular_velocity_rad_s: Any = None,
                orientation_xyzw: Any = None, frame_id: str = BASE_FRAME, *,
                linear_acceleration_covariance: Any = None, angular_velocity_covariance: Any = None,
                orientation_covariance: Any = None) -> Imu:
    """An ``/imu`` message.

    ``sensor_msgs/Imu`` marks a quantity the sensor does not provide by element 0 of its covariance set to -1;
    an omitted ``angular_velocity_rad_s`` or ``orientation_xyzw`` is written so (values zero, orientation the
    identity), and an omitted covariance of a provided quantity is all zeros ("unknown").

    Parameters
    ----------
    linear_acceleration_m_s2 : array_like, shape (3,)
        Specific force in the body frame, m/s^2 (what an accelerometer measures: a body at rest on level ground
        reads ``(0, 0, +g)``, REP 103 z up); finite.
    stamp : Time, rclpy Time or float
    angular_velocity_rad_s : array_like, shape (3,), optional
        Body rates in the body frame, rad/s.
    orientation_xyzw : array_like, shape (4,), optional
        Body orientation, unit quaternion (x, y, z, w) (renormalised).
    frame_id : str, optional
        Default ``"base_link"``.
    linear_acceleration_covariance, angular_velocity_covariance, orientation_covariance : array_like, optional
        Row-major 3 x 3 covariances, shape (3, 3) or (9,), (m/s^2)^2, (rad/s)^2, rad^2; finite.  Refused for a
        quantity that is not provided.

    Returns
    -------
    sensor_msgs.msg.Imu

    Raises
    ------
    MessageError
        For a wrong shape, a non-finite value, a quaternion that is not of unit norm, or a covariance given for a
        quantity that is not.
    """
    acceleration = _vector(linear_acceleration_m_s2, "the linear acceleration", 3, unit="m/s^2")
    msg = Imu()
    msg.header.stamp = _stamp(stamp)
    msg.header.frame_id = frame_id
    a = msg.linear_acceleration
    a.x, a.y, a.z = (float(v) for v in acceleration)
    msg.linear_acceleration_covariance = _covariance(linear_acceleration_covariance, 3,
                                                     "the linear acceleration covariance")
    for what, value, covariance, field in (
            ("angular velocity", angular_velocity_rad_s, angular_velocity_covariance, "angular_velocity"),
            ("orientation", orientation_xyzw, orientation_covariance, "orientation")):
        if value is None:
            if covariance is not None:
                raise MessageError(f"the {what} covariance is given but the {what} is not.")
            unknown = np.zeros(9)
            unknown[0] = -1.0
            setattr(msg, field + "_covariance", unknown)
            continue
        if field == "orientation":
            q = _unit_quaternion(value, "the IMU orientation")
            msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (float(v) for v in q)
        else:
            w = _vector(value, "the angular velocity", 3, unit="rad/s")
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in w)
        setattr(msg, field + "_covariance", _covariance(covariance, 3, f"the {what} covariance"))
    return msg


def imu_to_acceleration(msg: Imu, frame_id: str | None = BASE_FRAME) -> np.ndarray:
    """The linear acceleration (specific force) of an IMU message, body frame, m/s^2, shape (3,).

    Parameters
    ----------
    msg : sensor_msgs.msg.Imu
    frame_id : str or None, optional
        Frame the message must be in; default ``"base_link"``; None accepts any.

    Raises
    ------
    MessageError
        If the message marks the acceleration as not provided (``linear_acceleration_covariance[0] == -1``), a
        component is not finite, or the frame is another.
    """
    _check_frame(msg.header, frame_id, "the IMU message")
    if len(msg.linear_acceleration_covariance) and msg.linear_acceleration_covariance[0] == -1.0:
        raise MessageError("the IMU message does not provide a linear acceleration (its covariance[0] is -1).")
    return _vector3(msg.linear_acceleration, "the IMU linear acceleration", "m/s^2")
