"""Finding the pipe pair: a coarse pair search and a robust two-cylinder fit.

Both work in the floor frame (:mod:`gh_bt.perception.floor`): ``qx`` forward, ``qy`` left,
``h`` height above the floor (m). A rail pair is modelled as two horizontal cylinders of the known
radius whose axes are at the known height, parallel, and ``gauge`` apart (perpendicular distance)::

    left / right axis:   qy = c + m * qx + sign * gauge * sqrt(1 + m^2) / 2,   h = pipe_height + dh

with ``c`` the centreline's offset at ``qx = 0``, ``m = tan(yaw)`` and ``dh`` a small height
correction. ``search_pair`` finds a starting ``(c, m)`` from a histogram of raised points over a
fan of slopes; ``fit_pair`` refines ``(c, m, dh)`` by Gauss-Newton on the point-to-surface
distance with Tukey weights scaled by each point's depth noise, so leaves and stray points do not
pull the fit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from gh_bt.perception.lsq import solve3
from gh_bt.perception.params import PerceptionParams

_BIN_M = 0.01
_WINDOW_BINS = 6
_TUKEY = 4.685
#: Largest correction of the pipe height relative to the fitted floor (m).
_DH_MAX = 0.025


@dataclass(frozen=True)
class PairGuess:
    """Coarse pair position in the floor frame: centreline offset (m), slope, support (points)."""

    c: float
    m: float
    score: int


@dataclass(frozen=True)
class PipeStats:
    """How well one pipe of the pair is supported by the data."""

    inliers: int
    extent_m: float
    rms_sigma: float
    raised_fraction: float
    agreement: float = 1.0  # inliers / (inliers + pixels that see through the model pipe)


@dataclass(frozen=True)
class PairFit:
    """Refined pair in the floor frame and per-pipe support (index 0 left, 1 right)."""

    c: float
    m: float
    dh: float
    pipes: tuple[PipeStats, PipeStats]
    iterations: int


def search_pair(
    qx: np.ndarray,
    qy: np.ndarray,
    h: np.ndarray,
    sigma: np.ndarray,
    params: PerceptionParams,
    max_candidates: int = 3,
) -> list[PairGuess]:
    """Coarse search for rail pairs among raised floor-frame points, best first.

    ``sigma`` is each point's height noise (m). Points at pipe height are binned by
    ``qy - m * qx`` for a fan of slopes ``m``; a pair shows
    as two peaks ``gauge`` apart, scored by the smaller of the two peaks' support. Returns up to
    ``max_candidates`` distinct peaks of that score within ``max_lateral_m`` (each is verified by
    the fine fit; a false one is rejected there), or an empty list.
    """

    r = params.pipe_radius_m
    g = _search_grid(params)
    lo_h = params.pipe_height_m - r - 0.01
    reach = g.half_span + g.max_slope * float(qx.max(initial=0.0))
    hi_h = sigma * 2.0
    hi_h += params.pipe_height_m + r + 0.02
    sel = h < hi_h
    sel &= h > lo_h
    band = np.flatnonzero(sel)
    band = band[np.abs(qy[band]) < reach]
    if band.size < 4:
        return []
    bx, by = qx[band], qy[band]
    off = by[None, :] - g.slopes[:, None] * bx[None, :]
    off += g.half_span
    off *= 1.0 / _BIN_M
    b = off.astype(np.int64)
    ok = (off >= 0.0) & (b < g.n_bins)
    b += g.row_base
    hist = np.bincount(b[ok], minlength=g.slopes.size * g.n_bins).reshape(g.slopes.size, -1)
    cs = np.zeros((g.slopes.size, g.n_bins + 1), np.int64)
    np.cumsum(hist, axis=1, out=cs[:, 1:])
    win = cs[:, _WINDOW_BINS:] - cs[:, :-_WINDOW_BINS]  # win[k, j] = sum hist[k, j:j+W]
    left = np.take(win, g.partner_flat)  # the window a gauge to the left of each
    score = np.minimum(win, left)
    score *= g.allowed
    out: list[PairGuess] = []
    best = int(score.max())
    for _ in range(max_candidates):
        flat = int(np.argmax(score))
        kk, jj = divmod(flat, score.shape[1])
        sc = int(score[kk, jj])
        if sc < max(3, best // 4):
            break
        c = float(g.centre[kk, jj])
        out.append(PairGuess(c, float(g.slopes[kk]), sc))
        k0, k1 = max(kk - 3, 0), kk + 4
        rows = score[k0:k1]
        rows[np.abs(g.centre[k0:k1] - c) < 0.10] = 0
    return out


@dataclass(frozen=True)
class _SearchGrid:
    """The slope fan and offset bins of :func:`search_pair`, fixed for given parameters."""

    slopes: np.ndarray
    max_slope: float
    half_span: float
    n_bins: int
    row_base: np.ndarray  # (K, 1) offset of each slope's histogram row
    partner_flat: np.ndarray  # (K, n_win) flat index of the window a gauge to the left (clipped)
    allowed: np.ndarray  # (K, n_win) 1 where the partner exists and the centre is in range
    centre: np.ndarray  # (K, n_win) pair centre offset (m)


@functools.lru_cache(maxsize=16)
def _search_grid(params: PerceptionParams) -> _SearchGrid:
    n_slopes = 2 * int(math.ceil(math.degrees(params.max_yaw))) + 1
    slopes = np.tan(np.linspace(-params.max_yaw, params.max_yaw, n_slopes))
    half_span = params.max_lateral_m + params.gauge_m / 2.0 + 0.1
    n_bins = int(math.ceil(2.0 * half_span / _BIN_M))
    n_win = n_bins + 1 - _WINDOW_BINS
    gap = np.rint(params.gauge_m * np.sqrt(1.0 + slopes * slopes) / _BIN_M).astype(np.int64)
    j = np.arange(n_win)[None, :]
    jl = j + gap[:, None]
    centre = -half_span + (j + _WINDOW_BINS / 2.0 + gap[:, None] / 2.0) * _BIN_M
    allowed = ((jl < n_win) & (np.abs(centre) <= params.max_lateral_m)).astype(np.int64)
    return _SearchGrid(
        slopes, float(slopes[-1]), half_span, n_bins,
        (np.arange(n_slopes) * n_bins)[:, None],
        np.minimum(jl, n_win - 1) + (np.arange(n_slopes) * n_win)[:, None], allowed, centre,
    )  # fmt: skip


#: Rows of :attr:`PipePixels.data`.
DX, DY, DZ, Z, SIGMA, HG = range(6)


@dataclass(frozen=True)
class PipePixels:
    """Depth pixels sampled along both pipes' predicted images, in the floor frame.

    Attributes:
        origin: the common origin of the pixels' rays, the camera centre (floor frame, m).
        data: (6, n) float64, one pixel per column; rows ``DX, DY, DZ`` its ray direction per
            unit optical depth (floor frame), ``Z`` its measured optical depth (m), ``SIGMA`` the
            depth noise there (m), ``HG`` the signed half gauge of its pipe (+gauge/2 for the
            left pipe, -gauge/2 for the right one, m).
        split: the first ``split`` columns are the left pipe's pixels, the rest the right's.
    """

    origin: np.ndarray
    data: np.ndarray
    split: int

    def take(self, idx: np.ndarray) -> PipePixels:
        """The pixels at the ascending column indices ``idx`` (one gather for all rows)."""

        split = int(np.searchsorted(idx, self.split))
        return PipePixels(self.origin, np.take(self.data, idx, axis=1), split)


def fit_pair_rays(
    pix: PipePixels,
    start: PairGuess | PairFit,
    params: PerceptionParams,
    *,
    iterations: int = 3,
    margin_m: float = 0.012,
) -> PairFit:
    """Refine the pair by comparing measured depth with the depth the model predicts per pixel.

    Each pixel's ray is intersected with its pipe's cylinder; where it hits, the predicted
    optical depth is compared with the measured one (m). Unlike the point-to-surface distance
    this never mistakes a floor pixel beside a pipe for a pipe pixel, which matters far away
    where the depth noise is as large as the pipe. Gauss-Newton with Tukey weights on
    ``(z - predicted) / sigma``.

    From a coarse ``PairGuess`` one step on every second pixel with a wide noise scale (at
    least 2 cm, so a guess a few centimetres off still finds its pipes) comes first; only rays
    that hit the model cylinders take part in a step. Then ``iterations`` fine steps on the
    pixels whose ray passes within ``margin_m`` of its pipe's axis.
    """

    c, m = start.c, start.m
    dh = start.dh if isinstance(start, PairFit) else 0.0
    if isinstance(start, PairGuess):
        half = np.ascontiguousarray(pix.data[:, ::2])  # (strided rows are slow to compute on)
        c, m, dh, _, _ = _gauss_newton(pix.origin, half, c, m, dh, params, 1, True)
    near = _near_pipes(pix, c, m, dh, params.pipe_radius_m + margin_m, params)
    pts = pix.take(near)
    c, m, dh, it, (ok, e, w, px) = _gauss_newton(pts.origin, pts.data, c, m, dh, params,
                                                 iterations, False)  # fmt: skip
    raised = _raised_fractions(pix, c, m, dh, params)
    sigma = pts.data[SIGMA]
    inlier = (w > 0.0) & (np.abs(e) < 2.5 * sigma)
    # Pixels that see *through* the model pipe contradict it; nearer depth (a leaf) does not.
    through = ok & (e > 2.5 * sigma)
    r2 = e / sigma
    r2 *= r2
    stats = []
    for k, sl in enumerate((slice(0, pts.split), slice(pts.split, None))):
        sel = inlier[sl]
        n = int(np.count_nonzero(sel))
        agree = 0.0
        if n >= 2:
            xs = px[sl][sel]
            lo, hi = float(xs.min()), float(xs.max())
            extent = hi - lo
            rms = math.sqrt(float(r2[sl] @ sel) / n)
            # ... counted over the stretch where the pipe was seen (pipes start and end)
            hx = px[sl]
            n_through = int(np.count_nonzero(through[sl] & (hx >= lo) & (hx <= hi)))
            agree = n / (n + n_through)
        else:
            extent, rms = 0.0, float("inf")
        stats.append(PipeStats(n, extent, rms, raised[k], agree))
    return PairFit(c, m, dh, (stats[0], stats[1]), it)


def _near_pipes(
    pix: PipePixels, c: float, m: float, dh: float, reach_m: float, params: PerceptionParams
) -> np.ndarray:
    """Column indices (ascending) of the pixels whose ray passes within ``reach_m`` of its pipe's
    axis."""

    dx, dy, dz, _, _, hg = pix.data
    ox, oy, oz = pix.origin.tolist()
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    u0 = (oy - c - m * ox) * inv_s - hg
    du = dy - m * dx
    du *= inv_s
    w0 = oz - (params.pipe_height_m + dh)
    a = du * du
    a += dz * dz
    b = u0 * du
    b += w0 * dz
    u0 *= u0
    u0 += w0 * w0 - reach_m * reach_m
    u0 *= a
    b *= b
    return np.flatnonzero(b > u0)


def _gauss_newton(
    origin: np.ndarray,
    data: np.ndarray,
    c: float,
    m: float,
    dh: float,
    params: PerceptionParams,
    iterations: int,
    wide: bool,
) -> tuple[float, float, float, int, tuple[np.ndarray, ...]]:
    """Gauss-Newton iterations of the ray-cylinder fit on :class:`PipePixels` data rows.

    Returns (c, m, dh, iterations run, state) with the state of the last evaluation: per pixel
    whether its ray hits its cylinder, the residual ``z - predicted`` (m), the weight, and the
    hit point's floor-frame x (m).
    """

    dx, dy, dz, z, sigma, hg = data
    n = z.size
    r = params.pipe_radius_m
    ox, oy, oz = origin.tolist()
    prior_dh = 1.0 / (0.02**2)
    # work rows, reused every iteration (no temporaries): dun = -du, bn = -b, t scratch
    inv_var, inv_tk, dz2, dun, a, bn, sq, lam, t, u = np.empty((10, n))
    gw = np.empty((3, n))
    g = np.empty((3, n))  # Jacobian rows: d lambda / d(c, m, dh)
    e = np.empty(n)
    w = np.empty(n)
    px = np.empty(n)
    ok = np.empty(n, bool)
    ok2 = np.empty(n, bool)
    np.multiply(sigma, sigma, out=inv_var)
    np.divide(1.0, inv_var, out=inv_var)
    if wide:
        np.maximum(sigma, 0.02, out=inv_tk)
        inv_tk *= _TUKEY
    else:
        np.multiply(sigma, _TUKEY, out=inv_tk)
    np.divide(1.0, inv_tk, out=inv_tk)
    np.multiply(dz, dz, out=dz2)
    graze = (0.15 * r) ** 2
    it = 0
    for it in range(1, iterations + 1):
        s = math.sqrt(1.0 + m * m)
        inv_s = 1.0 / s
        w0 = oz - (params.pipe_height_m + dh)
        # u = u0 = horizontal offset of the ray origin from the axis; dun = -du
        np.subtract((oy - c - m * ox) * inv_s, hg, out=u)
        np.multiply(dx, m * inv_s, out=dun)
        np.multiply(dy, inv_s, out=t)
        dun -= t
        np.multiply(dun, dun, out=a)
        a += dz2
        # bn = -b = u0 * dun - w0 * dz
        np.multiply(u, dun, out=bn)
        np.multiply(dz, w0, out=t)
        bn -= t
        # disc = b^2 - a (u0^2 + w0^2 - r^2)
        np.multiply(u, u, out=sq)
        sq += w0 * w0 - r * r
        sq *= a
        np.multiply(bn, bn, out=t)
        np.subtract(t, sq, out=sq)
        np.multiply(a, graze, out=t)
        np.greater(sq, t, out=ok)
        np.maximum(sq, 1e-12, out=sq)
        np.sqrt(sq, out=sq)
        np.subtract(bn, sq, out=lam)
        lam /= a
        np.greater(lam, 0.0, out=ok2)
        ok &= ok2
        np.subtract(z, lam, out=e)
        np.multiply(e, inv_tk, out=w)
        np.multiply(w, w, out=w)
        np.subtract(1.0, w, out=w)
        np.maximum(w, 0.0, out=w)
        w *= w
        w *= inv_var
        w *= ok
        np.divide(1.0, sq, out=sq)  # 1 / sqrt(disc)
        # U = u0 + lam du = u0 - lam dun
        np.multiply(lam, dun, out=t)
        u -= t
        # us = U / sq  -> t
        np.multiply(u, sq, out=t)
        np.multiply(t, -inv_s, out=g[0])
        np.multiply(lam, dx, out=px)
        px += ox
        np.multiply(g[0], px, out=g[1])
        u += hg
        u *= t
        u *= m * inv_s * inv_s
        g[1] -= u
        np.multiply(lam, dz, out=g[2])
        np.subtract(-w0, g[2], out=g[2])
        g[2] *= sq
        np.multiply(g, w, out=gw)
        mat = gw @ g.T
        rhs = gw @ e
        if mat[0, 0] <= 0.0:
            break
        mat[2, 2] += prior_dh
        rhs[2] -= prior_dh * dh
        step = solve3(mat, rhs)
        if step is None:
            break
        c += step[0]
        m += step[1]
        dh = min(max(dh + step[2], -_DH_MAX), _DH_MAX)
        if it >= 2 and abs(step[0]) < 2e-5 and abs(step[1]) < 1e-5:
            break
    return c, m, dh, it, (ok, e, w, px)


def _raised_fractions(
    pix: PipePixels, c: float, m: float, dh: float, params: PerceptionParams
) -> tuple[float, float]:
    """Per pipe (left, right): share of the points over its footprint that stand well above it.

    A pipe is a ridge: seen from above, what lies over its footprint is the pipe (or a leaf on
    it). A wall or the canopy edge at pipe height fails this test.
    """

    dx, dy, dz, z, sigma, hg = pix.data
    ox, oy, oz = pix.origin.tolist()
    r = params.pipe_radius_m
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    # horizontal offset of each point from its pipe's axis: (qy - c - m qx) / s - hg
    dhor = dy - m * dx
    dhor *= z
    dhor *= inv_s
    dhor += (oy - c - m * ox) * inv_s
    dhor -= hg
    over = np.abs(dhor) < r
    # height above the axis top: h = oz + z dz > pipe_height + dh + r + max(0.04, 3 sigma)
    top = z * dz
    top -= np.maximum(0.04, 3.0 * sigma)
    tall = over & (top > params.pipe_height_m + dh + r - oz)
    out = []
    for sl in (slice(0, pix.split), slice(pix.split, None)):
        n_over = int(np.count_nonzero(over[sl]))
        out.append(np.count_nonzero(tall[sl]) / n_over if n_over else 1.0)
    return out[0], out[1]
