"""How much the image errors move per metre or radian: small-signal gains from the camera model.

Computed numerically with :meth:`gh_bt.camera.CameraModel.project` (not by the closed forms), so
that any mount (height, pitch, offsets, yaw, roll) is handled the way perception sees it:

* ``cx_gain_px_per_m``: d(CXerror)/d(lateral_offset_m) at the reference row ``round(ppy)``,
  for a rail pair parallel to the robot. About ``fx sin(pitch) / h`` for a level camera.
* ``vx_gain_px_per_rad``: d(VXerror)/d(rail yaw) at zero yaw. About ``fx / cos(pitch)``.

Both are positive for the thesis conventions (CXerror > 0 when the rail is to the left, VXerror > 0
when the rail points left).
"""

from __future__ import annotations

import math

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.errors import ConfigError


def _column_at_row(camera: CameraModel, p0: np.ndarray, p1: np.ndarray, row: float) -> float:
    """Column where the image of the 3-D line p0-p1 (robot frame) crosses image row ``row``."""

    u, v, z = camera.project(np.stack([p0, p1]))
    if z[0] <= 0 or z[1] <= 0 or abs(v[1] - v[0]) < 1e-12:
        raise ConfigError("the camera does not see the floor line at its reference row")
    s = (row - v[0]) / (v[1] - v[0])
    return float(u[0] + s * (u[1] - u[0]))


def cx_error_px(camera: CameraModel, lateral_offset_m: float) -> float:
    """CXerror (px) of a rail centreline parallel to the robot at ``lateral_offset_m`` (+left).

    The centreline is the floor line ``y = lateral_offset_m``; CX is its column at the reference
    row ``round(ppy)``, CXerror = width / 2 - CX.
    """

    row = float(round(camera.intrinsics.ppy))
    p0 = np.array([camera.mount.x + 0.5, lateral_offset_m, 0.0])
    p1 = np.array([camera.mount.x + 3.0, lateral_offset_m, 0.0])
    return camera.width / 2.0 - _column_at_row(camera, p0, p1, row)


def vx_error_px(camera: CameraModel, rail_yaw_rad: float) -> float:
    """VXerror (px) of rails whose direction in the robot frame is ``rail_yaw_rad`` (+CCW)."""

    far = camera.mount.translation + 1.0e6 * np.array(
        [math.cos(rail_yaw_rad), math.sin(rail_yaw_rad), 0.0]
    )
    u, _, z = camera.project(far[None, :])
    if z[0] <= 0:
        raise ConfigError("the rails' vanishing point is behind the camera")
    return camera.width / 2.0 - float(u[0])


def cx_gain_px_per_m(camera: CameraModel, step_m: float = 1e-3) -> float:
    """d(CXerror)/d(lateral offset) (px/m), central difference at zero offset."""

    return (cx_error_px(camera, step_m) - cx_error_px(camera, -step_m)) / (2.0 * step_m)


def vx_gain_px_per_rad(camera: CameraModel, step_rad: float = 1e-4) -> float:
    """d(VXerror)/d(rail yaw) (px/rad), central difference at zero yaw."""

    return (vx_error_px(camera, step_rad) - vx_error_px(camera, -step_rad)) / (2.0 * step_rad)


def reference_range_m(camera: CameraModel) -> float:
    """Optical depth z (m) of the floor straight ahead at the reference row (centre column)."""

    k = camera.intrinsics
    ray = camera.mount.rotation @ np.array(
        [(camera.width / 2.0 - k.ppx) / k.fx, (round(k.ppy) - k.ppy) / k.fy, 1.0]
    )
    if ray[2] >= 0:
        raise ConfigError("the camera's reference row does not look down at the floor")
    return float(-camera.mount.z / ray[2])


def depth_rms_m(
    z_m: float, fx_px: float, baseline_m: float = 0.050, subpixel: float = 0.08
) -> float:
    """RealSense stereo depth RMS error at depth ``z_m``: z^2 * subpixel / (fx * baseline) (m)."""

    return z_m * z_m * subpixel / (fx_px * baseline_m)
