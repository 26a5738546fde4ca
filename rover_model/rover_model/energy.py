"""The energy of a power signal sampled at message stamps, each sample held until the next.

The force estimator integrates the motors' winding power over the stamps of the joint states it receives: a
sample's power holds from its stamp to the next one's.  Gaps longer than ``max_gap_s`` (the input was stale) and
stamps that go backwards (a restart) are not integrated.
"""

from __future__ import annotations

import math

__all__ = ["EnergyMeter"]


class EnergyMeter:
    """Energy of a power signal sampled at message stamps; each sample is held until the next stamp.

    Parameters
    ----------
    max_gap_s : float
        Intervals longer than this (the input was stale) are not integrated, s.

    Attributes
    ----------
    energy_j : float
        Energy so far, J.
    samples : int
        Samples added.
    """

    def __init__(self, max_gap_s: float = math.inf) -> None:
        self.max_gap_s = float(max_gap_s)
        self.energy_j = 0.0
        self.samples = 0
        self._last: tuple[float, float] | None = None

    def add(self, time_s: float, power_w: float) -> None:
        """Add a sample: power ``power_w`` (W) from stamp ``time_s`` (s) on; a stamp that goes back restarts."""
        if self._last is not None:
            dt = time_s - self._last[0]
            if 0.0 < dt <= self.max_gap_s:
                self.energy_j += self._last[1] * dt
        self._last = (float(time_s), float(power_w))
        self.samples += 1
