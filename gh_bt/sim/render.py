"""Depth images of the simulated greenhouse by vectorised ray casting.

The scene is analytic: the floor plane, the steel pipes (finite cylinders with end caps), the
end wall, the crop canopy between working paths (with a ragged face, holes, missing plants and
leaves hanging into the path) and fallen leaves on the floor and on the pipes. Every pixel's ray
comes from ``CameraModel.robot_rays`` (unit optical z), so the ray parameter of a hit *is* the
optical depth z that a RealSense z16 pixel holds. What the D435 makes of that depth (noise,
stereo occlusion, dropout, range limits) is the sensor model of :mod:`gh_bt.sim.depth_sensor`.

Speed: the rays, the floor depth and other per-camera quantities are computed once per
renderer. Per frame, in blocks of rows, the work is float32 array operations over every pixel
without masks or gathers of pixel subsets (numpy pays more for a gather, a boolean index or a
masked operation on a ragged mask than for several plain operations), plus: one
``cv2.warpPerspective`` for the floor texture (a plane seen through a pinhole is a
homography), one pass over the candidate pixels of all pipes together
(``gh_bt.sim.pipe_pixels``), and a windowed maximum by doubling for the stereo occlusion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.sim import render_kernel
from gh_bt.sim.depth_sensor import DepthSensor, noise_table
from gh_bt.sim.pipe_pixels import (
    PipeView,
    expand_spans,
    silhouette_lines,
    strip_lines,
    window_spans,
)
from gh_bt.sim.pose import Pose2D
from gh_bt.sim.stereo import StereoEffects
from gh_bt.sim.texture import (
    FACE_RES_M,
    FACE_SHAPE,
    FACE_STEP_M,
    LEAF_RES_M,
    LEAF_SHAPE,
    RAIL_RES_M,
    make_textures,
)
from gh_bt.sim.vegetation import FLOOR_LEAF_RANGE_M, RAIL_LEAF_LIFT_M, Vegetation
from gh_bt.sim.world import World

_FLOOR_LEAF_HEIGHT_M = 0.015
_RAIL_LEAF_HALF_WIDTH_M = 0.06
_PIPE_HULL_M = 0.07  # radius around a pipe axis that holds the pipe and leaves on it
_BLOCK_PIXELS = 100_000  # pixels per block of rows: keeps the temporaries in the CPU cache


@dataclass(frozen=True)
class _View:
    """Per-frame quantities of one pose: heading and camera origin (world, m)."""

    pose: Pose2D
    c: np.float32
    s: np.float32
    ox: float
    oy: float
    oz: float


class DepthRenderer(Vegetation, StereoEffects, DepthSensor):
    """Renders depth frames of ``world`` seen by ``camera`` from robot poses.

    Args:
        world: the greenhouse.
        camera: intrinsics and mount. The simulated camera has no distortion: the image is
            rendered through the camera's undistorted rays and pinhole projection.

        kernel: use the compiled per-pixel loops of :mod:`gh_bt.sim.render_kernel` where numba
            is installed (the same frames to the bit, several times faster); False: the numpy
            path, the reference.

    The numpy path works in blocks of rows so that every temporary array stays in the CPU
    cache. A renderer keeps scratch buffers between frames: use one renderer per thread.
    """

    def __init__(self, world: World, camera: CameraModel, kernel: bool = True) -> None:
        self.world = world
        self.camera = camera
        self.kernel = bool(kernel) and render_kernel.AVAILABLE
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

        def plane_points(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            tt = np.where(np.isfinite(t), t, np.float32(0.0))
            return np.float32(m.x) + tt * self._rx, np.float32(m.y) + tt * self._ry

        near_rows = np.nonzero(np.any(self._t_floor_leaf < FLOOR_LEAF_RANGE_M, axis=1))[0]
        self._fl_row0 = int(near_rows[0]) if near_rows.size else camera.height
        h, w = camera.height, camera.width
        self._cols = np.arange(w, dtype=np.float32)[None, :]
        self._block = max(8, _BLOCK_PIXELS // w)
        self._n = h * w
        self._noise = noise_table(max(1 << 21, 3 * self._n))
        tex = make_textures(world)
        self._face = np.ascontiguousarray(tex.face, dtype=np.uint8).reshape(-1)
        self._leaves = np.ascontiguousarray(tex.leaves, dtype=np.uint8).reshape(-1)
        self._dz_face = rz * np.float32(1.0 / FACE_RES_M)
        self._dz_leaf = rz * np.float32(1.0 / LEAF_RES_M)
        self._floor_tex = np.tile(tex.floor.astype(np.uint8), (2, 2))  # see _floor_leaf_mask
        self._fl_on = world.floor_leaf_density > 0.0
        self._fl_homography = self._plane_homography(_FLOOR_LEAF_HEIGHT_M)
        self._ray_coeffs: list[tuple[np.float32, np.float32, np.float32]] | None = None
        if not camera.intrinsics.has_distortion:  # ray = coefficients . (u, v, 1)
            k_inv = np.linalg.inv(self._camera_matrix())
            lin = np.asarray(self._mount_r, dtype=np.float64) @ k_inv
            self._ray_coeffs = [(np.float32(a), np.float32(b), np.float32(c)) for a, b, c in lin]
        self._ray_table = (
            None if self._ray_coeffs is None else np.array(self._ray_coeffs, dtype=np.float32)
        )
        self._fl_xy: tuple[np.ndarray, np.ndarray] | None = None
        if camera.intrinsics.has_distortion:  # rays are not a homography of the pixels
            self._fl_xy = plane_points(self._t_floor_leaf)
        self._fl_leaf = np.zeros((h, w), dtype=np.uint8)
        self._fl_line: tuple[np.ndarray, np.ndarray] = (self._cols, np.zeros((h, 1), np.float32))
        self._rail_tex = np.ascontiguousarray(tex.rail, dtype=np.float32)
        self._pipe_y = np.array(world.all_pipe_centres_y(), dtype=np.float64)
        self._clip_leaf_rows = world.canopy_height_m >= (LEAF_SHAPE[0] - 1) * LEAF_RES_M
        self._clip_face_rows = world.canopy_height_m >= (FACE_SHAPE[0] - 1) * FACE_RES_M
        shape = (self._block, w)
        names = ("dx", "dy", "inv", "t1", "a", "b", "c")
        self._buf = {k: np.empty(shape, np.float32) for k in names}
        self._mask = np.empty(shape, dtype=bool)
        self._mask2 = np.empty(shape, dtype=bool)
        cnames = ("ta", "tb", "lo", "hi", "dd", "tmp", "iv", "wi", "te", "tf", "along")
        self._cbuf = {k: np.empty(shape, np.float32) for k in cnames}
        self._cmask = np.empty(shape, dtype=bool)
        self._cbase = np.empty(shape, dtype=bool)
        self._ibuf = (np.empty(shape, np.int32), np.empty(shape, np.int32))
        self._u8buf = np.empty(shape, np.uint8)
        self._blob = np.ones((h, w), dtype=np.uint8)
        self._no_keep = np.ones(self._n, dtype=bool)  # the compiled loops' "no dropout"
        self._no_blobs = np.ones((h, w), dtype=bool)
        self._mask3 = np.empty(shape, dtype=bool)
        self._pad = 128  # columns of -inf right of each row for the occlusion windows
        self._key = np.full((self._block, w + self._pad), -np.inf, dtype=np.float32)
        self._key_b = np.empty_like(self._key)
        self._key_c = np.empty_like(self._key)

    def _camera_matrix(self) -> np.ndarray:
        """The pinhole camera matrix (px)."""

        k = self.camera.intrinsics
        return np.array([[k.fx, 0.0, k.ppx], [0.0, k.fy, k.ppy], [0.0, 0.0, 1.0]])

    def _plane_homography(self, height: float) -> np.ndarray:
        """3x3 map from pixel (u, v, 1) to the homogeneous robot-frame point (X, Y, 1) where
        the pixel's ray meets the plane z = ``height`` (m); the weight is the ray's z, < 0 on
        rays that go down."""

        k_inv = np.linalg.inv(self._camera_matrix())
        mx, my, mz = self._m
        dz = height - mz
        plane = np.array([[dz, 0.0, mx], [0.0, dz, my], [0.0, 0.0, 1.0]])
        return plane @ np.asarray(self._mount_r, dtype=np.float64) @ k_inv

    # -- geometry --------------------------------------------------------------------------
    def depth_m(self, pose: Pose2D) -> np.ndarray:
        """Noise-free optical depth (m) per pixel, float32 (H, W); ``inf`` where nothing is hit."""

        if self.kernel:
            z = self._trace_kernel(pose)
            if z is not None:
                return z
        return self._trace(pose, None)

    def _view(self, pose: Pose2D) -> _View:
        mx, my, mz = self._m
        ox, oy = pose.to_world(mx, my)
        return _View(
            pose, np.float32(math.cos(pose.yaw)), np.float32(math.sin(pose.yaw)), ox, oy, mz
        )

    def _trace_kernel(self, pose: Pose2D) -> np.ndarray | None:
        """:meth:`_trace`'s depth by the compiled loops: ``scene_depth`` for the floor, wall,
        fallen leaves and canopy, ``pipe_hits`` for the pipes and their leaves in their
        windows (in numpy for a camera whose rays are not linear in the pixel); None where a
        depth came out NaN (the numpy path's NaN rules then decide)."""

        view = self._view(pose)
        if self._ray_table is None:  # rays not linear in the pixel: the pipes in numpy
            pipes = self._pipe_candidates(view)
        else:
            wins, leaf_wins = self._pipe_windows(view)
        h, wd = self.camera.height, self.camera.width
        z = np.empty((h, wd), dtype=np.float32)
        fp, ip = self._kernel_params(view)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self._fl_on:
                self._floor_leaf_mask(view)
            cu, cv = self._fl_line
            nans = render_kernel.loops().scene_depth(
                z, self._rx, self._ry, self._t_floor, self._t_wall_top, self._t_canopy_top,
                self._fl_row0, self._fl_on, self._fl_leaf, cu[0], cv[:, 0], self._t_floor_leaf,
                self._dz_leaf, self._dz_face, self._leaves, self._face, fp, ip,
            )  # fmt: skip
            if nans:
                return None
            if self._ray_table is not None:
                if wins.size or leaf_wins.size:
                    self._kernel_pipes(view, z, wins, leaf_wins)
                return z
            zf = z.reshape(-1)
            idx, pipe, leaf_idx, leaf_pipe = pipes
            if idx.size:
                self._pipes(view, zf, idx, pipe)
            if leaf_idx.size:
                self._rail_leaves(view, zf, leaf_idx, leaf_pipe)
        return z

    def _kernel_pipes(
        self, v: _View, z: np.ndarray, wins: np.ndarray, leaf_wins: np.ndarray
    ) -> None:
        """:meth:`_pipes` and :meth:`_rail_leaves` in their windows by the compiled
        ``pipe_hits``."""

        w = self.world
        f32 = np.float32
        dzc, r = f32(v.oz - w.pipe_height_m), f32(w.pipe_radius_m)
        fpp = np.array(
            [v.c, v.s, dzc, dzc * dzc - r * r, f32(-v.ox), f32(w.rail_length_m - v.ox)],
            dtype=np.float32,
        )
        dyc = (np.float32(v.oy) - self._pipe_y).astype(np.float32)
        dyp = (np.float32(v.pose.y) - self._pipe_y).astype(np.float32)
        mx, my, mz = self._m
        lp = np.array(
            [v.c, v.s, f32(w.pipe_top_m + RAIL_LEAF_LIFT_M - mz), f32(mx), f32(my),
             f32(v.pose.x), f32(1.0 / RAIL_RES_M), f32(RAIL_RES_M), f32(w.rail_length_m)],
            dtype=np.float32,
        )  # fmt: skip
        render_kernel.loops().pipe_hits(
            z, self._ray_table, wins, dyc, fpp, leaf_wins, dyp, self._rail_tex, lp
        )

    def _kernel_params(self, v: _View) -> tuple[np.ndarray, np.ndarray]:
        """The scalars of the compiled ``scene_depth``, rounded as the numpy path's."""

        w = self.world
        f32 = np.float32
        sign, pitch = f32(w.side_sign), f32(w.rail_pitch_m)
        ox, oy, oz = v.ox, v.oy, v.oz
        inside = w.edge_x_m <= ox <= w.wall_x_m
        mode = 0 if inside else (1 if ox < w.edge_x_m else 2)
        d0 = 0.0
        if inside:
            d0 = float(oy) * float(sign)
            d0 -= min(max(round(d0 / float(pitch)), 0), w.rails - 1) * float(pitch)
        leaves = w.leaf_density > 0.0 and w.leaf_reach_m > 0.0
        off_leaf = w.canopy_offset_m - (w.leaf_reach_m if leaves else 0.0)
        fp = np.array(
            [
                v.c, v.s, f32(w.wall_x_m - ox), f32(w.edge_x_m - ox), sign, pitch,
                f32(1.0) / pitch, f32(oy) * sign, f32(d0), f32(abs(d0)), f32(off_leaf),
                f32(w.canopy_offset_m), f32((ox + oy) / FACE_RES_M), f32(FACE_RES_M / LEAF_RES_M),
                f32(FACE_RES_M / FACE_RES_M), f32(oz / LEAF_RES_M), f32(oz / FACE_RES_M),
                f32(FACE_STEP_M), f32(1.0 / FACE_RES_M),
            ],
            dtype=np.float32,
        )  # fmt: skip
        ip = np.array(
            [
                mode, w.rails, int(leaves), LEAF_SHAPE[0], LEAF_SHAPE[1],
                int(self._clip_leaf_rows), FACE_SHAPE[0], FACE_SHAPE[1],
                int(self._clip_face_rows),
            ],
            dtype=np.int64,
        )  # fmt: skip
        return fp, ip

    def _trace(
        self, pose: Pose2D, sink: Callable[[int, int, np.ndarray], None] | None
    ) -> np.ndarray:
        """Depth of every pixel, block of rows by block; ``sink(r0, r1, z_rows)`` after each."""

        view = self._view(pose)
        pipes = self._pipe_candidates(view)
        h, w = self.camera.height, self.camera.width
        z = np.empty((h, w), dtype=np.float32)
        zf = z.reshape(-1)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            blocks = [(r0, min(r0 + self._block, h)) for r0 in range(0, h, self._block)]
            if self._fl_on:
                self._floor_leaf_mask(view)
            for r0, r1 in blocks:
                self._depth_rows(view, r0, r1, z[r0:r1])
            idx, pipe, leaf_idx, leaf_pipe = pipes  # few pixels: one pass over the frame
            if idx.size:
                self._pipes(view, zf, idx, pipe)
            if leaf_idx.size:
                self._rail_leaves(view, zf, leaf_idx, leaf_pipe)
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
        self._end_wall(v, rows, z, inv_dx)  # and the floor
        if self._fl_on and r1 > self._fl_row0:
            a = max(r0, self._fl_row0)
            self._floor_leaves(a, r1, z[a - r0 :])
        self._canopy(v, rows, z, dx, dy, inv_dx)

    def _end_wall(self, v: _View, rows: slice, z: np.ndarray, inv_dx: np.ndarray) -> None:
        """``z`` := the nearer of the floor and the end wall (below its top, in front)."""

        n = z.shape[0]
        t, bad, tmp = self._buf["t1"][:n], self._mask[:n], self._mask2[:n]
        np.multiply(inv_dx, np.float32(self.world.wall_x_m - v.ox), out=t)
        np.less_equal(t, np.float32(0.0), out=bad)
        np.greater(t, self._t_wall_top[rows], out=tmp)
        bad |= tmp
        np.copyto(t, np.float32(np.inf), where=bad)
        np.minimum(self._t_floor[rows], t, out=z)

    def _pipe_candidates(self, v: _View) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Candidate pixels of every pipe in view, and of the leaves lying on the pipes.

        Returns flat pixel indices with the pipe (index into ``self._pipe_y``) of each: the
        pixels of the spans of :meth:`_pipe_windows`' windows.
        """

        out: list[np.ndarray] = []
        for lw in self._pipe_windows(v):
            idx, owner = expand_spans(window_spans(lw), self.camera.width)
            out += [idx, lw[owner, 11].astype(np.int32)]
        return out[0], out[1], out[2], out[3]

    def _pipe_windows(self, v: _View) -> tuple[np.ndarray, np.ndarray]:
        """The windows of every pipe in view and of the leaves lying on the pipes, with the
        lines that bound their candidate pixels: (P, 12), ``PipeView.line_windows`` and the
        pipe (index into ``self._pipe_y``).

        For the pipes, the lines are the silhouette lines of a cylinder 4 mm wider than the
        pipe; for the leaves, the edges of the strip they can lie in (half-width
        ``_RAIL_LEAF_HALF_WIDTH_M``, just above the pipe's top). Both inside the window of
        the part of the pipe at optical depth 0.2..10.5 m (see ``gh_bt.sim.pipe_pixels``).
        """

        w = self.world
        k = self.camera.intrinsics
        empty = np.empty((0, 12))
        if self._pipe_y.size == 0:
            return empty, empty
        view = PipeView(
            self._mount_t,
            self._mount_r,
            k.fx,
            k.fy,
            k.ppx,
            k.ppy,
            self.camera.width,
            self.camera.height,
            (v.pose.x, v.pose.y, v.pose.yaw),
        )
        win = view.windows(self._pipe_y, w.pipe_height_m, w.rail_length_m, _PIPE_HULL_M)
        if win.pipe.size == 0:
            return empty, empty
        yp = self._pipe_y[win.pipe]
        lines, ok = silhouette_lines(
            (v.oy, v.oz), yp, w.pipe_height_m, w.pipe_radius_m + 0.004, win.x_range
        )
        pipe = win.pipe[:, None].astype(np.float64)
        wins = np.hstack([view.line_windows(win, lines, ok), pipe])
        leaf_wins = empty
        if w.rail_leaf_density > 0.0:
            strips = strip_lines(
                yp, w.pipe_top_m + RAIL_LEAF_LIFT_M, _RAIL_LEAF_HALF_WIDTH_M, win.x_range
            )
            lw = view.line_windows(win, strips, np.ones(yp.size, dtype=bool))
            leaf_wins = np.hstack([lw, pipe])
        return wins, leaf_wins

    def _pipes(self, v: _View, zf: np.ndarray, idx: np.ndarray, pipe: np.ndarray) -> None:
        """The pipes: finite cylinders with end caps.

        ``idx`` are the candidate pixels (flat indices, see :meth:`_pipe_candidates`) and
        ``pipe`` the pipe of each. On those pixels the ray is intersected exactly with the
        pipe's cylinder and the slab 0 <= x <= rail_length (so the end caps are hit when a
        pipe is seen end-on). A pixel may be a candidate of two pipes: the nearer hit wins.
        """

        w = self.world
        r = np.float32(w.pipe_radius_m)
        dzc = np.float32(v.oz - w.pipe_height_m)
        rx, ry, dz = self._rays_at(idx)
        dx = v.c * rx - v.s * ry
        dy = v.s * rx + v.c * ry
        dyc = np.take((np.float32(v.oy) - self._pipe_y).astype(np.float32), pipe)
        a = dy * dy + dz * dz
        bb = dyc * dy + dzc * dz
        cc = dyc * dyc + (dzc * dzc - r * r)
        disc = bb * bb - a * cc
        ok = disc >= 0
        sq = np.sqrt(np.maximum(disc, np.float32(0.0)))
        ivx = np.float32(1.0) / dx
        tx0 = np.float32(-v.ox) * ivx
        tx1 = np.float32(w.rail_length_m - v.ox) * ivx
        t_in = np.maximum((-bb - sq) / a, np.minimum(tx0, tx1))
        t_out = np.minimum((-bb + sq) / a, np.maximum(tx0, tx1))
        hit = np.flatnonzero(ok & (t_in <= t_out) & (t_in > 0))
        np.minimum.at(zf, idx[hit], t_in[hit])

    def _rays_at(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Robot-frame rays (unit optical z) of the pixels ``idx`` (flat indices).

        Without distortion a ray is a linear function of the pixel's column and row, which is
        cheaper to evaluate than reading three full-image arrays at scattered places.
        """

        if self._ray_coeffs is None:
            return (
                np.take(self._rx.reshape(-1), idx),
                np.take(self._ry.reshape(-1), idx),
                np.take(self._rz.reshape(-1), idx),
            )
        row, col = np.divmod(idx, self.camera.width)
        u, vv = col.astype(np.float32), row.astype(np.float32)
        out = []
        for a, b, c in self._ray_coeffs:
            r = u * a
            r += vv * b
            r += c
            out.append(r)
        return out[0], out[1], out[2]
