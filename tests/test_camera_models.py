"""Lens distortion models of the camera file against librealsense's formulas.

``rs_project`` and ``rs_deproject`` below are librealsense's ``rs2_project_point_to_pixel`` and
``rs2_deproject_pixel_to_point`` (include/librealsense2/rsutil.h) written out in numpy, with
their iteration counts, one model at a time. The camera's rays (``optical_rays``, what perception
uses) and its projection (``project``) must agree with them, and undo each other.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Intrinsics, Mount, distort, undistort
from gh_bt.errors import ConfigError

COEFFS = {
    "brown_conrady": (-0.12, 0.05, 0.004, -0.003, -0.01),
    "modified_brown_conrady": (-0.08, 0.03, 0.006, -0.005, -0.005),
    "inverse_brown_conrady": (-0.08, 0.03, 0.006, -0.005, -0.005),
    "kannala_brandt4": (0.05, -0.01, 0.002, -0.0005, 0.0),
}


def rs_project(model: str, c, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rs2_project_point_to_pixel, normalised (before fx, ppx)."""

    if model in ("modified_brown_conrady", "inverse_brown_conrady"):
        r2 = x * x + y * y
        f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2
        x, y = x * f, y * f
        dx = x + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x)
        dy = y + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y)
        return dx, dy
    if model == "brown_conrady":
        r2 = x * x + y * y
        f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2
        dx = x * f + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x)
        dy = y * f + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y)
        return dx, dy
    assert model == "kannala_brandt4"
    r = np.maximum(np.sqrt(x * x + y * y), np.finfo(np.float32).eps)
    theta = np.arctan(r)
    t2 = theta * theta
    series = 1 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3])))
    rd = theta * series
    return x * rd / r, y * rd / r


def rs_deproject(model: str, c, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rs2_deproject_pixel_to_point, normalised (after removing ppx, fx), for depth 1."""

    if model == "inverse_brown_conrady":
        x0, y0 = x, y
        for _ in range(10):
            r2 = x * x + y * y
            icdist = 1 / (1 + ((c[4] * r2 + c[1]) * r2 + c[0]) * r2)
            xq, yq = x / icdist, y / icdist
            delta_x = 2 * c[2] * xq * yq + c[3] * (r2 + 2 * xq * xq)
            delta_y = 2 * c[3] * xq * yq + c[2] * (r2 + 2 * yq * yq)
            x, y = (x0 - delta_x) * icdist, (y0 - delta_y) * icdist
        return x, y
    if model == "brown_conrady":
        xo, yo = x, y
        for _ in range(10):
            r2 = x * x + y * y
            icdist = 1 / (1 + ((c[4] * r2 + c[1]) * r2 + c[0]) * r2)
            delta_x = 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x)
            delta_y = 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y)
            x, y = (xo - delta_x) * icdist, (yo - delta_y) * icdist
        return x, y
    assert model == "kannala_brandt4"
    rd = np.maximum(np.sqrt(x * x + y * y), np.finfo(np.float32).eps)
    theta = rd.copy()
    for _ in range(4):
        t2 = theta * theta
        f = theta * (1 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3])))) - rd
        df = 1 + t2 * (3 * c[0] + t2 * (5 * c[1] + t2 * (7 * c[2] + 9 * t2 * c[3])))
        theta = theta - f / df
    r = np.tan(theta)
    return x * r / rd, y * r / rd


def camera(model: str) -> CameraModel:
    k = Intrinsics(848, 480, 426.0, 425.0, 421.3, 238.7, model, COEFFS[model])
    return CameraModel(k, Mount(pitch=math.radians(20.0), yaw=math.radians(3.0)))


def pixel_grid(cam: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.arange(0, cam.width, 53), np.arange(0, cam.height, 47))
    return u.ravel(), v.ravel()


@pytest.mark.parametrize("model", ["brown_conrady", "inverse_brown_conrady", "kannala_brandt4"])
def test_rays_are_librealsense_deprojection(model):
    cam = camera(model)
    k = cam.intrinsics
    u, v = pixel_grid(cam)
    rays = cam.optical_rays[v, u].astype(np.float64)
    xr, yr = rs_deproject(model, k.coeffs, (u - k.ppx) / k.fx, (v - k.ppy) / k.fy)
    # float32 rays; compared where the ray meets the image plane, in pixels
    assert np.max(np.abs(rays[:, 0] - xr)) * k.fx < 2e-3
    assert np.max(np.abs(rays[:, 1] - yr)) * k.fy < 2e-3
    pin = (u - k.ppx) / k.fx
    assert np.max(np.abs(pin - xr)) * k.fx > 1.0  # the distortion is not negligible here


@pytest.mark.parametrize("model", list(COEFFS))
def test_projection_is_librealsense_projection(model):
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-1.0, 1.0, 500), rng.uniform(-0.6, 0.6, 500)
    xd, yd = distort(model, COEFFS[model], x, y)
    xr, yr = rs_project(model, COEFFS[model], x, y)
    assert np.allclose(xd, xr, atol=1e-12) and np.allclose(yd, yr, atol=1e-12)


@pytest.mark.parametrize("model", [*COEFFS, "none"])
def test_deprojection_and_projection_undo_each_other(model):
    cam = camera(model) if model != "none" else CameraModel()
    u, v = pixel_grid(cam)
    z = np.linspace(0.5, 6.0, u.size)
    points = cam.mount.translation + z[:, None] * cam.robot_rays[v, u].astype(np.float64)
    pu, pv, pz = cam.project(points)
    assert np.allclose(pz, z, rtol=1e-5)
    assert np.max(np.abs(pu - u)) < 0.01 and np.max(np.abs(pv - v)) < 0.01
    # and the other way round in float64, without the float32 ray table
    k = cam.intrinsics
    xd, yd = (u - k.ppx) / k.fx, (v - k.ppy) / k.fy
    x, y = undistort(k.model, k.coeffs, xd, yd)
    if model in ("modified_brown_conrady", "inverse_brown_conrady"):
        xr, yr = rs_deproject("inverse_brown_conrady", k.coeffs, xd, yd)
        assert np.allclose(x, xr, atol=1e-6)
    back = distort(k.model, k.coeffs, x, y)
    assert np.max(np.abs(back[0] - xd)) * k.fx < 1e-6 and np.max(np.abs(back[1] - yd)) < 1e-8


def test_pyrealsense2_agrees_when_it_can_be_imported():
    rs = pytest.importorskip("pyrealsense2", exc_type=ImportError)
    for model in ("inverse_brown_conrady", "kannala_brandt4"):
        cam = camera(model)
        k = cam.intrinsics
        intr = rs.intrinsics()
        intr.width, intr.height = k.width, k.height
        intr.fx, intr.fy, intr.ppx, intr.ppy = k.fx, k.fy, k.ppx, k.ppy
        intr.model = getattr(rs.distortion, model)
        intr.coeffs = list(k.coeffs)
        for u, v in ((10, 12), (400, 200), (840, 470)):
            x, y, z = rs.rs2_deproject_pixel_to_point(intr, [float(u), float(v)], 1.0)
            ray = cam.optical_rays[v, u]
            assert abs(ray[0] - x) * k.fx < 0.01 and abs(ray[1] - y) * k.fy < 0.01


CAMERA_FILE = """\
width: 848
height: 480
fx: 426.0
fy: 426.0
ppx: 424.0
ppy: 240.0
model: {model}
coeffs: {coeffs}
mount: {{x: 0.9, y: 0.0, z: 0.5, pitch_deg: 30.0}}
"""


@pytest.mark.parametrize(
    "model, coeffs, message",
    [
        ("kannala_brandt4", "[0.1, 0, 0, 0, 0.2]", r"cam.yaml:8:\d+: coeffs: kannala_brandt4 uses"),
        ("ftheta", "[0.9, 0, 0, 0, 0]", r"cam.yaml:8:\d+: coeffs: the ftheta model is not"),
    ],
)
def test_unsupported_coefficients_are_refused_where_they_are(tmp_path, model, coeffs, message):
    path = tmp_path / "cam.yaml"
    path.write_text(textwrap.dedent(CAMERA_FILE.format(model=model, coeffs=coeffs)))
    with pytest.raises(ConfigError, match=message):
        CameraModel.load(path)


def test_supported_models_load(tmp_path):
    for model, coeffs in COEFFS.items():
        path = tmp_path / "cam.yaml"
        path.write_text(CAMERA_FILE.format(model=model, coeffs=list(coeffs)))
        assert CameraModel.load(path).intrinsics.coeffs == coeffs


def test_pixels_the_model_cannot_invert_get_no_ray():
    strong = (-0.25, 0.09, 0.01, -0.008, -0.02)  # the fixed point diverges in the corners
    k = Intrinsics(848, 480, 426.0, 425.0, 421.3, 238.7, "inverse_brown_conrady", strong)
    rays = CameraModel(k).optical_rays
    assert np.isnan(rays[0, 0, 0]) and np.isnan(rays[479, 847, 1])
    assert np.isfinite(rays[240, 424]).all() and np.isfinite(rays[:, 300:550]).all()


@pytest.mark.parametrize(
    "coeffs", [COEFFS["inverse_brown_conrady"], (-0.25, 0.09, 0.01, -0.008, -0.02)]
)
def test_rays_stop_iterating_where_they_settle_and_come_out_the_same(monkeypatch, coeffs):
    k = Intrinsics(848, 480, 426.0, 425.0, 421.3, 238.7, "inverse_brown_conrady", coeffs)
    settled = CameraModel(k).optical_rays
    monkeypatch.setattr("gh_bt.camera._SETTLED", -1.0)  # no point ever settles: every step
    every_step = CameraModel(k).optical_rays
    assert np.array_equal(settled, every_step, equal_nan=True)
