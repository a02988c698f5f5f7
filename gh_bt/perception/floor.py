"""Robust floor-plane fit and the floor frame.

The floor is fitted as ``z = a x + b y + c`` in the robot frame by iteratively re-weighted least
squares (Tukey biweight, scale from the depth noise model), starting from the nominal level floor
``z = 0``. A robot pitched or rolled by a few degrees, or a camera mount slightly off, shows up as
a small ``a``, ``b`` or ``c``. Pipes, leaves and canopy stand above the floor and are rejected as
outliers.

The floor frame has its origin on the plane under the robot origin, z along the plane normal (up)
and x along the robot's x axis projected onto the plane. Pipe heights are measured in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gh_bt.perception.lsq import solve3


@dataclass(frozen=True)
class FloorPlane:
    """The fitted floor ``z = a x + b y + c`` (robot frame, metres) and its floor frame.

    Attributes:
        coeffs: (a, b, c).
        rotation: 3x3, columns are the floor frame's x, y, z axes in the robot frame.
        origin: floor-frame origin in the robot frame (m), the plane point under the robot origin.
        inliers: number of points that supported the fit.
        noise_scale: measured noise over the noise model (1 when the model holds).
    """

    coeffs: tuple[float, float, float]
    rotation: np.ndarray
    origin: np.ndarray
    inliers: int
    noise_scale: float

    @staticmethod
    def from_coeffs(a: float, b: float, c: float, inliers: int = 0, noise_scale: float = 1.0):  # type: ignore[no-untyped-def]
        nn = math.sqrt(a * a + b * b + 1.0)
        n = (-a / nn, -b / nn, 1.0 / nn)
        ne = math.sqrt(1.0 + a * a)
        ex = (1.0 / ne, 0.0, a / ne)
        ey = (
            n[1] * ex[2] - n[2] * ex[1],
            n[2] * ex[0] - n[0] * ex[2],
            n[0] * ex[1] - n[1] * ex[0],
        )
        rot = np.array([ex[0], ey[0], n[0], ex[1], ey[1], n[1], ex[2], ey[2], n[2]]).reshape(3, 3)
        return FloorPlane((a, b, c), rot, np.array([0.0, 0.0, c]), inliers, noise_scale)

    def to_floor(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
        """Robot-frame coordinates (arrays, m) to floor-frame coordinates (qx, qy, height)."""

        r = self.rotation
        dz = z - self.origin[2]
        qx = r[0, 0] * x + r[2, 0] * dz
        qy = r[0, 1] * x + r[1, 1] * y + r[2, 1] * dz
        qz = r[0, 2] * x + r[1, 2] * y + r[2, 2] * dz
        return qx, qy, qz

    def to_robot(self, q: np.ndarray) -> np.ndarray:
        """Floor-frame points (..., 3) to the robot frame (m)."""

        return np.asarray(q) @ self.rotation.T + self.origin


def fit_floor(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    sigma_h: np.ndarray,
    *,
    start_tolerance_m: float = 0.05,
    iterations: int = 3,
    min_points: int = 50,
) -> FloorPlane | None:
    """Fit the floor plane to robot-frame points (1-D float arrays, m).

    ``sigma_h`` is each point's expected height noise (m): the depth noise times the vertical
    component of its ray. Besides the plane, the fit measures how noisy the frame really is:
    ``noise_scale`` is the spread of the floor residuals in units of ``sigma_h`` (RMS within
    3 spreads, corrected for the truncation), about 1 when the noise model holds (night) and
    larger in sunlight. Returns None when fewer than ``min_points`` points lie near a plane,
    which means the floor is not in view.
    """

    w = (np.abs(z) < np.maximum(start_tolerance_m, 3.0 * sigma_h)).astype(z.dtype)
    if np.count_nonzero(w) < min_points:
        return None
    inv_sh = 1.0 / sigma_h
    inv_var = inv_sh * inv_sh
    design = np.empty((4, z.size), z.dtype)  # rows x, y, 1, z: normal equations, residuals
    design[0] = x
    design[1] = y
    design[2] = 1.0
    design[3] = z
    gw = np.empty((3, z.size), z.dtype)
    scale = 1.0
    coeffs = (0.0, 0.0, 0.0)
    for it in range(iterations):
        w *= inv_var
        np.multiply(design[:3], w, out=gw)
        (m00, m01, m02, r0), (m10, m11, m12, r1), (m20, m21, m22, r2) = (gw @ design.T).tolist()
        sol = solve3(((m00, m01, m02), (m10, m11, m12), (m20, m21, m22)), (r0, r1, r2))
        if sol is None:
            return None
        coeffs = sol
        rn = np.array([-sol[0], -sol[1], -sol[2], 1.0], z.dtype) @ design  # z - (a x + b y + c)
        if it == 0:
            u = rn / (4.685 * np.maximum(sigma_h, 0.01))
        else:
            rn *= inv_sh
            r2 = rn * rn
            near = r2 < (3.0 * scale) ** 2
            n_near = np.count_nonzero(near)
            if n_near >= min_points:
                # RMS of a normal truncated at 3 sigma is 0.9866 sigma
                rms = math.sqrt(float(r2 @ near) / n_near)
                scale = min(max(rms / 0.9866, 0.5), 4.0)
            u = rn
            u *= 1.0 / (4.685 * scale)
        u *= u
        w = np.subtract(1.0, u, out=u)
        np.maximum(w, 0.0, out=w)
        w *= w
        n_w = np.count_nonzero(w)
        if n_w < min_points:
            return None
    a_, b_, c_ = coeffs
    return FloorPlane.from_coeffs(a_, b_, c_, int(n_w), scale)
