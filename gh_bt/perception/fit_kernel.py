"""Compiled loops of the fixed-geometry two-cylinder fit (:func:`~.rails.fit_pair_rays`).

:func:`fit_pair` is the whole fit in one call: the wide step on every third pixel, the choice of
the pixels whose rays pass near the model pipes, the fine Gauss-Newton steps, each pipe's
support (:func:`~.pipe_support.pipe_stats`), the raised fractions
(:func:`~.pipe_support.raised_fractions`) and the sums the free-geometry step needs
(:func:`~.geometry_step.geometry_sums`). Per pixel it computes what the numpy path's matrix
product of :func:`~.pipe_rays._ray_coefficients` with the monomial rows gives, in the same
order of steps, in double precision (the numpy path's single precision rows agree to well under
a micrometre).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gh_bt.perception.geometry_step import _PRIOR_GAUGE, _PRIOR_RADIUS
from gh_bt.perception.kernel import Loops, solve3
from gh_bt.perception.pipe_rays import _GRAZE, _TUKEY, DX, DY, DZ, HG, INV_TK, INV_VAR, SIGMA, Z

__all__ = ["FP_N", "N_OUT", "OUT_STATS", "OUT_SUMS", "loops"]

#: ``fp`` of :func:`fit_pair`: radius, pipe height, reach of the near pixels, lowest height
#: correction, largest one, its prior weight, over-relaxation, and the flags wide (start from
#: a coarse guess), low (the floor behind a hit must stand out) as 0/1
FP_R, FP_H, FP_REACH, FP_DH_LO, FP_DH_MAX, FP_PRIOR, FP_OMEGA, FP_WIDE, FP_LOW, FP_ITER = range(10)
FP_N = 10
#: ``out`` of :func:`fit_pair`: c, m, dh, iterations, then per pipe (left, right) inliers,
#: extent, rms_sigma, agreement, raised fraction, then the 33 sums of
#: :func:`~.geometry_step.geometry_sums` (left 3x4, right 3x4, ql 4, qr 4, qq), the count of
#: the fine pixels and of the left pipe's among them
OUT_STATS = 4
OUT_SUMS = 14
#: ... then the free-geometry step (:func:`~.geometry_step.step_from_sums`): 1 when there is
#: one, the step in (c, m, height, gauge, radius) and its variances
OUT_STEP = 49
N_OUT = 60

_WIDE_TK_MIN = 0.02
_WIDE_STRIDE = 3
_solve3 = solve3  # (compiled into this module's loops)


#: Rows of the compact pixel arrays the loops work on (:func:`_compact`)
P_DX, P_DY, P_DZ, P_HG, P_Z, P_IV, P_TK, P_SIGMA = range(8)


def _compact(data, idx, n, wide):  # type: ignore[no-untyped-def]
    """The columns ``idx[:n]`` of ``data`` as contiguous double rows (``P_DX`` ..), the inverse
    Tukey scale the wide step's (noise at least 2 cm) when ``wide``."""

    p = np.empty((8, n))
    for j in range(n):
        col = idx[j]
        p[P_DX, j] = data[DX, col]
        p[P_DY, j] = data[DY, col]
        p[P_DZ, j] = data[DZ, col]
        p[P_HG, j] = data[HG, col]
        p[P_Z, j] = data[Z, col]
        p[P_IV, j] = data[INV_VAR, col]
        p[P_SIGMA, j] = data[SIGMA, col]
        if wide:
            p[P_TK, j] = 1.0 / (_TUKEY * max(data[SIGMA, col], _WIDE_TK_MIN))
        else:
            p[P_TK, j] = data[INV_TK, col]
    return p


def _gauss_newton(p, origin, c, m, dh, fp, iterations, wide, st):  # type: ignore[no-untyped-def]
    """:func:`~.rails._gauss_newton` on the compact pixels ``p`` (:func:`_compact`): (c, m,
    dh, iterations run). ``st`` (8, n) gets the last evaluation per pixel: residual, weight,
    hit, predicted depth, U / sq, W / sq, T U / sq, sq. Per step one loop evaluates the pixels
    (no reduction in it: the compiler vectorises it), another sums the normal equations."""

    n = p.shape[1]
    ox, oy, oz = origin[0], origin[1], origin[2]
    r, height = fp[FP_R], fp[FP_H]
    low = fp[FP_LOW] != 0.0
    r2 = r * r
    rg = r2 * (1.0 - _GRAZE * _GRAZE)
    pdx, pdy, pdz, phg, pz, piv, ptk = p[P_DX], p[P_DY], p[P_DZ], p[P_HG], p[P_Z], p[P_IV], p[P_TK]
    s_e, s_w, s_ok, s_lam, s_uu, s_ww, s_tu, s_sq = (
        st[0],
        st[1],
        st[2],
        st[3],
        st[4],
        st[5],
        st[6],
        st[7],
    )
    it = 0
    for it in range(1, iterations + 1):
        inv_s = 1.0 / math.sqrt(1.0 + m * m)
        i2 = inv_s * inv_s
        mi = m * inv_s
        k = (oy - c - m * ox) * inv_s
        w0 = oz - (height + dh)
        tc = ox + mi * k
        for j in range(n):
            dx, dy, dz = pdx[j], pdy[j], pdz[j]
            inv_tk = ptk[j]
            du = (dy - m * dx) * inv_s
            a = du * du + dz * dz
            u0 = k - phg[j]
            cr = u0 * dz - w0 * du
            bn = -(u0 * du + w0 * dz)
            cr2 = cr * cr
            ok = (cr2 < a * rg) & (dz < 0.0)
            sq = math.sqrt(max(a * r2 - cr2, 1e-12))
            lam = (bn - sq) / a
            if low:
                ok &= ((lam * dz + w0 + height + dh) * inv_tk + dz) > 0.0
            e = pz[j] - lam
            u = e * inv_tk
            w = max(1.0 - u * u, 0.0)
            isq = 1.0 / sq
            uu = (u0 + lam * du) * isq
            s_e[j] = e
            s_w[j] = w * w * piv[j] * ok
            s_ok[j] = ok
            s_lam[j] = lam
            s_uu[j] = uu
            s_ww[j] = (w0 + lam * dz) * isq
            s_tu[j] = (tc + lam * (dx + m * dy) * i2) * uu
            s_sq[j] = sq
        s00, s01, s02, s03, s11, s12, s13, s22, s23 = _gn_sums(s_w, s_uu, s_ww, s_tu, s_e, n)
        m00 = s00 * i2
        if m00 <= 0.0:
            break
        m01 = s01 * inv_s
        m02 = s02 * i2
        m12 = s12 * inv_s
        prior = fp[FP_PRIOR]
        good, x0, x1, x2 = _solve3(
            m00, m02, m01, m02, s22 * i2, m12, m01, m12, s11 + prior,
            -inv_s * s03, -inv_s * s23, -s13 - prior * dh,
        )  # fmt: skip
        if not good:
            break
        om = fp[FP_OMEGA] if (not wide and it >= 2) else 1.0
        c += om * x0
        m += om * x1
        dh = min(max(dh + om * x2, fp[FP_DH_LO]), fp[FP_DH_MAX])
        if it >= 2 and abs(x0) < 2e-5 and abs(x1) < 1e-5:
            break
    return c, m, dh, it


def _gn_sums(s_w, s_uu, s_ww, s_tu, s_e, n):  # type: ignore[no-untyped-def]
    """The sums of the normal equations of a Gauss-Newton step over the first ``n`` pixels
    (compiled with reassociation, so that they vectorise)."""

    s00 = s01 = s02 = s03 = s11 = s12 = s13 = s22 = s23 = 0.0
    for j in range(n):
        w, uu, ww, tu, e = s_w[j], s_uu[j], s_ww[j], s_tu[j], s_e[j]
        wu, wwr, wt = w * uu, w * ww, w * tu
        s00 += wu * uu
        s01 += wu * ww
        s02 += wu * tu
        s03 += wu * e
        s11 += wwr * ww
        s12 += wwr * tu
        s13 += wwr * e
        s22 += wt * tu
        s23 += wt * e
    return s00, s01, s02, s03, s11, s12, s13, s22, s23


def _support(p, lo_j, hi_j, ox, st, out, o):  # type: ignore[no-untyped-def]
    """:func:`~.pipe_support.pipe_stats` of one pipe (the pixels ``lo_j:hi_j`` of the last
    evaluation ``st`` on the compact pixels ``p``): inliers, extent, rms_sigma, agreement
    into ``out[o:o + 4]``."""

    n = 0
    lo, hi, sr2 = np.inf, -np.inf, 0.0
    for j in range(lo_j, hi_j):
        r = st[0, j] / p[P_SIGMA, j]
        if st[1, j] > 0.0 and abs(r) < 2.5:
            n += 1
            px = st[3, j] * p[P_DX, j] + ox
            lo = min(lo, px)
            hi = max(hi, px)
            sr2 += r * r
    out[o] = n
    if n < 2:
        out[o + 1], out[o + 2], out[o + 3] = 0.0, np.inf, 0.0
        return
    through = 0
    for j in range(lo_j, hi_j):
        if st[2, j] != 0.0 and st[0, j] / p[P_SIGMA, j] > 2.5:
            px = st[3, j] * p[P_DX, j] + ox
            if lo <= px <= hi:
                through += 1
    out[o + 1] = hi - lo
    out[o + 2] = math.sqrt(sr2 / n)
    out[o + 3] = n / (n + through)


def _raised(data, split, origin, c, m, dh, r, height, out):  # type: ignore[no-untyped-def]
    """:func:`~.pipe_support.raised_fractions` into ``out[0]``, ``out[1]``."""

    n_all = data.shape[1]
    ox, oy, oz = origin[0], origin[1], origin[2]
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    k = (oy - c - m * ox) * inv_s
    top_min = height + dh + r - oz
    for side in range(2):
        j0, j1 = (0, split) if side == 0 else (split, n_all)
        n_over = n_tall = 0
        for j in range(j0, j1):
            z = data[Z, j]
            du = (data[DY, j] - m * data[DX, j]) * inv_s
            if abs(k - data[HG, j] + z * du) < r:
                n_over += 1
                if z * data[DZ, j] - max(0.04, 3.0 * data[SIGMA, j]) > top_min:
                    n_tall += 1
        out[side] = n_tall / n_over if n_over else 1.0


def fit_pair(data, split, origin, c, m, dh, fp, out):  # type: ignore[no-untyped-def]
    """The whole :func:`~.rails.fit_pair_rays` on :class:`~.pipe_rays.PipePixels` ``data``
    (rows, n) float32 whose first ``split`` columns are the left pipe's; results into ``out``
    (see :data:`N_OUT`)."""

    n_all = data.shape[1]
    r, height = fp[FP_R], fp[FP_H]
    st = np.empty((8, n_all))
    idx = np.empty(n_all, np.int64)
    if fp[FP_WIDE] != 0.0:
        n = 0
        for j in range(0, n_all, _WIDE_STRIDE):
            idx[n] = j
            n += 1
        c, m, dh, _ = _gauss_newton(_compact(data, idx, n, True), origin, c, m, dh, fp, 1, True, st)
    # the pixels whose ray passes within reach of its pipe's axis: cr^2 < a reach^2
    ox, oy, oz = origin[0], origin[1], origin[2]
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    k = (oy - c - m * ox) * inv_s
    w0 = oz - (height + dh)
    reach2 = fp[FP_REACH] * fp[FP_REACH]
    n = 0
    n_left = 0
    for j in range(n_all):
        dx, dy, dz = data[DX, j], data[DY, j], data[DZ, j]
        du = (dy - m * dx) * inv_s
        cr = (k - data[HG, j]) * dz - w0 * du
        if cr * cr < (du * du + dz * dz) * reach2:
            idx[n] = j
            n += 1
            if j < split:
                n_left += 1
    pts = _compact(data, idx, n, False)
    c, m, dh, it = _gauss_newton(pts, origin, c, m, dh, fp, int(fp[FP_ITER]), False, st)
    out[0], out[1], out[2], out[3] = c, m, dh, it
    _support(pts, 0, n_left, ox, st, out, OUT_STATS)
    _support(pts, n_left, n, ox, st, out, OUT_STATS + 5)
    _raised(data, split, origin, c, m, dh, r, height, out[OUT_STATS + 4 : OUT_STATS + 10 : 5])
    # the free-geometry step's sums over each pipe: w (u, W, t)_i (u, W, t, e)_j, and
    # (u, W, t, e) w / sq, w / sq^2 (see geometry_step.geometry_sums)
    for t in range(OUT_SUMS, OUT_SUMS + 33):
        out[t] = 0.0
    for j in range(n):
        side = 0 if j < n_left else 1
        w = st[1, j]
        q = w / st[7, j]
        o = OUT_SUMS + 12 * side
        for a in range(3):
            wa = w * st[4 + a, j]
            for b in range(3):
                out[o + 4 * a + b] += wa * st[4 + b, j]
            out[o + 4 * a + 3] += wa * st[0, j]
        o = OUT_SUMS + 24 + 4 * side
        for b in range(3):
            out[o + b] += st[4 + b, j] * q
        out[o + 3] += st[0, j] * q
        out[OUT_SUMS + 32] += q / st[7, j]
    out[OUT_STEP - 2] = n
    out[OUT_STEP - 1] = n_left
    out[OUT_STEP] = 0.0
    if 1 <= n_left < n:
        _free_step(out, m, dh, r, fp[FP_PRIOR])


def _free_step(out, m, dh, r, prior_dh):  # type: ignore[no-untyped-def]
    """:func:`~.geometry_step.step_from_sums` from the sums in ``out``: the step and the
    variances (the diagonal of the normal equations' inverse, Gauss-Jordan with partial
    pivoting) into ``out[OUT_STEP:]``."""

    v = out[OUT_SUMS : OUT_SUMS + 33]
    lu, lw, lt = v[0:4], v[4:8], v[8:12]
    ru, rw, rt = v[12:16], v[16:20], v[20:24]
    ql, qr, qq = v[24:28], v[28:32], v[32]
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    i2 = inv_s * inv_s
    s_uu, d_uu = lu[0] + ru[0], lu[0] - ru[0]
    a = np.empty((5, 10))
    a[:, 5:] = 0.0
    for i in range(5):
        a[i, 5 + i] = 1.0
    a[0, 0] = i2 * s_uu
    a[0, 1] = a[1, 0] = i2 * (lu[2] + ru[2])
    a[0, 2] = a[2, 0] = inv_s * (lu[1] + ru[1])
    a[0, 3] = a[3, 0] = 0.5 * inv_s * d_uu
    a[0, 4] = a[4, 0] = r * inv_s * (ql[0] + qr[0])
    a[1, 1] = i2 * (lt[2] + rt[2])
    a[1, 2] = a[2, 1] = inv_s * (lt[1] + rt[1])
    a[1, 3] = a[3, 1] = 0.5 * inv_s * (lt[0] - rt[0])
    a[1, 4] = a[4, 1] = r * inv_s * (ql[2] + qr[2])
    a[2, 2] = lw[1] + rw[1] + prior_dh
    a[2, 3] = a[3, 2] = 0.5 * (lw[0] - rw[0])
    a[2, 4] = a[4, 2] = r * (ql[1] + qr[1])
    a[3, 3] = 0.25 * s_uu + _PRIOR_GAUGE
    a[3, 4] = a[4, 3] = 0.5 * r * (ql[0] - qr[0])
    a[4, 4] = r * r * qq + _PRIOR_RADIUS
    rhs = np.empty(5)
    rhs[0] = -inv_s * (lu[3] + ru[3])
    rhs[1] = -inv_s * (lt[3] + rt[3])
    rhs[2] = -(lw[3] + rw[3] + prior_dh * dh)
    rhs[3] = -0.5 * (lu[3] - ru[3])
    rhs[4] = -r * (ql[3] + qr[3])
    for col in range(5):
        piv = col
        for i in range(col + 1, 5):
            if abs(a[i, col]) > abs(a[piv, col]):
                piv = i
        if a[piv, col] == 0.0:
            return
        if piv != col:
            for j in range(10):
                a[col, j], a[piv, j] = a[piv, j], a[col, j]
        d = 1.0 / a[col, col]
        for j in range(10):
            a[col, j] *= d
        for i in range(5):
            if i != col:
                f = a[i, col]
                for j in range(10):
                    a[i, j] -= f * a[col, j]
    ok = True
    for i in range(5):
        x = 0.0
        for j in range(5):
            x += a[i, 5 + j] * rhs[j]
        var = a[i, 5 + i]
        out[OUT_STEP + 1 + i] = x
        out[OUT_STEP + 6 + i] = var
        ok = ok and math.isfinite(x) and var > 0.0
    out[OUT_STEP] = 1.0 if ok else 0.0


_LOOPS = Loops(
    globals(),
    ("_solve3", "_compact", "_gauss_newton", "_support", "_raised", "_free_step"),
    {
        "fit_pair": "float32[:, ::1], int64, float64[::1], float64, float64, float64, "
        "float64[::1], float64[::1]"
    },
    sums=("_gn_sums",),
)


def loops() -> Any:
    """The compiled loops (``fit_pair``), compiled or loaded from numba's cache on first use."""

    return _LOOPS.get()


def new_out() -> np.ndarray:
    """An ``out`` array for :func:`fit_pair`."""

    return np.empty(N_OUT)
