"""The simulated depth camera's sensor model: the depth image an Intel RealSense D435 (active IR
stereo, baseline 50 mm) makes of the depth the renderer traces.

* depth noise, per pixel, Gaussian with ``sigma_z = z^2 * subpixel / (fx * baseline)`` (m);
  ``subpixel`` = 0.08 at night, 0.13 by day (sunlight washes out the projected IR pattern);
* stereo occlusion: pixels just left of a nearer object are invalid (the right imager cannot see
  them), computed exactly from the disparities (:mod:`gh_bt.sim.stereo`);
* random dropout (0.4 % at night, 3 % by day) and, by day, blobs of lost depth (~6 % of the
  area, ellipses at random places, sizes and angles, :mod:`gh_bt.sim.stereo`);
* invalid (0) below the minimum depth 0.1 m and beyond the maximum range (10 m at night, 8 m by
  day), and where a ray hits nothing.

The noise comes from a pre-drawn table of standard normal values read at a random offset per
frame (drawing 400 k normals per frame would cost more than the whole geometry).

:class:`DepthSensor` is a part of :class:`~gh_bt.sim.render.DepthRenderer` (its noise table,
scratch buffers and traced depth are the renderer's).
"""

from __future__ import annotations

import functools
from statistics import NormalDist
from typing import Any

import numpy as np

from gh_bt.sim import render_kernel
from gh_bt.sim.conditions import CONDITIONS, Condition
from gh_bt.sim.pose import Pose2D

__all__ = [
    "BASELINE_M",
    "MIN_DEPTH_M",
    "DepthSensor",
    "condition_named",
    "noise_sigma_m",
    "noise_table",
]

BASELINE_M = 0.050
MIN_DEPTH_M = 0.10
_NOISE_TABLE_SEED = 20260613


@functools.lru_cache(maxsize=4)
def noise_table(size: int) -> np.ndarray:
    """The table of ``size`` standard normal values the frames' noise is read from (read only,
    shared by every renderer of a process: drawing it costs more than the rest of a renderer's
    set-up)."""

    table = np.random.default_rng(_NOISE_TABLE_SEED).standard_normal(size, dtype=np.float32)
    table.flags.writeable = False
    return table


@functools.lru_cache(maxsize=8)
def _keep_table(size: int, dropout: float) -> np.ndarray:
    """Entries kept by random dropout, one boolean per entry of :func:`noise_table`: an entry
    is dropped when its value is beyond the two-sided quantile of ``dropout`` (read at another
    offset than the noise, so the two are independent). Read only."""

    threshold = np.float32(NormalDist().inv_cdf(1.0 - dropout / 2.0))
    table = np.abs(noise_table(size)) <= threshold
    table.flags.writeable = False
    return table


def condition_named(name: str) -> Condition:
    try:
        return CONDITIONS[name]
    except KeyError:
        raise ValueError(f"unknown condition {name!r}, expected day or night") from None


def noise_sigma_m(z_m: np.ndarray | float, fx: float, subpixel: float = 0.08) -> np.ndarray:
    """The D435 depth RMS error (m) at optical depth ``z_m`` (m) for focal length ``fx`` (px)."""

    return np.asarray(z_m) ** 2 * (subpixel / (fx * BASELINE_M))


class DepthSensor:
    """The depth images of :class:`~gh_bt.sim.render.DepthRenderer`: noise-free and realistic."""

    # the renderer's state these methods read (set in DepthRenderer.__init__)
    camera: Any
    kernel: bool

    def render_clean(self, pose: Pose2D, max_range_m: float = 10.0) -> np.ndarray:
        """Noise-free depth (uint16 mm, (H, W)); 0 where nothing is hit or out of range."""

        z = self.depth_m(pose)
        valid = (z >= MIN_DEPTH_M) & (z <= max_range_m)
        mm = np.rint(np.where(valid, z, 0.0) * np.float32(1000.0))
        return mm.astype(np.uint16)

    def render(
        self,
        pose: Pose2D,
        condition: str = "night",
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """A realistic depth frame (uint16 mm, (H, W), 0 = invalid) of the world from ``pose``.

        ``rng`` drives the noise; None means ``np.random.default_rng(0)`` (repeatable).
        """

        cond = condition_named(condition)
        if rng is None:
            rng = np.random.default_rng(0)
        h, w = self.camera.height, self.camera.width
        fx = float(self.camera.intrinsics.fx)
        table = self._noise
        # the same three draws from ``rng`` in every condition: callers' later draws do not
        # depend on the condition or on how the blobs are drawn
        o1, o2, blob_seed = (int(v) for v in rng.integers(0, table.size - self._n, size=3))
        blobs = None
        if cond.blob_dropout > 0.0:
            blobs = self._blob_mask(np.random.default_rng(blob_seed), cond.blob_dropout)
        drop = _keep_table(self._noise.size, cond.dropout) if cond.dropout > 0.0 else None
        k = np.float32(1000.0 * cond.subpixel / (fx * BASELINE_M))  # mm per m^2 of z^2
        fxb = np.float32(fx * BASELINE_M)
        lo, hi = np.float32(MIN_DEPTH_M), np.float32(cond.max_range_m)
        out = np.empty((h, w), dtype=np.uint16)
        if self.kernel:
            z = self._trace_kernel(pose)
            if z is not None:
                if drop is None:
                    drop, o2 = self._no_keep, 0
                render_kernel.loops().sensor_image(
                    out, z, fxb, lo, hi, k, table, o1, drop, o2,
                    blobs if blobs is not None else self._no_blobs,
                )  # fmt: skip
                return out
        b = self._buf

        def sensor(r0: int, r1: int, z: np.ndarray) -> None:
            n = r1 - r0
            n0, n1 = r0 * w, r1 * w
            valid, tmp = self._mask[:n], self._mask2[:n]
            zn, t = b["a"][:n], b["b"][:n]
            np.greater_equal(z, lo, out=valid)
            np.less_equal(z, hi, out=tmp)
            valid &= tmp
            valid[:, :-1] &= self._visible_to_right_imager(z, fxb, n)
            if drop is not None:
                valid &= drop[o2 + n0 : o2 + n1].reshape(n, w)
            if blobs is not None:
                valid &= blobs[r0:r1]
            # z + sigma(z) * N(0, 1), sigma = z^2 * subpixel / (fx * baseline), in millimetres:
            # z (1000 + k z N), k = 1000 subpixel / (fx * baseline)
            np.fmin(z, hi, out=zn)  # finite, so that invalid pixels become exactly 0
            zn *= valid
            np.multiply(zn, table[o1 + n0 : o1 + n1].reshape(n, w), out=t)
            t *= k
            t += np.float32(1000.0)
            t *= zn
            np.rint(t, out=t)  # z <= 10 m and 5 sigma < 2 m there: always within 0..65535
            out[r0:r1] = t

        self._trace(pose, sensor)
        return out
