"""What grows and falls in the simulated greenhouse, as the depth renderer traces it: the crop
canopy between the working paths (a ragged face, holes, missing plants, leaves hanging into the
path) and fallen leaves on the floor and on the pipes.

:class:`Vegetation` is a part of :class:`~gh_bt.sim.render.DepthRenderer` (its per-camera tables
and scratch buffers are the renderer's); the textures come from :mod:`gh_bt.sim.texture`.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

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
)

__all__ = ["FLOOR_LEAF_RANGE_M", "RAIL_LEAF_LIFT_M", "Vegetation"]

FLOOR_LEAF_RANGE_M = 3.0  # fallen leaves are drawn only this close (invisible beyond)
RAIL_LEAF_LIFT_M = 0.004


class Vegetation:
    """The canopy and the leaves, traced for :class:`~gh_bt.sim.render.DepthRenderer`.

    ``v`` in every method is the renderer's per-frame view of one pose (heading, camera origin).
    """

    # the renderer's state these methods read (set in DepthRenderer.__init__)
    world: Any
    camera: Any

    def _floor_leaf_mask(self, v: Any) -> None:
        """Fill ``self._fl_leaf`` (uint8 0/1, rows from ``_fl_row0``) with the floor texture
        seen through each pixel, for this pose.

        The pixel -> texture-cell map of a plane is a homography, so one
        ``cv2.warpPerspective`` (nearest cell) samples the texture for every pixel. The texture
        is periodic (1024 cells, 10.24 m) and held as 2 x 2 periods; the periods are placed so
        that the camera lies in the middle one, so leaves exist at least 5.12 m around the
        camera along x and y (they are invisible in the noise well before that, see
        ``FLOOR_LEAF_RANGE_M``).
        """

        r0 = self._fl_row0
        h, w = self.camera.height, self.camera.width
        if r0 >= h:
            return
        c, s = float(v.c), float(v.s)
        px, py = float(v.pose.x), float(v.pose.y)
        world = np.array([[c, -s, px], [s, c, py], [0.0, 0.0, 1.0]])
        inv = 1.0 / FLOOR_RES_M
        rows, cols = FLOOR_SHAPE
        off_x = math.floor(v.ox * inv / cols - 0.5) * cols  # camera at 512..1536 of 2048
        off_y = math.floor(v.oy * inv / rows - 0.5) * rows
        # -0.5: nearest-cell sampling of (coordinate - 0.5) is the floor of the coordinate
        tex = np.array([[inv, 0.0, -off_x - 0.5], [0.0, inv, -off_y - 0.5], [0.0, 0.0, 1.0]])
        if self._fl_xy is None:
            shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, float(r0)], [0.0, 0.0, 1.0]])  # row 0
            m = tex @ world @ self._fl_homography @ shift
            cv2.warpPerspective(
                self._floor_tex,
                m,
                (w, h - r0),
                dst=self._fl_leaf[r0:],
                flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
        else:  # a camera with distortion: the same cells through the per-pixel rays
            m = tex @ world
            lx, ly = self._fl_xy[0][r0:], self._fl_xy[1][r0:]
            mx = (m[0, 0] * lx + m[0, 1] * ly + m[0, 2]).astype(np.float32)
            my = (m[1, 0] * lx + m[1, 1] * ly + m[1, 2]).astype(np.float32)
            cv2.remap(self._floor_tex, mx, my, cv2.INTER_NEAREST, dst=self._fl_leaf[r0:],
                      borderMode=cv2.BORDER_CONSTANT, borderValue=0)  # fmt: skip
        # the aisle (world x < edge_x) is kept clean: a half-plane of the image, linear in the
        # homogeneous coordinates; its weight (row 2) is negative on every ray that goes down
        line = (world @ self._fl_homography)[0] - self.world.edge_x_m * self._fl_homography[2]
        self._fl_line = (
            (line[0] * np.arange(w)).astype(np.float32)[None, :],
            (line[1] * np.arange(h) + line[2]).astype(np.float32)[:, None],
        )

    def _floor_leaves(self, r0: int, r1: int, z: np.ndarray) -> None:
        """Fallen leaves: 1.5 cm above the floor where the floor texture has one (not in the
        aisle, which is kept clean). Rows r0..r1 (all at or below ``_fl_row0``)."""

        n = r1 - r0
        lin, mask = self._buf["t1"][:n], self._mask[:n]
        cu, cv = self._fl_line
        np.add(cu, cv[r0:r1], out=lin)
        np.less_equal(lin, np.float32(0.0), out=mask)  # not in the aisle
        mask &= self._fl_leaf[r0:r1].view(bool)
        np.minimum(z, self._t_floor_leaf[r0:r1], out=z, where=mask)

    def _canopy(
        self,
        v: Any,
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

        Computed densely over the block with branch-free array operations (most pixels see
        some canopy, and gathering a subset costs more than it saves); only the rays that
        enter the canopy before ``t_hi`` (the x range's far end, the canopy top, ``z``) are
        written back. Rays parallel to a boundary give inf or NaN, which ``np.fmin`` skips.
        """

        w = self.world
        n = z.shape[0]
        sign = np.float32(w.side_sign)
        pitch = np.float32(w.rail_pitch_m)
        b = {k: a[:n] for k, a in self._cbuf.items()}
        ox, oy, oz = v.ox, v.oy, v.oz
        # the ray inside the x range [edge, wall]: t_lo..t_hi, also below the canopy top and
        # before what it already hits (floor, wall, leaves on the floor)
        ta, tb, t_hi = b["ta"], b["tb"], b["hi"]
        np.multiply(inv_dx, np.float32(w.edge_x_m - ox), out=ta)
        np.multiply(inv_dx, np.float32(w.wall_x_m - ox), out=tb)
        inside = w.edge_x_m <= ox <= w.wall_x_m
        t_lo: np.ndarray | np.float32
        if inside:  # the camera is in the x range: every ray starts in it, leaves it once
            t_lo = np.float32(0.0)
            np.fmax(ta, tb, out=t_hi)
        elif ox < w.edge_x_m:  # in the aisle: rays going +x enter at the edge, leave at the wall
            t_lo = np.fmax(ta, np.float32(0.0), out=b["lo"])
            np.copyto(t_hi, tb)
        else:
            t_lo = np.fmax(np.fmin(ta, tb, out=b["lo"]), np.float32(0.0), out=b["lo"])
            np.fmax(ta, tb, out=t_hi)
        np.fmin(t_hi, self._t_canopy_top[rows], out=t_hi)
        np.fmin(t_hi, z, out=t_hi)
        # lateral position (along the rail index direction) where the ray enters the x range,
        # and its offset dd from the nearest rail centreline (one number from inside)
        dyr = dy if sign > 0 else np.negative(dy, out=ta)
        iv, wi, front = b["iv"], b["wi"], self._cmask[:n]
        dd: np.ndarray | np.float32
        ad: np.ndarray | np.float32
        if inside:
            d0 = float(oy) * float(sign)
            d0 -= min(max(round(d0 / float(pitch)), 0), w.rails - 1) * float(pitch)
            dd, ad = np.float32(d0), np.float32(abs(d0))
        else:
            dd, tmp = b["dd"], b["tmp"]
            np.multiply(t_lo, dyr, out=dd)
            dd += np.float32(oy) * sign
            np.multiply(dd, np.float32(1.0) / pitch, out=tmp)
            np.rint(tmp, out=tmp)
            np.clip(tmp, 0, w.rails - 1, out=tmp)
            tmp *= pitch
            dd -= tmp
            ad = np.abs(dd, out=tmp)
        # a ray inside a path at t_lo leaves it sideways through |dd| = off at
        # t_lo + off / |dyr| - dd / dyr
        np.divide(np.float32(1.0), dyr, out=iv)
        np.abs(iv, out=wi)
        ddiv = np.multiply(dd, iv, out=b["dd"])  # dd / dyr
        front_all: list[bool] = [False]  # the camera itself is in the layer (from inside)

        def entry(off: float, out: np.ndarray) -> None:
            """Optical depth at which each ray enters the layer ``off`` from the rail
            centreline (``front``: the rays that enter it through ``x = edge``)."""

            if inside:
                front_all[0] = bool(ad >= off)
                if front_all[0]:
                    out.fill(0.0)
                else:
                    np.multiply(wi, np.float32(off), out=out)
                    np.subtract(out, ddiv, out=out)
                return
            np.multiply(wi, np.float32(off), out=out)
            np.subtract(out, ddiv, out=out)
            np.add(out, t_lo, out=out)
            np.greater_equal(ad, np.float32(off), out=front)
            np.copyto(out, t_lo, where=front)

        te, i1, i2, tf = b["te"], self._ibuf[0][:n], self._ibuf[1][:n], b["tf"]
        u8 = self._u8buf[:n]
        along = b["along"]  # d(x + y)/dt in face cells: position along the face
        np.add(dx, dy, out=along)
        along *= np.float32(1.0 / FACE_RES_M)
        along0 = np.float32((ox + oy) / FACE_RES_M)

        def lookup(t: np.ndarray, res: float, dz_cells: np.ndarray, shape: tuple[int, int],
                   clip: bool, texture: np.ndarray) -> None:  # fmt: skip
            """Texture ``texture`` (flat uint8, ``shape``, cells of ``res`` m) at the point
            (x + y, z) reached at ``t``, into ``u8``."""

            k = np.float32(FACE_RES_M / res)
            np.multiply(t, along, out=tf)
            np.add(tf, along0, out=tf)
            if k != 1.0:
                np.multiply(tf, k, out=tf)
            np.copyto(i1, tf, casting="unsafe")  # toward zero, like the texture's wrap
            np.bitwise_and(i1, np.int32(shape[1] - 1), out=i1)
            np.multiply(t, dz_cells, out=tf)
            np.add(tf, np.float32(oz / res), out=tf)
            np.copyto(i2, tf, casting="unsafe")
            if clip:
                np.clip(i2, 0, shape[0] - 1, out=i2)
            np.multiply(i2, np.int32(shape[1]), out=i2)
            np.add(i2, i1, out=i2)
            # rows out of range (only rays that miss the canopy: any row will do) wrap around
            np.take(texture, i2, out=u8, mode="wrap")

        # the rays that enter the outermost layer (hanging leaves, or the face when there are
        # none) before t_hi: only these change; the lookups below are clamped to t_hi, which
        # changes nothing for them and keeps the other rays' texture reads near theirs
        leaves = w.leaf_density > 0.0 and w.leaf_reach_m > 0.0
        entry(w.canopy_offset_m - (w.leaf_reach_m if leaves else 0.0), te)
        enters = np.less(te, t_hi, out=self._cbase[:n])
        if leaves:  # one layer ``leaf_reach_m`` in front of the face, where the texture has a leaf
            np.fmin(te, t_hi, out=te)
            lookup(te, LEAF_RES_M, self._dz_leaf[rows], LEAF_SHAPE, self._clip_leaf_rows,
                   self._leaves)  # fmt: skip
            np.divide(te, u8, out=tf)  # te where there is a leaf, inf (or NaN) where not
            np.fmin(t_hi, tf, out=t_hi)
            entry(w.canopy_offset_m, te)
        # the face, pushed back by the face texture (plant jitter, holes, missing plants):
        # FACE_STEP_M per step, along the ray: / |dx| through the front, / |dyr| sideways
        np.fmin(te, t_hi, out=te)
        lookup(te, FACE_RES_M, self._dz_face[rows], FACE_SHAPE, self._clip_face_rows,
               self._face)  # fmt: skip
        if inside and front_all[0]:
            np.abs(inv_dx, out=wi)
        elif not inside:
            speed = b["ta"] if dyr is not b["ta"] else b["tb"]
            np.abs(inv_dx, out=speed)
            np.copyto(wi, speed, where=front)
        np.fmin(wi, np.float32(1e4), out=wi)  # 1 / max(speed, 1e-4)
        wi *= np.float32(FACE_STEP_M)
        np.multiply(u8, wi, out=tf)
        tf += te
        np.fmin(t_hi, tf, out=t_hi)
        np.copyto(z, t_hi, where=enters)

    def _rail_leaves(self, v: Any, zf: np.ndarray, idx: np.ndarray, pipe: np.ndarray) -> None:
        """Leaves lying on a pipe: flat patches just above its top, wider than the pipe.

        ``idx``: candidate pixels, ``pipe``: the pipe of each (see :meth:`_pipe_candidates`)."""

        w = self.world
        rx, ry, rz = self._rays_at(idx)
        with np.errstate(divide="ignore"):
            t = np.float32(w.pipe_top_m + RAIL_LEAF_LIFT_M - self._m[2]) / rz  # to the patch
        lx = np.float32(self._m[0]) + t * rx
        ly = np.float32(self._m[1]) + t * ry
        g = np.float32(v.pose.x) + v.c * lx
        g -= v.s * ly
        g *= np.float32(1.0 / RAIL_RES_M)
        cell = g.astype(np.int32)
        cell &= np.int32(RAIL_LEN - 1)
        cell += pipe.astype(np.int32) * np.int32(RAIL_LEN)
        half_width = np.take(self._rail_tex.reshape(-1), cell)
        some = np.flatnonzero(half_width > 0)  # a leaf lies on this stretch of pipe
        if some.size == 0:
            return
        g, half_width, lx, ly, t = g[some], half_width[some], lx[some], ly[some], t[some]
        idx, pipe = idx[some], pipe[some]
        dyp = np.take((np.float32(v.pose.y) - self._pipe_y).astype(np.float32), pipe)
        off = np.abs(dyp + v.s * lx + v.c * ly)
        leaf = (off < half_width) & (t > 0) & np.isfinite(t)
        leaf &= (g >= 0) & (g * np.float32(RAIL_RES_M) < w.rail_length_m)
        hi = np.flatnonzero(leaf)
        np.minimum.at(zf, idx[hi], t[hi])
