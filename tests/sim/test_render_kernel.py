"""The compiled render loops (gh_bt.sim.render_kernel) give the numpy renderer's frames to the
bit: geometry, noise, dropouts, blobs and occlusion, from every kind of pose (in the aisle,
entering, on the rail, inside the leaf layer, beyond the rail ends, looking across rows)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.description import RobotDescription
from gh_bt.sim import DepthRenderer, Pose2D, World, render_kernel

pytestmark = pytest.mark.skipif(
    not render_kernel.AVAILABLE, reason="numba is not installed, or GH_BT_NO_KERNEL=1 is set"
)

POSES = [
    Pose2D.from_degrees(-1.5, 0.05, 2.0),  # lining up in the aisle
    Pose2D.from_degrees(-0.2, -0.01, -1.0),  # entering
    Pose2D.from_degrees(2.0, 0.02, -3.0),  # on the rail
    Pose2D.from_degrees(4.0, 0.26, 8.0),  # inside the leaf layer: objects nearer than 0.1 m
    Pose2D.from_degrees(-0.6, 1.1, 25.0),  # in the aisle, looking across two rows
    Pose2D.from_degrees(24.0, 0.0, 170.0),  # beyond the rail ends, looking back
    Pose2D.from_degrees(6.0, -1.6, 0.0),  # on rail 1 of a world whose next rail is right
]


def _pair(world: World, camera: CameraModel) -> tuple[DepthRenderer, DepthRenderer]:
    fast = DepthRenderer(world, camera)
    assert fast.kernel
    return fast, DepthRenderer(world, camera, kernel=False)


@pytest.mark.parametrize("next_rail", ["left", "right"])
def test_kernel_frames_equal_numpy_frames(next_rail: str) -> None:
    world = World.from_layout(3, 1.6, 20.0, next_rail)
    fast, ref = _pair(world, RobotDescription.load("thesis").camera)
    for i, pose in enumerate(POSES):
        np.testing.assert_array_equal(fast.depth_m(pose), ref.depth_m(pose))
        for condition in ("night", "day"):
            a = fast.render(pose, condition, np.random.default_rng(i))
            b = ref.render(pose, condition, np.random.default_rng(i))
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(fast.render_clean(pose), ref.render_clean(pose))


def test_kernel_without_hanging_leaves_and_small_camera() -> None:
    world = World.from_layout(2, 1.6, 12.0, "left", leaf_density=0.0, floor_leaf_density=0.0)
    k = Intrinsics(424, 240, 213.0, 213.0, 211.5, 119.5)
    cam = CameraModel(k, Mount(x=0.915, y=0.0, z=0.45, pitch=math.radians(25.0)))
    fast, ref = _pair(world, cam)
    for i, pose in enumerate(POSES[:5]):
        a = fast.render(pose, "day", np.random.default_rng(i))
        np.testing.assert_array_equal(a, ref.render(pose, "day", np.random.default_rng(i)))


def test_kernel_occlusion_equals_numpy_on_steep_rows() -> None:
    """The compiled occlusion (a maximum over the rest of each row) hides the same pixels as
    the numpy path's windowed maximum, on rows of random steps, near objects and misses."""

    cam = RobotDescription.load("thesis").camera
    r = DepthRenderer(World(), cam, kernel=False)
    h, w = 64, cam.width
    rng = np.random.default_rng(7)
    z = np.empty((h, w), np.float32)
    for i in range(h):
        steps = np.sort(rng.integers(0, w, 12))
        near = [0.05] if i < h // 2 else []  # nearer than 0.1 m: reach beyond the padding
        levels = rng.choice(near + [0.3, 0.8, 1.5, 4.0, 9.0, np.inf], 13).astype(np.float32)
        z[i] = levels[np.searchsorted(steps, np.arange(w))]
        z[i] += rng.uniform(0.0, 0.02, w).astype(np.float32)
    fxb = np.float32(cam.intrinsics.fx * 0.05)
    lo, hi = np.float32(0.1), np.float32(10.0)
    out = np.empty((h, w), np.uint16)
    zeros = np.zeros(h * w, np.float32)
    ones = np.ones(h * w, bool)
    # read-only, as the renderer's noise and keep tables are: the loop's declared types, so
    # the test runs the machine code a render runs (and compiles no second version of it)
    zeros.flags.writeable = ones.flags.writeable = False
    render_kernel.loops().sensor_image(
        out, z, fxb, lo, hi, np.float32(0.0), zeros, 0, ones, 0, np.ones((h, w), bool)
    )
    valid = (z >= lo) & (z <= hi)
    for r0 in range(0, h, 16):  # the numpy path's blocks of rows
        valid[r0 : r0 + 16, :-1] &= r._visible_to_right_imager(z[r0 : r0 + 16], fxb, 16)
    ref = np.where(valid, np.rint(np.fmin(z, hi) * np.float32(1000.0)), 0).astype(np.uint16)
    assert (out == 0).sum() > 0.2 * out.size
    np.testing.assert_array_equal(out, ref)
