"""The textbook baseline: Canny edges and probabilistic Hough lines on a depth visualisation.

This is the comparison method of the benchmark, implemented the way such a pipeline is usually
written, with the same camera model and scene knowledge as :class:`RailPerception`:

1. Depth visualisation: depth clipped to ``vis_max_m`` and scaled to 8 bits, median-filtered
   (removes dropout speckle) and Gaussian-smoothed.
2. ``cv2.Canny`` edges and ``cv2.HoughLinesP`` segments.
3. Each segment is back-projected through the camera model onto the plane of the pipe tops
   (nominal mount, level floor); segments running within ``max_yaw`` of the robot's x axis are
   rail-edge candidates. They are grouped by their lateral position at the robot origin, and the
   pair of groups closest to the known gauge, nearest the robot's centre, is the rail.
4. Lateral offset and yaw: length-weighted means of the two groups' 3-D lines. CX: the mean
   column of the two groups' image lines at the reference row; VX: the column where those two
   image lines intersect (the vanishing point).
5. Ground boundary: the lowest near-horizontal segment beside the working path is taken as the
   canopy base; its midpoint is back-projected onto the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.errors import ImageError
from gh_bt.messages import Correction, DepthFrame, RailMeasurement
from gh_bt.perception.params import PerceptionParams


@dataclass(frozen=True)
class BaselineParams:
    """Tuning of the Hough baseline (pixels unless a unit is given)."""

    vis_max_m: float = 4.0
    median_ksize: int = 5
    blur_ksize: int = 5
    canny_low: int = 30
    canny_high: int = 90
    hough_threshold: int = 40
    min_line_length: int = 25
    max_line_gap: int = 6
    group_gap_m: float = 0.08
    gauge_tolerance_m: float = 0.10
    horizontal_max_deg: float = 20.0


class HoughBaseline:
    """Canny + HoughLinesP rail detector with the same interface as :class:`RailPerception`."""

    def __init__(
        self,
        camera: CameraModel,
        params: PerceptionParams | None = None,
        baseline: BaselineParams | None = None,
    ) -> None:
        self.camera = camera
        self.params = params or PerceptionParams()
        self.bp = baseline or BaselineParams()
        self._rays = camera.robot_rays
        self._ref_row = int(min(max(round(camera.intrinsics.ppy), 0), camera.height - 1))
        self._alpha = 255.0 / (self.bp.vis_max_m / camera.depth_scale)

    def visualise(self, depth: np.ndarray) -> np.ndarray:
        """The 8-bit depth visualisation the edges are found in."""

        vis = cv2.convertScaleAbs(depth, alpha=self._alpha)
        vis = cv2.medianBlur(vis, self.bp.median_ksize)
        return cv2.GaussianBlur(vis, (self.bp.blur_ksize, self.bp.blur_ksize), 0)

    def segments(self, depth: np.ndarray) -> np.ndarray:
        """Hough segments (N, 4) as (u1, v1, u2, v2) in pixels."""

        edges = cv2.Canny(self.visualise(depth), self.bp.canny_low, self.bp.canny_high)
        lines = cv2.HoughLinesP(
            edges,
            1.0,
            math.pi / 180.0,
            self.bp.hough_threshold,
            minLineLength=self.bp.min_line_length,
            maxLineGap=self.bp.max_line_gap,
        )
        if lines is None:
            return np.zeros((0, 4))
        return lines.reshape(-1, 4).astype(np.float64)

    def _on_plane(self, u: np.ndarray, v: np.ndarray, height: float) -> np.ndarray:
        """Robot-frame points where the pixels' rays meet the plane z = height (NaN if never)."""

        ui = np.clip(np.rint(u).astype(int), 0, self.camera.width - 1)
        vi = np.clip(np.rint(v).astype(int), 0, self.camera.height - 1)
        r = self._rays[vi, ui].astype(np.float64)
        t = self.camera.mount.translation
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (height - t[2]) / r[:, 2]
        lam = np.where(lam > 0, lam, np.nan)
        return t + lam[:, None] * r

    def measure(self, frame: DepthFrame, want: Correction | None = None) -> RailMeasurement:
        depth = frame.depth
        cam = self.camera
        if depth.dtype != np.uint16 or depth.shape != (cam.height, cam.width):
            raise ImageError(f"depth frame is {depth.dtype} {depth.shape}, expected uint16")
        p = self.params
        out = RailMeasurement(stamp=frame.stamp, rail_found=False)
        seg = self.segments(depth)
        if seg.shape[0] == 0:
            return RailMeasurement(frame.stamp, False, reason="no edges found")
        top = p.pipe_height_m + p.pipe_radius_m
        a = self._on_plane(seg[:, 0], seg[:, 1], top)
        b = self._on_plane(seg[:, 2], seg[:, 3], top)
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            psi = np.arctan2(d[:, 1], d[:, 0])
            psi = np.where(psi > math.pi / 2, psi - math.pi, psi)
            psi = np.where(psi < -math.pi / 2, psi + math.pi, psi)
            y0 = a[:, 1] - a[:, 0] * np.tan(psi)
        cand = np.isfinite(y0) & (np.abs(psi) <= p.max_yaw) & (length > 0.1)
        cand &= np.abs(y0) <= p.max_lateral_m + p.gauge_m
        fields: dict[str, object] = {}
        reason = ""
        pair = self._pair(y0[cand], psi[cand], length[cand], seg[cand])
        if pair is None:
            reason = "no rail pair of lines found"
        else:
            (yl, psl, segl), (yr, psr, segr) = pair
            lateral = 0.5 * (yl + yr)
            yaw = 0.5 * (psl + psr)
            line_l, line_r = _image_line(segl), _image_line(segr)
            v_ref = float(self._ref_row)
            cx = 0.5 * (_u_at(line_l, v_ref) + _u_at(line_r, v_ref))
            vp = _intersect(line_l, line_r)
            fields.update(rail_found=True, confidence=1.0)
            if want in (None, Correction.Y):
                fields.update(lateral_offset_m=lateral, cx_px=cx, cx_error_px=cam.width / 2 - cx)
            if want in (None, Correction.YAW):
                fields.update(yaw_rad=yaw)
                if vp is not None:
                    fields.update(vx_px=vp, vx_error_px=cam.width / 2 - vp)
        if want in (None, Correction.X):
            c0, m0 = (0.0, 0.0)
            if pair is not None:
                c0 = float(fields.get("lateral_offset_m", 0.0) or 0.0)
                m0 = math.tan(float(fields.get("yaw_rad", 0.0) or 0.0))
            bd = self._boundary(seg, c0, m0)
            if bd is None:
                reason = "; ".join(x for x in (reason, "no canopy edge line found") if x)
            else:
                fields["boundary_distance_m"] = bd
        return RailMeasurement(
            stamp=out.stamp,
            rail_found=bool(fields.get("rail_found", False)),
            confidence=float(fields.get("confidence", 0.0)),  # type: ignore[arg-type]
            cx_px=fields.get("cx_px"),  # type: ignore[arg-type]
            cx_error_px=fields.get("cx_error_px"),  # type: ignore[arg-type]
            vx_px=fields.get("vx_px"),  # type: ignore[arg-type]
            vx_error_px=fields.get("vx_error_px"),  # type: ignore[arg-type]
            lateral_offset_m=fields.get("lateral_offset_m"),  # type: ignore[arg-type]
            yaw_rad=fields.get("yaw_rad"),  # type: ignore[arg-type]
            boundary_distance_m=fields.get("boundary_distance_m"),  # type: ignore[arg-type]
            reason=reason,
        )

    def _pair(
        self, y0: np.ndarray, psi: np.ndarray, length: np.ndarray, seg: np.ndarray
    ) -> tuple[tuple[float, float, np.ndarray], tuple[float, float, np.ndarray]] | None:
        """Group segments by lateral position and pick the pair of groups a gauge apart."""

        if y0.size < 2:
            return None
        order = np.argsort(y0)
        y0, psi, length, seg = y0[order], psi[order], length[order], seg[order]
        breaks = np.flatnonzero(np.diff(y0) > self.bp.group_gap_m) + 1
        groups = np.split(np.arange(y0.size), breaks)
        stats = []
        for g in groups:
            w = length[g]
            stats.append(
                (float(np.average(y0[g], weights=w)), float(np.average(psi[g], weights=w)),
                 float(w.sum()), g)
            )  # fmt: skip
        best = None
        best_key = None
        for i in range(len(stats)):
            for j in range(i + 1, len(stats)):
                yr, yl = stats[i][0], stats[j][0]
                sep = yl - yr
                if abs(sep - self.params.gauge_m) > self.bp.gauge_tolerance_m:
                    continue
                centre = 0.5 * (yl + yr)
                if abs(centre) > self.params.max_lateral_m:
                    continue
                weight = min(stats[i][2], stats[j][2])
                key = (abs(centre) - 0.05 * weight, i, j)
                if best_key is None or key < best_key:
                    best_key, best = key, (j, i)
        if best is None:
            return None
        jl, ir = best
        left, right = stats[jl], stats[ir]
        return (left[0], left[1], seg[left[3]]), (right[0], right[1], seg[right[3]])

    def _boundary(self, seg: np.ndarray, c: float, m: float) -> float | None:
        du = seg[:, 2] - seg[:, 0]
        dv = seg[:, 3] - seg[:, 1]
        ang = np.degrees(np.abs(np.arctan2(dv, du)))
        ang = np.minimum(ang, 180.0 - ang)
        horiz = ang <= self.bp.horizontal_max_deg
        if not horiz.any():
            return None
        mu = 0.5 * (seg[:, 0] + seg[:, 2])
        mv = 0.5 * (seg[:, 1] + seg[:, 3])
        pts = self._on_plane(mu, mv, 0.0)
        s = math.sqrt(1.0 + m * m)
        lat = np.abs(pts[:, 1] - c - m * pts[:, 0]) / s
        ok = horiz & np.isfinite(lat) & (lat >= self.params.canopy_clearance_m)
        ok &= lat <= self.params.canopy_outer_m
        ok &= pts[:, 0] < self.camera.mount.x + self.params.max_range_m
        if not ok.any():
            return None
        i = int(np.argmax(np.where(ok, mv, -np.inf)))
        along = (pts[i, 0] + m * (pts[i, 1] - c)) / s
        return float(along * s + m * c)


def _image_line(seg: np.ndarray) -> tuple[float, float]:
    """Least-squares image line u = a v + b through the segments' end points."""

    v = np.concatenate([seg[:, 1], seg[:, 3]])
    u = np.concatenate([seg[:, 0], seg[:, 2]])
    if np.ptp(v) < 1e-6:
        return 0.0, float(u.mean())
    a, b = np.polyfit(v, u, 1)
    return float(a), float(b)


def _u_at(line: tuple[float, float], v: float) -> float:
    return line[0] * v + line[1]


def _intersect(l1: tuple[float, float], l2: tuple[float, float]) -> float | None:
    """Column of the intersection of two image lines u = a v + b (None if parallel)."""

    da = l1[0] - l2[0]
    if abs(da) < 1e-9:
        return None
    v = (l2[1] - l1[1]) / da
    return _u_at(l1, v)
