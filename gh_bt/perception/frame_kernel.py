"""Compiled loops of a frame's sample points (:meth:`~.rail_perception.RailPerception.frame_points`).

:func:`gather_floor` reads the sparse sample set (the coarse grid, then the far block), keeps
the valid samples in range with their rays, and fits the floor (:func:`~.floor.fit_floor`) on
every n-th coarse-grid sample; :func:`to_floor` expresses the samples in the floor frame with
their noise. Both follow the numpy path's steps in the same order, in double precision, and
store single precision as it does.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gh_bt.perception.kernel import Loops, solve3

__all__ = ["loops"]

#: ``fp`` of :func:`gather_floor`: depth scale, noise coefficient, least noise, the floor
#: fit's start tolerance (m), the least valid share of the grid, the floor subsample
G_SCALE, G_RMS, G_RMS_MIN, G_TOL, G_MIN_VALID, G_SUB = range(6)
#: ``out`` of :func:`gather_floor`: status (0 ok, 1 too few valid pixels, 2 no floor), the
#: valid share of the grid, the samples kept, a, b, c, inliers, noise scale
O_STATUS, O_FRAC, O_N, O_A, O_B, O_C, O_INLIERS, O_SCALE = range(8)
N_OUT = 8

_FLOOR_ITERATIONS = 3
_FLOOR_MIN_POINTS = 50
_solve3 = solve3  # (compiled into this module's loops)


def _floor_sums(x, y, z, w, inv_var, n):  # type: ignore[no-untyped-def]
    """The floor fit's normal equations (compiled with reassociation, so that they
    vectorise)."""

    m00 = m01 = m02 = m11 = m12 = m22 = r0 = r1 = r2 = 0.0
    for i in range(n):
        wi = w[i] * inv_var[i]
        xi, yi, zi = x[i], y[i], z[i]
        m00 += wi * xi * xi
        m01 += wi * xi * yi
        m02 += wi * xi
        m11 += wi * yi * yi
        m12 += wi * yi
        m22 += wi
        r0 += wi * xi * zi
        r1 += wi * yi * zi
        r2 += wi * zi
    return m00, m01, m02, m11, m12, m22, r0, r1, r2


def _fit_floor(x, y, z, sh, n, tol, out):  # type: ignore[no-untyped-def]
    """:func:`~.floor.fit_floor` on the first ``n`` points (robot frame, m; ``sh`` their height
    noise): a, b, c, inliers, noise scale into ``out``; False when there is no floor."""

    w = np.empty(n)
    inv_sh = np.empty(n)
    inv_var = np.empty(n)
    n_w = 0
    for i in range(n):
        w[i] = 1.0 if abs(z[i]) < max(tol, 3.0 * sh[i]) else 0.0
        n_w += w[i] != 0.0
        inv_sh[i] = 1.0 / sh[i]
        inv_var[i] = inv_sh[i] * inv_sh[i]
    if n_w < _FLOOR_MIN_POINTS:
        return False
    scale = 1.0
    ca = cb = cc = 0.0
    for it in range(_FLOOR_ITERATIONS):
        m00, m01, m02, m11, m12, m22, r0, r1, r2 = _floor_sums(x, y, z, w, inv_var, n)
        good, ca, cb, cc = _solve3(m00, m01, m02, m01, m11, m12, m02, m12, m22, r0, r1, r2)
        if not good:
            return False
        if it > 0:
            lim = (3.0 * scale) ** 2
            n_near = 0
            s2 = 0.0
            for i in range(n):
                rn = (z[i] - (ca * x[i] + cb * y[i] + cc)) * inv_sh[i]
                if rn * rn < lim:
                    n_near += 1
                    s2 += rn * rn
            if n_near >= _FLOOR_MIN_POINTS:
                scale = min(max(math.sqrt(s2 / n_near) / 0.9866, 0.5), 4.0)
        n_w = 0
        inv_tk = 1.0 / (4.685 * scale)
        for i in range(n):
            rn = z[i] - (ca * x[i] + cb * y[i] + cc)
            u = rn / (4.685 * max(sh[i], 0.01)) if it == 0 else rn * inv_sh[i] * inv_tk
            wi = max(1.0 - u * u, 0.0)
            w[i] = wi * wi
            n_w += w[i] != 0.0
        if n_w < _FLOOR_MIN_POINTS:
            return False
    out[O_A], out[O_B], out[O_C], out[O_INLIERS], out[O_SCALE] = ca, cb, cc, n_w, scale
    return True


def gather_floor(depth, views, n_grid, limit, rays, t, fp, out):  # type: ignore[no-untyped-def]
    """The valid samples in range: (optical depth (n,) float32, rays (3, n) float32), the
    fit's results in ``out``. ``views``: (row start, stop, step, column start, stop, step)
    of the coarse grid, then of the far block; ``limit``: each sample's largest depth value
    minus one (:func:`~.tables.sample_limit`); ``rays``: the samples' robot-frame rays."""

    n_all = limit.size
    z = np.empty(n_all, np.float32)
    kept = np.empty(n_all, np.int64)
    n = 0
    s = 0
    n_valid = 0
    n_g = 0
    scale = np.float32(fp[G_SCALE])
    one = np.uint16(1)
    for b in range(2):  # the coarse grid (the first n_grid samples), then the far block
        o = 6 * b
        for v in range(views[o], views[o + 1], views[o + 2]):
            for u in range(views[o + 3], views[o + 4], views[o + 5]):
                d = depth[v, u]
                if b == 0:
                    n_valid += d != 0
                # (branch-free: which samples are kept follows the scene)
                z[n] = np.float32(d) * scale
                kept[n] = s
                n += np.uint16(d - one) < limit[s]
                s += 1
        if b == 0:
            n_g = n
    out[O_FRAC] = n_valid / n_grid
    out[O_N] = n
    zs = z[:n].copy()
    rs = np.empty((3, n), np.float32)
    for i in range(n):
        for a in range(3):
            rs[a, i] = rays[a, kept[i]]
    if out[O_FRAC] < fp[G_MIN_VALID]:
        out[O_STATUS] = 1
        return zs, rs
    # the floor fit on every n-th point of the coarse grid
    sub = int(fp[G_SUB])
    m = (n_g + sub - 1) // sub
    x, y, h, sh = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    coeff, least = np.float32(fp[G_RMS]), np.float32(fp[G_RMS_MIN])
    for j in range(m):
        i = j * sub
        zi = zs[i]
        x[j] = np.float32(rs[0, i] * zi + np.float32(t[0]))
        y[j] = np.float32(rs[1, i] * zi + np.float32(t[1]))
        h[j] = np.float32(rs[2, i] * zi + np.float32(t[2]))
        sg = max(zi * zi * coeff, least) * abs(rs[2, i])
        sh[j] = max(sg, np.float32(0.001))
    out[O_STATUS] = 0 if _fit_floor(x, y, h, sh, m, fp[G_TOL], out) else 2
    return zs, rs


def to_floor(z, rays, rt, off, coeff, least):  # type: ignore[no-untyped-def]
    """Floor-frame points ``rt (rays z) + off`` (3, n) float32, their depth noise
    ``max(coeff z^2, least)`` and height noise (the noise times the ray's vertical part)."""

    n = z.size
    q = np.empty((3, n), np.float32)
    sigma = np.empty(n, np.float32)
    sigma_up = np.empty(n, np.float32)
    c32, l32 = np.float32(coeff), np.float32(least)
    for i in range(n):
        zi = np.float64(z[i])
        rx, ry, rz = np.float64(rays[0, i]), np.float64(rays[1, i]), np.float64(rays[2, i])
        for a in range(3):
            q[a, i] = np.float32((rt[a, 0] * rx + rt[a, 1] * ry + rt[a, 2] * rz) * zi + off[a])
        sg = max(z[i] * z[i] * c32, l32)
        sigma[i] = sg
        sigma_up[i] = abs(rays[2, i]) * sg
    return q, sigma, sigma_up


_LOOPS = Loops(
    globals(),
    ("_solve3", "_fit_floor"),
    {
        "gather_floor": "uint16[:, ::1], int64[::1], int64, uint16[::1], float32[:, ::1], "
        "float64[::1], float64[::1], float64[::1]",
        # rt: the camera's rotation, transposed (Fortran order)
        "to_floor": "float32[::1], float32[:, ::1], float64[::1, :], float64[::1], float64, "
        "float64",
    },
    sums=("_floor_sums",),
)


def loops() -> Any:
    """The compiled loops (``gather_floor``, ``to_floor``), compiled or loaded from numba's
    cache on first use."""

    return _LOOPS.get()
