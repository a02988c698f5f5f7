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

from gh_bt.perception.lsq import normal_equations_rows, solve3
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
    hi_h = params.pipe_height_m + r + 0.02 + 2.0 * sigma
    reach = g.half_span + g.max_slope * float(qx.max(initial=0.0))
    band = np.flatnonzero((h > lo_h) & (h < hi_h) & (np.abs(qy) < reach))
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
    left = np.take_along_axis(win, g.partner, axis=1)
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
    partner: np.ndarray  # (K, n_win) window index a gauge to the left (clipped)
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
        (np.arange(n_slopes) * n_bins)[:, None], np.minimum(jl, n_win - 1), allowed, centre,
    )  # fmt: skip


def fit_pair_rays(
    origin: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    dz: np.ndarray,
    z: np.ndarray,
    sigma: np.ndarray,
    side: np.ndarray,
    start: PairGuess | PairFit,
    params: PerceptionParams,
    *,
    iterations: int = 3,
    margin_m: float = 0.012,
    wide_margin_m: float | None = None,
) -> PairFit:
    """Refine the pair by comparing measured depth with the depth the model predicts per pixel.

    Each pixel's ray (floor frame: common ``origin``, directions ``dx, dy, dz`` per unit optical
    depth) is intersected with its pipe's cylinder; where it hits, the predicted optical depth
    is compared with the measured ``z`` (m). Unlike the point-to-surface distance this never
    mistakes a floor pixel beside a pipe for a pipe pixel, which matters far away where the depth
    noise is as large as the pipe. Gauss-Newton with Tukey weights on ``(z - predicted) / sigma``.

    Only pixels whose ray passes within ``margin_m`` of the pipes take part. From a coarse
    ``PairGuess`` with ``wide_margin_m`` set, one step with that margin and a wide noise scale
    comes first.
    """

    c, m = start.c, start.m
    wide = not isinstance(start, PairFit)
    dh = 0.0 if wide else start.dh
    all_pts = (dx, dy, dz, z, sigma, side)
    pts = all_pts
    if wide and wide_margin_m is not None:
        pts = _near_pipes(origin, pts, c, m, dh, params.pipe_radius_m + wide_margin_m, params)
        # the wide step only positions the pipes for the fine fit: every second pixel will do
        half = tuple(a[::2] for a in pts)
        c, m, dh, _, _ = _gauss_newton(origin, half, c, m, dh, params, 1, True)
        wide = False
    pts = _near_pipes(origin, pts, c, m, dh, params.pipe_radius_m + margin_m, params)
    c, m, dh, it, (ok, e, w, lam) = _gauss_newton(origin, pts, c, m, dh, params, iterations, wide)
    dx, dy, dz, z, sigma, side = pts
    ox = float(origin[0])
    raised = _raised_fractions(origin, all_pts, c, m, dh, params)
    inlier = ok & (w > 0) & (np.abs(e) < 2.5 * sigma)
    stats = []
    for k, sgn in enumerate((1.0, -1.0)):
        mine = side == sgn
        sel = inlier & mine
        n = int(sel.sum())
        agree = 0.0
        if n >= 2:
            xs = ox + lam[sel] * dx[sel]
            lo, hi = float(xs.min()), float(xs.max())
            extent = hi - lo
            rms = float(np.sqrt(np.mean((e[sel] / sigma[sel]) ** 2)))
            # Over the stretch where the pipe was seen (pipes start and end): pixels that see
            # *through* the model pipe contradict it; nearer depth (a leaf on it) does not.
            hx = ox + lam * dx
            through = ok & mine & (hx >= lo) & (hx <= hi) & (e > 2.5 * sigma)
            agree = n / (n + int(np.count_nonzero(through)))
        else:
            extent, rms = 0.0, float("inf")
        stats.append(PipeStats(n, extent, rms, raised[k], agree))
    return PairFit(c, m, dh, (stats[0], stats[1]), it)


def _near_pipes(
    origin: np.ndarray,
    pts: tuple[np.ndarray, ...],
    c: float,
    m: float,
    dh: float,
    reach_m: float,
    params: PerceptionParams,
) -> tuple[np.ndarray, ...]:
    """The pixels whose ray passes within ``reach_m`` of its pipe's axis."""

    dx, dy, dz, z, sigma, side = pts
    ox, oy, oz = (float(v) for v in origin)
    s = math.sqrt(1.0 + m * m)
    u0 = (oy - c - m * ox) / s - (params.gauge_m / 2.0) * side
    du = (dy - m * dx) / s
    w0 = oz - (params.pipe_height_m + dh)
    a = du * du + dz * dz
    b = u0 * du + w0 * dz
    near = np.flatnonzero(b * b > a * (u0 * u0 + (w0 * w0 - reach_m * reach_m)))
    return dx[near], dy[near], dz[near], z[near], sigma[near], side[near]


def _gauss_newton(
    origin: np.ndarray,
    pts: tuple[np.ndarray, ...],
    c: float,
    m: float,
    dh: float,
    params: PerceptionParams,
    iterations: int,
    wide: bool,
) -> tuple[float, float, float, int, tuple[np.ndarray, ...]]:
    """Gauss-Newton iterations of the ray-cylinder fit; returns (c, m, dh, iterations, state)."""

    dx, dy, dz, z, sigma, side = pts
    r = params.pipe_radius_m
    ox, oy, oz = (float(v) for v in origin)
    half_g_side = (params.gauge_m / 2.0) * side
    prior_dh = 1.0 / (0.02**2)
    inv_var = 1.0 / (sigma * sigma)
    inv_tukey = 1.0 / (_TUKEY * sigma)
    inv_tukey_wide = 1.0 / (_TUKEY * np.maximum(sigma, 0.02))
    dz2 = dz * dz
    graze = (0.15 * r) ** 2
    it = 0
    ok = np.zeros(z.shape, bool)
    e = np.zeros_like(z)
    w = np.zeros_like(z)
    lam = np.zeros_like(z)
    g = np.empty((3, z.size))  # Jacobian rows (contiguous): d lambda / d(c, m, dh)
    for it in range(1, iterations + 1):
        s = math.sqrt(1.0 + m * m)
        inv_s = 1.0 / s
        u0 = (oy - c - m * ox) * inv_s - half_g_side
        du = dy - m * dx
        du *= inv_s
        w0 = oz - (params.pipe_height_m + dh)
        a = du * du
        a += dz2
        b = u0 * du
        b += w0 * dz
        disc = u0 * u0
        disc += w0 * w0 - r * r
        disc *= a
        np.subtract(b * b, disc, out=disc)
        ok = disc > graze * a
        np.maximum(disc, 1e-12, out=disc)
        sq = np.sqrt(disc, out=disc)
        lam = b + sq
        lam /= a
        np.negative(lam, out=lam)
        ok &= lam > 0
        e = z - lam
        uu = e * (inv_tukey_wide if it == 1 and wide else inv_tukey)
        w = uu * uu
        np.subtract(1.0, w, out=w)
        np.maximum(w, 0.0, out=w)
        w *= w
        w *= inv_var
        w *= ok
        inv_sq = 1.0 / sq
        uu = lam * du
        uu += u0  # U: horizontal offset of the hit point from the pipe axis
        us = uu * inv_sq
        px = lam * dx
        px += ox
        np.multiply(us, -inv_s, out=g[0])
        uu += half_g_side
        uu *= us
        uu *= m * inv_s * inv_s
        np.multiply(g[0], px, out=g[1])
        g[1] -= uu
        wz = lam * dz
        wz += w0
        np.multiply(wz, inv_sq, out=g[2])
        np.negative(g[2], out=g[2])
        mat, rhs = normal_equations_rows(g, w, e)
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
    return c, m, dh, it, (ok, e, w, lam)


def _raised_fractions(
    origin: np.ndarray,
    pts: tuple[np.ndarray, ...],
    c: float,
    m: float,
    dh: float,
    params: PerceptionParams,
) -> tuple[float, float]:
    """Per pipe (left, right): share of the points over its footprint that stand well above it.

    A pipe is a ridge: seen from above, what lies over its footprint is the pipe (or a leaf on
    it). A wall or the canopy edge at pipe height fails this test.
    """

    dx, dy, dz, z, sigma, side = pts
    r = params.pipe_radius_m
    s = math.sqrt(1.0 + m * m)
    qx = origin[0] + z * dx
    qy = origin[1] + z * dy
    h = origin[2] + z * dz
    dhor = (qy - c - m * qx) * (1.0 / s) - (params.gauge_m / 2.0) * side
    over = np.abs(dhor) < r
    tall = over & (h > params.pipe_height_m + dh + r + np.maximum(0.04, 3.0 * sigma))
    out = []
    for sgn in (1.0, -1.0):
        mine = side == sgn
        n_over = int(np.count_nonzero(over & mine))
        out.append(np.count_nonzero(tall & mine) / n_over if n_over else 1.0)
    return out[0], out[1]
