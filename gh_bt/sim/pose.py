"""A planar robot pose in the world frame."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Pose2D:
    """Robot origin (floor under its centre) in the world frame.

    Attributes:
        x: along the rails, into the crop row (m); negative is out in the aisle.
        y: sideways, +left (m).
        yaw: heading about +z relative to the rail direction (rad, CCW positive).
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @staticmethod
    def from_degrees(x: float, y: float, yaw_deg: float) -> Pose2D:
        return Pose2D(float(x), float(y), math.radians(yaw_deg))

    @property
    def yaw_deg(self) -> float:
        return math.degrees(self.yaw)

    def to_world(self, px: float, py: float) -> tuple[float, float]:
        """A robot-frame point (m) in world coordinates (m)."""

        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * px - s * py, self.y + s * px + c * py
