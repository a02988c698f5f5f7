"""Per-camera lookup tables, computed once and reused for every frame.

Back-projecting a depth pixel needs its robot-frame ray; the rays depend only on the camera model,
so they are computed once per :class:`~gh_bt.camera.CameraModel` (intrinsics, distortion and mount)
and split into contiguous per-axis arrays, which gather faster than an interleaved (H, W, 3) table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.perception.params import PerceptionParams


@dataclass(frozen=True)
class CameraTables:
    """Rays and sampling grids of one camera.

    Attributes:
        rx, ry, rz: robot-frame ray components per pixel for unit optical depth, (H, W) float32,
            so pixel (v, u) with depth z (m) sees ``t + z * (rx, ry, rz)[v, u]``.
        t: camera position in the robot frame (m).
        coarse_rows, coarse_cols: the coarse grid, as slices of the image.
        crx, cry, crz: rays of the coarse grid, flattened (float32).
        ref_row: the reference row round(ppy) (px).
        roi_flat: flat pixel indices of the ROI-depth window.
    """

    rx: np.ndarray
    ry: np.ndarray
    rz: np.ndarray
    t: np.ndarray
    coarse_rows: slice
    coarse_cols: slice
    crx: np.ndarray
    cry: np.ndarray
    crz: np.ndarray
    ref_row: int
    roi_flat: np.ndarray

    @staticmethod
    def build(camera: CameraModel, params: PerceptionParams) -> CameraTables:
        rays = camera.robot_rays
        rx = np.ascontiguousarray(rays[..., 0])
        ry = np.ascontiguousarray(rays[..., 1])
        rz = np.ascontiguousarray(rays[..., 2])
        sy, sx = params.coarse_stride
        rows = slice(sy // 2, None, sy)
        cols = slice(sx // 2, None, sx)
        crx = np.ascontiguousarray(rx[rows, cols]).ravel()
        cry = np.ascontiguousarray(ry[rows, cols]).ravel()
        crz = np.ascontiguousarray(rz[rows, cols]).ravel()
        ref_row = int(min(max(round(camera.intrinsics.ppy), 0), camera.height - 1))
        roi_flat = roi_pixels(camera, params, ref_row, rz, ry)
        return CameraTables(
            rx, ry, rz, camera.mount.translation.astype(np.float64), rows, cols,
            crx, cry, crz, ref_row, roi_flat,
        )  # fmt: skip


def roi_pixels(
    camera: CameraModel, params: PerceptionParams, ref_row: int, rz: np.ndarray, ry: np.ndarray
) -> np.ndarray:
    """Flat indices of the ROI used for the thesis's ROI depth figure.

    The ROI is the band of rows ``ref_row +/- roi_half_height_px`` (every second row and column),
    restricted to the pixels whose ray meets the nominal floor ``z = 0`` at least
    ``canopy_clearance_m`` to the side of the robot's x axis: the floor beside the working path
    where, past the aisle edge, the crop canopy stands. Its median depth falls as the canopy comes
    into it.
    """

    h, w = camera.height, camera.width
    half = params.roi_half_height_px
    v0, v1 = max(0, ref_row - half), min(h, ref_row + half + 1)
    vv, uu = np.mgrid[v0:v1:2, 0:w:2]
    tz, ty = float(camera.mount.z), float(camera.mount.y)
    dz = rz[vv, uu].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth_floor = np.where(dz < -1e-6, -tz / dz, np.inf)
    y_floor = ty + depth_floor * ry[vv, uu]
    sel = np.isfinite(depth_floor) & (np.abs(y_floor) >= params.canopy_clearance_m)
    if not sel.any():
        sel = np.ones_like(sel)
    return (vv[sel] * w + uu[sel]).astype(np.intp)
