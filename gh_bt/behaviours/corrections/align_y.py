"""``align_y``, the thesis's Y-correction: move sideways until the rail pair is centred.

Also the geometry the PID's Y error is made of (:func:`entry_offset_m`, also used by the guided
``enter_rail``) and the CXerror a centred, square robot sees (:func:`square_cx_offset_px`).
"""

from __future__ import annotations

import math
from typing import Any

from gh_bt.behaviours.base import MissionContext
from gh_bt.behaviours.corrections.base import CorrectionAction, common_params
from gh_bt.behaviours.events import AlignedY
from gh_bt.behaviours.schema import metres, pixels, register, speed
from gh_bt.control.laws import error_gain
from gh_bt.messages import Correction, RailMeasurement

__all__ = ["AlignY", "entry_offset_m", "square_cx_offset_px"]


@register(
    "align_y",
    "action",
    "Y-correction: move sideways on the mecanum wheels until the rail pair is centred (|CXerror| < T).",
    params=(
        speed("speed_m_s", "speed_y_m_s", "largest sideways speed (the thesis's speed_y)"),
        pixels("tolerance_px", None, "T: aligned when |CXerror| < T", inherit="y_tolerance_px"),
        metres(
            "edge_distance_m",
            None,
            "pid: the aisle edge distance to predict the entry offset with when perception gives none",
            max=10.0,
            inherit="edge_distance_m",
        ),
        *common_params(40.0),
    ),
    needs=("depth",),
    thesis="Fig. 2-22 step 1; eq. 2.8-2.9",
)
class AlignY(CorrectionAction):
    """Y-correction (thesis step 1): drive vy from CXerror until the rail is centred.

    With the bang-bang law the error is the thesis's CXerror. With the PID it is the offset the
    robot will have when its front rail wheels reach the pipe ends, from perception's lateral
    offset and yaw (:meth:`entry_offset_m`), in the same px: a slightly turned robot then still
    meets the rail centred.
    SUCCESS: |error| < tolerance (and, with the PID, a low error rate) for ``hold_s``.
    FAILURE: rail lost for ``lost_timeout_s``, or ``timeout_s``.
    Terminate: zero velocity, request withdrawn.
    """

    correction = Correction.Y
    aligned = AlignedY

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_m_s: float,
        tolerance_px: float,
        edge_distance_m: float,
        **common: Any,
    ):
        accel = ctx.description.limits.accel_m_s2
        super().__init__(name, ctx, speed=speed_m_s, tolerance=tolerance_px, accel=accel, **common)
        self.edge_distance_m = edge_distance_m
        self.front_axle_x_m = ctx.description.inner.wheelbase_m / 2.0
        self.cx_gain = error_gain(Correction.Y, ctx.description)
        self.centre_offset_px = 0.0

    def start(self) -> None:
        super().start()
        self.centre_offset_px = square_cx_offset_px(self.believed_camera())

    def error_of(self, m: RailMeasurement) -> float | None:
        if not m.rail_found:
            return None
        if self.spec.controller == "bangbang" or m.lateral_offset_m is None or m.yaw_rad is None:
            if m.cx_error_px is None:
                return None
            # the thesis's CXerror at the reference row, less what a centred, square robot
            # sees (0.5 px for a camera looking straight ahead; more for a calibrated mount)
            return m.cx_error_px - self.centre_offset_px
        return self.cx_gain * self.entry_offset_m(m)

    def entry_offset_m(self, m: RailMeasurement) -> float:
        """The rail centreline's offset from the robot origin (m, +left) at the moment the front
        rail-wheel axle reaches the pipe ends, if the robot drove straight ahead from here.

        CXerror is the offset at the reference row, about 1.8 m ahead; a robot turned by
        ``yaw`` meets the pipes ``(reach - 1.8 m) * tan(yaw)`` away from that, with ``reach`` =
        aisle edge distance - front axle x (about 0.9 m). The PID lines up on this prediction
        instead (in CXerror px, ``cx_gain`` px/m, so the same tuned gains apply).
        """

        edge = m.boundary_distance_m
        if edge is None or not math.isfinite(edge):
            edge = self.edge_distance_m
        return entry_offset_m(m, min(edge - self.front_axle_x_m, 3.0))

    def output(self, u: float) -> None:
        self.drive(vy=u)


def entry_offset_m(m: RailMeasurement, reach_m: float) -> float:
    """The rail centreline's offset from the robot origin (m, +left) after the robot drives
    ``reach_m`` straight ahead (its front rail wheels then at the pipe ends): perception's
    lateral offset plus ``reach * tan(yaw)``. ``m`` must have ``lateral_offset_m`` and
    ``yaw_rad``; a negative reach counts as 0."""

    assert m.lateral_offset_m is not None and m.yaw_rad is not None
    return m.lateral_offset_m + max(reach_m, 0.0) * math.tan(m.yaw_rad)


def square_cx_offset_px(camera: Any) -> float:
    """CXerror (width / 2 - CX, px) that a robot centred on the rail and square to it sees
    through ``camera`` (:func:`gh_bt.estimation.sensitivity.cx_error_px` at offset 0): about 0
    for a camera mounted on the centreline looking straight ahead (width / 2 - ppx); a
    calibrated mount's yaw or lateral offset moves it."""

    from gh_bt.estimation.sensitivity import cx_error_px  # numpy: imported when a run starts

    return cx_error_px(camera, 0.0)
