"""Camera extrinsic calibration from a rail: the math, the refusals, and the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Mount
from gh_bt.clock import ManualClock
from gh_bt.description import RobotDescription
from gh_bt.messages import RailMeasurement, SensorSnapshot, WheelSet
from gh_bt.perception.extrinsics import (
    CalibrationError,
    calibrate_on_rail,
    estimate_extrinsics,
    mount_error_from_rail,
)
from gh_bt.sim import MountError, SimRobot, World, as_built_mount_error


def _rail_seen_through(believed: Mount, true: Mount) -> tuple[float, float]:
    """Forward model with the full rotations: the rail (true robot frame y = 0, at pipe height)
    mapped through the true camera into the frame perception believes in; (yaw, offset)."""

    pts = np.array([[2.0, 0.0, 0.06], [6.0, 0.0, 0.06]])
    cam = (pts - true.translation) @ true.rotation  # optical frame
    seen = cam @ believed.rotation.T + believed.translation
    d = seen[1] - seen[0]
    yaw = math.atan2(d[1], d[0])
    offset = seen[0, 1] - seen[0, 0] * d[1] / d[0]
    return yaw, offset


@pytest.mark.parametrize(
    "believed_yaw, believed_y, d_deg, dy",
    [
        (0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, -2.5, 0.01),
        (0.02, -0.03, 0.7, -0.004),
        (0.0, 0.1, 4.0, 0.03),
    ],
)
def test_the_inverse_is_exact_against_the_full_rotations(believed_yaw, believed_y, d_deg, dy):
    believed = Mount(x=0.915, y=believed_y, z=0.5, pitch=math.radians(30), yaw=believed_yaw)
    true = MountError(yaw_deg=d_deg, y_m=dy).apply(believed)
    yaw, offset = _rail_seen_through(believed, true)
    est_d, est_dy = mount_error_from_rail(believed, yaw, offset)
    assert math.degrees(est_d) == pytest.approx(d_deg, abs=1e-9)
    assert est_dy == pytest.approx(dy, abs=1e-9)


def _m(yaw_deg: float | None, offset_m: float | None = 0.0, reason: str = "") -> RailMeasurement:
    found = yaw_deg is not None
    return RailMeasurement(
        0.0,
        found,
        yaw_rad=None if yaw_deg is None else math.radians(yaw_deg),
        lateral_offset_m=offset_m if found else None,
        reason=reason,
    )


def test_median_ignores_a_few_bad_frames_and_corrects_the_mount():
    cam = CameraModel()
    ms = [_m(-1.0 + 0.01 * k, 0.016) for k in range(-5, 6)] + [_m(9.0, 0.3), _m(None)]
    res = estimate_extrinsics(cam, ms)
    assert (res.frames, res.found) == (13, 12)
    assert res.yaw_error_deg == pytest.approx(1.0, abs=0.006)
    assert res.calibrated.mount.yaw == pytest.approx(math.radians(res.yaw_error_deg))
    assert res.calibrated.intrinsics == cam.intrinsics
    assert res.calibrated.mount.pitch == cam.mount.pitch
    d = res.to_dict()
    assert set(d) >= {"yaw_error_deg", "y_error_m", "frames", "found", "calibrated_mount"}


def test_refuses_too_few_frames_too_few_rails_a_spread_and_a_huge_error():
    cam = CameraModel()
    with pytest.raises(CalibrationError, match="at least 5 frames"):
        estimate_extrinsics(cam, [_m(0.0)] * 3)
    with pytest.raises(CalibrationError, match="found in only 7 of 10 frames.*no pipes"):
        estimate_extrinsics(cam, [_m(0.0)] * 7 + [_m(None, reason="no pipes")] * 3)
    spread = [_m(y) for y in np.linspace(-1.0, 1.0, 10)]
    with pytest.raises(CalibrationError, match="spread too much"):
        estimate_extrinsics(cam, spread)
    wobbly = [_m(0.0, o) for o in np.linspace(-0.02, 0.02, 10)]
    with pytest.raises(CalibrationError, match="spread too much"):
        estimate_extrinsics(cam, wobbly)
    with pytest.raises(CalibrationError, match="seems \\+8.00 deg"):
        estimate_extrinsics(cam, [_m(-8.0, 0.128)] * 10)


class _Blind:
    """A robot on the rail whose camera delivers nothing."""

    def __init__(self, on_rail: bool | None = True):
        self.clock = ManualClock()
        self.camera = CameraModel()
        self.on_rail = on_rail
        self.stopped = False

    def read(self, depth: bool = False) -> SensorSnapshot:
        t = self.clock.now()
        return SensorSnapshot(t, None, self.on_rail, t, None, t, WheelSet.INNER)

    def stop(self) -> None:
        self.stopped = True


def test_refuses_without_frames_and_off_the_rail():
    blind = _Blind()
    with pytest.raises(CalibrationError, match="delivered 0 of 10 frames in 6.0 s"):
        calibrate_on_rail(blind, 10, perception=object())
    assert blind.stopped and blind.clock.now() == pytest.approx(6.0, abs=0.05)
    with pytest.raises(CalibrationError, match="off the rail"):
        calibrate_on_rail(_Blind(False), 10, perception=object())
    with pytest.raises(CalibrationError, match="unknown"):
        calibrate_on_rail(_Blind(None), 10, perception=object())


@pytest.fixture(scope="module")
def world():
    return World.from_layout(1, 1.6, 12.0, "left")


def test_refuses_on_the_floor(world):
    robot = SimRobot(world, RobotDescription.load("thesis"), mount_error=MountError(yaw_deg=1.0))
    with pytest.raises(CalibrationError, match="off the rail"):
        calibrate_on_rail(robot, 10)


@pytest.mark.parametrize(
    "seed, condition, error",
    [
        (0, "night", None),
        (1, "day", None),
        (2, "night", MountError(yaw_deg=1.5, y_m=0.006)),
        (3, "day", MountError(yaw_deg=-2.2, y_m=-0.01)),
    ],
)
def test_recovers_a_known_error_in_the_simulator(world, seed, condition, error):
    error = error or as_built_mount_error(seed + 100)
    robot = SimRobot(world, RobotDescription.load("thesis"), condition, seed, mount_error=error)
    robot.place_on_rail(0, 3.0)
    res = calibrate_on_rail(robot, 15)
    assert res.found == 15
    assert res.yaw_error_deg == pytest.approx(error.yaw_deg, abs=0.1)
    assert res.y_error_m == pytest.approx(error.y_m, abs=0.002)
    # the corrected camera is the true one (to the calibration's accuracy)
    true = robot.truth.camera.mount
    assert res.calibrated.mount.yaw == pytest.approx(true.yaw, abs=math.radians(0.1))
    assert res.calibrated.mount.y == pytest.approx(true.y, abs=0.002)
