"""The simulator's camera mount error: the model, and its geometry as perception sees it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Mount
from gh_bt.description import RobotDescription
from gh_bt.perception import RailPerception
from gh_bt.sim import MountError, SimRobot, World, as_built_mount_error


def test_apply_and_between_are_inverse():
    believed = Mount(x=0.9, y=0.01, z=0.5, pitch=math.radians(30), yaw=0.02, roll=-0.01)
    err = MountError(yaw_deg=1.2, pitch_deg=-0.3, roll_deg=0.1, x_m=0.002, y_m=-0.004, z_m=0.01)
    true = err.apply(believed)
    assert true.yaw == pytest.approx(0.02 + math.radians(1.2))
    assert true.pitch == pytest.approx(math.radians(30 - 0.3))
    assert (true.x, true.y, true.z) == pytest.approx((0.902, 0.006, 0.51))
    back = MountError.between(believed, true)
    assert back.to_dict() == pytest.approx(err.to_dict())
    assert (err + MountError(yaw_deg=-1.2)).yaw_deg == pytest.approx(0.0)


def test_no_error_keeps_the_believed_camera_itself():
    cam = CameraModel()
    assert MountError().is_zero and MountError().true_camera(cam) is cam
    assert not MountError(yaw_deg=0.1).is_zero
    with pytest.raises(ValueError):
        MountError(yaw_deg=math.nan)


def test_as_built_draws_yaw_only_with_the_given_sigma_and_is_repeatable():
    rng = np.random.default_rng(1)
    draws = [as_built_mount_error(rng) for _ in range(2000)]
    yaws = np.array([d.yaw_deg for d in draws])
    assert yaws.std() == pytest.approx(1.0, rel=0.06)
    assert abs(yaws.mean()) < 0.07
    assert all(d.pitch_deg == d.roll_deg == d.y_m == 0.0 for d in draws)
    assert as_built_mount_error(7) == as_built_mount_error(7)
    assert as_built_mount_error(7).yaw_deg != as_built_mount_error(8).yaw_deg
    assert as_built_mount_error(7, 0.0).is_zero
    assert as_built_mount_error(7, 2.0).yaw_deg == pytest.approx(
        2 * as_built_mount_error(7).yaw_deg
    )
    with pytest.raises(ValueError):
        as_built_mount_error(7, -1.0)


@pytest.fixture(scope="module")
def world():
    return World.from_layout(1, 1.6, 12.0, "left")


def test_default_robot_renders_through_the_believed_camera(world):
    robot = SimRobot(world, RobotDescription.load("thesis"))
    assert robot.true_camera is robot.camera
    assert robot.truth.mount_error.is_zero and robot.truth.camera is robot.camera


def _measure_on_rail(world, error: MountError, frames: int = 4):
    robot = SimRobot(world, RobotDescription.load("thesis"), "night", seed=2, mount_error=error)
    robot.place_on_rail(0, 3.0)
    perception = RailPerception(robot.camera)
    out = []
    for _ in range(frames):
        robot.clock.advance(1 / 30)
        frame = robot.read(depth=True).depth
        assert frame is not None and frame.camera is robot.camera  # frames carry the believed one
        m = perception.measure(frame)
        assert m.rail_found, m.reason
        out.append((math.degrees(m.yaw_rad), m.lateral_offset_m, m.vx_error_px))
    return robot, np.median(np.array(out), axis=0)


def test_a_yaw_error_turns_the_rail_the_other_way_for_perception(world):
    """Camera truly turned +1 deg (left): the rail straight ahead looks turned 1 deg right, its
    vanishing point right of the centre (VXerror < 0: "turn -yaw"), and the rail crosses the
    robot's y axis at x_cam tan(1 deg) to the left (the camera turns about its own centre)."""

    _, exact = _measure_on_rail(world, MountError())
    robot, (yaw, offset, vx_error) = _measure_on_rail(world, MountError(yaw_deg=1.0))
    assert robot.truth.mount_error.yaw_deg == 1.0
    assert robot.truth.camera.mount.yaw == pytest.approx(math.radians(1.0))
    assert robot.camera.mount.yaw == 0.0
    assert abs(exact[0]) < 0.03 and abs(exact[1]) < 0.001
    assert yaw == pytest.approx(-1.0, abs=0.03)
    x_cam = robot.camera.mount.x
    assert offset == pytest.approx(x_cam * math.tan(math.radians(1.0)), abs=0.001)
    # the vanishing point of a level direction turned by d, seen by a camera pitched down by p
    fx, pitch = robot.camera.intrinsics.fx, robot.camera.mount.pitch
    shift = fx * math.tan(math.radians(1.0)) / math.cos(pitch)
    assert vx_error == pytest.approx(exact[2] - shift, abs=0.3)


def test_a_lateral_error_shifts_the_rail_the_other_way(world):
    _, (yaw, offset, _) = _measure_on_rail(world, MountError(y_m=0.02), frames=2)
    assert yaw == pytest.approx(0.0, abs=0.03)
    assert offset == pytest.approx(-0.02, abs=0.001)
