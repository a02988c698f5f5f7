"""align_yaw tick by tick on the fake robot; it squares the robot, not the camera."""

from __future__ import annotations

import dataclasses
import math

from py_trees.common import Status

from gh_bt.behaviours.base import CAMERA_INFO
from gh_bt.behaviours.corrections.align_yaw import square_vx_offset_px
from gh_bt.description import RobotDescription
from gh_bt.estimation.sensitivity import vx_gain_px_per_rad
from gh_bt.messages import Correction
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.model import MissionParams

DESC = RobotDescription.load("thesis")


def test_align_yaw_squares_the_robot(params):
    robot = FakeRobot(yaw_deg=3.0)
    h = Harness("align_yaw", robot=robot, params=params)
    trace = h.tick(600, until=Status.SUCCESS)
    assert trace[-1] is Status.SUCCESS
    assert abs(math.degrees(robot.yaw)) < 0.8  # T = 6 px is about 0.7 deg
    assert robot.command_v.is_zero
    assert set(h.perception.calls) == {Correction.YAW}


def test_align_yaw_turns_the_right_way():
    robot = FakeRobot(yaw_deg=2.0)  # robot turned left: the rail points right, VXerror < 0
    h = Harness("align_yaw", robot=robot)
    h.tick(5)
    assert robot.command_v.wz < 0


def test_square_offset_is_zero_for_a_straight_camera_and_fx_tan_yaw_for_a_turned_one():
    cam = DESC.camera
    assert square_vx_offset_px(cam) == cam.width / 2.0 - cam.intrinsics.ppx
    turned = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, yaw=math.radians(1.0)))
    shift = square_vx_offset_px(cam) - square_vx_offset_px(turned)
    expected = cam.intrinsics.fx * math.tan(math.radians(1.0)) / math.cos(cam.mount.pitch)
    assert abs(shift - expected) < 0.05 * expected


def test_align_yaw_squares_the_robot_with_the_camera_it_believes_in(gains_file):
    params = MissionParams(controller="pid", gains=str(gains_file), yaw_tolerance_px=1.0)
    cam = DESC.camera
    turned = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, yaw=math.radians(1.0)))
    robot = FakeRobot(yaw_deg=0.0)
    h = Harness("align_yaw", robot=robot, params=params)
    # the fake perception reports VXerror of a straight camera; the robot believes in a
    # camera turned 1 deg: square means VXerror = that camera's offset, so it must turn
    h.executive.bb.set(CAMERA_INFO, turned)
    assert h.tick(600, until="done")[-1] is Status.SUCCESS
    # the fake's VXerror is -vx_gain * yaw; square for the turned camera: VXerror = its offset
    target = square_vx_offset_px(turned) - square_vx_offset_px(cam)
    expected_yaw = -target / vx_gain_px_per_rad(cam)
    assert math.degrees(expected_yaw) > 0.8
    assert abs(robot.yaw - expected_yaw) < math.radians(0.15)
