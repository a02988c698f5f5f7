"""align_y tick by tick on the fake robot: success, failure, halt; the PID lines up on the offset
at the pipe ends; the bang-bang law aims at what the believed camera sees when centred."""

from __future__ import annotations

import dataclasses
import math

from py_trees.common import Status

from gh_bt.behaviours.base import CAMERA_INFO, CORRECTION_REQUEST, VELOCITY_COMMAND
from gh_bt.description import RobotDescription
from gh_bt.messages import Correction
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.model import MissionParams

DESC = RobotDescription.load("thesis")


def _bb(h, key):
    return h.executive.bb.get(key)


FRONT_AXLE_X = 0.6  # thesis robot: inner wheelbase 1.2 m / 2


def entry_offset(robot: FakeRobot) -> float:
    """Rail 0's offset from the robot origin when the front axle reaches the pipe ends (m)."""

    reach = robot.boundary_distance_m - FRONT_AXLE_X
    return robot.lateral_offset_m + reach * math.tan(-robot.yaw)


def test_align_y_centres_the_rail_and_stops(params):
    robot = FakeRobot(lateral_offset_m=0.12)
    h = Harness("align_y", robot=robot, params=params)
    trace = h.tick(600, until=Status.SUCCESS)
    assert trace[-1] is Status.SUCCESS
    assert Status.RUNNING in trace[:-1]
    assert abs(robot.lateral_offset_m) < 0.015  # T = 6 px is about 14 mm at 426 px/m
    assert robot.command_v.is_zero  # stopped on success
    assert _bb(h, CORRECTION_REQUEST) is None  # request withdrawn
    assert h.perception.calls and set(h.perception.calls) == {Correction.Y}


def test_align_y_moves_towards_the_rail_on_either_side(params):
    for offset in (0.08, -0.08):
        robot = FakeRobot(lateral_offset_m=offset)
        h = Harness("align_y", robot=robot, params=params)
        h.tick(10)
        assert math.copysign(1, robot.command_v.vy) == math.copysign(1, offset)


def test_align_y_fails_when_the_rail_is_lost_and_stops(params):
    robot = FakeRobot(lateral_offset_m=0.1)
    h = Harness("align_y: {lost_timeout_s: 0.5}", robot=robot, params=params)
    h.tick(5)
    robot.rail_visible = False
    h.tick(3)  # the next frame without the rail: it stands still and waits
    assert robot.command_v.is_zero and h.root.status is Status.RUNNING
    trace = h.tick(40, until="done")
    assert trace[-1] is Status.FAILURE
    assert "lost" in h.root.feedback_message
    assert robot.command_v.is_zero
    assert 5 <= len(trace) <= 11  # 0.5 s at 20 Hz after the last sighting


def test_align_y_times_out_on_the_simulated_clock(params):
    robot = FakeRobot(lateral_offset_m=0.3)
    h = Harness("align_y: {timeout_s: 1.0, speed_m_s: 0.01}", robot=robot, params=params)
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.FAILURE and len(trace) in (21, 22)
    assert "timed out" in h.root.feedback_message
    assert robot.command_v.is_zero


def test_align_y_halt_stops_the_robot_and_withdraws_the_request(params):
    robot = FakeRobot(lateral_offset_m=0.2)
    h = Harness("align_y", robot=robot, params=params)
    h.tick(10)
    assert _bb(h, CORRECTION_REQUEST) is Correction.Y
    assert not _bb(h, VELOCITY_COMMAND).is_zero
    h.halt()
    assert h.root.status is Status.INVALID
    assert _bb(h, VELOCITY_COMMAND).is_zero
    assert _bb(h, CORRECTION_REQUEST) is None
    assert robot.command_v.is_zero


def test_pid_align_y_lines_up_on_the_offset_at_the_pipe_ends(pid, gains_file):
    # turned 1.5 deg, centred at the origin: driving straight in would meet the pipes 24 mm off
    start = dict(x=-1.5, lateral_offset_m=0.0, yaw_deg=1.5)
    robot = FakeRobot(**start)
    assert abs(entry_offset(robot)) > 0.02
    h = Harness("align_y", robot=robot, params=pid)
    assert h.tick(600, until="done")[-1] is Status.SUCCESS
    assert abs(entry_offset(robot)) < 0.006  # 2 px is 4.7 mm
    assert abs(robot.lateral_offset_m) > 0.015  # it moved the origin off-centre to do so
    # the thesis's bang-bang acts on CXerror as measured: nothing to do here
    bb = dataclasses.replace(pid, controller="bangbang")
    robot = FakeRobot(**start)
    h = Harness("align_y", robot=robot, params=bb)
    assert h.tick(600, until="done")[-1] is Status.SUCCESS
    assert abs(robot.lateral_offset_m) < 0.002


def test_bang_bang_align_y_centres_the_robot_with_the_camera_it_believes_in(gains_file):
    from gh_bt.behaviours.corrections.align_y import square_cx_offset_px
    from gh_bt.estimation.sensitivity import cx_gain_px_per_m

    params = MissionParams(controller="bangbang", gains=str(gains_file), y_tolerance_px=1.0)
    cam = DESC.camera
    shifted = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, y=0.02))
    robot = FakeRobot(lateral_offset_m=0.0)
    h = Harness("align_y", robot=robot, params=params)
    h.executive.bb.set(CAMERA_INFO, shifted)
    assert h.tick(900, until="done")[-1] is Status.SUCCESS
    # the fake's CXerror (cx_gain * lateral) knows no mount, so aiming at the shifted camera's
    # centred CXerror instead of the straight one's moves the robot by the difference / gain
    target = square_cx_offset_px(shifted) - square_cx_offset_px(cam)
    expected = target / cx_gain_px_per_m(cam)
    assert expected < -0.005
    assert abs(robot.lateral_offset_m - expected) < 0.004
