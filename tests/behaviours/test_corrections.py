"""align_y, align_yaw and approach_edge tick by tick on the fake robot: success, failure, halt."""

from __future__ import annotations

import math

import pytest
from py_trees.common import Status

from gh_bt.behaviours.base import CORRECTION_REQUEST, VELOCITY_COMMAND
from gh_bt.messages import Correction
from gh_bt.testing import FakePerception, FakeRobot, Harness


def _bb(h, key):
    return h.executive.bb.get(key)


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


def test_approach_edge_backs_up_to_the_target_and_stops(params):
    robot = FakeRobot(x=-0.9)  # edge 0.9 m ahead, target 1.6 m: back up 0.7 m
    h = Harness("approach_edge: {target_m: 1.6}", robot=robot, params=params)
    h.tick(3)
    assert robot.command_v.vx < 0
    trace = h.tick(2000, until=Status.SUCCESS)
    assert trace[-1] is Status.SUCCESS
    assert abs(robot.boundary_distance_m - 1.6) < 0.03
    assert robot.command_v.is_zero
    assert set(h.perception.calls) == {Correction.X}


def test_approach_edge_backs_up_while_the_edge_is_below_the_view(params):
    # after a rail escape the edge (0.65 m) is nearer than the nearest floor the camera sees
    # (1.2 m here): perception says "not in view", the X-correction backs up slowly to find it
    robot = FakeRobot(x=-0.65)
    perception = FakePerception(robot, nearest_edge_m=1.2)
    h = Harness("approach_edge: {target_m: 1.5}", robot=robot, params=params, perception=perception)
    h.tick(4)
    assert robot.command_v.vx == pytest.approx(-params.slow_factor * params.speed_x_m_s)
    assert "searching" in h.root.feedback_message
    trace = h.tick(3000, until="done")
    assert trace[-1] is Status.SUCCESS
    assert abs(robot.boundary_distance_m - 1.5) < 0.03
    assert robot.command_v.is_zero


def test_approach_edge_fails_without_a_boundary(params):
    robot = FakeRobot(x=-0.9)
    robot.rail_visible = False  # the fake then reports no boundary either
    h = Harness("approach_edge: {lost_timeout_s: 0.3}", robot=robot, params=params)
    trace = h.tick(50, until="done")
    assert trace[-1] is Status.FAILURE and robot.command_v.is_zero


def test_corrections_converge_with_camera_latency_longer_than_a_tick(params):
    # frames stamped 70 ms before they are read (more than the 50 ms tick): each must still count
    robot = FakeRobot(x=-0.9)
    robot.depth_latency_s = 0.07
    h = Harness("approach_edge: {target_m: 1.5, speed_m_s: 0.15}", robot=robot, params=params)
    trace = h.tick(1200, until="done")
    assert trace[-1] is Status.SUCCESS
    assert abs(robot.boundary_distance_m - 1.5) < 0.03
    assert len(trace) < 400  # well under 20 s
