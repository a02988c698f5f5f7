"""Stopping distance: the speed from which the robot stops within a given distance.

Used by the safety governor's rail-end cap and by ``traverse_rail``'s own braking profile, so
both brake on the same law: ``v * lag + v^2 / (2 a) = d``.
"""

from __future__ import annotations

import math

__all__ = ["stopping_speed"]


def stopping_speed(distance_m: float, decel_m_s2: float, lag_s: float) -> float:
    """Largest speed (m/s) that stops within ``distance_m``: solves v*lag + v^2/(2a) = d.

    Args:
        distance_m: distance left (m); zero or less gives 0.
        decel_m_s2: deceleration once braking (m/s^2).
        lag_s: time before braking starts (command latency plus drive lag, s).
    """

    if distance_m <= 0.0:
        return 0.0
    return decel_m_s2 * (-lag_s + math.sqrt(lag_s * lag_s + 2.0 * distance_m / decel_m_s2))
