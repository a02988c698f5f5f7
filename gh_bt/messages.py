"""Message types that flow through one tick (frozen dataclasses, SI units).

Names follow the thesis's ROS 2 topics (its Fig. 2-21, docs/thesis.md); the blackboard keys that carry
them are :data:`gh_bt.behaviours.base.BLACKBOARD_KEYS`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gh_bt.camera import CameraModel

if TYPE_CHECKING:
    import numpy as np


class WheelSet(enum.Enum):
    """Which wheels carry the robot: outer mecanum wheels on the floor, inner wheels on the rail."""

    OUTER = "outer"
    INNER = "inner"


class Correction(enum.Enum):
    """The thesis's three corrections (section 2.2), as named in a correction request."""

    Y = "y"
    YAW = "yaw"
    X = "x"


@dataclass(frozen=True)
class DepthFrame:
    """One depth image: uint16 (H, W) in depth units (mm for z16), 0 = invalid.

    ``stamp`` is the capture time (s) on the executive's clock, which is earlier than the time it
    is read by at least the camera latency.
    """

    depth: np.ndarray
    camera: CameraModel
    stamp: float
    seq: int = 0


@dataclass(frozen=True)
class SensorSnapshot:
    """Everything the robot's sensors say at one tick.

    Attributes:
        stamp: time of the snapshot (s, executive clock).
        depth: the newest depth frame, or None when not requested or not available.
        on_rail: proximity sensor: True when steel (the pipe) is under it; None if unknown.
        on_rail_stamp: time of the last proximity reading (s).
        front_range_m: forward 1D LiDAR distance (m); None when no valid range (weak return,
            out of range or no reading).
        front_range_stamp: time of the last LiDAR reading (s).
        wheel_set: wheels in use.
    """

    stamp: float
    depth: DepthFrame | None
    on_rail: bool | None
    on_rail_stamp: float
    front_range_m: float | None
    front_range_stamp: float
    wheel_set: WheelSet


@dataclass(frozen=True)
class BodyVelocity:
    """Body velocity command in the robot frame: vx forward (m/s), vy left (m/s), wz CCW (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0


ZERO_VELOCITY = BodyVelocity()


#: Start of the reason perception gives when the aisle edge lies below the camera's view (nearer
#: than the nearest floor it sees): :attr:`RailMeasurement.edge_not_in_view` says so.
EDGE_NOT_IN_VIEW = "aisle edge not in view"


@dataclass(frozen=True)
class RailMeasurement:
    """What perception finds in one depth frame (the thesis's /correction_result).

    Every measurement is None when its part of the scene was not found; ``reason`` says why.

    Attributes:
        stamp: capture time of the frame it came from (s).
        rail_found: both rails of the pair were found.
        confidence: 0..1, how well the rail model fits the frame.
        cx_px: column of the rail pair's centre at the reference row (px).
        cx_error_px: width/2 - cx_px (px); positive: rail to the left, move +y.
        vx_px: column of the rails' vanishing point (px).
        vx_error_px: width/2 - vx_px (px); positive: rail points left, turn +yaw.
        lateral_offset_m: y of the rail centreline at the robot origin, robot frame (m, +left).
        yaw_rad: direction of the rail in the robot frame (rad, +CCW).
        boundary_distance_m: along robot x from the robot origin to the aisle edge (m).
        roi_depth_m: the thesis's ROI depth figure for X-correction (m).
        reason: why something was not found ("" when everything was).
    """

    stamp: float
    rail_found: bool
    confidence: float = 0.0
    cx_px: float | None = None
    cx_error_px: float | None = None
    vx_px: float | None = None
    vx_error_px: float | None = None
    lateral_offset_m: float | None = None
    yaw_rad: float | None = None
    boundary_distance_m: float | None = None
    roi_depth_m: float | None = None
    reason: str = ""

    @property
    def edge_not_in_view(self) -> bool:
        """True when the aisle edge lies below the camera's view, nearer than the nearest floor
        it sees (the X-correction then backs up to bring it into view). Perception says so in
        ``reason`` (:data:`EDGE_NOT_IN_VIEW`)."""

        return EDGE_NOT_IN_VIEW in self.reason
