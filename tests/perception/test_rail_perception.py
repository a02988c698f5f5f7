"""RailPerception on crafted and simulated frames: right answers or a clean "not found"."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Mount
from gh_bt.errors import ImageError
from gh_bt.messages import EDGE_NOT_IN_VIEW, Correction, DepthFrame
from gh_bt.perception import RailPerception
from tests.perception import scenes

CAM = scenes.CAMERA


@pytest.fixture(scope="module")
def perception() -> RailPerception:
    return RailPerception(CAM)


def assert_close_to_truth(m, gt, lat_mm=8.0, yaw_deg=0.2, boundary_mm=20.0, edge=True) -> None:
    """Single-frame tolerances; the RMSE targets are measured by benchmarks/eval_perception.py.

    ``edge=False``: the aisle edge is too near the bottom of the view to be measured, and the
    measurement must say so instead.
    """

    assert m.rail_found, m.reason
    assert abs(m.lateral_offset_m - gt.lateral_offset_m) * 1e3 < lat_mm
    assert abs(math.degrees(m.yaw_rad - gt.yaw_rad)) < yaw_deg
    if not edge:
        assert m.boundary_distance_m is None and EDGE_NOT_IN_VIEW in m.reason
        return
    assert m.boundary_distance_m is not None, m.reason
    assert abs(m.boundary_distance_m - gt.boundary_distance_m) * 1e3 < boundary_mm


@pytest.mark.parametrize(
    ("lateral", "yaw", "ahead", "condition"),
    [(0.10, 3.0, 1.0, "night"), (-0.12, -4.0, 1.6, "day"), (0.03, -1.0, 0.6, "day"),
     (-0.05, 4.5, 1.9, "night")],
)  # fmt: skip
def test_matches_simulator_ground_truth(perception, lateral, yaw, ahead, condition) -> None:
    f, gt = scenes.frame(scenes.pose_for(lateral, yaw, ahead), condition, seed=3)
    m = perception.measure(f)
    assert_close_to_truth(m, gt)
    assert m.stamp == f.stamp
    assert 0.0 < m.confidence <= 1.0
    assert m.reason == ""
    assert m.roi_depth_m is not None and 0.1 < m.roi_depth_m < 10.0


def test_signs_follow_the_thesis(perception) -> None:
    """Rail to the left: CXerror > 0; rail pointing left (+yaw): VXerror > 0."""

    left, _ = scenes.frame(scenes.pose_for(0.12, 3.0, 1.2), seed=1)
    right, _ = scenes.frame(scenes.pose_for(-0.12, -3.0, 1.2), seed=1)
    ml, mr = perception.measure(left), perception.measure(right)
    assert ml.cx_error_px > 20 and mr.cx_error_px < -20
    assert ml.vx_error_px > 10 and mr.vx_error_px < -10
    assert ml.cx_error_px == pytest.approx(CAM.width / 2 - ml.cx_px)
    assert ml.vx_error_px == pytest.approx(CAM.width / 2 - ml.vx_px)


def test_small_signal_gains_match_the_camera_geometry(perception) -> None:
    """d(CXerror)/d(lateral) ~ fx sin(theta)/h and d(VXerror)/d(yaw) ~ fx/cos(theta)."""

    k, mnt = CAM.intrinsics, CAM.mount
    a = perception.measure(scenes.frame(scenes.pose_for(0.05, 0.0, 1.2), seed=2)[0])
    b = perception.measure(scenes.frame(scenes.pose_for(-0.05, 0.0, 1.2), seed=2)[0])
    gain_cx = (a.cx_error_px - b.cx_error_px) / (a.lateral_offset_m - b.lateral_offset_m)
    assert gain_cx == pytest.approx(k.fx * math.sin(mnt.pitch) / mnt.z, rel=0.05)
    c = perception.measure(scenes.frame(scenes.pose_for(0.0, 2.0, 1.2), seed=2)[0])
    d = perception.measure(scenes.frame(scenes.pose_for(0.0, -2.0, 1.2), seed=2)[0])
    gain_vx = (c.vx_error_px - d.vx_error_px) / (c.yaw_rad - d.yaw_rad)
    assert gain_vx == pytest.approx(k.fx / math.cos(mnt.pitch), rel=0.05)


def test_all_invalid_frame_is_not_found_with_reason(perception) -> None:
    f = DepthFrame(np.zeros((CAM.height, CAM.width), np.uint16), CAM, stamp=2.0)
    m = perception.measure(f)
    assert not m.rail_found
    assert "too few valid depth pixels" in m.reason
    assert m.confidence == 0.0
    for name in ("cx_px", "cx_error_px", "vx_px", "vx_error_px", "lateral_offset_m", "yaw_rad",
                 "boundary_distance_m", "roi_depth_m"):  # fmt: skip
        assert getattr(m, name) is None, name


def test_sparse_frame_is_refused(perception) -> None:
    f, _ = scenes.frame(scenes.pose_for(0.0, 0.0, 1.0))
    keep = np.random.default_rng(0).random(f.depth.shape) < 0.02
    m = perception.measure(
        dataclasses.replace(f, depth=np.where(keep, f.depth, 0).astype(np.uint16))
    )
    assert not m.rail_found and "too few valid depth pixels" in m.reason


def test_no_rail_in_view(perception) -> None:
    """Beside the outermost rail: canopy and aisle floor, no pipe anywhere in the image."""

    w = scenes.WORLD
    pose = scenes.pose_for(0.0, 2.0, 1.2)
    pose = dataclasses.replace(pose, y=w.rail_centre_y(0) - 2.6)
    for cond in ("night", "day"):
        f, _ = scenes.frame(pose, cond, seed=5)
        m = perception.measure(f)
        assert not m.rail_found
        assert m.reason
        assert m.lateral_offset_m is None and m.yaw_rad is None and m.cx_px is None


def test_flat_floor_only_has_no_rail(perception) -> None:
    """A level floor seen by the nominal camera: floor found, nothing raised, no rail."""

    rays = CAM.robot_rays
    with np.errstate(divide="ignore"):
        z = np.where(rays[..., 2] < 0, -CAM.mount.z / rays[..., 2], 0.0)
    depth = np.where((z > 0) & (z < 8.0), np.rint(z * 1000), 0).astype(np.uint16)
    m = perception.measure(DepthFrame(depth, CAM, 0.0))
    assert not m.rail_found and "no rail pair" in m.reason
    assert m.boundary_distance_m is None and "canopy" in m.reason


def _pipe_mask(pose, pipe_index: int, x_from: float, x_to: float) -> np.ndarray:
    """Pixels of the clean frame that see pipe ``pipe_index`` (0 right, 1 left) between x values."""

    w = scenes.WORLD
    clean = scenes.renderer().render_clean(pose)
    pts = CAM.points_robot(clean)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    xw = pose.x + c * pts[..., 0] - s * pts[..., 1]
    yw = pose.y + s * pts[..., 0] + c * pts[..., 1]
    yp = w.pipe_centres_y(0)[pipe_index]
    d = np.hypot(yw - yp, pts[..., 2] - w.pipe_height_m) - w.pipe_radius_m
    near = np.abs(d) < 0.02
    return np.nan_to_num(near) & (xw >= x_from) & (xw <= x_to)


def test_leaves_on_one_rail_do_not_move_the_fit(perception) -> None:
    """Leaves (nearer depth) lying over a third of the left pipe's visible length."""

    pose = scenes.pose_for(0.06, 2.0, 0.5)
    f, gt = scenes.frame(pose, "night", seed=7)
    mask = _pipe_mask(pose, 1, 0.3, 1.2)
    mask = np.logical_or(mask, np.roll(mask, 4, axis=1))
    rng = np.random.default_rng(1)
    lift = (0.93 - 0.05 * rng.random(f.depth.shape)) * f.depth
    depth = np.where(mask & (f.depth > 0), lift, f.depth).astype(np.uint16)
    m = perception.measure(dataclasses.replace(f, depth=depth))
    assert_close_to_truth(m, gt)


def test_rail_hidden_by_leaves_is_not_found(perception) -> None:
    """The whole left pipe under leaves: the pair is not claimed on one pipe's evidence."""

    pose = scenes.pose_for(0.0, 0.0, 0.5)
    f, _ = scenes.frame(pose, "night", seed=8)
    mask = _pipe_mask(pose, 1, -1.0, 30.0)
    mask = np.logical_or.reduce([np.roll(mask, k, axis=1) for k in range(-3, 4)])
    depth = np.where(mask & (f.depth > 0), 0.9 * f.depth, f.depth).astype(np.uint16)
    m = perception.measure(dataclasses.replace(f, depth=depth))
    assert not m.rail_found
    assert "left pipe" in m.reason
    assert m.lateral_offset_m is None


def test_rails_cut_off_at_the_image_edge(perception) -> None:
    """Offset 0.45 m: the right pipe leaves the image at the bottom right but is still seen."""

    f, gt = scenes.frame(scenes.pose_for(-0.45, 0.0, 0.4), "night", seed=9)
    # the right pipe (at -0.725 m) leaves the image sideways in the lower rows
    u, v, _ = CAM.project(np.array([[1.2, gt.lateral_offset_m - 0.275, 0.1]]))
    assert u[0] > CAM.width
    m = perception.measure(f)
    # the aisle edge, 0.4 m ahead of the camera, is within MIN_FLOOR_STRIP_M of the nearest
    # floor in view: too near the bottom of the view to tell from a gap between plants
    assert_close_to_truth(m, gt, edge=False)


def test_robot_rolled_two_degrees(perception) -> None:
    """The robot rolled 2 deg about its origin; perception assumes a level robot."""

    pose = scenes.pose_for(0.05, 1.0, 1.2)
    for roll, pitch in ((2.0, 0.0), (-2.0, 0.0), (0.0, 1.5)):
        tilted = scenes.robot_tilted_camera(CAM, roll_deg=roll, pitch_deg=pitch)
        f, gt = scenes.frame(pose, "night", seed=11, camera=tilted)
        m = perception.measure(dataclasses.replace(f, camera=CAM))
        assert_close_to_truth(m, gt)


def test_correction_request_computes_only_what_it_needs(perception) -> None:
    f, gt = scenes.frame(scenes.pose_for(0.04, 1.0, 1.0), seed=12)
    y = perception.measure(f, Correction.Y)
    assert y.rail_found and y.cx_px is not None and y.lateral_offset_m is not None
    # Y reports the rail direction too (align_y predicts the offset at the pipe ends from it)
    # and where the pipes start (the governor's aisle-edge bound), but not the vanishing point
    assert y.yaw_rad is not None and y.vx_px is None and y.roi_depth_m is None
    assert y.boundary_distance_m is not None
    assert abs(y.boundary_distance_m - gt.boundary_distance_m) < 0.02
    yaw = perception.measure(f, Correction.YAW)
    assert yaw.vx_px is not None and yaw.yaw_rad is not None
    assert yaw.cx_px is None and yaw.boundary_distance_m is None
    x = perception.measure(f, Correction.X)
    assert x.boundary_distance_m is not None and x.roi_depth_m is not None
    assert x.cx_px is None and x.yaw_rad is None
    assert abs(x.boundary_distance_m - gt.boundary_distance_m) < 0.02


def test_other_camera_mount(perception) -> None:
    cam = CAM.with_mount(Mount(x=0.9, y=0.0, z=0.42, pitch=math.radians(22.0)))
    f, gt = scenes.frame(scenes.pose_for(-0.08, 2.5, 1.4, camera=cam), "day", seed=13, camera=cam)
    assert_close_to_truth(RailPerception(cam).measure(f), gt)


def test_camera_with_lens_distortion() -> None:
    """A distorted camera takes the per-pixel ray table instead of the pinhole shortcut, and
    still measures the rail (frames rendered through the same distortion)."""

    k = dataclasses.replace(CAM.intrinsics, coeffs=(0.08, -0.05, 0.001, -0.001, 0.0))
    cam = dataclasses.replace(CAM, intrinsics=k)
    rp = RailPerception(cam)
    assert not rp.tables.separable
    for lateral, yaw, ahead, condition in ((0.06, -2.0, 1.2, "night"), (-0.1, 3.5, 1.7, "day")):
        pose = scenes.pose_for(lateral, yaw, ahead, camera=cam)
        f, gt = scenes.frame(pose, condition, seed=5, camera=cam)
        assert_close_to_truth(rp.measure(f), gt)


def test_wrong_frame_size_or_type_is_an_image_error(perception) -> None:
    with pytest.raises(ImageError, match="expected uint16"):
        perception.measure(DepthFrame(np.zeros((10, 10), np.uint16), CAM, 0.0))
    with pytest.raises(ImageError, match="expected uint16"):
        perception.measure(DepthFrame(np.zeros((CAM.height, CAM.width), np.float32), CAM, 0.0))


def test_roi_depth_drops_when_the_canopy_comes_near(perception) -> None:
    far = perception.measure(scenes.frame(scenes.pose_for(0.0, 0.0, 2.0), seed=14)[0])
    near = perception.measure(scenes.frame(scenes.pose_for(0.0, 0.0, 0.3), seed=14)[0])
    assert near.roi_depth_m < far.roi_depth_m


def test_camera_model_default_is_the_thesis_camera() -> None:
    assert CameraModel.load("gh_bt/data/cameras/d435i.yaml").mount.z == pytest.approx(CAM.mount.z)


def test_aisle_edge_nearer_than_the_floor_in_view_is_mostly_refused(perception) -> None:
    # After a rail escape the aisle edge is 0.6-0.7 m from the robot origin, below the camera's
    # view (its nearest floor is ~1.2 m ahead). Perception must say "not in view" rather than
    # report the nearest canopy it sees. A missing plant right behind the edge leaves a clean
    # floor strip that looks like an edge, so a few frames are still misread (about 3 %, see
    # docs/perception.md); this bounds that share. Before the check, every frame was misread.
    rng = np.random.default_rng(11)
    invented = 0
    for i in range(16):
        pose = scenes.Pose2D(-rng.uniform(0.55, 1.1), rng.uniform(-0.08, 0.08), 0.01)
        f, truth = scenes.frame(pose, "day" if i % 2 else "night", seed=i)
        assert truth.boundary_distance_m < 1.15
        m = perception.measure(f, Correction.X)
        if m.boundary_distance_m is not None:
            invented += 1
        else:
            assert "not in view" in m.reason
    assert invented <= 2


def test_aisle_edge_just_in_view_is_still_measured(perception) -> None:
    f, truth = scenes.frame(scenes.Pose2D(-1.35, 0.0, 0.0), "night", seed=4)
    m = perception.measure(f, Correction.X)
    assert m.boundary_distance_m == pytest.approx(truth.boundary_distance_m, abs=0.01)
