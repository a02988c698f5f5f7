"""Compiled loop of the two-cylinder fit with the geometry free (:func:`~.geometry_fit.fit_pair_geometry`).

:func:`fit_geometry` is the whole free-geometry fit in one call: per round the pixels whose
rays pass near the model pipes, the Gauss-Newton steps in (c, m, height, gauge, radius) with
their priors and step limits, then the last evaluation's support, raised fractions, residual
RMS and the standard errors. The same model and steps as the numpy path, evaluated per pixel
in double precision (the numpy path's ray coefficients are single precision; both agree to
well under a micrometre).

(numba's cache is keyed by this file: after a change to :func:`~.fit_kernel._compact` or
:func:`~.fit_kernel._support`, which are compiled in here, delete this module's cache files.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gh_bt.perception.fit_kernel import P_DX, P_DY, P_DZ, P_HG, P_IV, P_TK, P_Z, _compact, _support
from gh_bt.perception.kernel import Loops
from gh_bt.perception.pipe_rays import _GRAZE, DX, DY, DZ, HG, SIGMA, Z

__all__ = ["G_N", "N_OUT", "loops"]

#: ``fp`` of :func:`fit_geometry`: rounds, iterations, margin (m), 1 when the radius is free,
#: the priors on height, gauge and radius (1/m^2), the step limits of c, m, height, gauge,
#: radius, the gauge's and the radius' limits, the highest height, the site's pipe height, the
#: gauge the pixel data's half-gauge rows are for, the low-pipe height
(
    G_ROUNDS, G_ITER, G_MARGIN, G_FREE_R, G_PRIOR_H, G_PRIOR_G, G_PRIOR_R, G_LIM_C, G_LIM_M,
    G_LIM_H, G_LIM_G, G_LIM_R, G_G_LO, G_G_HI, G_R_LO, G_R_HI, G_H_MAX, G_SITE_H, G_G_DATA,
    G_LOW,
) = range(20)  # fmt: skip
G_N = 20
#: ``out``: c, m, gauge, radius, height, then per pipe (left, right) inliers, extent,
#: rms_sigma, agreement, raised fraction, then sd gauge, sd diameter, sd height, rms, sd c
N_OUT = 20

_compact_rows = _compact  # (compiled into this module's loop)
_pipe_support = _support


def _evaluate(p, n, n_left, origin, c, m, h, r, gs, fp, st):  # type: ignore[no-untyped-def]
    """:func:`~.geometry_fit._evaluate` on the compact pixels ``p[:, :n]``: ``st`` rows
    residual, weight, hit, predicted depth, then the Jacobian rows (c, m, height, gauge,
    radius)."""

    ox, oy, oz = origin[0], origin[1], origin[2]
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    i2 = inv_s * inv_s
    mi = m * inv_s
    k = (oy - c - m * ox) * inv_s
    w0 = oz - (fp[G_SITE_H] + (h - fp[G_SITE_H]))
    tc = ox + mi * k
    r2 = r * r
    rg = r2 * (1.0 - _GRAZE * _GRAZE)
    low = h - r < fp[G_LOW]
    for j in range(n):
        dx, dy, dz = p[P_DX, j], p[P_DY, j], p[P_DZ, j]
        inv_tk = p[P_TK, j]
        du = (dy - m * dx) * inv_s
        a = du * du + dz * dz
        u0 = k - p[P_HG, j] * gs
        cr = u0 * dz - w0 * du
        bn = -(u0 * du + w0 * dz)
        cr2 = cr * cr
        ok = (cr2 < a * rg) & (dz < 0.0)
        sq = math.sqrt(max(a * r2 - cr2, 1e-12))
        lam = (bn - sq) / a
        if low:
            ok &= ((w0 + lam * dz + h) * inv_tk + dz) > 0.0
        e = p[P_Z, j] - lam
        u = e * inv_tk
        w = max(1.0 - u * u, 0.0)
        isq = 1.0 / sq
        uu = (u0 + lam * du) * isq
        st[0, j] = e
        st[1, j] = w * w * p[P_IV, j] * ok
        st[2, j] = ok
        st[3, j] = lam
        j0 = -inv_s * uu
        st[4, j] = j0
        st[5, j] = j0 * (tc + lam * (dx + m * dy) * i2)
        st[6, j] = -(w0 + lam * dz) * isq
        st[7, j] = (-0.5 if j < n_left else 0.5) * uu
        st[8, j] = -r * isq


def _normal(st, n, n_par, a):  # type: ignore[no-untyped-def]
    """The normal equations ``J W J^T`` and ``J W e`` of the last evaluation into ``a``
    (n_par, n_par + 1)."""

    a[:, :] = 0.0
    for j in range(n):
        w = st[1, j]
        if w == 0.0:
            continue
        for i in range(n_par):
            wi = w * st[4 + i, j]
            for q in range(i, n_par):
                a[i, q] += wi * st[4 + q, j]
            a[i, n_par] += wi * st[0, j]
    for i in range(n_par):
        for q in range(i):
            a[i, q] = a[q, i]


def _gauss_jordan(a, n_par, inv):  # type: ignore[no-untyped-def]
    """Solve ``a[:, :n_par] x = a[:, n_par]`` and invert ``a[:, :n_par]`` (into ``inv``) by
    Gauss-Jordan with partial pivoting; False when it is singular. ``a`` is destroyed; the
    solution is left in ``a[:, n_par]``."""

    for i in range(n_par):
        for q in range(n_par):
            inv[i, q] = 1.0 if i == q else 0.0
    for col in range(n_par):
        piv = col
        for i in range(col + 1, n_par):
            if abs(a[i, col]) > abs(a[piv, col]):
                piv = i
        if a[piv, col] == 0.0:
            return False
        if piv != col:
            for q in range(n_par + 1):
                a[col, q], a[piv, q] = a[piv, q], a[col, q]
            for q in range(n_par):
                inv[col, q], inv[piv, q] = inv[piv, q], inv[col, q]
        d = 1.0 / a[col, col]
        for q in range(n_par + 1):
            a[col, q] *= d
        for q in range(n_par):
            inv[col, q] *= d
        for i in range(n_par):
            if i != col:
                f = a[i, col]
                if f != 0.0:
                    for q in range(n_par + 1):
                        a[i, q] -= f * a[col, q]
                    for q in range(n_par):
                        inv[i, q] -= f * inv[col, q]
    return True


def fit_geometry(data, split, origin, c, m, h, r, g, fp, out):  # type: ignore[no-untyped-def]
    """The whole :func:`~.geometry_fit.fit_pair_geometry` from ``(c, m)``, pipe-centre height
    ``h``, radius ``r`` and gauge ``g`` on :class:`~.pipe_rays.PipePixels` ``data`` (rows, n)
    float32; results into ``out`` (see :data:`N_OUT`)."""

    n_all = data.shape[1]
    free_r = fp[G_FREE_R] != 0.0
    n_par = 5 if free_r else 4
    prior = np.zeros(5)
    prior[2], prior[3] = fp[G_PRIOR_H], fp[G_PRIOR_G]
    if free_r:
        prior[4] = fp[G_PRIOR_R]
    g0, r0, h0 = g, r, h
    g_data = fp[G_G_DATA]
    ox, oy, oz = origin[0], origin[1], origin[2]
    idx = np.empty(n_all, np.int64)
    st = np.empty((9, n_all))
    a = np.empty((5, 6))
    inv = np.empty((5, 5))
    step = np.empty(5)
    pts = np.empty((8, 0))
    n = n_left = 0
    for _ in range(int(fp[G_ROUNDS])):
        gs = g / g_data
        inv_s = 1.0 / math.sqrt(1.0 + m * m)
        k = (oy - c - m * ox) * inv_s
        w0 = oz - (fp[G_SITE_H] + (h - fp[G_SITE_H]))
        reach = r + fp[G_MARGIN]
        reach2 = reach * reach
        n = n_left = 0
        for j in range(n_all):
            dx, dy, dz = data[DX, j], data[DY, j], data[DZ, j]
            du = (dy - m * dx) * inv_s
            cr = (k - data[HG, j] * gs) * dz - w0 * du
            if cr * cr < (du * du + dz * dz) * reach2:
                idx[n] = j
                n += 1
                n_left += j < split
        pts = _compact_rows(data, idx, n, False)
        for _ in range(int(fp[G_ITER])):
            _evaluate(pts, n, n_left, origin, c, m, h, r, g / g_data, fp, st)
            _normal(st, n, n_par, a)
            for i in range(n_par):
                a[i, i] += prior[i]
            a[2, n_par] -= prior[2] * (h - h0)
            a[3, n_par] -= prior[3] * (g - g0)
            if free_r:
                a[4, n_par] -= prior[4] * (r - r0)
            if not _gauss_jordan(a, n_par, inv):
                break
            big = 0.0
            for i in range(n_par):
                step[i] = a[i, n_par]
                big = max(big, abs(step[i]) / fp[G_LIM_C + i])
            if not math.isfinite(big):
                break
            if big > 1.0:
                for i in range(n_par):
                    step[i] /= big
            c += step[0]
            m += step[1]
            h = min(max(h + step[2], r - 0.005), fp[G_H_MAX])
            g = min(max(g + step[3], fp[G_G_LO]), fp[G_G_HI])
            if free_r:
                r = min(max(r + step[4], fp[G_R_LO]), fp[G_R_HI])
    _evaluate(pts, n, n_left, origin, c, m, h, r, g / g_data, fp, st)
    out[0], out[1], out[2], out[3], out[4] = c, m, g, r, h
    _pipe_support(pts, 0, n_left, ox, st, out, 5)
    _pipe_support(pts, n_left, n, ox, st, out, 10)
    _raised(data, split, origin, c, m, h, r, g / g_data, out)
    # the residuals' RMS in noise units over the inliers, and the standard errors
    s2 = 0.0
    n_in = 0
    for j in range(n):
        v = st[0, j] * math.sqrt(pts[P_IV, j])
        if st[1, j] > 0.0 and abs(v) < 2.5:
            s2 += v * v
            n_in += 1
    rms = math.sqrt(s2 / n_in) if n_in else np.inf
    _normal(st, n, n_par, a)
    for i in range(n_par):
        a[i, i] += prior[i]
    scale = 1.5 * max(rms, 1.0)
    if _gauss_jordan(a, n_par, inv):
        sd = [math.sqrt(max(inv[i, i], 0.0)) * scale for i in range(n_par)]
    else:
        sd = [np.inf] * n_par
    out[15] = sd[3]
    out[16] = 2.0 * sd[4] if free_r else 0.0
    out[17] = sd[2]
    out[18] = rms
    out[19] = sd[0]


def _raised(data, split, origin, c, m, h, r, gs, out):  # type: ignore[no-untyped-def]
    """:func:`~.pipe_support.raised_fractions` of pipes of radius ``r`` centred ``h`` high,
    ``gs`` times as far apart as the data's half-gauge rows say, into ``out[9]``, ``out[14]``."""

    n_all = data.shape[1]
    ox, oy, oz = origin[0], origin[1], origin[2]
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    k = (oy - c - m * ox) * inv_s
    top_min = h + r - oz
    for side in range(2):
        j0, j1 = (0, split) if side == 0 else (split, n_all)
        n_over = n_tall = 0
        for j in range(j0, j1):
            z = data[Z, j]
            du = (data[DY, j] - m * data[DX, j]) * inv_s
            over = abs(k - data[HG, j] * gs + z * du) < r
            n_over += over
            n_tall += over & (z * data[DZ, j] - max(0.04, 3.0 * data[SIGMA, j]) > top_min)
        out[9 + 5 * side] = n_tall / n_over if n_over else 1.0


_LOOPS = Loops(
    globals(),
    ("_compact_rows", "_pipe_support", "_evaluate", "_normal", "_gauss_jordan", "_raised"),
    {
        "fit_geometry": "float32[:, ::1], int64, float64[::1], float64, float64, float64, "
        "float64, float64, float64[::1], float64[::1]"
    },
)


def loops() -> Any:
    """The compiled loop (``fit_geometry``), compiled or loaded from numba's cache on first
    use."""

    return _LOOPS.get()
