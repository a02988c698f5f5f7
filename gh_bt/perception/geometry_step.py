"""Which geometry does a fitted pair point to? One Gauss-Newton step with the geometry free.

The fixed-geometry fit (:func:`gh_bt.perception.rails.fit_pair_rays`) ends with its last
evaluation: per pixel the residual ``e``, the Tukey weight ``w``, the rows ``u = U / sq``,
``W / sq``, ``t = T U / sq`` and ``sq``. From them, the normal equations of the same model with
two more unknowns, the gauge and the pipe radius, need only a few sums over the two pipes
separately (the gauge moves them apart: ``d lam / d gauge = -+ U / (2 sq)``; the radius
``d lam / d r = -r / sq``; see :mod:`gh_bt.perception.geometry_fit`). Their solution is the
step a free-geometry fit would take first: the gauge, radius and height the frame points to
and how well it knows them. It costs two small matrix products and a 5x5 solve, so every
accepted pair gets it; a large or significant step sends the pair to the full free fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["NO_STEP", "GeometryStep", "linear_geometry_step"]

#: Weak priors (1 / m^2) on the gauge and radius steps: they only keep the system well posed.
_PRIOR_GAUGE = 1.0 / 0.05**2
_PRIOR_RADIUS = 1.0 / 0.01**2


@dataclass(frozen=True)
class GeometryStep:
    """The first free-geometry step from a fitted pair (m) and its standard errors (m).

    Attributes:
        gauge, diameter, height: how much wider, thicker and higher than fitted the frame
            shows the rail (``height`` beyond the fit's own height correction).
        sd_gauge, sd_diameter, sd_height: their standard errors.
        offset, sd_offset: how far the pair's centreline would move sideways at ``qx = 0`` (the
            robot origin) with the geometry free, and its standard error: how much the
            reported position depends on the geometry.
    """

    gauge: float = 0.0
    diameter: float = 0.0
    height: float = 0.0
    sd_gauge: float = math.inf
    sd_diameter: float = math.inf
    sd_height: float = math.inf
    offset: float = 0.0
    sd_offset: float = math.inf


#: No step known (the fit had too little data for one).
NO_STEP = GeometryStep()


def linear_geometry_step(
    rows: np.ndarray,
    sq: np.ndarray,
    e: np.ndarray,
    w: np.ndarray,
    split: int,
    m: float,
    dh: float,
    radius_m: float,
    prior_dh: float,
) -> GeometryStep:
    """The step in (c, m, height, gauge, radius) from the fixed-geometry fit's last evaluation.

    Args:
        rows: (3, n) the rows ``U / sq``, ``W / sq``, ``T U / sq``; sq: (n,) the square root of
            the discriminant; e, w: residuals (m) and weights (1 / m^2); split: the first
            ``split`` pixels are the left pipe's.
        m, dh: the fit's slope and height correction; radius_m: the fitted radius;
        prior_dh: the height correction's prior weight (1 / m^2), as in the fit.
    """

    n = e.size
    if split < 1 or split >= n:
        return NO_STEP
    wr = rows * w
    left = (wr[:, :split] @ np.vstack((rows[:, :split], e[None, :split])).T).tolist()
    right = (wr[:, split:] @ np.vstack((rows[:, split:], e[None, split:])).T).tolist()
    isq = 1.0 / sq
    q = w * isq
    ql = (rows[:, :split] @ q[:split]).tolist() + [float(e[:split] @ q[:split])]
    qr = (rows[:, split:] @ q[split:]).tolist() + [float(e[split:] @ q[split:])]
    qq = float(q @ isq)
    # left[i][j], right[i][j]: i in (u, W, t), j in (u, W, t, e); ql, qr: (u, W, t, e) . q
    (lu, lw, lt), (ru, rw, rt) = left, right
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    i2 = inv_s * inv_s
    r = radius_m
    s_uu, d_uu = lu[0] + ru[0], lu[0] - ru[0]
    normal = np.array(
        [
            [i2 * s_uu, i2 * (lu[2] + ru[2]), inv_s * (lu[1] + ru[1]),
             0.5 * inv_s * d_uu, r * inv_s * (ql[0] + qr[0])],
            [0.0, i2 * (lt[2] + rt[2]), inv_s * (lt[1] + rt[1]),
             0.5 * inv_s * (lt[0] - rt[0]), r * inv_s * (ql[2] + qr[2])],
            [0.0, 0.0, lw[1] + rw[1] + prior_dh, 0.5 * (lw[0] - rw[0]), r * (ql[1] + qr[1])],
            [0.0, 0.0, 0.0, 0.25 * s_uu + _PRIOR_GAUGE, 0.5 * r * (ql[0] - qr[0])],
            [0.0, 0.0, 0.0, 0.0, r * r * qq + _PRIOR_RADIUS],
        ]
    )  # fmt: skip
    normal += np.triu(normal, 1).T
    rhs = -np.array(
        [
            inv_s * (lu[3] + ru[3]),
            inv_s * (lt[3] + rt[3]),
            lw[3] + rw[3] + prior_dh * dh,
            0.5 * (lu[3] - ru[3]),
            r * (ql[3] + qr[3]),
        ]
    )
    try:
        cov = np.linalg.inv(normal)
    except np.linalg.LinAlgError:
        return NO_STEP
    x = cov @ rhs
    var = np.diag(cov)
    if not np.all(np.isfinite(x)) or np.any(var <= 0.0):
        return NO_STEP
    sd = np.sqrt(var)
    return GeometryStep(
        float(x[3]), 2.0 * float(x[4]), float(x[2]), float(sd[3]), 2.0 * float(sd[4]),
        float(sd[2]), float(x[0]), float(sd[0]),
    )  # fmt: skip
