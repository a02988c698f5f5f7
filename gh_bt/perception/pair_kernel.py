"""Compiled loop of the coarse pair search's histograms (:func:`~.pair_search.search_pair`).

:func:`pair_scores` selects the points at pipe height, bins them by ``qy - m qx`` over the
slope fan, forms each slope's window counts and the pair score (the weaker of a window and the
one a gauge to its left), and for high or thin pipes the ridge-aware score with the points
standing above the pipes counted against each window. Its bins are the numpy path's to the bit
(the same single-precision operations in the same order); the peaks are picked in Python, one
at a time as they are asked for.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gh_bt.perception.kernel import Loops

__all__ = ["loops"]

#: ``fp`` of :func:`pair_scores`: the band's bottom, the band's top over twice the height
#: noise, 1 when the band starts near the floor (then points must also stand 2.5 height
#: noises above it), the ridge's clearance over the height noise three times, the ridge's reach,
#: 1 when the ridge score is wanted, the offset of bin 1 (bins), the inverse bin width (1/m)
F_LO, F_HI, F_NEAR_FLOOR, F_TALL_LO, F_TALL_HI, F_RIDGE, F_OFFSET, F_INV_BIN = range(8)


def _counts(qx, qy, idx, n, slopes_bins, n_bins, wb, offset, inv_bin, win):  # type: ignore[no-untyped-def]
    """Per slope and window the points ``idx[:n]`` in it (:func:`~.pair_search._window_counts`)
    into ``win`` (K, n_win)."""

    n_k = slopes_bins.size
    hist = np.zeros((n_k, n_bins + 2), np.int64)
    top = np.float32(n_bins + 1.0)
    zero = np.float32(0.0)
    for t in range(n):
        i = idx[t]
        by = qy[i] * inv_bin
        bx = qx[i]
        for k in range(n_k):
            off = by - slopes_bins[k] * bx
            off = off + offset
            off = min(max(off, zero), top)
            hist[k, int(off)] += 1
    n_win = win.shape[1]
    for k in range(n_k):
        run = 0
        cs = np.zeros(n_bins + 1, np.int64)
        for b in range(n_bins):
            run += hist[k, b + 1]
            cs[b + 1] = run
        for j in range(n_win):
            win[k, j] = cs[j + wb] - cs[j]


def _pair(win, partner_flat, allowed, out):  # type: ignore[no-untyped-def]
    """:func:`~.pair_search._pair_score` into ``out``."""

    n_k, n_win = win.shape
    for k in range(n_k):
        for j in range(n_win):
            p = partner_flat[k, j]
            left = win[p // n_win, p % n_win]
            out[k, j] = min(win[k, j], left) * allowed[k, j]


def pair_scores(qx, qy, h, sigma, fp, slopes_bins, n_bins, wb, partner_flat, allowed):  # type: ignore[no-untyped-def]
    """(plain score, ridge score (empty unless asked for), points in the band), the scores
    (K, n_win) int64."""

    n = sigma.size
    lo, hi = np.float32(fp[F_LO]), np.float32(fp[F_HI])
    two, clear = np.float32(2.0), np.float32(2.5)
    near_floor = fp[F_NEAR_FLOOR] != 0.0
    band = np.empty(n, np.int64)
    nb = 0
    for i in range(n):
        band[nb] = i
        keep = (h[i] < sigma[i] * two + hi) & (h[i] > lo)
        if near_floor:
            keep &= h[i] > sigma[i] * clear
        nb += keep
    n_k = slopes_bins.size
    n_win = n_bins + 1 - wb
    plain = np.zeros((n_k, n_win), np.int64)
    ridge = np.zeros((0, n_win), np.int64)
    if nb < 4:
        return plain, ridge, nb
    offset, inv_bin = np.float32(fp[F_OFFSET]), np.float32(fp[F_INV_BIN])
    win = np.empty((n_k, n_win), np.int64)
    _counts(qx, qy, band, nb, slopes_bins, n_bins, wb, offset, inv_bin, win)
    _pair(win, partner_flat, allowed, plain)
    if fp[F_RIDGE] == 0.0:
        return plain, ridge, nb
    three = np.float32(3.0)
    t_lo, t_hi = np.float32(fp[F_TALL_LO]), np.float32(fp[F_TALL_HI])
    na = 0
    for i in range(n):
        band[na] = i
        na += (h[i] > sigma[i] * three + t_lo) & (h[i] < t_hi)
    above = np.zeros((n_k, n_win), np.int64)
    if na:
        _counts(qx, qy, band, na, slopes_bins, n_bins, wb, offset, inv_bin, above)
    for k in range(n_k):
        for j in range(n_win):
            above[k, j] = max(win[k, j] - int(above[k, j] * 0.5), 0)
    ridge = np.empty((n_k, n_win), np.int64)
    _pair(above, partner_flat, allowed, ridge)
    return plain, ridge, nb


_LOOPS = Loops(
    globals(),
    ("_counts", "_pair"),
    {
        "pair_scores": "float32[::1], float32[::1], float32[::1], float32[::1], float64[::1], "
        "float32[::1], int64, int64, int64[:, ::1], int64[:, ::1]"
    },
)


def loops() -> Any:
    """The compiled loop (``pair_scores``), compiled or loaded from numba's cache on first use."""

    return _LOOPS.get()
