"""The ground boundary (aisle edge) and the thesis's ROI depth figure.

Beside the working path, the floor is open concrete up to the aisle edge; past it the crop canopy
stands from the floor up. Perception looks at the bands ``canopy_clearance_m`` to
``canopy_outer_m`` either side of the rail centreline (outside the pipes and the hanging leaves),
splits their points into floor (height within the noise of the fitted floor) and canopy (raised
well above it), and finds the front face of the canopy along the rail direction: the aisle edge.
It is reported as the distance along the robot's x axis from the robot origin to that line.
"""

from __future__ import annotations

import math

import numpy as np

from gh_bt.perception.params import PerceptionParams


def roi_depth(depth: np.ndarray, roi_flat: np.ndarray, depth_scale: float) -> float | None:
    """Median optical depth (m) of the valid pixels in the ROI; None when none is valid."""

    d = depth.ravel()[roi_flat]
    d = d[d > 0]
    if d.size == 0:
        return None
    return float(np.median(d)) * depth_scale


def estimate_boundary(
    qx: np.ndarray,
    qy: np.ndarray,
    h: np.ndarray,
    sigma: np.ndarray,
    c: float,
    m: float,
    params: PerceptionParams,
) -> tuple[float | None, str]:
    """Distance (m) along robot x from the robot origin to the aisle edge, or (None, reason).

    Args:
        qx, qy, h: floor-frame points (m); sigma: their depth noise (m).
        c, m: rail centreline ``qy = c + m qx`` in the floor frame (the direction the edge is
            perpendicular to).
    """

    s = math.sqrt(1.0 + m * m)
    lat = (qy - c - m * qx) / s
    along = (qx + m * (qy - c)) / s
    zone = (np.abs(lat) >= params.canopy_clearance_m) & (np.abs(lat) <= params.canopy_outer_m)
    raised = zone & (h > np.maximum(0.05, 4.0 * sigma)) & (h < 1.0)
    n = int(raised.sum())
    if n < params.min_boundary_points:
        return None, "no crop canopy beside the working path in view"
    a = along[raised]
    sg = sigma[raised]
    front = float(np.percentile(a, 5))
    sel = a < front + 0.06
    est = float(np.median(a[sel]))
    for _ in range(4):
        r = (a - est) / (4.685 * np.maximum(sg, 0.01))
        w = np.where(np.abs(r) < 1.0, (1.0 - r * r) ** 2, 0.0) / (sg * sg)
        w = np.where(a < est + 0.05, w, 0.0)
        if w.sum() <= 0:
            break
        est = float((w * a).sum() / w.sum())
    # along = (X - m c) / s on the robot's x axis (qy = 0): solve for X.
    return est * s + m * c, ""
