"""The shortcuts that make perception cheap compute exactly what the plain formulas do."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.perception import PerceptionParams, RailPerception
from gh_bt.perception.boundary import roi_depth
from gh_bt.perception.floor import FloorPlane
from gh_bt.perception.pair_search import PairGuess
from gh_bt.perception.pipe_rays import (
    DTYPE,
    DX,
    DY,
    DZ,
    HG,
    INV_TK,
    INV_VAR,
    N_MONO,
    N_ROWS,
    SIGMA,
    PipePixels,
    Z,
    _ray_coefficients,
)
from gh_bt.perception.rails import _gauss_newton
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
    """a, cr, -b, u0, du, dt from the monomial product equal the cross-section formulas, and the
    discriminant a r^2 - cr^2 equals b^2 - a q."""

    p = PerceptionParams()
    rng = np.random.default_rng(3)
    n = 300
    data = np.zeros((N_ROWS, n), DTYPE)
    data[DX] = rng.uniform(0.5, 1.0, n)
    data[DY] = rng.uniform(-0.5, 0.5, n)
    data[DZ] = rng.uniform(-0.6, -0.1, n)
    data[Z] = rng.uniform(0.5, 4.0, n)
    data[SIGMA] = 0.01
    pix = PipePixels.from_rays(np.array([0.9, 0.02, 0.5]), data, n // 2, p.gauge_m)
    c, m, dh, radius = 0.03, 0.05, 0.004, 0.04
    coef = _ray_coefficients(pix.origin, c, m, dh, radius, p)
    rows = coef.astype(np.float64) @ pix.data[:N_MONO].astype(np.float64)
    a, arg, ar2, cr, bn, dt, du, dz, tc, u0, w0_row = rows
    ox, oy, oz = pix.origin
    s = math.sqrt(1.0 + m * m)
    hg = pix.data[HG]
    assert np.all(hg[: n // 2] == p.gauge_m / 2) and np.all(hg[n // 2 :] == -p.gauge_m / 2)
    d = data.astype(np.float64)
    u0_ref = (oy - c - m * ox) / s - hg
    du_ref = (d[DY] - m * d[DX]) / s
    w0 = oz - (p.pipe_height_m + dh)
    a_ref = du_ref**2 + d[DZ] ** 2
    b_ref = u0_ref * du_ref + w0 * d[DZ]
    q_ref = u0_ref**2 + w0**2 - radius**2
    tol = 1e-6  # float32 coefficients and monomials
    assert np.allclose(u0, u0_ref, atol=tol)
    assert np.allclose(du, du_ref, atol=tol)
    assert np.allclose(a, a_ref, atol=tol)
    assert np.allclose(ar2, a_ref * radius**2, atol=tol)
    assert np.allclose(arg, a_ref * (radius**2) * (1 - 0.15**2), atol=tol)
    assert np.allclose(-bn, b_ref, atol=tol)
    assert np.allclose(cr, u0_ref * d[DZ] - w0 * du_ref, atol=tol)
    assert np.allclose(ar2 - cr**2, b_ref**2 - a_ref * q_ref, atol=1e-5)
    assert np.allclose(dt, d[DX] + m * du_ref / s, atol=tol)
    assert np.allclose(dz, d[DZ], atol=tol)
    assert np.allclose(w0_row, w0, atol=tol)
    k = (oy - c - m * ox) / s
    assert np.allclose(tc, ox + m * k / s, atol=tol)
    assert np.allclose(pix.data[INV_VAR], 1.0 / d[SIGMA] ** 2, rtol=1e-6)
    assert np.allclose(pix.data[INV_TK], 1.0 / (4.685 * d[SIGMA]), rtol=1e-6)


def test_gauss_newton_step_equals_the_plain_normal_equations() -> None:
    """One fit step with the scaled, stacked normal equations equals the textbook step: the
    Jacobian of the predicted depth by finite differences, Tukey weights, dh prior."""

    p = PerceptionParams()
    rng = np.random.default_rng(5)
    n = 400
    origin = np.array([0.915, 0.01, 0.5])
    c0, m0 = 0.02, 0.03
    # rays aimed at points on the two pipes' top halves, 0.8-3 m ahead
    x = rng.uniform(1.2, 3.5, n)
    side = np.where(np.arange(n) < n // 2, 1.0, -1.0)
    ang = rng.uniform(0.2, np.pi - 0.2, n)
    y = c0 + m0 * x + side * p.gauge_m * math.sqrt(1 + m0**2) / 2 + p.pipe_radius_m * np.cos(ang)
    h = p.pipe_height_m + p.pipe_radius_m * np.sin(ang)
    vec = np.stack([x, y, h]) - origin[:, None]
    vec[:2] += rng.normal(0.0, 0.005, (2, n))  # some rays pass beside the pipe
    zopt = rng.uniform(0.8, 1.2, n) * np.linalg.norm(vec, axis=0)  # any optical depth scale
    data = np.zeros((N_ROWS, n), DTYPE)
    data[DX : DZ + 1] = vec / zopt
    data[Z] = zopt + rng.normal(0.0, 0.002, n)
    data[SIGMA] = 0.004
    pix = PipePixels.from_rays(origin, data, n // 2, p.gauge_m)
    c, m, dh = c0 + 0.004, m0 - 0.002, 0.003

    d = pix.data.astype(np.float64)
    hg = d[HG]

    def predicted(c_: float, m_: float, dh_: float) -> tuple[np.ndarray, np.ndarray]:
        """Nearer ray-circle root (plain cross-section formulas, float64) and the hit mask."""
        s_ = math.sqrt(1.0 + m_ * m_)
        u0 = (origin[1] - c_ - m_ * origin[0]) / s_ - hg
        du = (d[DY] - m_ * d[DX]) / s_
        w0 = origin[2] - (p.pipe_height_m + dh_)
        a = du**2 + d[DZ] ** 2
        b = u0 * du + w0 * d[DZ]
        disc = b**2 - a * (u0**2 + w0**2 - p.pipe_radius_m**2)
        hit = disc > a * (0.15 * p.pipe_radius_m) ** 2
        return (-b - np.sqrt(np.maximum(disc, 1e-12))) / a, hit

    lam, hit = predicted(c, m, dh)
    assert 0.6 * n < np.count_nonzero(hit) < n  # some rays graze and take no part
    e = d[Z] - lam
    w = np.maximum(1 - (e / (4.685 * d[SIGMA])) ** 2, 0.0) ** 2 / d[SIGMA] ** 2 * hit
    eps = 1e-7
    jac = np.stack([(predicted(c + eps, m, dh)[0] - lam) / eps,
                    (predicted(c, m + eps, dh)[0] - lam) / eps,
                    (predicted(c, m, dh + eps)[0] - lam) / eps])  # fmt: skip
    mat = (jac * w) @ jac.T
    rhs = (jac * w) @ e
    prior = 1.0 / 0.02**2
    mat[2, 2] += prior
    rhs[2] -= prior * dh
    ref = np.array([c, m, dh]) + np.linalg.solve(mat, rhs)
    got = _gauss_newton(origin, pix.data, c, m, dh, p, 1, False)
    assert np.allclose(got[:3], ref, atol=2e-6), (got[:3], ref)


def test_pipe_windows_follow_the_projected_pipe_axes() -> None:
    """Every window pixel lies within the window's half width of its pipe axis' image."""

    rp = RailPerception(CAM)
    floor = FloorPlane.from_coeffs(0.0, 0.0, 0.0)
    guess = PairGuess(c=0.05, m=0.03, score=100)
    depth = np.full((CAM.height, CAM.width), 2000, np.uint16)
    pix = rp.windows.sample(depth, floor, guess, qx_min=1.2, noise_scale=1.0)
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
    for n_valid in (1, 2, 7, 8):  # odd and even counts, most of the ROI invalid
        depth[:] = 0
        pick = rng.choice(tb.roi_flat, n_valid, replace=False)
        depth.ravel()[pick] = rng.integers(1, 5000, n_valid)
        expected = float(np.median(depth.ravel()[pick])) * CAM.depth_scale
        assert roi_depth(depth, tb.roi_rows, tb.roi_mask, CAM.depth_scale) == expected
    depth[:] = 0
    assert roi_depth(depth, tb.roi_rows, tb.roi_mask, CAM.depth_scale) is None


def test_strided_sample_views_read_the_sample_set() -> None:
    """The two strided views read exactly the pixels of ``sample_flat``, and the samples the
    limit can keep are the coarse grid plus the far-region dense grid, each pixel once."""

    p = PerceptionParams()
    for cam in (CAM, CAM.with_mount(dataclasses.replace(CAM.mount, pitch=math.radians(40.0)))):
        tb = CameraTables.build(cam, p)
        depth = np.arange(cam.height * cam.width, dtype=np.int64).reshape(cam.height, cam.width)
        sub = np.concatenate((depth[tb.grid_view], depth[tb.block_view]), axis=None)
        assert np.array_equal(sub, tb.sample_flat)
        keepable = tb.sample_flat[tb.sample_limit > 0]
        assert np.unique(keepable).size == keepable.size
        assert np.array_equal(keepable[: tb.n_grid], tb.sample_flat[: tb.n_grid])
        far_part = keepable[tb.n_grid :]
        assert far_part.size > 0
        v, u = np.divmod(far_part, cam.width)
        fy, fx = p.far_stride
        assert np.all(v % fy == fy // 2) and np.all(u % fx == fx // 2)
        rz = tb.rz.ravel()[far_part]
        floor_depth = np.where(rz < -1e-6, -cam.mount.z / np.minimum(rz, -1e-6), np.inf)
        assert np.all(floor_depth > p.far_floor_m)
