"""Compiled loop of the ground boundary (:func:`~.boundary.estimate_boundary`).

:func:`estimate` is the whole estimate in one call: the points' positions along and across the
rail, the canopy band, the front surface (:func:`~.boundary.front_surface`), the open-floor
check and, without the rail, the edge line through both sides' fronts. It takes the numpy
path's steps in the same order and precision (double, the thresholds on single-precision heights
in single), so that its decisions, which the trimmed mean's window makes discontinuous in the
positions, are the same.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gh_bt.perception.kernel import Loops

__all__ = ["loops"]

#: ``fp`` of :func:`estimate`: canopy band's inner and outer limit, where open floor is looked
#: for, the least canopy points, the open floor's least distance before the edge, the least
#: strip depth, the largest clutter share
F_INNER, F_OUTER, F_CHECK, F_MIN_POINTS, F_BEFORE, F_STRIP, F_CLUTTER = range(7)
#: ``estimate``'s status: the distance found, no canopy in the band, no open floor before it
OK, NO_CANOPY, NO_FLOOR = range(3)

_TRUNC_MEAN = -0.28277
_FRONT_SHARE = 0.03


def _front(a, sigma, n):  # type: ignore[no-untyped-def]
    """:func:`~.boundary.front_surface` of the first ``n`` samples (6 iterations)."""

    s_sum = 0.0
    lo = np.inf
    s_max = 0.0
    for i in range(n):
        s_sum += sigma[i]
        lo = min(lo, a[i])
        s_max = max(s_max, np.float64(sigma[i]))
    bin_m = max(s_sum / n, 0.004)
    inv_bin = 1.0 / bin_m
    top = 0
    for i in range(n):
        top = max(top, int((a[i] - lo) * inv_bin))
    counts = np.zeros(top + 1, np.int64)
    for i in range(n):
        counts[int((a[i] - lo) * inv_bin)] += 1
    thr = max(3.0, _FRONT_SHARE * counts.max())
    first = 0
    for b in range(top + 1):
        if counts[b] >= thr:
            first = b
            break
    est = (first + 0.5) * bin_m
    cut = est + 0.3 + 3.0 * s_max
    m = 0
    keep = np.empty(n, np.int64)
    for i in range(n):
        keep[m] = i
        m += a[i] - lo < cut
    lo_w, hi_w, inv, s1 = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for j in range(m):
        i = keep[j]
        ai, si = a[i] - lo, np.float64(sigma[i])
        lo_w[j] = ai - si
        hi_w[j] = si * 3.0 + ai
        inv[j] = 1.0 / (si * si)
        s1[j] = (si * -_TRUNC_MEAN + ai) * inv[j]
    for _ in range(6):
        wsum, wa = _window_sums(lo_w, hi_w, inv, s1, est)
        if wsum <= 0.0:
            break
        new = wa / wsum
        if abs(new - est) < 2e-4:
            est = new
            break
        est = new
    return lo + est


def _window_sums(lo_w, hi_w, inv, s1, est):  # type: ignore[no-untyped-def]
    """The sums of ``inv`` and ``s1`` over the samples whose window ``(lo_w, hi_w)`` holds
    ``est`` (branch-free: the window's edges fall anywhere among the samples; compiled with
    reassociation, so that it vectorises)."""

    wsum = wa = 0.0
    for j in range(lo_w.size):
        win = (lo_w[j] < est) & (hi_w[j] > est)
        wsum += inv[j] * win
        wa += s1[j] * win
    return wsum, wa


def estimate(q, sigma, c, m, fp, aligned, out):  # type: ignore[no-untyped-def]
    """:func:`~.boundary.estimate_boundary` on floor-frame points ``q`` (3, n) float32 with
    depth noise ``sigma``: (status, distance) into ``out``."""

    n = sigma.size
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    s = 1.0 / inv_s
    mi, mci, ci = m * inv_s, m * c * inv_s, c * inv_s
    inner, outer, check = fp[F_INNER], fp[F_OUTER], fp[F_CHECK]
    # the band beside the path (positions along it and distances from it), then the canopy
    # points in it (the loops are branch-free: which points are kept follows the scene)
    al_all = np.empty(n)
    lat_all = np.empty(n)
    q0, q1 = q[0], q[1]
    for i in range(n):  # (no compaction in this loop: the compiler vectorises it)
        qx, qy = np.float64(q0[i]), np.float64(q1[i])
        lat_all[i] = qy * inv_s - qx * mi - ci
        al_all[i] = qx * inv_s + qy * mi - mci
    b_i = np.empty(n, np.int64)
    nb = 0
    for i in range(n):
        alat = abs(lat_all[i])
        b_i[nb] = i
        nb += (alat >= inner) & (alat <= outer)
    b_al = np.empty(nb)
    b_lat = np.empty(nb)
    for j in range(nb):
        b_al[j] = al_all[b_i[j]]
        b_lat[j] = lat_all[b_i[j]]
    a = np.empty(nb)
    la = np.empty(nb)
    sg = np.empty(nb, np.float32)
    zone_up = np.float32(0.15)
    two = np.float32(2.0)
    nz = 0
    for j in range(nb):
        i = b_i[j]
        h = q[2, i]
        a[nz], la[nz], sg[nz] = b_al[j], b_lat[j], sigma[i]
        nz += (h > zone_up + two * sigma[i]) & (h < 1.5)
    out[0], out[1] = NO_CANOPY, np.nan
    if nz < fp[F_MIN_POINTS]:
        return
    front = _front(a, sg, nz)
    # open floor in front of the canopy, beside the path
    n_strip = n_floor = n_near = 0
    near_min = np.inf
    edge = front - fp[F_BEFORE]
    for j in range(nb):
        i = b_i[j]
        near = abs(b_lat[j]) >= check
        n_near += near
        al = b_al[j]
        near_min = min(near_min, al if near else np.inf)
        strip = near & (al < edge)
        n_strip += strip
        n_floor += strip & (abs(q[2, i]) < np.float32(0.03) + two * sigma[i])
    depth_of_strip = front - near_min if n_near else 0.0
    other = n_strip - n_floor
    out[0] = NO_FLOOR
    if (
        depth_of_strip < fp[F_STRIP]
        or n_floor < max(fp[F_MIN_POINTS] // 4, 6)
        or other > max(2.0, fp[F_CLUTTER] * (n_floor + other))
    ):
        return
    out[0] = OK
    if aligned:
        out[1] = front * s + m * c
        return
    half = max(fp[F_MIN_POINTS] // 2, 8)
    fe = np.zeros(2)
    fl = np.zeros(2)
    n_fronts = 0
    sel_a = np.empty(nz)
    sel_s = np.empty(nz, np.float32)
    for side in range(2):
        k = 0
        for i in range(nz):
            if (la[i] > 0.0) if side == 0 else (la[i] < 0.0):
                sel_a[k], sel_s[k] = a[i], sg[i]
                k += 1
        if k < half:
            continue
        e_s = _front(sel_a, sel_s, k)
        sum_near = sum_all = 0.0
        cnt_near = 0
        for i in range(nz):
            if (la[i] > 0.0) if side == 0 else (la[i] < 0.0):
                sum_all += la[i]
                if abs(a[i] - e_s) < two * sg[i]:
                    sum_near += la[i]
                    cnt_near += 1
        fe[n_fronts] = e_s
        fl[n_fronts] = sum_near / cnt_near if cnt_near else sum_all / k
        n_fronts += 1
    if n_fronts == 2 and abs(fl[0] - fl[1]) > 0.2:
        e_r, l_r = fe[1], fl[1]
        k_e = (fe[0] - fe[1]) / (fl[0] - fl[1])
    else:
        if n_fronts:
            e_r, l_r = fe[0], fl[0]
        else:
            e_r, l_r = _front(a, sg, nz), 0.0
        k_e = 0.0
    out[1] = (e_r - k_e * (c / s + l_r) + m * c / s) * s / (1.0 + k_e * m)


def roi_median(depth, r0, r1, mask):  # type: ignore[no-untyped-def]
    """:func:`~.boundary.roi_depth`'s median depth value of the valid pixels (depth units; -1
    when none is valid): rows ``r0:r1:2``, every second column, where ``mask`` is True."""

    vals = np.empty(mask.size, np.uint16)
    n = 0
    for i in range(mask.shape[0]):
        v = r0 + 2 * i
        if v >= r1:
            break
        for j in range(mask.shape[1]):
            d = depth[v, 2 * j]
            vals[n] = d
            n += mask[i, j] & (d != 0)
    if n == 0:
        return -1.0
    k = (n - 1) // 2
    lo = _select(vals, n, k)
    return float(lo) if n % 2 else 0.5 * (float(lo) + float(_select(vals, n, k + 1)))


def _select(vals, n, k):  # type: ignore[no-untyped-def]
    """The ``k``-th smallest of the uint16 ``vals[:n]`` (0-based): by a histogram of the high
    bytes, then one of the low bytes within the high byte that holds it."""

    hi = np.zeros(256, np.int64)
    for i in range(n):
        hi[vals[i] >> 8] += 1
    b = 0
    while k >= hi[b]:
        k -= hi[b]
        b += 1
    lo = np.zeros(256, np.int64)
    for i in range(n):
        if vals[i] >> 8 == b:
            lo[vals[i] & 255] += 1
    c = 0
    while k >= lo[c]:
        k -= lo[c]
        c += 1
    return b * 256 + c


_LOOPS = Loops(
    globals(),
    ("_front", "_select"),
    {
        "estimate": "float32[:, ::1], float32[::1], float64, float64, float64[::1], boolean, "
        "float64[::1]",
        "roi_median": "uint16[:, ::1], int64, int64, boolean[:, ::1]",
    },
    sums=("_window_sums",),
)


def loops() -> Any:
    """The compiled loops (``estimate``, ``roi_median``), compiled or loaded from numba's cache
    on first use."""

    return _LOOPS.get()
