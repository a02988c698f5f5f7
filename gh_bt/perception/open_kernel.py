"""Compiled loop of the open search's candidates (:func:`~.open_search.open_candidates`).

:func:`candidates` builds the histogram over height, slope and offset, the slabs' ridge scores,
the windows' pair scores and picks the best pairs with the same suppression of their
neighbours, all in integers from the numpy path's bins (the same single-precision operations
in the same order): the same candidates in the same order.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gh_bt.perception.kernel import Loops

__all__ = ["loops"]

#: ``fp`` of :func:`candidates`: the offset of bin 1 (bins), the inverse bin width (1/m), the
#: inverse height bin (1/m), the height histogram's top (m), the tall points' weight
F_OFFSET, F_INV_BIN, F_INV_HBIN, F_H_TOP, F_TALL_W = range(5)
#: ``ip``: height bins, window bins, the band's reach down and up, the tall points' first and
#: last bin above a slab's top, the window step, the least ridge score, the most candidates
(
    I_NH, I_WB, I_DOWN, I_UP, I_TALL_FROM, I_TALL_UP, I_STEP, I_MIN_RIDGE, I_MAX,
) = range(9)  # fmt: skip


def candidates(  # type: ignore[no-untyped-def]
    qx, qy, h, sigma_up, slopes_bins, n_bins, tops, gaps, partner, allowed, centre, fp, ip
):
    """The best pairs as rows (slab, slope, gap, window, score) int64, best first.

    ``tops``: each slab's top (height bin); ``gaps``: the gaps tried (bins); ``partner``,
    ``allowed``, ``centre`` (G, n_win): each pair's left window, whether it is in range, its
    centre (m)."""

    n = sigma_up.size
    n_k = slopes_bins.size
    n_h = ip[I_NH]
    n_row = n_bins + 2
    keep_lo, keep_up = np.float32(0.005), np.float32(fp[F_H_TOP])
    two5 = np.float32(2.5)
    inv_hbin = np.float32(fp[F_INV_HBIN])
    inv_bin = np.float32(fp[F_INV_BIN])
    offset = np.float32(fp[F_OFFSET])
    top = np.float32(n_bins + 1.0)
    zero = np.float32(0.0)
    sel = np.empty(n, np.int64)
    ns = 0
    for i in range(n):
        sel[ns] = i
        ns += (h[i] > sigma_up[i] * two5) & (h[i] > keep_lo) & (h[i] < keep_up)
    out = np.zeros((ip[I_MAX], 5), np.int64)
    if ns < 8:
        return out[:0]
    hist = np.zeros((n_h, n_k, n_row), np.int32)
    for t in range(ns):
        i = sel[t]
        hb = int(h[i] * inv_hbin)
        by = qy[i] * inv_bin
        bx = qx[i]
        for k in range(n_k):
            off = by - slopes_bins[k] * bx
            off = off + offset
            off = min(max(off, zero), top)
            hist[hb, k, int(off)] += 1
    # cum[i]: the points below height bin i (inner offset bins only)
    cum = np.zeros((n_h + 1, n_k, n_bins), np.int32)
    for hb in range(n_h):
        for k in range(n_k):
            for b in range(n_bins):
                cum[hb + 1, k, b] = cum[hb, k, b] + hist[hb, k, b + 1]
    n_slab = tops.size
    wb, step = ip[I_WB], ip[I_STEP]
    n_win = partner.shape[1]
    ridge = np.zeros((n_slab, n_k, n_win), np.int64)
    cs = np.zeros(n_bins + 1, np.int64)
    for ti in range(n_slab):
        t0 = tops[ti]
        lo_b, hi_b = t0 - ip[I_DOWN], t0 + ip[I_UP]
        tall_hi, tall_lo = min(t0 + ip[I_TALL_UP], n_h), t0 + ip[I_TALL_FROM]
        for k in range(n_k):
            run = 0
            for b in range(n_bins):
                band = cum[hi_b, k, b] - cum[lo_b, k, b]
                tall = cum[tall_hi, k, b] - cum[tall_lo, k, b]
                run += band - int(tall * fp[F_TALL_W])
                cs[b + 1] = run
            for j in range(n_win):
                ridge[ti, k, j] = max(np.int32(cs[wb + step * j] - cs[step * j]), 0)
    n_g = gaps.size
    block = n_g * n_win
    pair = np.zeros((n_slab * n_k, block), np.int32)
    # per (slab, slope) block its largest score and the first place of it (C order)
    bmax = np.zeros(n_slab * n_k, np.int64)
    bat = np.zeros(n_slab * n_k, np.int64)
    for ti in range(n_slab):
        for k in range(n_k):
            bi = ti * n_k + k
            for gi in range(n_g):
                for j in range(n_win):
                    if allowed[gi, j]:
                        v = min(ridge[ti, k, j], ridge[ti, k, partner[gi, j]])
                        pair[bi, gi * n_win + j] = v
                        if v > bmax[bi]:
                            bmax[bi], bat[bi] = v, gi * n_win + j
    best = bmax.max()
    found = 0
    while found < ip[I_MAX] and best > 0:
        # the first maximum in C order, as np.argmax: the first block with the largest maximum
        bi = 0
        for b2 in range(1, n_slab * n_k):
            if bmax[b2] > bmax[bi]:
                bi = b2
        sc = bmax[bi]
        ti, k = bi // n_k, bi % n_k
        gi, jj = bat[bi] // n_win, bat[bi] % n_win
        if sc < max(ip[I_MIN_RIDGE], best // 4):
            break
        out[found, 0], out[found, 1], out[found, 2], out[found, 3] = ti, k, gi, jj
        out[found, 4] = sc
        found += 1
        # the same pair in other slabs, slopes and gauges nearby is not another candidate
        c = centre[gi, jj]
        for g2 in range(n_g):
            if abs(gaps[g2] - gaps[gi]) > 5:
                continue
            for j2 in range(n_win):
                if abs(centre[g2, j2] - c) < 0.10:
                    col = g2 * n_win + j2
                    for b2 in range(n_slab * n_k):
                        pair[b2, col] = 0
        for b2 in range(n_slab * n_k):  # blocks whose maximum was suppressed: look again
            if pair[b2, bat[b2]] != bmax[b2]:
                m2, a2 = 0, 0
                for col in range(block):
                    if pair[b2, col] > m2:
                        m2, a2 = np.int64(pair[b2, col]), col
                bmax[b2], bat[b2] = m2, a2
    return out[:found]


_LOOPS = Loops(
    globals(),
    (),
    {
        "candidates": "float32[::1], float32[::1], float32[::1], float32[::1], float32[::1], "
        "int64, int64[::1], int64[::1], int64[:, ::1], int64[:, ::1], float64[:, ::1], "
        "float64[::1], int64[::1]"
    },
)


def loops() -> Any:
    """The compiled loop (``candidates``), compiled or loaded from numba's cache on first use."""

    return _LOOPS.get()
