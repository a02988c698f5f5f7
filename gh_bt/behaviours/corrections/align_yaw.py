"""``align_yaw``, the thesis's Yaw-correction: rotate until the rails' vanishing point is
centred, and the VXerror a square robot sees (:func:`square_vx_offset_px`)."""

from __future__ import annotations

from typing import Any

from gh_bt.behaviours.base import MissionContext
from gh_bt.behaviours.corrections.base import CorrectionAction, common_params
from gh_bt.behaviours.events import AlignedYaw
from gh_bt.behaviours.schema import DEG, Param, pixels, register
from gh_bt.messages import Correction, RailMeasurement

__all__ = ["AlignYaw", "square_vx_offset_px"]


@register(
    "align_yaw",
    "action",
    "Yaw-correction: rotate on the mecanum wheels until the rails' vanishing point is centred (|VXerror| < T).",
    params=(
        Param(
            "speed_deg_s",
            "number",
            unit="deg/s",
            min=0.0,
            exclusive_min=True,
            max=90.0,
            inherit="speed_yaw_deg_s",
            si_scale=DEG,
            description="largest yaw rate (the thesis's speed_yaw)",
        ),
        pixels("tolerance_px", None, "T: square when |VXerror| < T", inherit="yaw_tolerance_px"),
        *common_params(40.0),
    ),
    needs=("depth",),
    thesis="Fig. 2-22 step 6; Fig. 2-14",
)
class AlignYaw(CorrectionAction):
    """Yaw-correction (thesis step 6): drive wz from VXerror until square to the rail.

    The error is VXerror less what a square robot sees (:func:`square_vx_offset_px`, from the
    camera the robot believes in: 0.5 px for the thesis's camera, more for a calibrated one
    whose mount is turned), so the robot, not just the camera, ends square.

    SUCCESS: |VXerror| < tolerance (and low rate with the PID) for ``hold_s``.
    FAILURE: vanishing point lost for ``lost_timeout_s``, or ``timeout_s``.
    Terminate: zero velocity, request withdrawn.
    """

    correction = Correction.YAW
    aligned = AlignedYaw

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_deg_s: float,
        tolerance_px: float,
        **common: Any,
    ):
        # speed_deg_s arrives in rad/s: the schema scales it (si_scale)
        accel = ctx.description.limits.yaw_accel_rad_s2
        super().__init__(
            name, ctx, speed=speed_deg_s, tolerance=tolerance_px, accel=accel, **common
        )
        self.square_offset_px = 0.0

    def start(self) -> None:
        super().start()
        self.square_offset_px = square_vx_offset_px(self.believed_camera())

    def error_of(self, m: RailMeasurement) -> float | None:
        if not m.rail_found or m.vx_error_px is None:
            return None
        return m.vx_error_px - self.square_offset_px

    def output(self, u: float) -> None:
        self.drive(wz=u)


def square_vx_offset_px(camera: Any) -> float:
    """VXerror (width / 2 - VX, px) that a robot square to the rails sees
    (:func:`gh_bt.estimation.sensitivity.vx_error_px` at yaw 0): the vanishing point then lies
    at the image column of the robot's forward direction. About 0 for a camera looking straight
    ahead (width / 2 - ppx); ``fx tan(yaw) / cos(pitch)`` for a mount turned by ``yaw`` (a
    calibrated camera), so align_yaw squares the robot, not the camera."""

    from gh_bt.estimation.sensitivity import vx_error_px  # numpy: imported when a run starts

    return vx_error_px(camera, 0.0)
