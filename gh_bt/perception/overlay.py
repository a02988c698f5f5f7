"""A picture of what perception measured: fitted pipes, reference row, CX, VP and boundary."""

from __future__ import annotations

import math

import cv2
import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.messages import RailMeasurement
from gh_bt.perception.params import PerceptionParams


def depth_colour(depth_mm: np.ndarray, max_m: float = 5.0) -> np.ndarray:
    """8-bit BGR visualisation of a depth image (near warm, far cool, invalid black)."""

    scaled = np.clip(depth_mm.astype(np.float32) / (max_m * 1000.0), 0.0, 1.0)
    img = cv2.applyColorMap((255 - scaled * 255).astype(np.uint8), cv2.COLORMAP_JET)
    img[depth_mm == 0] = 0
    return img


def draw_measurement(
    depth_mm: np.ndarray,
    camera: CameraModel,
    m: RailMeasurement,
    params: PerceptionParams | None = None,
    roi_flat: np.ndarray | None = None,
) -> np.ndarray:
    """The depth frame with the measurement drawn on it (BGR uint8).

    White: the fitted pipe axes (at pipe height, on a level floor). Yellow: the reference row
    and CX on it. Magenta: the rails' vanishing point VX. Green: the ground boundary on the
    floor. Grey dots: the ROI of the ROI depth figure.
    """

    p = params or PerceptionParams()
    img = depth_colour(depth_mm)
    h, w = depth_mm.shape
    if roi_flat is not None:
        vv, uu = np.divmod(roi_flat[::97], w)
        for v, u in zip(vv.tolist(), uu.tolist(), strict=True):
            cv2.circle(img, (u, v), 2, (200, 200, 200), -1)
    ref = round(camera.intrinsics.ppy)
    cv2.line(img, (0, ref), (w - 1, ref), (0, 255, 255), 1)
    if m.rail_found and m.lateral_offset_m is not None and m.yaw_rad is not None:
        c, s = math.cos(m.yaw_rad), math.sin(m.yaw_rad)
        t = np.linspace(0.05, camera.mount.x + p.max_range_m, 60)
        for side in (1.0, -1.0):
            off = m.lateral_offset_m + side * p.gauge_m / (2.0 * c)
            pts = np.stack([t * c, off + t * s, np.full_like(t, p.pipe_height_m)], axis=1)
            pts[:, 0] = t
            pts[:, 1] = off + t * math.tan(m.yaw_rad)
            u, v, z = camera.project(pts)
            ok = (z > 0.1) & (u > -w) & (u < 2 * w) & (v > -h) & (v < 2 * h)
            poly = np.stack([u[ok], v[ok]], axis=1).round().astype(np.int32)
            if len(poly) > 1:
                cv2.polylines(img, [poly], False, (255, 255, 255), 2)
        if m.vx_px is not None:
            vp_dir = np.array([[c * 100.0, s * 100.0, 0.0]]) + camera.mount.translation
            _, vv, _ = camera.project(vp_dir)
            pt = (round(m.vx_px), round(float(vv[0])))
            cv2.drawMarker(img, pt, (255, 0, 255), cv2.MARKER_CROSS, 24, 2)
    if m.cx_px is not None:
        cv2.drawMarker(img, (round(m.cx_px), ref), (0, 255, 255), cv2.MARKER_DIAMOND, 16, 2)
    if m.boundary_distance_m is not None:
        yaw = m.yaw_rad or 0.0
        ys = np.linspace(-1.5, 1.5, 60)
        xs = m.boundary_distance_m - ys * math.tan(yaw)
        u, v, z = camera.project(np.stack([xs, ys, np.zeros_like(xs)], axis=1))
        ok = z > 0.1
        poly = np.stack([u[ok], v[ok]], axis=1).round().astype(np.int32)
        if len(poly) > 1:
            cv2.polylines(img, [poly], False, (0, 255, 0), 2)
    return img
