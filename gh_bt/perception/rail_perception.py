"""Rail perception: one depth frame in, one :class:`~gh_bt.messages.RailMeasurement` out.

Pipeline (all in numpy, no Python loop over pixels):

1. Back-project a coarse grid of depth pixels to robot-frame 3-D with the camera model's
   precomputed rays (:mod:`gh_bt.perception.tables`).
2. Fit the floor plane robustly (:mod:`gh_bt.perception.floor`); the robot may be pitched or
   rolled a little, so heights are measured from the fitted floor, not from z = 0.
3. Find the rail pair as two raised ridges ``gauge`` apart at pipe height (coarse search), then
   sample windows of pixels along the predicted pipe images and fit the pair of cylinders with
   known radius, height and gauge robustly (:mod:`gh_bt.perception.rails`).
4. From the fitted centreline (on the floor, midway between the pipe axes): lateral offset and
   yaw in the robot frame; CX by projecting the centreline through the camera and intersecting
   the reference row; VX by projecting the rail direction (its vanishing point).
5. Ground boundary and ROI depth (:mod:`gh_bt.perception.boundary`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.errors import ImageError
from gh_bt.messages import Correction, DepthFrame, RailMeasurement
from gh_bt.perception.boundary import estimate_boundary, roi_depth
from gh_bt.perception.floor import FloorPlane, fit_floor
from gh_bt.perception.params import PerceptionParams
from gh_bt.perception.rails import PairFit, PairGuess, fit_pair_rays, search_pair
from gh_bt.perception.tables import CameraTables


class RailPerception:
    """Measures the rail pair, its vanishing point and the ground boundary in depth frames.

    Args:
        camera: the camera model the frames come from (intrinsics and mount).
        params: scene geometry and thresholds; the thesis's values by default.

    The per-camera tables are built once here. ``measure`` is reentrant and keeps no state
    between frames.
    """

    def __init__(self, camera: CameraModel, params: PerceptionParams | None = None) -> None:
        self.camera = camera
        self.params = params or PerceptionParams()
        self.tables = CameraTables.build(camera, self.params)
        k = camera.intrinsics
        self._half_width = k.width / 2.0
        self._half_k = float(self.params.fine_samples_per_row // 2)
        self._k = np.arange(-self._half_k, self._half_k + 1.0)
        self._rows = np.arange(k.height)
        self._t_unit = np.linspace(0.0, 1.0, 24)
        self._rot = camera.mount.rotation
        self._trans = camera.mount.translation

    def _project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Robot-frame points (N, 3) to columns, rows and optical depth (pinhole, cached pose)."""

        k = self.camera.intrinsics
        o = (pts - self._trans) @ self._rot
        z = o[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / z
        return k.fx * o[:, 0] * inv + k.ppx, k.fy * o[:, 1] * inv + k.ppy, z

    # -- public --------------------------------------------------------------------------
    def measure(self, frame: DepthFrame, want: Correction | None = None) -> RailMeasurement:
        """Measure one frame.

        Args:
            frame: the depth frame (uint16, camera.height x camera.width, 0 = invalid).
            want: the correction asked for: ``Y`` computes the rail position and CX, ``YAW`` the
                vanishing point and yaw, ``X`` the ground boundary and ROI depth; None computes
                everything.

        Returns:
            The measurement; fields that were not asked for, or whose part of the scene was not
            found, are None, and ``reason`` says why something asked for was not found.

        Raises:
            ImageError: the depth array has the wrong type or size for this camera.
        """

        depth = frame.depth
        cam = self.camera
        if depth.dtype != np.uint16 or depth.shape != (cam.height, cam.width):
            raise ImageError(
                f"depth frame is {depth.dtype} {depth.shape}, expected uint16 "
                f"({cam.height}, {cam.width}) for this camera"
            )
        need_rail = want in (None, Correction.Y, Correction.YAW)
        need_x = want in (None, Correction.X)
        p = self.params
        tb = self.tables
        empty = RailMeasurement(stamp=frame.stamp, rail_found=False)

        sub = depth.ravel()[tb.sample_flat]
        valid = np.flatnonzero(sub)
        frac = np.count_nonzero(sub[: tb.n_grid]) / tb.n_grid
        if frac < p.min_valid_fraction:
            return replace(empty, reason=f"too few valid depth pixels ({100 * frac:.1f} %)")
        z = sub[valid].astype(np.float64)
        z *= cam.depth_scale
        rays = np.take(tb.sample_rays3, valid, axis=1)  # (np.take: 2-D fancy indexing is slow)
        near = np.flatnonzero(z * rays[0] < p.max_range_m)
        idx, z, rays = valid[near], z[near], np.take(rays, near, axis=1)
        pts = rays * z
        pts += tb.t[:, None]  # robot frame (3, N)
        sigma = p.sigma(z)
        up = np.abs(rays[2])
        in_grid = np.flatnonzero(idx < tb.n_grid)[:: p.floor_subsample]
        gp = np.take(pts, in_grid, axis=1)
        sigma_h = np.maximum(sigma[in_grid] * up[in_grid], 0.001)
        floor = fit_floor(gp[0], gp[1], gp[2], sigma_h)
        roi = roi_depth(depth, tb.roi_flat, cam.depth_scale) if need_x else None
        if floor is None:
            return replace(empty, roi_depth_m=roi, reason="floor not found in view")
        pts -= floor.origin[:, None]
        qx, qy, h = floor.rotation.T @ pts
        sigma = sigma * floor.noise_scale

        reasons: list[str] = []
        out = replace(empty, roi_depth_m=roi)
        pair: PairFit | None = None
        pair_ok = False
        # heights are as noisy as the depth times the ray's vertical component
        guesses = search_pair(qx, qy, h, sigma * up, p)
        if not guesses:
            if need_rail:
                reasons.append("no rail pair in view")
        else:
            # Candidates best first; a confident pair ends the search, otherwise the most
            # confident one that passes the checks wins (a pair shifted by one gauge, made of
            # one pipe and a canopy edge, passes weakly).
            first_why = ""
            best_conf = -1.0
            for guess in guesses:
                fit, why = self._fit(depth, floor, guess, float(qx.min()), floor.noise_scale)
                if why:
                    first_why = first_why or why
                    continue
                assert fit is not None
                conf = self._confidence(fit)
                if conf > best_conf:
                    pair, best_conf, pair_ok = fit, conf, True
                if conf >= p.accept_confidence:
                    break
            if pair_ok and best_conf < p.min_confidence:
                pair_ok = False
                first_why = f"rail pair too uncertain (confidence {best_conf:.2f})"
            if not pair_ok and need_rail:
                reasons.append(first_why)
        if pair_ok and need_rail:
            assert pair is not None
            out = replace(out, **self._rail_fields(floor, pair, want))
        elif pair_ok:
            out = replace(out, rail_found=True, confidence=self._confidence(pair))
        if need_x:
            c, m = (pair.c, pair.m) if pair_ok and pair is not None else (0.0, 0.0)
            bd, why = estimate_boundary(qx, qy, h, sigma, c, m, p, aligned=pair_ok)
            if why:
                reasons.append(why if pair_ok else f"{why} (rail not found: robot axes used)")
            else:
                out = replace(out, boundary_distance_m=bd)
        return replace(out, reason="; ".join(reasons))

    # -- steps ---------------------------------------------------------------------------
    def _fit(
        self,
        depth: np.ndarray,
        floor: FloorPlane,
        guess: PairGuess,
        qx_min: float,
        noise_scale: float,
    ) -> tuple[PairFit | None, str]:
        p = self.params
        o = self.tables.t
        origin = np.array(floor.to_floor(o[0], o[1], o[2]), dtype=np.float64)
        pts = self._pipe_windows(depth, floor, guess, qx_min, noise_scale)
        if pts is None:
            return None, "rail pair out of view"
        z, sigma, side, rays = pts
        # One wide step from the coarse guess, then the fine fit on the pixels near it. The
        # windows' margin covers what the coarse guess can be off by: re-centring them and
        # fitting again changed no result in the evaluation.
        fit = fit_pair_rays(origin, *rays, z, sigma, side, guess, p, wide_margin_m=0.03)
        names = ("left", "right")
        for name, st in zip(names, fit.pipes, strict=True):
            if st.inliers < p.min_pipe_inliers:
                return fit, f"{name} pipe not found ({st.inliers} supporting points)"
            if st.extent_m < p.min_pipe_extent_m:
                return fit, f"{name} pipe seen over only {st.extent_m:.2f} m"
            if st.agreement < p.min_pipe_agreement:
                return fit, (
                    f"{name} pipe model disagrees with the depth "
                    f"({100 * st.agreement:.0f} % of its pixels agree)"
                )
            if st.raised_fraction > 0.35:
                return fit, f"{name} pipe candidate is not a ridge (something tall stands on it)"
        if abs(fit.c) > p.max_lateral_m + 0.05 or abs(fit.m) > math.tan(p.max_yaw) + 0.02:
            return fit, "rail pair outside the search range"
        return fit, ""

    def _pipe_windows(
        self,
        depth: np.ndarray,
        floor: FloorPlane,
        guess: PairGuess,
        qx_min: float,
        noise_scale: float,
    ) -> tuple[np.ndarray, ...] | None:
        """Floor-frame points in windows along the predicted images of both pipes."""

        p = self.params
        cam = self.camera
        k = cam.intrinsics
        t0 = max(qx_min - 0.2, 0.05)
        t = t0 * ((cam.mount.x + p.max_range_m) / t0) ** self._t_unit
        s = math.sqrt(1.0 + guess.m * guess.m)
        n = t.size
        q = np.empty((2 * n, 3))
        q[:, 0] = np.concatenate([t, t])
        q[:n, 1] = guess.c + guess.m * t + p.gauge_m * s / 2.0
        q[n:, 1] = guess.c + guess.m * t - p.gauge_m * s / 2.0
        q[:, 2] = p.pipe_height_m
        u_all, v_all, z_all = self._project(floor.to_robot(q))
        flat_parts, side_parts = [], []
        for sgn, sl in ((1.0, slice(0, n)), (-1.0, slice(n, 2 * n))):
            u, v, zc = u_all[sl], v_all[sl], z_all[sl]
            ok = zc > 0.05
            if ok.sum() < 2:
                continue
            u, v, zc = u[ok], v[ok], zc[ok]
            order = np.argsort(v)
            u, v, zc = u[order], v[order], zc[order]
            v0 = max(int(math.ceil(v[0])), 0)
            v1 = min(int(math.floor(v[-1])), k.height - 1)
            if v1 < v0:
                continue
            rows = self._rows[v0 : v1 + 1]
            zr = np.interp(rows, v, zc)
            # Sample rows about evenly along the pipe (dense far away, sparse near) and a fixed
            # number of columns per row across a window of the pipe's width plus a margin.
            step = np.clip(np.rint(p.fine_row_density_m / zr), 1, 8).astype(np.intp)
            keep = rows % step == 0
            rows, zr = rows[keep], zr[keep]
            ur = np.interp(rows, v, u)
            half = (p.pipe_radius_m + p.fine_margin_m) * k.fx / zr
            cstep = np.maximum(np.ceil(half / self._half_k), 1.0)
            cols = np.rint(ur)[:, None] + self._k[None, :] * cstep[:, None]
            inside = (cols >= 0) & (cols < k.width)
            rr = np.broadcast_to(rows[:, None], cols.shape)[inside]
            flat_parts.append(rr * k.width + cols[inside].astype(np.intp))
            side_parts.append(np.full(rr.size, sgn))
        if len(flat_parts) < 2:
            return None
        flat = np.concatenate(flat_parts)
        side = np.concatenate(side_parts)
        d = depth.ravel()[flat]
        good = d > 0
        flat, side = flat[good], side[good]
        z = d[good].astype(np.float64) * cam.depth_scale
        rays = floor.rotation.T @ np.take(self.tables.rays3, flat, axis=1)  # floor frame (3, n)
        return z, p.sigma(z) * noise_scale, side, rays

    def _confidence(self, fit: PairFit) -> float:
        p = self.params
        vals = []
        for st in fit.pipes:
            support = min(1.0, st.inliers / (2.5 * p.min_pipe_inliers))
            extent = min(1.0, st.extent_m / (3.0 * p.min_pipe_extent_m))
            quality = 1.0 / (1.0 + max(0.0, st.rms_sigma - 1.0))
            vals.append(support * extent * quality * (1.0 - st.raised_fraction))
        return float(min(vals))

    def _rail_fields(self, floor: FloorPlane, fit: PairFit, want: Correction | None) -> dict:
        """Measurements derived from the fitted centreline."""

        cam = self.camera
        k = cam.intrinsics
        a = floor.to_robot(np.array([0.0, fit.c, 0.0]))
        b = floor.to_robot(np.array([1.0, fit.c + fit.m, 0.0]))
        d = b - a
        fields: dict[str, float | bool | None] = {
            "rail_found": True,
            "confidence": self._confidence(fit),
        }
        if want in (None, Correction.Y):
            lateral = float(a[1] - a[0] * d[1] / d[0])
            fields["lateral_offset_m"] = lateral
            cx = self._reference_column(a, d)
            if cx is not None:
                fields["cx_px"] = cx
                fields["cx_error_px"] = self._half_width - cx
        if want in (None, Correction.YAW):
            fields["yaw_rad"] = float(math.atan2(d[1], d[0]))
            do = self._rot.T @ d
            if do[2] > 1e-6:
                vx = float(k.fx * do[0] / do[2] + k.ppx)
                fields["vx_px"] = vx
                fields["vx_error_px"] = self._half_width - vx
        return fields

    def _reference_column(self, a: np.ndarray, d: np.ndarray) -> float | None:
        """Column where the image of the line ``a + s d`` (robot frame) crosses the reference row."""

        cam = self.camera
        k = cam.intrinsics
        rot = self._rot
        ao = rot.T @ (a - cam.mount.translation)
        do = rot.T @ d
        yn = (self.tables.ref_row - k.ppy) / k.fy
        den = do[1] - yn * do[2]
        if abs(den) < 1e-12:
            return None
        s = (yn * ao[2] - ao[1]) / den
        po = ao + s * do
        if po[2] <= 1e-6:
            return None
        return float(k.fx * po[0] / po[2] + k.ppx)
