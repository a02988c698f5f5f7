"""How well each pipe of a fitted pair is supported by the depth, and the checks on it.

:func:`pipe_stats` counts a fit's inliers, the stretch over which each pipe was seen, its RMS
residual and how many of its pixels agree with the model; :func:`raised_fractions` tells a ridge
(a pipe, seen from above) from a wall or the canopy edge at pipe height; :func:`pipe_checks`
says why a pair's pipes are not a rail's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gh_bt.perception.params import PerceptionParams
from gh_bt.perception.pipe_rays import DU, DZ, N_MONO, SIGMA, U0, PipePixels, Z, _ray_coefficients


@dataclass(frozen=True)
class PipeStats:
    """How well one pipe of the pair is supported by the data."""

    inliers: int
    extent_m: float
    rms_sigma: float
    raised_fraction: float
    agreement: float = 1.0  # inliers / (inliers + pixels that see through the model pipe)


#: A pipe candidate with more than this share of its points raised above it is not a ridge.
MAX_RAISED_FRACTION = 0.35


def pipe_checks(pipes: tuple[PipeStats, PipeStats], p: PerceptionParams) -> str:
    """Why a fitted pair's pipes are not a rail's (support, extent, agreement, ridge), or ""."""

    for name, st in zip(("left", "right"), pipes, strict=True):
        if st.inliers < p.min_pipe_inliers:
            return f"{name} pipe not found ({st.inliers} supporting points)"
        if st.extent_m < p.min_pipe_extent_m:
            return f"{name} pipe seen over only {st.extent_m:.2f} m"
        if st.agreement < p.min_pipe_agreement:
            return (
                f"{name} pipe model disagrees with the depth "
                f"({100 * st.agreement:.0f} % of its pixels agree)"
            )
        if st.raised_fraction > MAX_RAISED_FRACTION:
            return f"{name} pipe candidate is not a ridge (something tall stands on it)"
    return ""


def pipe_stats(
    pts: PipePixels,
    ok: np.ndarray,
    e: np.ndarray,
    w: np.ndarray,
    px: np.ndarray,
    raised: tuple[float, float],
) -> tuple[PipeStats, PipeStats]:
    """Per pipe (left, right) the support of a fit from its last evaluation on ``pts``: hits
    ``ok``, residuals ``e`` (m), weights ``w``, hit x ``px`` (m), and the raised fractions."""

    sigma = pts.data[SIGMA]
    r2 = e / sigma
    inlier = w > 0.0
    inlier &= np.abs(r2) < 2.5
    # Pixels that see *through* the model pipe contradict it; nearer depth (a leaf) does not.
    through = r2 > 2.5
    through &= ok
    r2 *= r2
    stats = []
    for k, sl in enumerate((slice(0, pts.split), slice(pts.split, None))):
        sel = inlier[sl]
        n = int(np.count_nonzero(sel))
        agree = 0.0
        if n >= 2:
            xs = px[sl][sel]
            lo, hi = float(np.minimum.reduce(xs)), float(np.maximum.reduce(xs))
            extent = hi - lo
            rms = math.sqrt(float(r2[sl] @ sel) / n)
            # ... counted over the stretch where the pipe was seen (pipes start and end)
            hx = px[sl]
            seen = hx >= lo
            seen &= hx <= hi
            seen &= through[sl]
            agree = n / (n + int(np.count_nonzero(seen)))
        else:
            extent, rms = 0.0, float("inf")
        stats.append(PipeStats(n, extent, rms, raised[k], agree))
    return stats[0], stats[1]


def raised_fractions(
    pix: PipePixels, c: float, m: float, dh: float, params: PerceptionParams
) -> tuple[float, float]:
    """Per pipe (left, right): share of the points over its footprint that stand well above it.

    A pipe is a ridge: seen from above, what lies over its footprint is the pipe (or a leaf on
    it). A wall or the canopy edge at pipe height fails this test.
    """

    r = params.pipe_radius_m
    coef = _ray_coefficients(pix.origin, c, m, dh, r, params)
    du, u0 = coef[[DU, U0]] @ pix.data[:N_MONO]
    # horizontal offset of each measured point from its pipe's axis: u0 + z du
    z, sigma = pix.data[Z], pix.data[SIGMA]
    du *= z
    du += u0
    over = np.abs(du) < r
    # height above the axis top: h = oz + z dz > pipe_height + dh + r + max(0.04, 3 sigma)
    top = z * pix.data[DZ]
    top -= np.maximum(0.04, 3.0 * sigma)
    tall = top > params.pipe_height_m + dh + r - float(pix.origin[2])
    tall &= over
    out = []
    for sl in (slice(0, pix.split), slice(pix.split, None)):
        n_over = int(np.count_nonzero(over[sl]))
        out.append(np.count_nonzero(tall[sl]) / n_over if n_over else 1.0)
    return out[0], out[1]
