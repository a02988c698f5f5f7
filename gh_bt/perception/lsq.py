"""Small weighted least-squares helpers with little per-call overhead.

Perception solves many 3-parameter problems per frame; ``numpy.linalg.solve`` costs tens of
microseconds of Python overhead per call for a 3x3 system, so the normal equations are formed
with one matrix product and solved in closed form here.
"""

from __future__ import annotations

import numpy as np


def normal_equations(g: np.ndarray, w: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(G^T W G, G^T W e)`` for a Jacobian ``g`` (N, k), weights ``w`` (N,), residuals ``e``."""

    gw = g * w[:, None]
    return gw.T @ g, gw.T @ e


def normal_equations_rows(
    g: np.ndarray, w: np.ndarray, e: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The same for a Jacobian stored as rows ``g`` (k, N) (contiguous, faster to build)."""

    gw = g * w
    return gw @ g.T, gw @ e


def solve3(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float] | None:
    """Solve the 3x3 system ``a x = b`` by Cramer's rule; None when it is singular."""

    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a.tolist()
    b0, b1, b2 = b.tolist()
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    scale = abs(a00) + abs(a11) + abs(a22)
    if scale == 0.0 or abs(det) <= 1e-14 * scale**3:
        return None
    x0 = (b0 * c00 + a01 * (a12 * b2 - b1 * a22) + a02 * (b1 * a21 - a11 * b2)) / det
    x1 = (a00 * (b1 * a22 - a12 * b2) + b0 * c01 + a02 * (a10 * b2 - b1 * a20)) / det
    x2 = (a00 * (a11 * b2 - b1 * a21) + a01 * (b1 * a20 - a10 * b2) + b0 * c02) / det
    return x0, x1, x2
