"""The one gate every incoming message of a rover node passes: read, checked, counted, or refused.

A node hands each message it receives to its :class:`InputGate` with a *reader* (a function of this module built
on :mod:`rover_msgs_py.conversions`, which checks shapes, names and finiteness).  The gate checks, in order: the
header's frame against the topic's ``frame`` (:data:`rover_msgs_py.interface.TOPIC_TABLE`); the stamp (not
negative; not more than :data:`MAX_STAMP_LEAD_S` ahead of the node's clock, or of the wall clock while the node's
clock reads zero or for latched data, the terrain, stamped when it was made; not earlier than the last stamp
accepted on the topic unless that was more than :data:`STAMP_MEMORY_S` ago on the steady clock or the node's clock
jumped since); the reader; then every quantity read against the topic's plausible range
(:class:`rover_msgs_py.interface.Limit`).  A refused message is counted per topic and per reason
(:data:`REASONS`), logged (throttled), and never reaches the node, which keeps its last valid value:
:meth:`InputGate.age_s` says how old that is, on the steady clock and on the node's clock (the larger), so it goes
stale even when ``/clock`` stops.

The gate also stands between ``/clock`` and rclpy's time source (which raises on a negative time, and the
exception would stop the node): a clock message that is malformed, negative or beyond the wall clock is refused
and counted; one that goes back, or forward by more than :data:`MAX_CLOCK_STEP_S`, is passed on and reported as a
jump (:meth:`InputGate.clock_fault`: ERROR for :data:`CLOCK_FAULT_HOLD_S`); no ``/clock`` for
:data:`CLOCK_TIMEOUT_S` of steady time while the node runs on sim time is reported as stopped (STALE).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy

from rover_msgs_py.conversions import (command_to_torques, joint_state_to_wheels, joint_values,
                                       odometry_to_arrays, pointcloud_to_terrain, pose_stamped_to_arrays,
                                       seconds_from_stamp, twist_to_velocity, worst_level, wrench_to_contact,
                                       imu_to_acceleration)
from rover_msgs_py.errors import MessageError
from rover_msgs_py.interface import (BASE_FRAME, CLOCK_TOPIC, SUSPENSION_JOINTS, WHEEL_JOINTS, topic_spec)

__all__ = ["REASONS", "MAX_STAMP_LEAD_S", "STAMP_MEMORY_S", "MAX_CLOCK_STEP_S", "CLOCK_TIMEOUT_S",
           "CLOCK_FAULT_HOLD_S", "Refusal", "Admitted", "InputGate", "check_limits",
           "read_wheel_velocities", "read_wheels", "read_suspension", "read_terrain", "read_pose", "read_odometry",
           "read_imu", "read_twist", "read_torques", "read_contact"]

#: Why a message is refused: its frame, its stamp (negative, ahead of the clock, earlier than the last accepted
#: one), a message the reader cannot read (shapes, names, non-finite values), a value outside its plausible range.
REASONS = ("frame", "stamp_negative", "stamp_future", "stamp_backwards", "malformed", "implausible")
#: Largest lead of a stamp over the node's clock (or the wall clock while the node's clock reads zero), s.
MAX_STAMP_LEAD_S = 30.0
#: A stamp earlier than the topic's last accepted one is accepted again once that one is this old (steady), s:
#: a publisher that restarted starts its stamps again.
STAMP_MEMORY_S = 0.5
#: A ``/clock`` step larger than this is reported as a jump forward, s.
MAX_CLOCK_STEP_S = 5.0
#: No ``/clock`` for this long (steady clock) while on sim time: the clock is reported stopped, s.
CLOCK_TIMEOUT_S = 1.0
#: A clock jump is reported (ERROR) for this long after it, s (steady clock).
CLOCK_FAULT_HOLD_S = 2.0
#: Least interval between two log lines about refused messages of one topic, s.
LOG_THROTTLE_S = 2.0

_NS_PER_S = 1_000_000_000


class Refusal(MessageError):
    """A message refused by the gate; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, text: str) -> None:
        super().__init__(text)
        self.reason = reason


@dataclass(frozen=True)
class Admitted:
    """The last message accepted on a topic, as read.

    Attributes
    ----------
    value : object
        What the reader returned (the ``value`` of its reading).
    stamp_s : float or None
        The header stamp, s (None for a message without header).
    steady_ns, clock_ns : int
        When it was accepted, steady clock and node clock, ns.
    """

    value: Any
    stamp_s: float | None
    steady_ns: int
    clock_ns: int


# ---------------------------------------------------------------------------------------------------- readers
# A reader turns a message into (value for the node, {quantity: values} to check against the topic's limits).
def read_wheel_velocities(msg) -> tuple[np.ndarray, dict]:
    """``/joint_states``: the wheel velocities, rad/s, wheel order (the controller's input)."""
    v = joint_values(msg, WHEEL_JOINTS, "velocity")
    return v, {"wheel_velocity_rad_s": v}


def read_wheels(msg) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], dict]:
    """``/joint_states``: wheel positions (rad), velocities (rad/s) and efforts (N m), wheel order."""
    p, v, e = joint_state_to_wheels(msg)
    return (p, v, e), {"wheel_position_rad": p, "wheel_velocity_rad_s": v, "wheel_effort_nm": e}


def read_suspension(msg) -> tuple[np.ndarray, dict]:
    """``/joint_states``: suspension angles, rad, ``SUSPENSION_JOINTS`` order."""
    a = joint_values(msg, SUSPENSION_JOINTS, "position")
    return a, {"suspension_position_rad": a}


def read_terrain(msg):
    """``/terrain``: a :class:`rover_model.terrain.Terrain` (the frame is the gate's check)."""
    terrain = pointcloud_to_terrain(msg, frame_id=None, name="terrain")
    corners = [terrain.x_min_m, terrain.x_max_m, terrain.y_min_m, terrain.y_max_m]
    return terrain, {"terrain_xy_m": corners, "terrain_height_m": terrain.heights_m}


def read_pose(msg):
    """``/posture``: position (3,) m and unit quaternion (4,) (x, y, z, w) in map."""
    position, q = pose_stamped_to_arrays(msg, frame_id=None)
    return (position, q), {"position_m": position}


def read_odometry(msg):
    """``/odom``: position, orientation, linear and angular velocity (``odometry_to_arrays``)."""
    arrays = odometry_to_arrays(msg, None, child_frame_id=BASE_FRAME)
    return arrays, {"position_m": arrays[0], "linear_velocity_m_s": arrays[2], "angular_velocity_rad_s": arrays[3]}


def read_imu(msg):
    """``/imu``: the specific force, m/s^2, body frame."""
    a = imu_to_acceleration(msg, None)
    return a, {"linear_acceleration_m_s2": a}


def read_twist(msg):
    """``/cmd_vel``: forward speed m/s and yaw rate rad/s."""
    speed, yaw_rate = twist_to_velocity(msg)
    return (speed, yaw_rate), {"speed_m_s": speed, "yaw_rate_rad_s": yaw_rate}


def read_torques(msg):
    """``/wheel_effort_controller/commands``: six torques, N m, wheel order."""
    t = command_to_torques(msg)
    return t, {"torque_nm": t}


def read_contact(msg):
    """``/wheel_contacts/<wheel joint>``: a :class:`rover_msgs_py.conversions.WheelContact`."""
    c = wrench_to_contact(msg)
    return c, {"force_n": [c.normal_force_n, c.traction_force_n, c.lateral_force_n],
               "drive_torque_nm": c.drive_torque_nm}


def check_limits(topic: str, quantities: Mapping[str, Any]) -> None:
    """Raise :class:`Refusal` (``implausible``) unless every quantity lies within its range of ``topic``.

    Parameters
    ----------
    topic : str
        An interface topic; every quantity must have a :class:`~rover_msgs_py.interface.Limit` there.
    quantities : mapping of str to array_like
        Values by quantity name, in the limit's unit.
    """
    spec = topic_spec(topic)
    for name, values in quantities.items():
        limit = spec.limit(name)
        arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
        outside = ~((arr >= limit.low) & (arr <= limit.high))
        if outside.any():
            i = int(np.argmax(outside.ravel()))
            raise Refusal("implausible", f"{name} {float(arr.ravel()[i])!r} {limit.unit} is outside its plausible "
                                         f"range [{limit.low:g}, {limit.high:g}] {limit.unit}")


# ------------------------------------------------------------------------------------------------------ gate
class InputGate:
    """Checks and counts every incoming message of one node; guards its ``/clock``.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its clock is the reference of the stamps; its logger reports refusals).
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._counts: dict[tuple[str, str], int] = {}
        self._last: dict[str, Admitted] = {}
        self._last_refusal = ""
        self._logged_ns: dict[str, int] = {}     # steady time of the last log line per topic
        self._clock_s: float | None = None       # the last /clock passed on, s
        self._clock_steady_ns: int | None = None
        self._clock_jump: tuple[str, int] | None = None    # (text, steady ns) of the last jump
        self.clock_jumps = 0
        self._guard_clock()

    # ------------------------------------------------------------------------------------------ messages
    def admit(self, topic: str, msg: Any, reader: Callable[[Any], tuple[Any, Mapping[str, Any]]], *,
              monotonic: bool = True, label: str = "") -> Any | None:
        """The value ``reader`` reads from ``msg`` if every check passes, else None (counted, logged).

        Parameters
        ----------
        topic : str
            The interface topic the message came on (the name before remapping).
        msg : message
        reader : callable
            One of this module's ``read_*`` functions: ``msg -> (value, quantities)``.
        monotonic : bool, optional
            Refuse a stamp earlier than the topic's last accepted one (default); False for a node that handles
            such a stamp itself (the traction controller restarts on it).
        label : str, optional
            What the log line calls a refusal; default ``"refused a <topic> message"``.
        """
        steady_ns = self._steady.now().nanoseconds
        clock_ns = self._node.get_clock().now().nanoseconds
        try:
            stamp_s = self._check_header(topic, msg, steady_ns, clock_ns, monotonic)
            try:
                value, quantities = reader(msg)
            except Refusal:
                raise
            except MessageError as error:
                raise Refusal("malformed", str(error)) from None
            check_limits(topic, quantities)
        except Refusal as refusal:
            self.refuse(topic, refusal, label)
            return None
        self._last[topic] = Admitted(value, stamp_s, steady_ns, clock_ns)
        return value

    def _check_header(self, topic: str, msg: Any, steady_ns: int, clock_ns: int, monotonic: bool) -> float | None:
        header = getattr(msg, "header", None)
        if header is None:
            return None
        frame = topic_spec(topic).frame
        if frame is not None and header.frame_id != frame:
            raise Refusal("frame", f"frame {header.frame_id!r}; frame {frame!r} is expected")
        # Latched data (the terrain) is stamped when it was made, maybe on another clock: the wall clock bounds it too.
        latched = topic_spec(topic).qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        stamp_s = self._check_stamp(header.stamp, clock_ns, latched)
        last = self._last.get(topic)
        if (monotonic and last is not None and last.stamp_s is not None and stamp_s < last.stamp_s
                and steady_ns - last.steady_ns <= STAMP_MEMORY_S * _NS_PER_S):
            raise Refusal("stamp_backwards", f"stamp {stamp_s!r} s is earlier than the last accepted one, "
                                             f"{last.stamp_s!r} s")
        return stamp_s

    def _check_stamp(self, stamp: Any, clock_ns: int, wall: bool = False) -> float:
        """Seconds of a stamp that is not negative, nor ahead of the reference clock by more than the lead (the
        node's clock; the wall clock while that reads zero; the later of both if ``wall``)."""
        if stamp.sec < 0:
            raise Refusal("stamp_negative", f"stamp sec {stamp.sec} is negative")
        try:
            stamp_s = seconds_from_stamp(stamp)
        except MessageError as error:
            raise Refusal("malformed", str(error)) from None
        reference_s = clock_ns / _NS_PER_S if clock_ns > 0 and not wall else max(clock_ns / _NS_PER_S, time.time())
        if stamp_s > reference_s + MAX_STAMP_LEAD_S:
            raise Refusal("stamp_future", f"stamp {stamp_s!r} s is more than {MAX_STAMP_LEAD_S:g} s ahead of the "
                                          f"clock ({reference_s:.3f} s)")
        return stamp_s

    def refuse(self, topic: str, refusal: Refusal, label: str = "") -> None:
        """Count and log a refusal (nodes call it for a value their own rules refuse, with reason ``implausible``)."""
        key = (topic, refusal.reason)
        self._counts[key] = self._counts.get(key, 0) + 1
        self._last_refusal = f"{topic}: {refusal.reason}: {refusal}"
        # Throttled per topic here: rclpy throttles per call site, and this one serves every topic.
        now_ns = self._steady.now().nanoseconds
        if now_ns - self._logged_ns.get(topic, -LOG_THROTTLE_S * _NS_PER_S) >= LOG_THROTTLE_S * _NS_PER_S:
            self._logged_ns[topic] = now_ns
            self._node.get_logger().warning(f"{label or f'refused a {topic} message'} ({refusal.reason}): {refusal}")

    @property
    def last_refusal(self) -> str:
        """``"<topic>: <reason>: <text>"`` of the last refused message ('' before any)."""
        return self._last_refusal

    def last(self, topic: str) -> Admitted | None:
        """The last message accepted on ``topic`` (None before the first)."""
        return self._last.get(topic)

    def age_s(self, topic: str) -> float:
        """Age of the last accepted message of ``topic``, s: the larger of its steady and node-clock ages (nan
        before the first)."""
        last = self._last.get(topic)
        if last is None:
            return math.nan
        steady = (self._steady.now().nanoseconds - last.steady_ns) / _NS_PER_S
        clock = (self._node.get_clock().now().nanoseconds - last.clock_ns) / _NS_PER_S
        return max(steady, clock)

    def forget(self, topic: str) -> None:
        """Drop the last accepted message of ``topic`` (its stamps start afresh)."""
        self._last.pop(topic, None)

    @property
    def rejected(self) -> int:
        """Messages refused so far, all topics and reasons."""
        return sum(self._counts.values())

    def counts(self) -> dict[tuple[str, str], int]:
        """Refused messages by (topic, reason)."""
        return dict(self._counts)

    def status_values(self) -> dict[str, Any]:
        """Diagnostic key/values: ``rejected_messages``, ``last_rejected``, ``rejected:<topic>:<reason>`` counts,
        ``clock_jumps``."""
        values: dict[str, Any] = {"rejected_messages": self.rejected, "last_rejected": self.last_refusal,
                                  "clock_jumps": self.clock_jumps}
        values.update({f"rejected:{topic}:{reason}": n for (topic, reason), n in sorted(self._counts.items())})
        return values

    # ------------------------------------------------------------------------------------------ clock
    def _guard_clock(self) -> None:
        """Put the checks of ``/clock`` before rclpy's time source callback (if the node subscribes to it)."""
        source = getattr(self._node, "_time_source", None)
        subscription = getattr(source, "_clock_sub", None)
        if subscription is None:
            return
        forward = subscription.callback

        def on_clock(msg) -> None:
            if self._admit_clock(msg):
                forward(msg)
        subscription.callback = on_clock

    def _admit_clock(self, msg) -> bool:
        steady_ns = self._steady.now().nanoseconds
        try:
            clock_s = self._check_stamp(msg.clock, 0)    # reference: the wall clock
        except Refusal as refusal:
            self.refuse(CLOCK_TOPIC, refusal)
            return False
        previous = self._clock_s
        if previous is not None and (clock_s < previous or clock_s - previous > MAX_CLOCK_STEP_S):
            direction = "back" if clock_s < previous else "forward"
            text = f"{CLOCK_TOPIC} jumped {direction} from {previous:.3f} s to {clock_s:.3f} s"
            self.clock_jumps += 1
            self._clock_jump = (text, steady_ns)
            self._last.clear()       # stamps start afresh on the new time line
            self._node.get_logger().error(text)
        self._clock_s, self._clock_steady_ns = clock_s, steady_ns
        return True

    @property
    def on_sim_time(self) -> bool:
        """Whether the node's clock follows ``/clock``."""
        source = getattr(self._node, "_time_source", None)
        return bool(source is not None and source.ros_time_is_active)

    def clock_fault(self) -> tuple[str, str]:
        """``("", "")``, or the level (``"STALE"``, ``"ERROR"``) and text of a fault of ``/clock`` now."""
        if not self.on_sim_time:
            return "", ""
        now_ns = self._steady.now().nanoseconds
        if self._clock_jump is not None and now_ns - self._clock_jump[1] <= CLOCK_FAULT_HOLD_S * _NS_PER_S:
            return "ERROR", self._clock_jump[0]
        if self._clock_steady_ns is None:
            return "", ""    # waiting for the first: the node's own inputs say so
        age_s = (now_ns - self._clock_steady_ns) / _NS_PER_S
        if age_s > CLOCK_TIMEOUT_S:
            return "STALE", (f"{CLOCK_TOPIC} stopped: none for {age_s:.3g} s (steady clock; the simulator is "
                             f"paused or gone)")
        return "", ""

    def annotate(self, level: Any, message: str, values: Mapping[str, Any]) -> tuple[bytes, str, dict[str, Any]]:
        """A node's status with the gate's: its counts appended to ``values``, and a clock fault, if any, raising
        ``level`` (to STALE or ERROR) and prefixing ``message``.

        Returns
        -------
        level : bytes
            A ``DiagnosticStatus`` level constant.
        message : str
        values : dict
        """
        fault_level, fault = self.clock_fault()
        if fault:
            level = worst_level([level, fault_level])
            message = f"{fault}; {message}"
        return worst_level([level]), message, {**values, **self.status_values()}
