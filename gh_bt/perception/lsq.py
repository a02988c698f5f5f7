"""A 3x3 solve with little per-call overhead.

Perception solves several 3-parameter least-squares problems per frame; ``numpy.linalg.solve``
costs tens of microseconds of Python overhead per call for a 3x3 system, so the callers form the
normal equations with one matrix product and solve them in closed form here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def solve3(
    a: np.ndarray | Sequence[Sequence[float]], b: np.ndarray | Sequence[float]
) -> tuple[float, float, float] | None:
    """Solve the 3x3 system ``a x = b`` by Cramer's rule; None when it is singular.

    ``a`` and ``b`` are arrays or nested sequences of floats (callers that assemble the system
    from scalars pass tuples and skip the array round trip)."""

    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = (
        a.tolist() if isinstance(a, np.ndarray) else a
    )
    b0, b1, b2 = b.tolist() if isinstance(b, np.ndarray) else b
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
