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
        t: camera position in the robot frame (m); t32: the same as a float32 column (3, 1).
        sample_flat: flat pixel indices of the sparse sample set: first the coarse grid
            (``n_grid`` pixels, used for the floor fit), then a denser grid where the nominal
            floor is far away (``far_floor_m`` .. ``max_range_m``), where distant pipes are only
            a few pixels wide. The set is read as ``depth[grid_view]`` then
            ``depth[block_view]`` (both raveled); the block's samples outside the far region
            have a ``sample_limit`` of 0, which drops them.
        rays3: all rays as one (3, H*W) float32 table (one gather for many pixels; used for
            cameras with distortion).
        sample_rays3: the sample set's rays, (3, N) float32.
        sample_limit: per sample, the largest depth value minus one (depth units, uint16)
            that lies nearer than ``max_range_m`` along robot x from the camera, so that
            ``(d - 1) < sample_limit`` in uint16 arithmetic (0 wraps to 65535) keeps exactly
            the valid samples in range.
        ref_row: the reference row round(ppy) (px).
        roi_flat: flat pixel indices of the ROI-depth window.
        roi_rows, roi_mask: the same window as the rows ``roi_rows[0] <= v < roi_rows[1]``
            taken every second row and column, and which pixels of that strided view are in it
            (a view and a mask read faster than a gather).
        separable: the camera has no distortion, so the optical ray of pixel (v, u) is
            ``(xn[u], yn[v], 1)``: rays of scattered pixels are computed from two small
            tables instead of gathered from ``rays3`` (cheaper than 3 cache misses a pixel).
        xn, yn: normalised image coordinates of each column (W,) and row (H,) (pinhole).
    """

    rx: np.ndarray
    ry: np.ndarray
    rz: np.ndarray
    t: np.ndarray
    t32: np.ndarray
    sample_flat: np.ndarray
    n_grid: int
    ref_row: int
    roi_flat: np.ndarray
    roi_rows: tuple[int, int]
    roi_mask: np.ndarray
    rays3: np.ndarray
    sample_rays3: np.ndarray
    sample_limit: np.ndarray
    grid_view: tuple[slice, slice]
    block_view: tuple[slice, slice]
    separable: bool
    xn: np.ndarray
    yn: np.ndarray

    @staticmethod
    def build(camera: CameraModel, params: PerceptionParams) -> CameraTables:
        rays = camera.robot_rays
        rx = np.ascontiguousarray(rays[..., 0])
        ry = np.ascontiguousarray(rays[..., 1])
        rz = np.ascontiguousarray(rays[..., 2])
        h, w = camera.height, camera.width
        sy, sx = params.coarse_stride
        grid = np.zeros((h, w), bool)
        grid[sy // 2 :: sy, sx // 2 :: sx] = True
        with np.errstate(divide="ignore", invalid="ignore"):
            floor_depth = np.where(rz < -1e-6, -float(camera.mount.z) / rz, np.inf)
        far = (floor_depth > params.far_floor_m) & (
            (floor_depth < params.max_range_m + 0.5) | (rz > -0.1)
        )
        fy, fx = params.far_stride
        dense = np.zeros((h, w), bool)
        dense[fy // 2 :: fy, fx // 2 :: fx] = True
        extra = far & dense & ~grid
        # The sample set is read as two strided views (faster than a gather): the coarse grid,
        # then the dense grid over the rows that hold any far sample; the block's samples that
        # are not far (or lie on the coarse grid) get a limit that never keeps them.
        grid_view = (slice(sy // 2, None, sy), slice(sx // 2, None, sx))
        far_rows = np.flatnonzero(extra.any(axis=1))
        if far_rows.size:
            block_view = (
                slice(int(far_rows[0]), int(far_rows[-1]) + 1, fy),
                slice(fx // 2, None, fx),
            )
        else:
            block_view = (slice(0, 0), slice(0, 0))
        index = np.arange(h * w).reshape(h, w)
        block = index[block_view].ravel()
        sample_flat = np.concatenate([index[grid_view].ravel(), block])
        in_set = np.concatenate([np.ones(int(grid.sum()), bool), extra.ravel()[block]])
        crx = rx.ravel()[sample_flat]
        cry = ry.ravel()[sample_flat]
        crz = rz.ravel()[sample_flat]
        limit = sample_limit(crx.astype(np.float64), camera.depth_scale, params.max_range_m)
        limit[~in_set] = 0  # (d - 1) < 0 never holds in uint16
        ref_row = int(min(max(round(camera.intrinsics.ppy), 0), camera.height - 1))
        roi_flat = roi_pixels(camera, params, ref_row, rz, ry)
        rv, ru = np.divmod(roi_flat, w)
        roi_v0 = max(0, ref_row - params.roi_half_height_px)
        roi_v1 = min(h, ref_row + params.roi_half_height_px + 1)
        roi_mask = np.zeros(((roi_v1 - roi_v0 + 1) // 2, (w + 1) // 2), bool)
        roi_mask[(rv - roi_v0) // 2, ru // 2] = True
        k = camera.intrinsics
        return CameraTables(
            rx, ry, rz, camera.mount.translation.astype(np.float64),
            camera.mount.translation.astype(np.float32)[:, None], sample_flat,
            int(grid.sum()), ref_row, roi_flat, (roi_v0, roi_v1), roi_mask,
            np.stack([rx.ravel(), ry.ravel(), rz.ravel()]).astype(np.float32),
            np.stack([crx, cry, crz]).astype(np.float32),
            limit, grid_view, block_view,
            not k.has_distortion,
            (np.arange(w) - k.ppx) / k.fx,
            (np.arange(h) - k.ppy) / k.fy,
        )  # fmt: skip


def sample_limit(rx: np.ndarray, depth_scale: float, max_range_m: float) -> np.ndarray:
    """Per ray (robot-frame x per unit optical depth): the depth values ``d`` (depth units) with
    ``d * depth_scale * rx < max_range_m`` are exactly those with ``d - 1 < limit`` (uint16).

    For an integer ``d`` and a real bound ``T``, ``d < T`` is ``d < ceil(T)``; rays that do not
    point forward (``rx <= 0``) never exceed the range: their limit 65535 keeps every valid value.
    """

    with np.errstate(divide="ignore"):
        bound = np.where(rx > 0.0, np.ceil(max_range_m / (depth_scale * rx)), 65536.0)
    return (np.clip(bound, 1.0, 65536.0) - 1.0).astype(np.uint16)


def roi_pixels(
    camera: CameraModel, params: PerceptionParams, ref_row: int, rz: np.ndarray, ry: np.ndarray
) -> np.ndarray:
    """Flat indices of the ROI used for the thesis's ROI depth figure.

    The ROI is the band of rows ``ref_row +/- roi_half_height_px`` (every second row and column),
    restricted to the pixels whose ray meets the nominal floor ``z = 0`` at least
    ``canopy_inner_m`` to the side of the robot's x axis: the floor beside the working path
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
    sel = np.isfinite(depth_floor) & (np.abs(y_floor) >= params.canopy_inner_m)
    if not sel.any():
        sel = np.ones_like(sel)
    return (vv[sel] * w + uu[sel]).astype(np.intp)
