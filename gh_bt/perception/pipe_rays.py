"""The depth pixels of the two-cylinder fit and their rays' coefficients.

:class:`PipePixels` holds the pixels sampled along both pipes' predicted images
(:mod:`gh_bt.perception.windows`) as rows of one single-precision array; the row names
(``ONE`` .. ``INV_TK``) and :func:`_ray_coefficients`, which turns a model pair into the rows
of each pixel's ray-cylinder equation in one matrix product, are shared by the fit
(:mod:`gh_bt.perception.rails`), the support of its pipes (:mod:`gh_bt.perception.pipe_support`)
and the free-geometry fit (:mod:`gh_bt.perception.geometry_fit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gh_bt.perception.params import PerceptionParams

#: Tukey's biweight constant: a residual beyond this many noise sigmas has weight 0.
_TUKEY = 4.685

#: Rows of :attr:`PipePixels.data`: the first ``N_MONO`` are the monomials of the ray-cylinder
#: equations (see :func:`_ray_coefficients`), then the measured depth, its noise, the inverse
#: noise variance and the inverse Tukey scale of a fine step.
ONE, HG, DX, DY, DZ, HGDX, HGDY, HGDZ, DX2, DXDY, DY2, DZ2, Z, SIGMA, INV_VAR, INV_TK = range(16)
N_MONO = 12
N_ROWS = 16
#: Pixel data are single precision: the fit's quantities are formed without cancellation (see
#: :func:`_ray_coefficients`), so float32 keeps them to well under a micrometre, and every
#: array operation of the fit moves half the bytes.
DTYPE = np.float32

#: Rows of :func:`_ray_coefficients`' matrix: per pixel ``a``, ``a (r^2 - graze^2)``,
#: ``a r^2``, the cross term ``cr``, ``-b``; then the directions ``dt, du, dz`` and the offsets
#: ``tc, u0, w0`` (constant, per pixel, constant) such that ``(T, U, W) = offsets + lam *
#: directions`` at the hit (see :func:`~.rails._gauss_newton`).
A, ARG, AR2, CR, BN, DT, DU, DZR, TC, U0, W0 = range(11)
N_COEF = 11
_COEF_IDX = np.array(
    [
        A * N_MONO + DX2, A * N_MONO + DXDY, A * N_MONO + DY2, A * N_MONO + DZ2,
        ARG * N_MONO + DX2, ARG * N_MONO + DXDY, ARG * N_MONO + DY2, ARG * N_MONO + DZ2,
        AR2 * N_MONO + DX2, AR2 * N_MONO + DXDY, AR2 * N_MONO + DY2, AR2 * N_MONO + DZ2,
        CR * N_MONO + DX, CR * N_MONO + DY, CR * N_MONO + DZ, CR * N_MONO + HGDZ,
        BN * N_MONO + DX, BN * N_MONO + DY, BN * N_MONO + DZ, BN * N_MONO + HGDX,
        BN * N_MONO + HGDY,
        DT * N_MONO + DX, DT * N_MONO + DY,
        DU * N_MONO + DX, DU * N_MONO + DY,
        DZR * N_MONO + DZ,
        TC * N_MONO + ONE,
        U0 * N_MONO + ONE, U0 * N_MONO + HG,
        W0 * N_MONO + ONE,
    ]
)  # fmt: skip
#: Share of the pipe radius within which a ray counts as grazing the pipe (no hit).
_GRAZE = 0.15


@dataclass(frozen=True)
class PipePixels:
    """Depth pixels sampled along both pipes' predicted images, in the floor frame.

    Attributes:
        origin: the common origin of the pixels' rays, the camera centre (floor frame, m).
        data: (N_ROWS, n) ``DTYPE``, one pixel per column. ``DX, DY, DZ``: its ray direction
            per unit optical depth (floor frame); ``HG``: the signed half gauge of its pipe
            (+gauge/2 for the left pipe, -gauge/2 for the right one, m); ``ONE, HGDX, HGDY,
            HGDZ, DX2, DXDY, DY2, DZ2``: 1 and the products named; ``Z``: its measured optical
            depth (m); ``SIGMA``: the depth noise there (m); ``INV_VAR``: 1 / SIGMA^2;
            ``INV_TK``: 1 / (4.685 SIGMA), the inverse scale of the Tukey weight.
        split: the first ``split`` columns are the left pipe's pixels, the rest the right's.
    """

    origin: np.ndarray
    data: np.ndarray
    split: int

    @staticmethod
    def from_rays(origin: np.ndarray, data: np.ndarray, split: int, gauge_m: float) -> PipePixels:
        """Complete ``data`` whose rows ``DX, DY, DZ, Z, SIGMA`` are filled (in place)."""

        data[ONE] = 1.0
        data[HG, :split] = gauge_m / 2.0
        data[HG, split:] = -gauge_m / 2.0
        np.multiply(data[DX : DZ + 1], data[HG], out=data[HGDX : HGDZ + 1])
        np.multiply(data[DX : DY + 1], data[DX], out=data[DX2 : DXDY + 1])  # dx^2, dx dy
        np.multiply(data[DY : DZ + 1], data[DY : DZ + 1], out=data[DY2 : DZ2 + 1])
        sigma = data[SIGMA]
        np.multiply(sigma, sigma, out=data[INV_VAR])
        np.divide(1.0, data[INV_VAR], out=data[INV_VAR])
        np.divide(1.0 / _TUKEY, sigma, out=data[INV_TK])
        return PipePixels(origin, data, split)

    def take(self, idx: np.ndarray) -> PipePixels:
        """The pixels at the ascending column indices ``idx`` (one gather for all rows)."""

        split = int(np.searchsorted(idx, self.split))
        return PipePixels(self.origin, np.take(self.data, idx, axis=1), split)


def _ray_coefficients(
    origin: np.ndarray,
    c: float,
    m: float,
    dh: float,
    radius_m: float,
    params: PerceptionParams,
) -> np.ndarray:
    """Coefficients (N_COEF, N_MONO) that turn the monomial rows into, per pixel, the rows
    ``A`` to ``W0``: ``a, a (r^2 - graze^2), a r^2, cr, -b, dt, du, dz, tc, u0, w0``.

    In the cross-section of a pipe (horizontal offset from its axis ``U``, height above it
    ``W``) a ray from ``origin`` is ``U = u0 + lam du``, ``W = w0 + lam dz``; it meets the
    circle of radius ``r = radius_m`` where ``a lam^2 + 2 b lam + q = 0`` with
    ``a = du^2 + dz^2``, ``b = u0 du + w0 dz``, ``q = u0^2 + w0^2 - r^2``. Its discriminant
    ``b^2 - a q`` equals ``a r^2 - cr^2`` with the cross term ``cr = u0 dz - w0 du``
    (Lagrange's identity): both terms are of the size of ``r^2``, so unlike ``b^2 - a q`` it
    suffers no cancellation far away. A ray hits (does not graze) while the discriminant
    exceeds ``a graze^2``, ``graze = 0.15 r``. ``T = tc + lam dt`` with ``dt = dx + m du / s``
    and ``tc = ox + m k / s`` enters the Jacobian (see :func:`~.rails._gauss_newton`). Each is
    linear in the monomials, so all of them come out of one matrix product.
    """

    ox, oy, oz = origin.tolist()
    inv_s = 1.0 / math.sqrt(1.0 + m * m)
    k = (oy - c - m * ox) * inv_s  # u0 = k - hg
    w0 = oz - (params.pipe_height_m + dh)
    i2 = inv_s * inv_s
    mi = m * inv_s
    r2 = radius_m * radius_m
    rg = r2 * (1.0 - _GRAZE * _GRAZE)
    a_x2, a_xy = m * m * i2, -2.0 * m * i2
    coef = np.zeros((N_COEF, N_MONO), DTYPE)
    coef.flat[_COEF_IDX] = [
        a_x2, a_xy, i2, 1.0,
        a_x2 * rg, a_xy * rg, i2 * rg, rg,
        a_x2 * r2, a_xy * r2, i2 * r2, r2,
        w0 * mi, -w0 * inv_s, k, -1.0,
        k * mi, -k * inv_s, -w0, -mi, inv_s,
        i2, m * i2,
        -mi, inv_s,
        1.0,
        ox + mi * k,
        k, -1.0,
        w0,
    ]  # fmt: skip
    return coef
