"""The renderer's shortcuts against straightforward references: stereo occlusion, floor leaves,
pipe candidate pixels, and the day's blobs of lost depth."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.sim import DepthRenderer, Pose2D, World
from gh_bt.sim.depth_sensor import BASELINE_M, MIN_DEPTH_M
from gh_bt.sim.pipe_pixels import PipeView
from gh_bt.sim.render import _View
from gh_bt.sim.texture import FLOOR_RES_M, FLOOR_SHAPE, make_textures

WORLD = World.from_layout(3, 1.6, 20.0, "left")
POSES = [
    Pose2D.from_degrees(-1.5, 0.05, 2.0),  # lining up in the aisle
    Pose2D.from_degrees(2.0, 0.02, -3.0),  # on the rail
    Pose2D.from_degrees(4.0, 0.26, 8.0),  # off the rail inside the leaf layer: objects < 0.1 m
    Pose2D.from_degrees(-0.6, 1.1, 25.0),  # in the aisle, looking across two rows
]


def camera(width: int = 424, rows: int = 240) -> CameraModel:
    fx = 426.0 * width / 848.0
    k = Intrinsics(width, rows, fx, fx, (width - 1) / 2.0, (rows - 1) / 2.0)
    return CameraModel(k, Mount(x=0.915, y=0.0, z=0.50, pitch=math.radians(30.0)))


def view(r: DepthRenderer, pose: Pose2D) -> _View:
    ox, oy = pose.to_world(r.camera.mount.x, r.camera.mount.y)
    c, s = np.float32(math.cos(pose.yaw)), np.float32(math.sin(pose.yaw))
    return _View(pose, c, s, ox, oy, r.camera.mount.z)


def occluded_reference(z: np.ndarray, fxb: float) -> np.ndarray:
    """Pixel u is occluded when some u' > u has d(u') - d(u) >= u' - u + 0.5 (full search)."""

    with np.errstate(divide="ignore"):
        key = fxb / z.astype(np.float64) - np.arange(z.shape[1])[None, :]
    right = np.maximum.accumulate(key[:, ::-1], axis=1)[:, ::-1]
    occ = np.zeros(z.shape, dtype=bool)
    occ[:, :-1] = right[:, 1:] >= key[:, :-1] + 0.5
    return occ


@pytest.mark.parametrize("pose", POSES)
def test_stereo_occlusion_matches_a_search_over_the_whole_row(pose: Pose2D) -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    z = r.depth_m(pose)
    fxb = cam.intrinsics.fx * BASELINE_M
    occ = occluded_reference(z, fxb)
    seen = ~occ & (z >= MIN_DEPTH_M) & (z <= 10.0)
    depth = r.render(pose, "night", np.random.default_rng(3))
    assert occ.sum() > 50  # the view has occlusions to find
    assert not (depth[occ] > 0).any()  # every occluded pixel is invalid
    # the other invalid pixels are the 0.4 % random dropout (and nothing else)
    lost = (depth == 0) & seen
    assert lost.sum() / seen.sum() == pytest.approx(0.004, abs=0.002)


def test_occlusion_by_objects_nearer_than_the_padding_takes_the_row_search() -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    z = np.full((r._block, cam.width), 2.0, dtype=np.float32)
    z[5, 300] = 0.02  # disparity 530 px: hides everything to its left in that row
    z[9, 200:210] = 1.0  # a near post: hides ~5 px (the disparity step) to its left
    fxb = np.float32(cam.intrinsics.fx * BASELINE_M)
    vis = r._visible_to_right_imager(z, fxb, z.shape[0])
    ref = ~occluded_reference(z, float(fxb))[:, :-1]
    assert np.array_equal(vis, ref)
    assert not vis[5, :300].any()
    z[5, 300] = 2.0  # now only the post: the padded windowed maximum
    vis = r._visible_to_right_imager(z, fxb, z.shape[0])
    assert np.array_equal(vis, ~occluded_reference(z, float(fxb))[:, :-1])
    assert (~vis[9]).sum() >= 4


@pytest.mark.parametrize("pose", POSES[:2] + [Pose2D.from_degrees(1.0, 1.6, -4.0)])
def test_floor_leaves_are_the_texture_under_each_pixel(pose: Pose2D) -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    v = view(r, pose)
    r._floor_leaf_mask(v)
    got = r._fl_leaf[r._fl_row0 :].astype(bool)
    # reference: each pixel's ray to the plane 1.5 cm above the floor, in world cells
    rays = cam.robot_rays.astype(np.float64)[r._fl_row0 :]
    m = cam.mount
    t = (0.015 - m.z) / rays[..., 2]
    down = rays[..., 2] < 0
    x, y = m.x + t * rays[..., 0], m.y + t * rays[..., 1]
    gx = pose.x + math.cos(pose.yaw) * x - math.sin(pose.yaw) * y
    gy = pose.y + math.sin(pose.yaw) * x + math.cos(pose.yaw) * y
    near = down & (np.abs(gx - v.ox) < 5.0) & (np.abs(gy - v.oy) < 5.0)
    tex = make_textures(WORLD).floor
    ix = np.floor(gx[near] / FLOOR_RES_M).astype(np.int64) % FLOOR_SHAPE[1]
    iy = np.floor(gy[near] / FLOOR_RES_M).astype(np.int64) % FLOOR_SHAPE[0]
    ref = tex[iy, ix]
    assert ref.sum() > 100
    assert (got[near] == ref).mean() > 0.999  # cell borders may round either way
    # and they are drawn where the floor is in front, except in the aisle
    z = r.depth_m(pose)[r._fl_row0 :]
    leaf_px = near & got & (gx > WORLD.edge_x_m + 0.02)
    floor_seen = np.isclose(z, (0.0 - m.z) / rays[..., 2], rtol=1e-5)
    assert not (leaf_px & floor_seen).any()  # a leaf pixel never shows the floor under it
    aisle = near & (gx < WORLD.edge_x_m - 0.02)
    assert not (np.isclose(z, t, rtol=1e-5) & aisle).any()


@pytest.mark.parametrize("pose", POSES + [Pose2D.from_degrees(6.0, 1.7, 9.0)])
def test_pipe_candidates_hold_every_pixel_that_sees_a_pipe_or_its_leaf_strip(pose: Pose2D) -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    v = view(r, pose)
    idx, _, leaf_idx, _ = r._pipe_candidates(v)
    cand = np.zeros(cam.width * cam.height, dtype=bool)
    cand[idx] = True
    leaf_cand = np.zeros_like(cand)
    leaf_cand[leaf_idx] = True
    rays = cam.robot_rays.astype(np.float64).reshape(-1, 3)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx = c * rays[:, 0] - s * rays[:, 1]
    dy = s * rays[:, 0] + c * rays[:, 1]
    dz = rays[:, 2]
    top = WORLD.pipe_top_m + 0.004
    t_leaf = (top - v.oz) / dz
    for yp in WORLD.all_pipe_centres_y():
        # exact cylinder hits (outside surface, in front), within the searched depths
        a = dy * dy + dz * dz
        b = (v.oy - yp) * dy + (v.oz - WORLD.pipe_height_m) * dz
        cc = (v.oy - yp) ** 2 + (v.oz - WORLD.pipe_height_m) ** 2 - WORLD.pipe_radius_m**2
        disc = b * b - a * cc
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / a
        x = v.ox + t * dx
        hit = (disc >= 0) & (t > 0.25) & (t < 10.0) & (x > 0.01) & (x < WORLD.rail_length_m)
        assert not (hit & ~cand).any()
        # the strip the leaves on this pipe can lie in
        xl, yl = v.ox + t_leaf * dx, v.oy + t_leaf * dy
        strip = (t_leaf > 0.25) & (t_leaf < 10.0) & (np.abs(yl - yp) < 0.059)
        strip &= (xl > 0.01) & (xl < WORLD.rail_length_m)
        assert not (strip & ~leaf_cand).any()


def blob_masks(r: DepthRenderer, seeds: range) -> list[np.ndarray]:
    return [~r._blob_mask(np.random.default_rng(s), 0.06).copy() for s in seeds]


def test_day_blobs_cover_the_share_at_random_places_and_sizes() -> None:
    cam = CameraModel()  # 848 x 480
    r = DepthRenderer(WORLD, cam)
    lost = blob_masks(r, range(200))
    share = np.mean([m.mean() for m in lost])
    assert share == pytest.approx(0.06, abs=0.01)
    # over many frames every part of the image is hit about equally (no lattice, no borders)
    freq = np.mean(lost, axis=0)
    cells = cv2.resize(freq.astype(np.float32), (8, 4), interpolation=cv2.INTER_AREA)
    assert cells.min() > 0.04 and cells.max() < 0.08
    centres, areas = [], []
    for m in lost:
        n, _, stats, cent = cv2.connectedComponentsWithStats(m.astype(np.uint8))
        areas += list(stats[1:, cv2.CC_STAT_AREA])
        centres += list(cent[1:])
    centres_a = np.array(centres)
    # centres modulo the old 16 px lattice are spread out, sizes vary by more than 5x
    hist, _ = np.histogram(centres_a[:, 0] % 16, bins=8, range=(0, 16))
    assert hist.min() > 0.5 * hist.mean()
    assert np.percentile(areas, 90) > 5 * np.percentile(areas, 10)


def test_day_blobs_are_deterministic_for_a_seed_and_leave_the_callers_draws_alone() -> None:
    cam = camera()
    r = DepthRenderer(WORLD, cam)
    pose = POSES[0]
    a = r.render(pose, "day", np.random.default_rng(5))
    b = r.render(pose, "day", np.random.default_rng(5))
    assert np.array_equal(a, b)
    m1, m2 = blob_masks(r, range(2))
    assert not np.array_equal(m1, m2)
    rng_day, rng_night = np.random.default_rng(9), np.random.default_rng(9)
    r.render(pose, "day", rng_day)
    r.render(pose, "night", rng_night)
    assert rng_day.random() == rng_night.random()


def test_pipe_view_projects_world_points_like_the_camera() -> None:
    cam = camera()
    pose = Pose2D.from_degrees(1.3, -0.4, 17.0)
    k = cam.intrinsics
    pv = PipeView(cam.mount.translation, cam.mount.rotation, k.fx, k.fy, k.ppx, k.ppy,
                  cam.width, cam.height, (pose.x, pose.y, pose.yaw))  # fmt: skip
    pts = np.random.default_rng(0).uniform([-2, -3, 0], [8, 3, 2], (50, 3))
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx, dy = pts[:, 0] - pose.x, pts[:, 1] - pose.y
    robot = np.column_stack([c * dx + s * dy, -s * dx + c * dy, pts[:, 2]])
    u0, v0, z0 = cam.project(robot)
    u1, v1, z1 = pv.project(pts)
    front = z0 > 0.05
    assert np.allclose(z1, z0) and np.allclose(pv.depth(pts), z0)
    assert np.allclose(u1[front], u0[front]) and np.allclose(v1[front], v0[front])


def test_floor_leaves_of_a_camera_with_distortion_follow_its_rays() -> None:
    pin = camera()
    k = pin.intrinsics
    bent = CameraModel(
        Intrinsics(k.width, k.height, k.fx, k.fy, k.ppx, k.ppy, coeffs=(1e-7, 0, 0, 0, 0)),
        pin.mount,
    )
    assert bent.intrinsics.has_distortion
    pose = POSES[1]
    masks = []
    for cam in (pin, bent):
        r = DepthRenderer(WORLD, cam)
        r._floor_leaf_mask(view(r, pose))
        masks.append(r._fl_leaf[r._fl_row0 :].copy())
    assert masks[0].sum() > 100
    assert (masks[0] == masks[1]).mean() > 0.999
