"""Depth images of the simulated greenhouse by vectorised ray casting.

The scene is analytic: the floor plane, the steel pipes (finite cylinders with end caps), the
end wall, the crop canopy between working paths (with a ragged face, holes, missing plants and
leaves hanging into the path) and fallen leaves on the floor and on the pipes. Every pixel's ray
comes from ``CameraModel.robot_rays`` (unit optical z), so the ray parameter of a hit *is* the
optical depth z that a RealSense z16 pixel holds.

Sensor model (Intel RealSense D435, active IR stereo, baseline 50 mm):

* depth noise, per pixel, Gaussian with ``sigma_z = z^2 * subpixel / (fx * baseline)`` (m);
  ``subpixel`` = 0.08 at night, 0.13 by day (sunlight washes out the projected IR pattern);
* stereo occlusion: pixels just left of a nearer object are invalid (the right imager cannot see
  them), computed exactly from the disparities;
* random dropout (0.4 % at night, 3 % by day) and, by day, blobs of lost depth (~6 % of the area);
* invalid (0) below the minimum depth 0.1 m and beyond the maximum range (10 m at night, 8 m by
  day), and where a ray hits nothing.

Speed: the rays, the floor depth and other per-camera quantities are computed once per
renderer; per frame the work is a few dozen float32 array operations plus small gathers.
The noise comes from a pre-drawn table of standard normal values read at a random offset per
frame (drawing 400 k normals per frame would cost more than the whole geometry).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from statistics import NormalDist

import cv2
import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.sim.pose import Pose2D
from gh_bt.sim.texture import (
    FACE_RES_M,
    FACE_SHAPE,
    FACE_STEP_M,
    FLOOR_RES_M,
    FLOOR_SHAPE,
    LEAF_RES_M,
    LEAF_SHAPE,
    RAIL_LEN,
    RAIL_RES_M,
    make_textures,
)
from gh_bt.sim.world import World

BASELINE_M = 0.050
MIN_DEPTH_M = 0.10
_NOISE_TABLE_SEED = 20260613
_FLOOR_LEAF_HEIGHT_M = 0.015
_FLOOR_LEAF_RANGE_M = 3.0  # fallen leaves are drawn only this close (invisible beyond)
_RAIL_LEAF_HALF_WIDTH_M = 0.06
_RAIL_LEAF_LIFT_M = 0.004
_PIPE_HULL_M = 0.07  # radius around a pipe axis that holds the pipe and leaves on it
_BLOCK_PIXELS = 100_000  # pixels per block of rows: keeps the temporaries in the CPU cache


@dataclass(frozen=True)
class Condition:
    """Lighting condition of the active IR stereo camera.

    Attributes:
        name: "night" or "day".
        subpixel: stereo matching error (px) in ``sigma_z = z^2 * subpixel / (fx * baseline)``.
        dropout: share of pixels lost at random.
        blob_dropout: share of the image lost in smooth blobs (sunlit patches).
        max_range_m: pixels farther than this read 0.
    """

    name: str
    subpixel: float
    dropout: float
    blob_dropout: float
    max_range_m: float


CONDITIONS: dict[str, Condition] = {
    "night": Condition("night", subpixel=0.08, dropout=0.004, blob_dropout=0.0, max_range_m=10.0),
    "day": Condition("day", subpixel=0.13, dropout=0.03, blob_dropout=0.06, max_range_m=8.0),
}


def condition_named(name: str) -> Condition:
    try:
        return CONDITIONS[name]
    except KeyError:
        raise ValueError(f"unknown condition {name!r}, expected day or night") from None


def noise_sigma_m(z_m: np.ndarray | float, fx: float, subpixel: float = 0.08) -> np.ndarray:
    """The D435 depth RMS error (m) at optical depth ``z_m`` (m) for focal length ``fx`` (px)."""

    return np.asarray(z_m) ** 2 * (subpixel / (fx * BASELINE_M))


@dataclass(frozen=True)
class _View:
    """Per-frame quantities of one pose: heading, camera origin, pipe windows."""

    pose: Pose2D
    c: np.float32
    s: np.float32
    ox: float
    oy: float
    oz: float
    pipes: tuple[tuple[int, float, int, int, int, int, float, float], ...]


class DepthRenderer:
    """Renders depth frames of ``world`` seen by ``camera`` from robot poses.

    Args:
        world: the greenhouse.
        camera: intrinsics and mount. The simulated camera has no distortion: the image is
            rendered through the camera's undistorted rays and pinhole projection.

    Work is done in blocks of rows so that every temporary array stays in the CPU cache. A
    renderer keeps scratch buffers between frames: use one renderer per thread.
    """

    def __init__(self, world: World, camera: CameraModel) -> None:
        self.world = world
        self.camera = camera
        m = camera.mount
        if m.z <= world.pipe_top_m + 0.05:
            raise ValueError("the simulated camera must be mounted above the pipes")
        rays = camera.robot_rays
        self._rx = np.ascontiguousarray(rays[..., 0], dtype=np.float32)
        self._ry = np.ascontiguousarray(rays[..., 1], dtype=np.float32)
        self._rz = np.ascontiguousarray(rays[..., 2], dtype=np.float32)
        self._m = (float(m.x), float(m.y), float(m.z))
        self._mount_r = m.rotation
        self._mount_t = m.translation
        rz = self._rz
        down = rz < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_rz = np.float32(1.0) / rz

            def plane_t(height: float) -> np.ndarray:
                """Optical depth at which each ray reaches the plane z = height (inf: never)."""

                t = np.float32(height - m.z) * inv_rz
                return np.where(t > 0, t, np.float32(np.inf)).astype(np.float32)

            self._t_floor = plane_t(0.0)
            self._t_wall_top = np.where(rz > 0, plane_t(world.wall_height_m), np.inf)
            self._t_wall_top = self._t_wall_top.astype(np.float32)
            self._t_canopy_top = np.where(down, self._t_floor, plane_t(world.canopy_height_m))
            self._t_canopy_top = self._t_canopy_top.astype(np.float32)
            self._t_floor_leaf = plane_t(_FLOOR_LEAF_HEIGHT_M)
            self._t_rail_leaf = plane_t(world.pipe_top_m + _RAIL_LEAF_LIFT_M)

        def plane_points(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            tt = np.where(np.isfinite(t), t, np.float32(0.0))
            return np.float32(m.x) + tt * self._rx, np.float32(m.y) + tt * self._ry

        self._fl_x, self._fl_y = plane_points(self._t_floor_leaf)
        self._rl_x, self._rl_y = plane_points(self._t_rail_leaf)
        near_rows = np.nonzero(np.any(self._t_floor_leaf < _FLOOR_LEAF_RANGE_M, axis=1))[0]
        self._fl_row0 = int(near_rows[0]) if near_rows.size else camera.height
        self._rz2 = rz * rz
        h, w = camera.height, camera.width
        self._block = max(8, _BLOCK_PIXELS // w)
        self._cols = np.arange(w, dtype=np.float32)[None, :]
        self._n = h * w
        self._noise = np.random.default_rng(_NOISE_TABLE_SEED).standard_normal(
            max(1 << 21, 3 * self._n), dtype=np.float32
        )
        self._keep: dict[float, np.ndarray] = {}
        tex = make_textures(world)
        self._face = tex.face.reshape(-1)
        self._leaves = tex.leaves.reshape(-1)
        self._floor_tex = tex.floor.reshape(-1)
        self._rail_tex = tex.rail
        self._clip_leaf_rows = world.canopy_height_m >= (LEAF_SHAPE[0] - 1) * LEAF_RES_M
        self._clip_face_rows = world.canopy_height_m >= (FACE_SHAPE[0] - 1) * FACE_RES_M
        shape = (self._block, w)
        names = ("dx", "dy", "inv", "t1", "t2", "a", "b", "c", "d")
        self._buf = {k: np.empty(shape, np.float32) for k in names}
        self._mask = np.empty(shape, dtype=bool)
        self._mask2 = np.empty(shape, dtype=bool)

    def _project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``CameraModel.project`` with the mount rotation computed once."""

        p = (np.asarray(points, dtype=np.float64) - self._mount_t) @ self._mount_r
        z = p[..., 2]
        k = self.camera.intrinsics
        with np.errstate(divide="ignore", invalid="ignore"):
            return k.fx * p[..., 0] / z + k.ppx, k.fy * p[..., 1] / z + k.ppy, z

    def _keep_table(self, dropout: float) -> np.ndarray:
        """Pixels kept by random dropout, one boolean per entry of the noise table.

        An entry is dropped when its standard normal value is beyond the two-sided quantile
        of ``dropout`` (read at another offset than the noise, so the two are independent).
        """

        table = self._keep.get(dropout)
        if table is None:
            threshold = np.float32(NormalDist().inv_cdf(1.0 - dropout / 2.0))
            table = np.abs(self._noise) <= threshold
            self._keep[dropout] = table
        return table

    # -- geometry --------------------------------------------------------------------------
    def depth_m(self, pose: Pose2D) -> np.ndarray:
        """Noise-free optical depth (m) per pixel, float32 (H, W); ``inf`` where nothing is hit."""

        return self._trace(pose, None)

    def _trace(
        self, pose: Pose2D, sink: Callable[[int, int, np.ndarray], None] | None
    ) -> np.ndarray:
        """Depth of every pixel, block of rows by block; ``sink(r0, r1, z_rows)`` after each."""

        mx, my, mz = self._m
        ox, oy = pose.to_world(mx, my)
        view = _View(
            pose,
            np.float32(math.cos(pose.yaw)),
            np.float32(math.sin(pose.yaw)),
            ox,
            oy,
            mz,
            (),
        )
        pipes = []
        w_pipe = self.world
        for pipe_id, yp in enumerate(self.world.all_pipe_centres_y()):
            win = self._pipe_window(pose, yp)
            if win is not None:
                idx = self._pipe_pixels(view, yp, *win, hull=w_pipe.pipe_radius_m + 0.004)
                leaf_idx = None
                if w_pipe.rail_leaf_density > 0.0:
                    leaf_idx = self._pipe_pixels(view, yp, *win, hull=_PIPE_HULL_M)
                pipes.append((pipe_id, yp, idx, leaf_idx))
        h, w = self.camera.height, self.camera.width
        z = np.empty((h, w), dtype=np.float32)
        zf = z.reshape(-1)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            blocks = [(r0, min(r0 + self._block, h)) for r0 in range(0, h, self._block)]
            for r0, r1 in blocks:
                self._depth_rows(view, r0, r1, z[r0:r1])
            for pipe_id, yp, idx, leaf_idx in pipes:  # few pixels each: one pass over the frame
                if idx.size:
                    self._pipe(view, zf, idx, yp)
                if leaf_idx is not None and leaf_idx.size:
                    self._rail_leaves(view, zf, leaf_idx, yp, pipe_id)
            if sink is not None:
                for r0, r1 in blocks:
                    sink(r0, r1, z[r0:r1])
        return z

    def _depth_rows(self, v: _View, r0: int, r1: int, z: np.ndarray) -> None:
        """Fill ``z`` (rows r0..r1 of the image) with the nearest hit of each ray."""

        n = r1 - r0
        b = self._buf
        rows = slice(r0, r1)
        rx, ry = self._rx[rows], self._ry[rows]
        dx, dy, inv_dx, t1 = b["dx"][:n], b["dy"][:n], b["inv"][:n], b["t1"][:n]
        np.multiply(rx, v.c, out=dx)
        np.multiply(ry, v.s, out=t1)
        dx -= t1
        np.multiply(rx, v.s, out=dy)
        np.multiply(ry, v.c, out=t1)
        dy += t1
        np.divide(np.float32(1.0), dx, out=inv_dx)
        np.copyto(z, self._t_floor[rows])
        self._end_wall(v, rows, z, inv_dx)
        if r1 > self._fl_row0:
            self._floor_leaves(v, max(r0, self._fl_row0), r1, z[max(r0, self._fl_row0) - r0 :])
        self._canopy(v, rows, z, dx, dy, inv_dx)

    def _end_wall(self, v: _View, rows: slice, z: np.ndarray, inv_dx: np.ndarray) -> None:
        n = z.shape[0]
        t, bad, tmp = self._buf["t1"][:n], self._mask[:n], self._mask2[:n]
        np.multiply(inv_dx, np.float32(self.world.wall_x_m - v.ox), out=t)
        np.less_equal(t, np.float32(0.0), out=bad)
        np.greater(t, self._t_wall_top[rows], out=tmp)
        bad |= tmp
        np.copyto(t, np.float32(np.inf), where=bad)
        np.minimum(z, t, out=z)

    def _floor_leaves(self, v: _View, r0: int, r1: int, z: np.ndarray) -> None:
        """Fallen leaves: 1.5 cm above the floor where the floor texture has one (not in the
        aisle, which is kept clean)."""

        if self.world.floor_leaf_density <= 0.0:
            return
        lx, ly = self._fl_x[r0:r1], self._fl_y[r0:r1]
        inv = np.float32(1.0 / FLOOR_RES_M)
        gx = np.float32(v.pose.x) + v.c * lx
        gx -= v.s * ly
        gx *= inv
        swept = gx < np.float32(self.world.edge_x_m / FLOOR_RES_M)  # the aisle is kept clean
        gy = np.float32(v.pose.y) + v.s * lx
        gy += v.c * ly
        gy *= inv
        ix = gx.astype(np.int32)
        ix &= np.int32(FLOOR_SHAPE[1] - 1)
        iy = gy.astype(np.int32)
        iy &= np.int32(FLOOR_SHAPE[0] - 1)
        iy *= np.int32(FLOOR_SHAPE[1])
        iy += ix
        leaf = np.take(self._floor_tex, iy)
        leaf &= ~swept
        leaf = np.flatnonzero(leaf)
        if leaf.size:
            zs = z.reshape(-1)
            zs[leaf] = np.minimum(zs[leaf], self._t_floor_leaf[r0:r1].reshape(-1)[leaf])

    def _canopy(
        self,
        v: _View,
        rows: slice,
        z: np.ndarray,
        dx: np.ndarray,
        dy: np.ndarray,
        inv_dx: np.ndarray,
    ) -> None:
        """The canopy face (ragged, with holes and missing plants) and hanging leaves.

        The canopy occupies ``edge_x <= x <= wall_x``, ``0 <= z <= canopy_height`` and every
        lateral position farther than the layer offset from the nearest rail centreline. A ray's
        entry into that region has a closed form: where it crosses ``x = edge_x`` (front face)
        or, starting inside a working path, where it crosses the path's side boundary.
        """

        w = self.world
        n = z.shape[0]
        sign = np.float32(w.side_sign)
        pitch = np.float32(w.rail_pitch_m)
        b = self._buf
        ta, tb = b["t1"][:n], b["t2"][:n]
        t_lo, dd, t_e, tmp = b["a"][:n], b["b"][:n], b["c"][:n], b["d"][:n]
        np.multiply(inv_dx, np.float32(w.edge_x_m - v.ox), out=ta)
        np.multiply(inv_dx, np.float32(w.wall_x_m - v.ox), out=tb)
        np.minimum(ta, tb, out=t_lo)
        np.maximum(t_lo, np.float32(0.0), out=t_lo)
        t_hi = np.maximum(ta, tb, out=tb)
        np.minimum(t_hi, self._t_canopy_top[rows], out=t_hi)
        np.minimum(t_hi, z, out=t_hi)
        # lateral position (along the rail index direction) where the ray enters the x range,
        # and its offset dd from the nearest rail centreline
        dyr = dy if sign > 0 else np.negative(dy, out=ta)
        np.multiply(t_lo, dyr, out=dd)
        dd += np.float32(v.oy) * sign
        np.multiply(dd, np.float32(1.0) / pitch, out=tmp)
        np.rint(tmp, out=tmp)
        np.clip(tmp, 0, w.rails - 1, out=tmp)
        tmp *= pitch
        dd -= tmp
        # entry into the outermost layer (hanging leaves, or the face when there are none)
        leaves = w.leaf_density > 0.0 and w.leaf_reach_m > 0.0
        outer = np.float32(w.canopy_offset_m - (w.leaf_reach_m if leaves else 0.0))
        np.copysign(outer, dyr, out=t_e)
        t_e -= dd
        t_e /= dyr
        t_e += t_lo
        ad = np.abs(dd, out=tmp)
        np.copyto(t_e, t_lo, where=ad >= outer)
        base = np.flatnonzero(np.less(t_e, t_hi, out=self._mask[:n]))
        if base.size == 0:
            return
        zf = z.reshape(-1)
        te_outer = np.take(t_e.reshape(-1), base)
        t_lo_c = np.take(t_lo.reshape(-1), base)
        dx_c = np.take(dx.reshape(-1), base)
        dy_c = np.take(dy.reshape(-1), base)
        dz_c = np.take(self._rz[rows].reshape(-1), base)
        dyr_c = np.take(dyr.reshape(-1), base)
        dd = np.take(dd.reshape(-1), base)
        ad = np.take(ad.reshape(-1), base)
        best = np.take(t_hi.reshape(-1), base)
        dxy_c = dx_c + dy_c
        ox, oy, oz = np.float32(v.ox), np.float32(v.oy), np.float32(v.oz)

        def entry(off: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """Pixels (of the compressed arrays) that enter the layer before ``best``, and where."""

            front = ad >= np.float32(off)
            t_e = np.copysign(np.float32(off), dyr_c)
            t_e -= dd
            t_e /= dyr_c
            t_e += t_lo_c
            np.copyto(t_e, t_lo_c, where=front)
            sel = np.flatnonzero(t_e < best)
            return sel, np.take(t_e, sel), np.take(front, sel)

        # hanging leaves first (they are in front of the face): one layer ``leaf_reach_m``
        # in front of it, where the leaf texture has a leaf
        if leaves:  # every compressed ray enters the leaf layer (the outermost) before best
            ih = (ox + oy) + te_outer * dxy_c
            ih *= np.float32(1.0 / LEAF_RES_M)
            iz = oz + te_outer * dz_c
            iz *= np.float32(1.0 / LEAF_RES_M)
            flat = iz.astype(np.int32)  # 0 <= z <= canopy height inside the canopy region
            if self._clip_leaf_rows:
                np.clip(flat, 0, LEAF_SHAPE[0] - 1, out=flat)
            flat *= np.int32(LEAF_SHAPE[1])
            flat += ih.astype(np.int32) & np.int32(LEAF_SHAPE[1] - 1)
            hit = np.flatnonzero(np.take(self._leaves, flat))
            best[hit] = te_outer[hit]
        # the face, pushed back by the face texture (plant jitter, holes, missing plants)
        sel, te, front = entry(w.canopy_offset_m)
        if sel.size:
            ih = (ox + oy) + te * np.take(dxy_c, sel)
            ih *= np.float32(1.0 / FACE_RES_M)
            iz = oz + te * np.take(dz_c, sel)
            iz *= np.float32(1.0 / FACE_RES_M)
            flat = iz.astype(np.int32)
            if self._clip_face_rows:
                np.clip(flat, 0, FACE_SHAPE[0] - 1, out=flat)
            flat *= np.int32(FACE_SHAPE[1])
            flat += ih.astype(np.int32) & np.int32(FACE_SHAPE[1] - 1)
            pen = np.take(self._face, flat).astype(np.float32)
            pen *= np.float32(FACE_STEP_M)
            speed = np.where(front, np.abs(np.take(dx_c, sel)), np.abs(np.take(dyr_c, sel)))
            np.maximum(speed, np.float32(1e-4), out=speed)
            pen /= speed
            pen += te
            keep = pen < best[sel]
            best[sel[keep]] = pen[keep]
        zf[base] = best

    def _pipe(self, v: _View, zf: np.ndarray, idx: np.ndarray, yp: float) -> None:
        """One pipe: a finite cylinder with end caps.

        ``idx`` are the candidate pixels (flat indices, see :meth:`_pipe_pixels`): between the
        two silhouette lines of a cylinder 4 mm wider than the pipe. On those pixels the ray is
        intersected exactly with the pipe's cylinder and the slab 0 <= x <= rail_length (so
        the end caps are hit when a pipe is seen end-on).
        """

        w = self.world
        r = np.float32(w.pipe_radius_m)
        dzc = np.float32(v.oz - w.pipe_height_m)
        rx, ry = np.take(self._rx.reshape(-1), idx), np.take(self._ry.reshape(-1), idx)
        dz = np.take(self._rz.reshape(-1), idx)
        dx = v.c * rx - v.s * ry
        dy = v.s * rx + v.c * ry
        dyc = np.float32(v.oy - yp)
        a = dy * dy + dz * dz
        bb = dyc * dy + dzc * dz
        cc = np.float32(float(dyc) ** 2 + float(dzc) ** 2 - float(r) ** 2)
        disc = bb * bb - a * cc
        ok = disc >= 0
        sq = np.sqrt(np.maximum(disc, np.float32(0.0)))
        ivx = np.float32(1.0) / dx
        tx0 = np.float32(-v.ox) * ivx
        tx1 = np.float32(w.rail_length_m - v.ox) * ivx
        t_in = np.maximum((-bb - sq) / a, np.minimum(tx0, tx1))
        t_out = np.minimum((-bb + sq) / a, np.maximum(tx0, tx1))
        hit = ok & (t_in <= t_out) & (t_in > 0)
        hi = idx[hit]
        zf[hi] = np.minimum(zf[hi], t_in[hit])

    def _pipe_pixels(
        self,
        v: _View,
        yp: float,
        r0: int,
        r1: int,
        c0: int,
        c1: int,
        xa: float,
        xb: float,
        hull: float,
    ) -> np.ndarray:
        """Flat indices (sorted) of the pixels that may see anything within ``hull`` (m) of the
        pipe axis at y = yp: row by row, between the two silhouette lines of that cylinder,
        inside the window (r0, r1, c0, c1) of its visible part x = xa..xb (world, m)."""

        cam = self.camera
        w = self.world
        width = cam.width
        rr = hull
        dyw, dzw = yp - v.oy, w.pipe_height_m - v.oz
        dist = math.hypot(dyw, dzw)
        lines = []
        if dist > rr * 1.01:
            base = math.atan2(dzw, dyw)
            half = math.asin(rr / dist)
            reach = math.sqrt(dist * dist - rr * rr)
            c, s = float(v.c), float(v.s)
            for sgn in (-1.0, 1.0):
                ty = v.oy + reach * math.cos(base + sgn * half)
                tz = v.oz + reach * math.sin(base + sgn * half)
                pts = []
                for xw in (xa, xb):
                    ddx, ddy = xw - v.pose.x, ty - v.pose.y
                    pts.append([c * ddx + s * ddy, -s * ddx + c * ddy, tz])
                u, vv, zc = self._project(np.array(pts))
                if np.any(zc <= 0) or abs(vv[1] - vv[0]) < 1e-6:
                    lines = []
                    break
                lines.append((float(u[0]), float(vv[0]), (u[1] - u[0]) / (vv[1] - vv[0])))
        rows = np.arange(r0, r1)
        if len(lines) == 2:
            ua = lines[0][0] + (rows - lines[0][1]) * lines[0][2]
            ub = lines[1][0] + (rows - lines[1][1]) * lines[1][2]
            lo = np.clip(np.floor(np.minimum(ua, ub)).astype(np.int64) - 1, c0, c1)
            hi = np.clip(np.ceil(np.maximum(ua, ub)).astype(np.int64) + 2, c0, c1)
        else:  # degenerate view: the whole bounding box
            lo = np.full(rows.shape, c0, dtype=np.int64)
            hi = np.full(rows.shape, c1, dtype=np.int64)
        counts = np.maximum(hi - lo, 0)
        total = int(counts.sum())
        if total == 0:
            return np.empty(0, dtype=np.int64)
        starts = rows * width + lo - (np.cumsum(counts) - counts)
        return np.repeat(starts, counts) + np.arange(total)

    def _rail_leaves(
        self, v: _View, zf: np.ndarray, idx: np.ndarray, yp: float, pipe_id: int
    ) -> None:
        """Leaves lying on a pipe: flat patches just above its top, wider than the pipe.

        ``idx``: candidate pixels within 0.07 m of the pipe axis (see :meth:`_pipe_pixels`)."""

        w = self.world
        lx = np.take(self._rl_x.reshape(-1), idx)
        ly = np.take(self._rl_y.reshape(-1), idx)
        g = np.float32(v.pose.x) + v.c * lx
        g -= v.s * ly
        g *= np.float32(1.0 / RAIL_RES_M)
        cell = g.astype(np.int32)
        cell &= np.int32(RAIL_LEN - 1)
        half_width = np.take(self._rail_tex[pipe_id], cell)
        some = np.flatnonzero(half_width > 0)  # a leaf lies on this stretch of pipe
        if some.size == 0:
            return
        g, half_width, lx, ly, idx = g[some], half_width[some], lx[some], ly[some], idx[some]
        off = np.abs(np.float32(v.pose.y - yp) + v.s * lx + v.c * ly)
        t = np.take(self._t_rail_leaf.reshape(-1), idx)
        leaf = (off < half_width) & np.isfinite(t)
        leaf &= (g >= 0) & (g * np.float32(RAIL_RES_M) < w.rail_length_m)
        hi = idx[leaf]
        zf[hi] = np.minimum(zf[hi], t[leaf])

    def _pipe_window(
        self, pose: Pose2D, yp: float
    ) -> tuple[int, int, int, int, float, float] | None:
        """Rows/columns (r0, r1, c0, c1) that can see the pipe at y = yp, and its x range.

        Returns None when no part of the pipe is in view; the x range (xa, xb) (m, world) is
        the part of the pipe in front of the camera.

        The pipe's axis is clipped to optical depths 0.2..10.5 m; the window is the bounding box
        of the projected box around the clipped axis (half-size 0.07 m, so leaves on the pipe
        are inside it too).
        """

        w = self.world
        cam = self.camera
        cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
        zp = w.pipe_height_m
        ex = np.array([0.0, w.rail_length_m]) - pose.x
        ey = yp - pose.y
        robot = np.column_stack([cy * ex + sy * ey, -sy * ex + cy * ey, [zp, zp]])
        _, _, zs = self._project(robot)
        za, zb = float(zs[0]), float(zs[1])
        z_near, z_far = 0.2, 10.5
        lo, hi = 0.0, 1.0
        dz = zb - za
        if abs(dz) < 1e-12:
            if not z_near <= za <= z_far:
                return None
        else:
            s1, s2 = (z_near - za) / dz, (z_far - za) / dz
            lo, hi = max(lo, min(s1, s2)), min(hi, max(s1, s2))
            if lo >= hi:
                return None
        seg = robot[0] + np.array([[lo], [hi]]) * (robot[1] - robot[0])
        rr = _PIPE_HULL_M
        offsets = np.array([[0.0, oy, oz] for oy in (-rr, rr) for oz in (-rr, rr)])
        corners = (seg[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
        u, v, zc = self._project(corners)
        if np.any(zc <= 0):
            return 0, cam.height, 0, cam.width, lo * w.rail_length_m, hi * w.rail_length_m
        c0 = max(int(math.floor(u.min())) - 2, 0)
        c1 = min(int(math.ceil(u.max())) + 3, cam.width)
        r0 = max(int(math.floor(v.min())) - 2, 0)
        r1 = min(int(math.ceil(v.max())) + 3, cam.height)
        if c0 >= c1 or r0 >= r1:
            return None
        return r0, r1, c0, c1, lo * w.rail_length_m, hi * w.rail_length_m

    # -- images ----------------------------------------------------------------------------
    def render_clean(self, pose: Pose2D, max_range_m: float = 10.0) -> np.ndarray:
        """Noise-free depth (uint16 mm, (H, W)); 0 where nothing is hit or out of range."""

        z = self.depth_m(pose)
        valid = (z >= MIN_DEPTH_M) & (z <= max_range_m)
        mm = np.rint(np.where(valid, z, 0.0) * np.float32(1000.0))
        return mm.astype(np.uint16)

    def render(
        self,
        pose: Pose2D,
        condition: str = "night",
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """A realistic depth frame (uint16 mm, (H, W), 0 = invalid) of the world from ``pose``.

        ``rng`` drives the noise; None means ``np.random.default_rng(0)`` (repeatable).
        """

        cond = condition_named(condition)
        if rng is None:
            rng = np.random.default_rng(0)
        h, w = self.camera.height, self.camera.width
        fx = float(self.camera.intrinsics.fx)
        table = self._noise
        o1, o2 = (int(v) for v in rng.integers(0, table.size - self._n, size=2))
        blobs = None
        if cond.blob_dropout > 0.0:
            small = rng.random((max(h // 16, 2), max(w // 16, 2)), dtype=np.float32)
            keep = (small > np.quantile(small, cond.blob_dropout)).astype(np.uint8) * 255
            blobs = cv2.resize(keep, (w, h), interpolation=cv2.INTER_LINEAR) > 127
        drop = self._keep_table(cond.dropout) if cond.dropout > 0.0 else None
        k = np.float32(1000.0 * cond.subpixel / (fx * BASELINE_M))
        fxb = np.float32(fx * BASELINE_M)
        out = np.empty((h, w), dtype=np.uint16)

        def sensor(r0: int, r1: int, z: np.ndarray) -> None:
            n0, n1 = r0 * w, r1 * w
            valid = z >= np.float32(MIN_DEPTH_M)
            valid &= z <= np.float32(cond.max_range_m)
            # stereo occlusion: pixel u is hidden from the right imager when some u' > u has
            # disparity d(u') - d(u) >= u' - u, i.e. d(u') - u' >= d(u) - u (a nearer object
            # just to its right); a running maximum from the right finds it for every pixel
            key = fxb / z  # 0 where nothing is hit; objects too near still occlude
            key -= self._cols
            right_max = np.maximum.accumulate(key[:, ::-1], axis=1)[:, ::-1]
            key += np.float32(0.5)
            valid[:, :-1] &= right_max[:, 1:] < key[:, :-1]
            if drop is not None:
                valid &= drop[o2 + n0 : o2 + n1].reshape(r1 - r0, w)
            if blobs is not None:
                valid &= blobs[r0:r1]
            # z + sigma(z) * N(0, 1), sigma = z^2 * subpixel / (fx * baseline), in millimetres
            zn = np.where(valid, z, np.float32(0.0))
            noise = zn * zn
            noise *= k
            noise *= table[o1 + n0 : o1 + n1].reshape(r1 - r0, w)
            zn *= np.float32(1000.0)
            zn += noise
            np.rint(zn, out=zn)  # z <= 10 m and 5 sigma < 2 m there: always within 0..65535
            out[r0:r1] = zn

        self._trace(pose, sensor)
        return out


def colour_preview(depth_mm: np.ndarray, near_m: float = 0.3, far_m: float = 5.0) -> np.ndarray:
    """A colour-mapped 8-bit BGR picture of a depth image: near red, far blue, invalid black.

    Depth is mapped on a log scale between ``near_m`` and ``far_m`` so that the pipes near the
    camera and the rows far away are both readable.
    """

    z = np.maximum(depth_mm.astype(np.float32) / 1000.0, 1e-3)
    scale = (np.log(z) - math.log(near_m)) / (math.log(far_m) - math.log(near_m))
    level = (255.0 * (1.0 - np.clip(scale, 0.0, 1.0))).astype(np.uint8)
    img = cv2.applyColorMap(level, cv2.COLORMAP_TURBO)
    img[depth_mm == 0] = 0
    return img
