"""Compiled loop of the pipe windows' sampling (:meth:`~.windows.PipeWindows.sample`).

:func:`sample` does, row by row, what the numpy path does with a dozen array operations after
the pipes' image lines are known: each row's axis depth and column, its column step, the
window's columns, the depth gather, the valid pixels, their rays in the floor frame and the
rows of :class:`~.pipe_rays.PipePixels` (:meth:`~.pipe_rays.PipePixels.from_rays`). The
columns are the numpy path's to the bit (the same double-precision operations in the same
order); the rays are formed in double precision and stored in single.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gh_bt.perception.kernel import Loops
from gh_bt.perception.pipe_rays import (
    _TUKEY,
    DX,
    DX2,
    DXDY,
    DY,
    DY2,
    DZ,
    DZ2,
    HG,
    HGDX,
    HGDY,
    HGDZ,
    INV_TK,
    INV_VAR,
    N_ROWS,
    ONE,
    SIGMA,
    Z,
)

__all__ = ["loops"]

#: ``sides`` of :func:`sample`, per pipe (left, right): the axis' optical depth numerator
#: ``cz``, the affine column ``ux0 + yn ux1`` and the slant factor
S_CZ, S_UX0, S_UX1, S_F = range(4)
#: ``fp``: ody, odz, the column step's constant, depth scale, noise coefficient, least noise,
#: noise scale, gauge
F_ODY, F_ODZ, F_STEP, F_SCALE, F_RMS, F_RMS_MIN, F_NOISE, F_GAUGE = range(8)
#: ``fw`` of :func:`sample_pair`: fx, fy, ppx, ppy, pipe height, gauge, the axis' nearest and
#: farthest point (floor-frame x, m), image rows, the window's half width (m), the largest
#: slant factor, depth scale, noise coefficient, least noise, noise scale
(
    W_FX, W_FY, W_PPX, W_PPY, W_H, W_GAUGE, W_T_NEAR, W_T_FAR, W_ROWS, W_REACH, W_SLANT_MAX,
    W_SCALE, W_RMS, W_RMS_MIN, W_NOISE,
) = range(15)  # fmt: skip
N_FW = 15


def _row_cols(v, side, yn, sides, fp, slant):  # type: ignore[no-untyped-def]
    """(column step, axis column) of row ``v``'s window on pipe ``side``, as numpy computes
    them."""

    zr = sides[side, S_CZ] / (fp[F_ODY] - yn[v] * fp[F_ODZ])
    ur = yn[v] * sides[side, S_UX1] + sides[side, S_UX0]
    cstep = sides[side, S_F] * fp[F_STEP] / zr if slant else fp[F_STEP] / zr
    return max(np.ceil(cstep), 1.0), np.rint(ur)


def sample(  # type: ignore[no-untyped-def]
    depth, rows, spans, yn, sides, kk, fp, slant, separable, xn32, rays3, mat
):
    """The window pixels' data (N_ROWS, n) float32 and the left pipe's count.

    ``rows``: the image rows the windows sample; ``spans``: (i0, i1, j0, j1), the left pipe's
    rows are ``rows[i0:i1]``, the right one's ``rows[j0:j1]``; ``yn``: each image row's
    normalised y; ``kk``: the window's column offsets (in steps); ``mat``: the 3x3 matrix that
    turns a pixel's ray into the floor frame: its optical ray ``(xn32[u], yn[v], 1)`` when
    ``separable``, else its robot-frame ray ``rays3[:, v * W + u]``.
    """

    width = depth.shape[1]
    nk = kk.size
    counts = np.zeros(2, np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            data = np.empty((N_ROWS, counts[0] + counts[1]), np.float32)
        n = 0
        for side in range(2):
            i_lo, i_hi = spans[2 * side], spans[2 * side + 1]
            hg = np.float32(fp[F_GAUGE] / 2.0 if side == 0 else -fp[F_GAUGE] / 2.0)
            for i in range(i_lo, i_hi):
                v = rows[i]
                cstep, u0 = _row_cols(v, side, yn, sides, fp, slant)
                for t in range(nk):
                    u = int(cstep * kk[t] + u0)
                    if u < 0 or u >= width:
                        continue
                    d = depth[v, u]
                    if d == 0:
                        continue
                    if pass_ == 0:
                        counts[side] += 1
                        continue
                    if separable:
                        ox, oy = np.float64(xn32[u]), np.float64(np.float32(yn[v]))
                        rx = mat[0, 0] * ox + mat[0, 1] * oy + mat[0, 2]
                        ry = mat[1, 0] * ox + mat[1, 1] * oy + mat[1, 2]
                        rz = mat[2, 0] * ox + mat[2, 1] * oy + mat[2, 2]
                    else:
                        f = v * width + u
                        ox, oy, oz = rays3[0, f], rays3[1, f], rays3[2, f]
                        rx = mat[0, 0] * ox + mat[0, 1] * oy + mat[0, 2] * oz
                        ry = mat[1, 0] * ox + mat[1, 1] * oy + mat[1, 2] * oz
                        rz = mat[2, 0] * ox + mat[2, 1] * oy + mat[2, 2] * oz
                    dx, dy, dz = np.float32(rx), np.float32(ry), np.float32(rz)
                    z = np.float32(d * fp[F_SCALE])
                    sig = max(z * z * np.float32(fp[F_RMS]), np.float32(fp[F_RMS_MIN]))
                    sig = sig * np.float32(fp[F_NOISE])
                    data[ONE, n] = 1.0
                    data[HG, n] = hg
                    data[DX, n] = dx
                    data[DY, n] = dy
                    data[DZ, n] = dz
                    data[HGDX, n] = dx * hg
                    data[HGDY, n] = dy * hg
                    data[HGDZ, n] = dz * hg
                    data[DX2, n] = dx * dx
                    data[DXDY, n] = dy * dx
                    data[DY2, n] = dy * dy
                    data[DZ2, n] = dz * dz
                    data[Z, n] = z
                    data[SIGMA, n] = sig
                    iv = sig * sig
                    data[INV_VAR, n] = np.float32(1.0) / iv
                    data[INV_TK, n] = np.float32(1.0 / _TUKEY) / sig
                    n += 1
    return data, counts[0]


def sample_pair(  # type: ignore[no-untyped-def]
    depth, a_mat, b_vec, c, m, fw, rows, yn, half_k, slant, separable, xn32, rays3, mat
):
    """:meth:`~.windows.PipeWindows.sample` from the pair's position on: the pipes' image lines
    (the same double-precision steps as the numpy path's), the rows of each, then
    :func:`sample`. ``a_mat``, ``b_vec``: floor frame to optical frame; ``fw``: see ``W_*``.
    (data, left pipe's count), or an empty data array and -1 when a pipe is out of view."""

    a00, a01, a02 = a_mat[0, 0], a_mat[0, 1], a_mat[0, 2]
    a10, a11, a12 = a_mat[1, 0], a_mat[1, 1], a_mat[1, 2]
    a20, a21, a22 = a_mat[2, 0], a_mat[2, 1], a_mat[2, 2]
    b0, b1, b2 = b_vec[0], b_vec[1], b_vec[2]
    fx, fy, ppx, ppy = fw[W_FX], fw[W_FY], fw[W_PPX], fw[W_PPY]
    height = fw[W_H]
    s = math.sqrt(1.0 + m * m)
    odx, ody, odz = a00 + m * a01, a10 + m * a11, a20 + m * a21
    sides = np.ones((2, 4))
    spans = np.empty(4, np.int64)
    for side in range(2):
        sgn = 1.0 if side == 0 else -1.0
        y_side = c + sgn * fw[W_GAUGE] * s / 2.0
        o0x = a01 * y_side + a02 * height + b0
        o0y = a11 * y_side + a12 * height + b1
        o0z = a21 * y_side + a22 * height + b2
        ta, tb = fw[W_T_NEAR], fw[W_T_FAR]
        if odz > 1e-12:
            ta = max(ta, (0.05 - o0z) / odz)
        elif odz < -1e-12:
            tb = min(tb, (0.05 - o0z) / odz)
        elif o0z <= 0.05:
            return np.empty((N_ROWS, 0), np.float32), -1
        if tb <= ta:
            return np.empty((N_ROWS, 0), np.float32), -1
        va = fy * (o0y + ta * ody) / (o0z + ta * odz) + ppy
        vb = fy * (o0y + tb * ody) / (o0z + tb * odz) + ppy
        v0 = max(int(math.ceil(min(va, vb))), 0)
        v1 = min(int(math.floor(max(va, vb))), int(fw[W_ROWS]) - 1)
        if v1 < v0:
            return np.empty((N_ROWS, 0), np.float32), -1
        c_z = o0z * ody - odz * o0y
        spans[2 * side] = np.searchsorted(rows, v0)
        spans[2 * side + 1] = np.searchsorted(rows, v1 + 1)
        sides[side, S_CZ] = c_z
        sides[side, S_UX0] = fx * (o0x * ody - odx * o0y) / c_z + ppx
        sides[side, S_UX1] = fx * (odx * o0z - o0x * odz) / c_z
    width = fw[W_REACH] * fx
    if slant:
        f_max = 0.0
        for side in range(2):
            f = min(math.sqrt(1.0 + (sides[side, S_UX1] / fy) ** 2), fw[W_SLANT_MAX])
            sides[side, S_F] = f
            f_max = max(f_max, f)
        n_half = half_k * math.ceil(f_max)
    else:
        n_half = half_k
    kk = np.arange(-n_half, n_half + 1.0)
    fp = np.empty(8)
    fp[F_ODY], fp[F_ODZ], fp[F_STEP] = ody, odz, width / n_half
    fp[F_SCALE], fp[F_RMS], fp[F_RMS_MIN] = fw[W_SCALE], fw[W_RMS], fw[W_RMS_MIN]
    fp[F_NOISE], fp[F_GAUGE] = fw[W_NOISE], fw[W_GAUGE]
    return sample(depth, rows, spans, yn, sides, kk, fp, slant, separable, xn32, rays3, mat)


_LOOPS = Loops(
    globals(),
    ("_row_cols", "sample"),
    {
        "sample_pair": "uint16[:, ::1], float64[:, ::1], float64[::1], float64, float64, "
        "float64[::1], int64[::1], float64[::1], float64, boolean, boolean, float32[::1], "
        "float32[:, ::1], float64[:, ::1]"
    },
)


def loops() -> Any:
    """The compiled loop (``sample_pair``), compiled or loaded from numba's cache on first use."""

    return _LOOPS.get()
