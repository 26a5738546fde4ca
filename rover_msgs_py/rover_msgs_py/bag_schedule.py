"""The player's clock: when each recorded message is due, on an absolute schedule that does not drift.

A message recorded at bag time ``t`` is due at wall time ``anchor_wall + (t - anchor_bag) / rate``: every due
time is computed from one anchor, never from the previous message, so sleeping late for one message does not
delay the next ones and no error accumulates over a long bag (``ros2 bag play`` keeps time the same way).
Pausing freezes bag time; resuming, changing the rate or stepping to a message (``play_next``) moves the anchor
to the bag time reached, so playback goes on from there.  Times are given in (wall seconds from a monotonic
clock, bag nanoseconds); nothing here reads a clock.
"""

from __future__ import annotations

import math

from rover_msgs_py.errors import BagError

__all__ = ["PlaybackSchedule", "check_rate"]


def check_rate(rate: float) -> float:
    """``rate`` as a float if it is a finite number > 0; BagError otherwise."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise BagError(f"the playback rate must be a number > 0; got {rate!r}")
    return float(rate)


class PlaybackSchedule:
    """Bag time against wall time, with rate, pause and jumps.

    Parameters
    ----------
    bag_start_ns : int
        Bag time at the anchor (the first message to play), ns.
    wall_start_s : float
        Wall time of the anchor, s.
    rate : float
        Bag seconds per wall second, > 0.
    paused : bool
        Start paused (bag time frozen at ``bag_start_ns``).
    """

    def __init__(self, bag_start_ns: int, wall_start_s: float, rate: float = 1.0, paused: bool = False):
        self._rate = check_rate(rate)
        self._anchor_bag_ns = int(bag_start_ns)
        self._anchor_wall_s = float(wall_start_s)
        self._paused = bool(paused)

    @property
    def rate(self) -> float:
        """Bag seconds per wall second."""
        return self._rate

    @property
    def paused(self) -> bool:
        """Bag time is frozen."""
        return self._paused

    def bag_time_ns(self, wall_s: float) -> int:
        """Bag time reached at ``wall_s`` (the frozen time while paused), ns."""
        if self._paused:
            return self._anchor_bag_ns
        return self._anchor_bag_ns + int(round((wall_s - self._anchor_wall_s) * self._rate * 1e9))

    def due_s(self, bag_ns: int) -> float:
        """Wall time at which bag time ``bag_ns`` is due, s (``inf`` while paused)."""
        if self._paused:
            return math.inf
        return self._anchor_wall_s + (bag_ns - self._anchor_bag_ns) * 1e-9 / self._rate

    def _anchor(self, bag_ns: int, wall_s: float) -> None:
        self._anchor_bag_ns = int(bag_ns)
        self._anchor_wall_s = float(wall_s)

    def set_rate(self, rate: float, wall_s: float) -> None:
        """Play on at ``rate`` from the bag time reached at ``wall_s``."""
        rate = check_rate(rate)
        self._anchor(self.bag_time_ns(wall_s), wall_s)
        self._rate = rate

    def pause(self, wall_s: float) -> None:
        """Freeze bag time at the time reached at ``wall_s``."""
        if not self._paused:
            self._anchor(self.bag_time_ns(wall_s), wall_s)
            self._paused = True

    def resume(self, wall_s: float) -> None:
        """Let bag time run again from where it was frozen."""
        if self._paused:
            self._anchor(self._anchor_bag_ns, wall_s)
            self._paused = False

    def jump(self, bag_ns: int, wall_s: float) -> None:
        """Make bag time ``bag_ns`` the time reached at ``wall_s`` (paused or not): play_next, loops, delays."""
        self._anchor(bag_ns, wall_s)
