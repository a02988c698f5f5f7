"""The shortcuts that make perception cheap compute exactly what the plain formulas do."""

from __future__ import annotations

import math

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.perception import PerceptionParams, RailPerception
from gh_bt.perception.boundary import roi_depth
from gh_bt.perception.floor import FloorPlane
from gh_bt.perception.rails import (
    DX,
    DY,
    DZ,
    HG,
    N_MONO,
    SIGMA,
    PairGuess,
    PipePixels,
    Z,
    _ray_coefficients,
)
from gh_bt.perception.tables import CameraTables, sample_limit

CAM = CameraModel()


def test_sample_limit_keeps_exactly_the_valid_depths_in_range() -> None:
    rng = np.random.default_rng(1)
    rx = np.concatenate([rng.uniform(-0.2, 1.2, 2000), [0.0, 1e-9, 1.0]])
    limit = sample_limit(rx, 0.001, 4.0)
    for d in (0, 1, 2, 3333, 4000, 4001, 65535):
        depth = np.full(rx.size, d, np.uint16)
        kept = (depth - np.uint16(1)) < limit
        expected = (d > 0) & (d * 0.001 * rx < 4.0)
        assert np.array_equal(kept, expected), d


def test_separable_rays_equal_the_ray_table() -> None:
    tb = CameraTables.build(CAM, PerceptionParams())
    assert tb.separable
    rng = np.random.default_rng(2)
    flat = rng.integers(0, CAM.width * CAM.height, 500)
    v, u = np.divmod(flat, CAM.width)
    optical = np.stack([tb.xn[u], tb.yn[v], np.ones(flat.size)])
    robot = CAM.mount.rotation @ optical
    assert np.allclose(robot, tb.rays3[:, flat], atol=2e-6)


def test_ray_coefficients_match_the_ray_circle_equation() -> None:
    """a, b, q, u0, du from the monomial product equal the cross-section formulas."""

    p = PerceptionParams()
    rng = np.random.default_rng(3)
    n = 300
    data = np.zeros((13, n))
    data[DX] = rng.uniform(0.5, 1.0, n)
    data[DY] = rng.uniform(-0.5, 0.5, n)
    data[DZ] = rng.uniform(-0.6, -0.1, n)
    data[Z] = rng.uniform(0.5, 4.0, n)
    data[SIGMA] = 0.01
    pix = PipePixels.from_rays(np.array([0.9, 0.02, 0.5]), data, n // 2, p.gauge_m)
    c, m, dh, radius = 0.03, 0.05, 0.004, 0.04
    a, bn, q, u0, du = _ray_coefficients(pix.origin, c, m, dh, radius, p) @ pix.data[:N_MONO]
    ox, oy, oz = pix.origin
    s = math.sqrt(1.0 + m * m)
    hg = pix.data[HG]
    assert np.all(hg[: n // 2] == p.gauge_m / 2) and np.all(hg[n // 2 :] == -p.gauge_m / 2)
    u0_ref = (oy - c - m * ox) / s - hg
    du_ref = (data[DY] - m * data[DX]) / s
    w0 = oz - (p.pipe_height_m + dh)
    assert np.allclose(u0, u0_ref, atol=1e-12)
    assert np.allclose(du, du_ref, atol=1e-12)
    assert np.allclose(a, du_ref**2 + data[DZ] ** 2, atol=1e-12)
    assert np.allclose(-bn, u0_ref * du_ref + w0 * data[DZ], atol=1e-12)
    assert np.allclose(q, u0_ref**2 + w0**2 - radius**2, atol=1e-12)


def test_pipe_windows_follow_the_projected_pipe_axes() -> None:
    """Every window pixel lies within the window's half width of its pipe axis' image."""

    rp = RailPerception(CAM)
    floor = FloorPlane.from_coeffs(0.0, 0.0, 0.0)
    guess = PairGuess(c=0.05, m=0.03, score=100)
    depth = np.full((CAM.height, CAM.width), 2000, np.uint16)
    pix = rp._pipe_windows(depth, floor, guess, qx_min=1.2, noise_scale=1.0)
    assert pix is not None and 0 < pix.split < pix.data.shape[1]
    p = rp.params
    # the floor frame is the robot frame here: each pixel's ray, scaled to its row's depth on the
    # axis, must come back to the axis' image row; check the column against the projected axis
    o = pix.origin
    for side, cols in ((1.0, slice(0, pix.split)), (-1.0, slice(pix.split, None))):
        d = pix.data[[DX, DY, DZ]][:, cols]
        y_axis = guess.c + side * p.gauge_m * math.sqrt(1 + guess.m**2) / 2
        # the axis point at the height of the pipe along each ray's vertical plane
        t = (p.pipe_height_m - o[2]) / d[2]
        x, y = o[0] + t * d[0], o[1] + t * d[1]
        lateral = y - (y_axis + guess.m * x)
        half = p.pipe_radius_m + p.fine_margin_m
        # columns are spread over +/- half at the axis' depth (a little more after rounding)
        assert np.all(np.abs(lateral) < 1.5 * half + 0.01), np.abs(lateral).max()


def test_roi_depth_is_the_median_of_the_valid_roi_pixels() -> None:
    tb = CameraTables.build(CAM, PerceptionParams())
    rng = np.random.default_rng(4)
    depth = rng.integers(0, 5000, (CAM.height, CAM.width)).astype(np.uint16)
    d = depth.ravel()[tb.roi_flat]
    expected = float(np.median(d[d > 0])) * CAM.depth_scale
    assert roi_depth(depth, tb.roi_rows, tb.roi_mask, CAM.depth_scale) == expected
    depth[:] = 0
    assert roi_depth(depth, tb.roi_rows, tb.roi_mask, CAM.depth_scale) is None
