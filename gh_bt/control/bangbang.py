"""The thesis's bang-bang correction law (eq. 2.9) with its slow zone near alignment.

Eq. 2.9 drives at full speed toward alignment until the error is inside the threshold band::

    v = +speed   if e >  T
    v = -speed   if e < -T
    v = 0        if -T <= e <= T     (aligned: the correction stops)

The flowchart (Fig. 2-22) slows to ``0.1 x speed`` near alignment. The thesis gives no width for
that zone; here it is ``slow_zone``: for ``T < |e| <= slow_zone`` the speed is
``slow_factor * speed``. The project's default width is :func:`default_slow_zone`: the distance
the robot covers at full speed during the loop's dead time (delay + drive lag), times a margin of
1.5, but at least 3 T: entering the slow zone at full speed, the robot has slowed down before it
reaches the band. ``slow_zone <= T`` disables the slow zone (the X-correction of the thesis runs
at one constant slow speed).

Units: the error in the correction's own units (px or m); speed in m/s or rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BangBang:
    """Eq. 2.9 with a slow zone.

    Attributes:
        speed: full speed (output units, > 0).
        threshold: T, the half-width of the aligned band (error units, >= 0).
        slow_zone: outer edge of the slow zone (error units); <= T means no slow zone.
        slow_factor: speed fraction in the slow zone (the thesis's 0.1).
    """

    speed: float
    threshold: float
    slow_zone: float = 0.0
    slow_factor: float = 0.1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"bang-bang speed must be > 0, got {self.speed}")
        if not (math.isfinite(self.threshold) and self.threshold >= 0.0):
            raise ValueError(f"bang-bang threshold must be >= 0, got {self.threshold}")
        if not (0.0 < self.slow_factor <= 1.0):
            raise ValueError(f"slow_factor must be in (0, 1], got {self.slow_factor}")

    def aligned(self, error: float) -> bool:
        """True inside the band -T <= e <= T (the thesis's stop condition)."""

        return abs(error) <= self.threshold

    def command(self, error: float) -> float:
        """The velocity command for this error (output units)."""

        magnitude = abs(error)
        if magnitude <= self.threshold:
            return 0.0
        speed = self.speed
        if magnitude <= self.slow_zone:
            speed *= self.slow_factor
        return math.copysign(speed, error)

    __call__ = command


def default_slow_zone(
    speed: float, dead_time_s: float, gain: float, threshold: float, margin: float = 1.5
) -> float:
    """The project's slow-zone width (error units).

    Args:
        speed: full speed (m/s or rad/s).
        dead_time_s: delay plus drive lag (s): how long the robot keeps going after the error
            has crossed into the slow zone.
        gain: error units per metre (or per radian): px/m for CX, px/rad for VX, 1 for X.
        threshold: T (error units).
        margin: safety factor on the coasting distance.
    """

    return max(3.0 * threshold, threshold + margin * speed * dead_time_s * gain)
