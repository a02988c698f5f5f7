"""Ground truth of a pose relative to a rail and the aisle edge (evaluation code only).

Definitions (the team's shared convention):

* ``lateral_offset_m``: the y coordinate, in the robot frame, of the point where rail k's
  centreline crosses the robot's y axis (+left). For pose (x, y, yaw) that is
  ``(y_k - y) / cos(yaw)``.
* ``yaw_rad``: the direction of the rail in the robot frame, ``-yaw`` (+CCW).
* ``boundary_distance_m``: distance along the robot x axis from the robot origin to the line
  ``x = edge_x``: ``(edge_x - x) / cos(yaw)``; positive when the edge is ahead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gh_bt.sim.pose import Pose2D
from gh_bt.sim.world import World


@dataclass(frozen=True)
class GroundTruth:
    """Where the rail and the aisle edge are, seen from the robot (m, rad)."""

    lateral_offset_m: float
    yaw_rad: float
    boundary_distance_m: float
    rail_index: int

    @property
    def yaw_deg(self) -> float:
        return math.degrees(self.yaw_rad)

    def to_dict(self) -> dict[str, float | int]:
        return {
            "lateral_offset_m": round(self.lateral_offset_m, 6) + 0.0,  # + 0.0: no "-0.0"
            "yaw_deg": round(self.yaw_deg, 6) + 0.0,
            "boundary_distance_m": round(self.boundary_distance_m, 6) + 0.0,
            "rail_index": self.rail_index,
        }


def ground_truth(world: World, pose: Pose2D, rail_index: int | None = None) -> GroundTruth:
    """The ground truth for ``pose`` relative to rail ``rail_index`` (default: the nearest).

    Raises ValueError when the robot is perpendicular to the rails (the quantities are undefined)
    or the rail index does not exist.
    """

    k = world.rail_index_near(pose.y) if rail_index is None else int(rail_index)
    if not 0 <= k < world.rails:
        raise ValueError(f"rail index {k} outside 0..{world.rails - 1}")
    c = math.cos(pose.yaw)
    if abs(c) < 1e-9:
        raise ValueError("robot is perpendicular to the rails: ground truth undefined")
    lateral = (world.rail_centre_y(k) - pose.y) / c
    boundary = (world.edge_x_m - pose.x) / c
    yaw = -math.remainder(pose.yaw, 2 * math.pi)
    return GroundTruth(lateral, yaw, boundary, k)
