"""Rail perception: one depth frame in, one :class:`~gh_bt.messages.RailMeasurement` out.

Pipeline (all in numpy, no Python loop over pixels):

1. Back-project a coarse grid of depth pixels to robot-frame 3-D with the camera model's
   precomputed rays (:mod:`gh_bt.perception.tables`).
2. Fit the floor plane robustly (:mod:`gh_bt.perception.floor`); the robot may be pitched or
   rolled a little, so heights are measured from the fitted floor, not from z = 0.
3. Find the rail pair as two raised ridges ``gauge`` apart at pipe height (coarse search), then
   sample windows of pixels along the predicted pipe images and fit the pair of cylinders with
   known radius, height and gauge robustly (:mod:`gh_bt.perception.pair_search`,
   :mod:`gh_bt.perception.rails`).
4. From the fitted centreline (on the floor, midway between the pipe axes): lateral offset and
   yaw in the robot frame; CX by projecting the centreline through the camera and intersecting
   the reference row; VX by projecting the rail direction (its vanishing point).
5. Ground boundary and ROI depth (:mod:`gh_bt.perception.boundary`).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.errors import ImageError
from gh_bt.geometry import RailGeometry
from gh_bt.messages import Correction, DepthFrame, RailMeasurement
from gh_bt.perception.boundary import estimate_boundary, roi_depth
from gh_bt.perception.floor import FloorPlane, fit_floor
from gh_bt.perception.pair_search import PairGuess, search_grid, search_pair
from gh_bt.perception.params import PerceptionParams
from gh_bt.perception.rails import (
    DTYPE,
    DX,
    DX2,
    DY2,
    DZ,
    N_ROWS,
    SIGMA,
    PairFit,
    PipePixels,
    Z,
    fit_pair_rays,
)
from gh_bt.perception.tables import CameraTables


class RailPerception:
    """Measures the rail pair, its vanishing point and the ground boundary in depth frames.

    Args:
        camera: the camera model the frames come from (intrinsics and mount).
        params: thresholds and sampling; the defaults when None.
        geometry: the site's rail (gauge, pipe diameter, pipe-centre height); when given it
            replaces ``params.geometry``, which is the thesis's rail by default.

    The per-camera tables are built once here. ``measure`` is reentrant and keeps no state
    between frames.
    """

    def __init__(
        self,
        camera: CameraModel,
        params: PerceptionParams | None = None,
        geometry: RailGeometry | None = None,
    ) -> None:
        self.camera = camera
        params = params or PerceptionParams()
        self.params = params if geometry is None else params.with_geometry(geometry)
        self.tables = CameraTables.build(camera, self.params)
        k = camera.intrinsics
        self._half_width = k.width / 2.0
        self._half_k = float(self.params.fine_samples_per_row // 2)
        self._k = np.arange(-self._half_k, self._half_k + 1.0)
        self._rows = np.arange(k.height)
        self._yn = (self._rows - k.ppy) / k.fy  # normalised image y of each row
        self._xn32 = self.tables.xn.astype(DTYPE)  # ... and image x of each column
        self._win_rows = window_rows(camera, self.params)
        self._grid = search_grid(self.params)
        self._win_rows_list = self._win_rows.tolist()
        self._rot = camera.mount.rotation
        self._trans = camera.mount.translation
        self._rot_l = self._rot.tolist()
        self._t_l = self._trans.tolist()

    # -- public --------------------------------------------------------------------------
    def measure(self, frame: DepthFrame, want: Correction | None = None) -> RailMeasurement:
        """Measure one frame.

        Args:
            frame: the depth frame (uint16, camera.height x camera.width, 0 = invalid).
            want: the correction asked for: ``Y`` computes the rail position, CX and the rail's
                yaw (for the entry prediction), ``YAW`` the vanishing point and yaw, ``X`` the ground boundary and ROI depth; None computes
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
        fields: dict[str, float | bool | str | None] = {}

        sub = np.concatenate((depth[tb.grid_view], depth[tb.block_view]), axis=None)
        frac = np.count_nonzero(sub[: tb.n_grid]) / tb.n_grid
        if frac < p.min_valid_fraction:
            reason = f"too few valid depth pixels ({100 * frac:.1f} %)"
            return RailMeasurement(stamp=frame.stamp, rail_found=False, reason=reason)
        # valid and nearer than max_range_m along robot x (sub - 1 wraps 0 to the top)
        idx = np.flatnonzero((sub - np.uint16(1)) < tb.sample_limit)
        z = sub[idx].astype(np.float32)
        z *= np.float32(cam.depth_scale)
        rays = np.take(tb.sample_rays3, idx, axis=1)  # (3, N) float32, robot frame
        # the floor fit on every n-th point of the coarse grid (a prefix of idx)
        n_g = int(np.searchsorted(idx, tb.n_grid))
        zg = z[: n_g : p.floor_subsample]
        rg = rays[:, : n_g : p.floor_subsample]
        gp = rg * zg
        gp += tb.t32
        sigma_h = zg * zg
        sigma_h *= np.float32(p.depth_rms_coeff)
        np.maximum(sigma_h, np.float32(p.depth_rms_min_m), out=sigma_h)
        sigma_h *= np.abs(rg[2])
        np.maximum(sigma_h, np.float32(0.001), out=sigma_h)
        floor = fit_floor(gp[0], gp[1], gp[2], sigma_h)
        if need_x:
            fields["roi_depth_m"] = roi_depth(depth, tb.roi_rows, tb.roi_mask, cam.depth_scale)
        if floor is None:
            fields["reason"] = "floor not found in view"
            return RailMeasurement(stamp=frame.stamp, rail_found=False, **fields)  # type: ignore[arg-type]
        # floor-frame points: R^T (t + z ray - origin) = (R^T ray) z + R^T (t - origin)
        rt = floor.rotation.T
        q = rt.astype(np.float32) @ rays
        q *= z
        q += (rt @ (tb.t - floor.origin)).astype(np.float32)[:, None]
        qx, qy, h = q
        ns = floor.noise_scale
        sigma = z * z
        sigma *= np.float32(p.depth_rms_coeff * ns)
        np.maximum(sigma, np.float32(p.depth_rms_min_m * ns), out=sigma)
        # heights are as noisy as the depth times the ray's vertical component
        sigma_up = np.abs(rays[2])
        sigma_up *= sigma

        reasons: list[str] = []
        pair: PairFit | None = None
        pair_ok = False
        # Candidates best first; a confident pair ends the search, otherwise the most
        # confident one that passes the checks wins (a pair shifted by one gauge, made of
        # one pipe and a canopy edge, passes weakly).
        tried = False
        first_why = ""
        best_conf = -1.0
        qx_min = 0.0
        for guess in search_pair(qx, qy, h, sigma_up, p, grid=self._grid):
            if not tried:
                tried = True
                qx_min = float(qx.min())
            fit, why = self._fit(depth, floor, guess, qx_min, ns)
            if why:
                first_why = first_why or why
                continue
            assert fit is not None
            conf = self._confidence(fit)
            if conf > best_conf:
                pair, best_conf, pair_ok = fit, conf, True
            if conf >= p.accept_confidence:
                break
        if not tried:
            if need_rail:
                reasons.append("no rail pair in view")
        else:
            if pair_ok and best_conf < p.min_confidence:
                pair_ok = False
                first_why = f"rail pair too uncertain (confidence {best_conf:.2f})"
            if not pair_ok and need_rail:
                reasons.append(first_why)
        if pair_ok and need_rail:
            assert pair is not None
            fields.update(self._rail_fields(floor, pair, want, best_conf))
        elif pair_ok:
            assert pair is not None
            fields.update(rail_found=True, confidence=best_conf)
        if need_x:
            c, m = (pair.c, pair.m) if pair_ok and pair is not None else (0.0, 0.0)
            bd, why = estimate_boundary(q, sigma, c, m, p, aligned=pair_ok)
            if why:
                reasons.append(why if pair_ok else f"{why} (rail not found: robot axes used)")
            else:
                fields["boundary_distance_m"] = bd
        fields["reason"] = "; ".join(reasons)
        fields.setdefault("rail_found", False)
        return RailMeasurement(stamp=frame.stamp, **fields)  # type: ignore[arg-type]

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
        pix = self._pipe_windows(depth, floor, guess, qx_min, noise_scale)
        if pix is None:
            return None, "rail pair out of view"
        # One wide step from the coarse guess, then the fine fit on the pixels near it. The
        # windows' margin covers what the coarse guess can be off by: re-centring them and
        # fitting again changed no result in the evaluation.
        fit = fit_pair_rays(pix, guess, p)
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
    ) -> PipePixels | None:
        """Valid depth pixels in windows along the predicted images of both pipes.

        A pipe axis is a straight 3-D line, so its pinhole image is a straight line too and,
        row by row, the point of the axis a row sees follows in closed form: no projection of
        sample points and no interpolation. Rows are taken about evenly along the pipe (dense
        far away, sparse near), and a fixed number of columns per row across a window of the
        pipe's width plus a margin.
        """

        p = self.params
        cam = self.camera
        k = cam.intrinsics
        m = guess.m
        s = math.sqrt(1.0 + m * m)
        # optical frame o = a_mat @ q + b_vec for floor-frame points q
        a_mat = self._rot.T @ floor.rotation
        b_vec = self._rot.T @ (floor.origin - self._trans)
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a_mat.tolist()
        b0, b1, b2 = b_vec.tolist()
        # the axis q(t) = (t, y_side + m t, pipe height): o(t) = o0 + t * od
        odx, ody, odz = a00 + m * a01, a10 + m * a11, a20 + m * a21
        t_near = max(qx_min - 0.2, 0.05)
        t_far = cam.mount.x + p.max_range_m
        # Per row v the axis point seen has t = (yn o0z - o0y) / den with den = ody - yn odz
        # (yn the row's normalised image y), so its optical depth is z = cz / den and its
        # column u = fx (o0x + t odx) / z + ppx is affine in yn: the image of a line is a line.
        spans, cz, ux0, ux1 = [], [], [], []
        for sgn in (1.0, -1.0):
            y_side = guess.c + sgn * p.gauge_m * s / 2.0
            o0x = a01 * y_side + a02 * p.pipe_height_m + b0
            o0y = a11 * y_side + a12 * p.pipe_height_m + b1
            o0z = a21 * y_side + a22 * p.pipe_height_m + b2
            ta, tb = t_near, t_far
            # in front of the camera only (optical depth > 5 cm)
            if odz > 1e-12:
                ta = max(ta, (0.05 - o0z) / odz)
            elif odz < -1e-12:
                tb = min(tb, (0.05 - o0z) / odz)
            elif o0z <= 0.05:
                continue
            if tb <= ta:
                continue
            va = k.fy * (o0y + ta * ody) / (o0z + ta * odz) + k.ppy
            vb = k.fy * (o0y + tb * ody) / (o0z + tb * odz) + k.ppy
            v0 = max(int(math.ceil(min(va, vb))), 0)
            v1 = min(int(math.floor(max(va, vb))), k.height - 1)
            if v1 < v0:
                continue
            c_z = o0z * ody - odz * o0y
            spans.append((v0, v1 + 1))
            cz.append(c_z)
            ux0.append(k.fx * (o0x * ody - odx * o0y) / c_z + k.ppx)
            ux1.append(k.fx * (odx * o0z - o0x * odz) / c_z)
        if len(spans) < 2:
            return None
        (l0, l1), (r0, r1) = spans
        wr, wl = self._win_rows, self._win_rows_list
        i0, i1 = bisect.bisect_left(wl, l0), bisect.bisect_left(wl, l1)
        j0, j1 = bisect.bisect_left(wl, r0), bisect.bisect_left(wl, r1)
        n_l = i1 - i0
        rows = np.concatenate((wr[i0:i1], wr[j0:j1]))
        yn = self._yn[rows]
        zr = np.empty(rows.size)  # optical depth of the axis point each row sees
        zr[:n_l] = cz[0]
        zr[n_l:] = cz[1]
        zr /= ody - yn * odz
        # the axis' column in each row, affine in yn on each side
        ur = np.empty(rows.size)
        np.multiply(yn[:n_l], ux1[0], out=ur[:n_l])
        ur[:n_l] += ux0[0]
        np.multiply(yn[n_l:], ux1[1], out=ur[n_l:])
        ur[n_l:] += ux0[1]
        # columns: a fixed number per row, spread over the pipe's width plus the margin
        cstep = ((p.pipe_radius_m + p.fine_margin_m) * k.fx / self._half_k) / zr
        np.ceil(cstep, out=cstep)
        np.maximum(cstep, 1.0, out=cstep)
        cols = np.multiply.outer(cstep, self._k)
        cols += np.rint(ur)[:, None]
        ci = cols.astype(np.intp).ravel()
        flat = (rows * k.width)[:, None] + ci.reshape(cols.shape)
        # columns outside the image read some other pixel (clipped at the ends): dropped below
        d = np.take(depth.ravel(), flat.ravel(), mode="clip")
        good = d != 0
        good &= ci.view(np.uintp) < k.width  # (negative columns wrap to huge values)
        good = np.flatnonzero(good)
        n_l = int(np.searchsorted(good, n_l * self._k.size))
        data = np.empty((N_ROWS, good.size), DTYPE)
        tb = self.tables
        rays = data[DX : DZ + 1]
        if tb.separable:
            # pinhole: the optical ray of pixel (v, u) is (xn[u], yn[v], 1), no table gather
            opt = data[DX2 : DY2 + 1]  # scratch rows, filled by from_rays below
            np.take(self._xn32, ci[good], out=opt[0])
            np.take(yn.astype(DTYPE), good // self._k.size, out=opt[1])
            opt[2] = 1.0
            np.matmul(a_mat.T.astype(DTYPE), opt, out=rays)  # floor.rotation.T @ R_cam
        else:
            flat = flat.ravel()[good]
            np.matmul(floor.rotation.T.astype(DTYPE), np.take(tb.rays3, flat, axis=1), out=rays)
        z = data[Z]
        np.multiply(d[good], cam.depth_scale, out=z)
        sigma = data[SIGMA]
        np.multiply(z, z, out=sigma)
        sigma *= p.depth_rms_coeff
        np.maximum(sigma, p.depth_rms_min_m, out=sigma)
        sigma *= noise_scale
        origin = floor.rotation.T @ (self.tables.t - floor.origin)
        return PipePixels.from_rays(origin, data, n_l, p.gauge_m)

    def _confidence(self, fit: PairFit) -> float:
        p = self.params
        vals = []
        for st in fit.pipes:
            support = min(1.0, st.inliers / (2.5 * p.min_pipe_inliers))
            extent = min(1.0, st.extent_m / (3.0 * p.min_pipe_extent_m))
            quality = 1.0 / (1.0 + max(0.0, st.rms_sigma - 1.0))
            vals.append(support * extent * quality * (1.0 - st.raised_fraction))
        return float(min(vals))

    def _rail_fields(
        self, floor: FloorPlane, fit: PairFit, want: Correction | None, confidence: float
    ) -> dict:
        """Measurements derived from the fitted centreline (plain floats: 3-vectors are cheaper
        in Python than in numpy)."""

        k = self.camera.intrinsics
        # robot frame: the centreline point a at floor x = 0 and its direction d
        (r00, r01, _), (r10, r11, _), (r20, r21, _) = floor.rotation.tolist()
        o0, o1, o2 = floor.origin.tolist()
        a = (o0 + r01 * fit.c, o1 + r11 * fit.c, o2 + r21 * fit.c)
        d = (r00 + r01 * fit.m, r10 + r11 * fit.m, r20 + r21 * fit.m)
        fields: dict[str, float | bool | None] = {
            "rail_found": True,
            "confidence": confidence,
        }
        if want in (None, Correction.Y):
            fields["lateral_offset_m"] = a[1] - a[0] * d[1] / d[0]
            cx = self._reference_column(a, d)
            if cx is not None:
                fields["cx_px"] = cx
                fields["cx_error_px"] = self._half_width - cx
        fields["yaw_rad"] = math.atan2(d[1], d[0])  # Y's entry prediction needs it too
        if want in (None, Correction.YAW):
            do = self._to_optical(d)
            if do[2] > 1e-6:
                vx = k.fx * do[0] / do[2] + k.ppx
                fields["vx_px"] = vx
                fields["vx_error_px"] = self._half_width - vx
        return fields

    def _to_optical(self, v: tuple[float, float, float]) -> tuple[float, float, float]:
        """A robot-frame vector in the optical frame (rotation only)."""

        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot_l
        x, y, z = v
        return (
            r00 * x + r10 * y + r20 * z,
            r01 * x + r11 * y + r21 * z,
            r02 * x + r12 * y + r22 * z,
        )

    def _reference_column(
        self, a: tuple[float, float, float], d: tuple[float, float, float]
    ) -> float | None:
        """Column where the image of the line ``a + s d`` (robot frame) crosses the reference row."""

        k = self.camera.intrinsics
        t0, t1, t2 = self._t_l
        ao = self._to_optical((a[0] - t0, a[1] - t1, a[2] - t2))
        do = self._to_optical(d)
        yn = (self.tables.ref_row - k.ppy) / k.fy
        den = do[1] - yn * do[2]
        if abs(den) < 1e-12:
            return None
        s = (yn * ao[2] - ao[1]) / den
        pz = ao[2] + s * do[2]
        if pz <= 1e-6:
            return None
        return k.fx * (ao[0] + s * do[0]) / pz + k.ppx


def window_rows(camera: CameraModel, params: PerceptionParams) -> np.ndarray:
    """Image rows the pipe windows sample (ascending): row ``v`` is taken when
    ``v % round(fine_row_density_m / z)`` is 0 (the step clipped to 1..8), ``z`` the optical
    depth at which the row's centre pixel sees the level floor plane at pipe height: dense far
    away, where each pixel carries less, sparse near. Rows that see no floor at that height
    (above the horizon) are all taken; no pipe is seen there anyway.
    """

    k = camera.intrinsics
    yn = (np.arange(k.height) - k.ppy) / k.fy
    optical = np.stack([np.zeros_like(yn), yn, np.ones_like(yn)])
    rz = (camera.mount.rotation @ optical)[2]
    drop = float(camera.mount.z) - params.pipe_height_m
    with np.errstate(divide="ignore"):
        z = np.where(rz < -1e-9, drop / -rz, np.inf)
    step = np.clip(np.rint(params.fine_row_density_m / z), 1.0, 8.0).astype(np.intp)
    return np.flatnonzero(np.arange(k.height) % step == 0)
