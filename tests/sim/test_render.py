"""The depth renderer: exact geometry, the D435 noise model, invalid pixels, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.sim import DepthRenderer, Pose2D, World
from gh_bt.sim.depth_sensor import MIN_DEPTH_M, noise_sigma_m

WORLD = World.from_layout(3, 1.6, 20.0, "left")


def camera(
    height: float = 0.50, pitch_deg: float = 30.0, width: int = 424, rows: int = 240
) -> CameraModel:
    """A camera with its principal point on a pixel centre, so the centre ray is a pixel."""

    fx = 426.0 * width / 848.0
    k = Intrinsics(width, rows, fx, fx, width / 2.0, rows / 2.0)
    return CameraModel(k, Mount(x=0.915, y=0.0, z=height, pitch=math.radians(pitch_deg)))


@pytest.mark.parametrize(("height", "pitch_deg"), [(0.50, 30.0), (0.42, 22.0), (0.55, 38.0)])
def test_centre_pixel_of_a_flat_floor_reads_height_over_sin_pitch(
    height: float, pitch_deg: float
) -> None:
    cam = camera(height, pitch_deg)
    r = DepthRenderer(WORLD, cam)
    depth = r.render_clean(Pose2D.from_degrees(-4.0, 0.8, 0.0))  # aisle floor ahead
    centre = int(depth[cam.height // 2, cam.width // 2])
    assert centre == round(1000 * height / math.sin(math.radians(pitch_deg)))


def test_floor_seen_from_the_aisle_reconstructs_to_z_zero() -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    depth = r.render_clean(Pose2D.from_degrees(-3.0, 0.3, 180.0))  # facing out of the rows
    pts = cam.points_robot(depth)
    valid = depth > 0
    assert valid.mean() > 0.9
    assert np.nanmax(np.abs(pts[valid][:, 2])) < 0.003  # 1 mm depth rounding at <= 10 m


def test_pipe_tops_appear_where_the_camera_projects_them() -> None:
    cam = camera()
    w = World.from_layout(2, 1.6, 20.0, "left", rail_leaf_density=0.0, leaf_density=0.0)
    r = DepthRenderer(w, cam)
    pose = Pose2D.from_degrees(-1.0, 0.06, 4.0)
    depth = r.depth_m(pose)
    row = cam.height // 2
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    for yp in w.pipe_centres_y(0):
        # find the x where the pipe's top line crosses the reference row (bisection)
        def row_of(xw: float, yp: float = yp) -> float:
            dx, dy = xw - pose.x, yp - pose.y
            _, v, _ = cam.project(np.array([[c * dx + s * dy, -s * dx + c * dy, w.pipe_top_m]]))
            return float(v[0])

        lo, hi = 0.0, 10.0
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if row_of(mid) > row else (lo, mid)
        dx, dy = lo - pose.x, yp - pose.y
        u, _, zt = cam.project(np.array([[c * dx + s * dy, -s * dx + c * dy, w.pipe_top_m]]))
        col = int(round(float(u[0])))
        # the pipe stands out of the floor around that column, nearest at its top
        line = depth[row]
        window = line[col - 15 : col + 16]
        nearest = col - 15 + int(np.argmin(window))
        assert abs(nearest - float(u[0])) <= 2.0
        assert float(line[col]) == pytest.approx(float(zt[0]), abs=0.01)
        floor_beside = float(line[col + 25]) if yp < pose.y else float(line[col - 25])
        assert floor_beside > float(zt[0])


def level_camera_at_wall(distance: float) -> tuple[DepthRenderer, Pose2D, CameraModel]:
    cam = camera(pitch_deg=0.0)
    w = World.from_layout(1, 1.6, 10.0, "left", end_gap_m=0.3, leaf_density=0.0)
    pose = Pose2D(w.wall_x_m - distance - cam.mount.x, 0.0, 0.0)
    return DepthRenderer(w, cam), pose, cam


@pytest.mark.parametrize("distance", [1.0, 2.0])
def test_noise_rms_follows_the_d435_model(distance: float) -> None:
    r, pose, cam = level_camera_at_wall(distance)
    clean = r.depth_m(pose)
    h, w = cam.height, cam.width
    roi = (slice(h // 2 - 40, h // 2 + 40), slice(w // 2 - 40, w // 2 + 40))
    assert np.allclose(clean[roi], distance, atol=1e-5)  # a flat wall at known z
    errors = []
    for seed in range(4):
        img = r.render(pose, "night", np.random.default_rng(seed))[roi].astype(np.float64)
        valid = img > 0
        errors.append(img[valid] / 1000.0 - distance)
    rms = float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))
    expected = float(noise_sigma_m(distance, cam.intrinsics.fx, 0.08))
    assert expected == pytest.approx(distance**2 * 0.08 / (cam.intrinsics.fx * 0.05))
    assert rms == pytest.approx(expected, rel=0.20)


def test_day_is_noisier_and_loses_more_pixels_than_night() -> None:
    r, pose, cam = level_camera_at_wall(2.0)
    clean = r.depth_m(pose) * 1000.0
    night = r.render(pose, "night", np.random.default_rng(1)).astype(np.float64)
    day = r.render(pose, "day", np.random.default_rng(1)).astype(np.float64)
    assert (day == 0).mean() > 2 * (night == 0).mean()
    roi = (slice(80, 160), slice(172, 252))  # the wall, 2 m away
    day_err = np.std((day - clean)[roi][day[roi] > 0])
    night_err = np.std((night - clean)[roi][night[roi] > 0])
    assert day_err > 1.3 * night_err


def test_invalid_pixels_are_zero() -> None:
    cam = camera(pitch_deg=-20.0)  # looking up: the sky above the aisle
    r = DepthRenderer(WORLD, cam)
    depth = r.render(Pose2D.from_degrees(-5.0, 0.0, 180.0))
    assert depth.dtype == np.uint16 and depth.shape == (cam.height, cam.width)
    assert (depth[: cam.height // 3] == 0).all()  # nothing there within range
    near = camera(height=0.08 + WORLD.pipe_top_m, pitch_deg=89.0)  # floor 0.2 m below
    depth = DepthRenderer(WORLD, near).render(Pose2D(-3.0, 0.8, 0.0))
    assert depth[depth > 0].min() >= 1000 * MIN_DEPTH_M


def test_render_is_deterministic_for_a_seed() -> None:
    r = DepthRenderer(WORLD, camera())
    pose = Pose2D.from_degrees(-1.5, 0.05, 2.0)
    a = r.render(pose, "day", np.random.default_rng(7))
    b = r.render(pose, "day", np.random.default_rng(7))
    c = r.render(pose, "day", np.random.default_rng(8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.array_equal(r.render(pose), r.render(pose))  # rng=None is repeatable


def test_scene_shows_canopy_beside_the_working_path_and_floor_between_the_pipes() -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    pose = Pose2D(3.0, 0.0, 0.0)
    pts = cam.points_robot(r.render_clean(pose))
    valid = np.isfinite(pts[..., 0])
    lateral = np.abs(pts[..., 1])
    height = pts[..., 2]
    # between the pipes, what is seen is (close to) the floor
    between = valid & (lateral < 0.2) & (pts[..., 0] < 4.0)
    assert np.median(height[between]) < 0.03
    # beside the path (beyond the canopy face) most of what is seen stands up: plants
    beside = valid & (lateral > 0.45)
    assert (height[beside] > 0.05).mean() > 0.4  # the lowest 30 cm are partly stripped


def test_canopy_clutter_differs_with_the_world_seed() -> None:
    cam = camera()
    pose = Pose2D(2.0, 0.0, 0.0)
    a = DepthRenderer(World.from_layout(2, 1.6, 20.0, "left", seed=1), cam).render_clean(pose)
    b = DepthRenderer(World.from_layout(2, 1.6, 20.0, "left", seed=2), cam).render_clean(pose)
    assert (a != b).mean() > 0.05


@settings(max_examples=15, deadline=None)
@given(
    height=st.floats(0.40, 0.55),
    pitch_deg=st.floats(20.0, 40.0),
    x=st.floats(-8.0, -3.0),
    y=st.floats(-2.0, 4.0),
    yaw_deg=st.floats(150.0, 210.0),
)
def test_any_level_view_of_the_open_aisle_reconstructs_the_floor(
    height: float, pitch_deg: float, x: float, y: float, yaw_deg: float
) -> None:
    cam = camera(height, pitch_deg, width=212, rows=120)
    depth = DepthRenderer(WORLD, cam).render_clean(Pose2D.from_degrees(x, y, yaw_deg))
    valid = depth > 0
    assert valid.any()
    pts = cam.points_robot(depth)[valid]
    assert np.abs(pts[:, 2]).max() < 0.004  # every pixel is floor, to the millimetre rounding
