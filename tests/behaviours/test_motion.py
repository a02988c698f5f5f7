"""Rail entry, traverse, escape, wheel change, shift, move and wait, tick by tick."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from gh_bt.behaviours.base import VELOCITY_COMMAND, WHEEL_SET_REQUEST
from gh_bt.messages import WheelSet
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.mission import Layout


def test_enter_rail_drives_slowly_until_on_rail_then_stops():
    robot = FakeRobot(x=-1.5)
    h = Harness("enter_rail", robot=robot)
    h.tick(3)
    assert 0 < robot.command_v.vx <= 0.1 * 0.8 + 1e-9  # slow_factor x speed_x
    trace = h.tick(1000, until="done")
    assert trace[-1] is Status.SUCCESS
    assert robot.true_on_rail()
    assert robot.command_v.is_zero


def test_enter_rail_fails_when_no_rail_comes_under_the_sensor():
    robot = FakeRobot(x=-1.5, lateral_offset_m=0.3)  # sensor misses the pipe
    h = Harness("enter_rail: {max_distance_m: 1.5}", robot=robot)
    trace = h.tick(2000, until="done")
    assert trace[-1] is Status.FAILURE
    assert "no rail" in h.root.feedback_message
    assert robot.command_v.is_zero


def test_enter_rail_halt_stops_the_robot():
    robot = FakeRobot(x=-1.5)
    h = Harness("enter_rail", robot=robot)
    h.tick(20)
    assert not robot.command_v.is_zero
    h.halt()
    assert h.executive.bb.get(VELOCITY_COMMAND).is_zero and robot.command_v.is_zero


def _on_rail_robot(x: float = 1.0, length: float = 10.0) -> FakeRobot:
    return FakeRobot(Layout(rails=1, rail_length_m=length), x=x, wheel_set=WheelSet.INNER)


def test_traverse_rail_stops_at_the_end_distance():
    robot = _on_rail_robot()
    h = Harness("traverse_rail: {end_distance_m: 0.6}", robot=robot)
    trace = h.tick(2000, until="done")
    assert trace[-1] is Status.SUCCESS
    h.tick(40)  # let the drive lag run out
    assert 0.45 < robot.true_front_range() <= 0.6
    assert robot.command_v.is_zero
    assert h.executive.governor.counts == {}  # its own profile never needed the governor


def test_traverse_rail_fails_when_derailed():
    robot = _on_rail_robot()
    h = Harness("traverse_rail", robot=robot)
    h.tick(10)
    robot.on_rail_stuck = False
    trace = h.tick(20, until="done")
    assert trace[-1] is Status.FAILURE and "off the rail" in h.root.feedback_message
    assert robot.command_v.is_zero


def test_traverse_rail_needs_the_rail_wheels():
    robot = FakeRobot(x=1.0)
    trace = Harness("traverse_rail", robot=robot).tick(3, until="done")
    assert trace == [Status.FAILURE]


def test_escape_rail_backs_off_until_off_rail():
    robot = _on_rail_robot(x=8.5)
    h = Harness("escape_rail", robot=robot)
    h.tick(3)
    assert robot.command_v.vx < 0
    trace = h.tick(3000, until="done")
    assert trace[-1] is Status.SUCCESS and not robot.true_on_rail()
    assert robot.command_v.is_zero
    assert robot.x < -0.6  # the proximity sensor (0.6 m ahead of the origin) is off the pipe


def test_escape_rail_times_out():
    robot = _on_rail_robot(x=8.5)
    robot.on_rail_stuck = True
    h = Harness("escape_rail: {timeout_s: 2}", robot=robot)
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.FAILURE and len(trace) in (41, 42)
    assert robot.command_v.is_zero


def test_set_wheels_asks_the_executive_and_waits_for_the_change():
    robot = FakeRobot(x=0.0)
    h = Harness("set_wheels: {wheels: inner, settle_s: 0.5}", robot=robot)
    trace = h.tick(50, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 10 + 2  # 0.5 s at rest, ask, done
    assert robot.wheel_changes == [WheelSet.INNER]
    assert h.executive.bb.get(WHEEL_SET_REQUEST) is WheelSet.INNER
    assert all(c.is_zero for c in robot.commands)


def test_set_wheels_keeps_asking_while_the_robot_refuses_because_it_still_rolls():
    robot = FakeRobot(x=-1.5)
    robot.velocity = robot.command_v = type(robot.velocity)(0.3)  # rolling at 0.3 m/s
    h = Harness("set_wheels: {wheels: inner, settle_s: 0.05}", robot=robot)
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.SUCCESS
    assert robot.refusals > 0 and robot.at_rest
    assert robot.wheel_changes == [WheelSet.INNER]


@pytest.mark.parametrize("side,sign", [("left", 1), ("right", -1)])
def test_shift_to_next_rail_moves_one_pitch_towards_the_next_rail(side, sign):
    layout = Layout(rails=2, rail_pitch_m=1.6, next_rail=side)
    robot = FakeRobot(layout)
    h = Harness("shift_to_next_rail", robot=robot)
    trace = h.tick(1000, until="done")
    assert trace[-1] is Status.SUCCESS
    assert robot.y == pytest.approx(sign * 1.6, abs=0.02)
    assert robot.nearest_rail() == 1
    assert robot.command_v.is_zero


def test_shift_halt_stops_the_robot():
    robot = FakeRobot(Layout(rails=2))
    h = Harness("shift_to_next_rail", robot=robot)
    h.tick(30)
    assert robot.command_v.vy > 0
    h.halt()
    assert robot.command_v.is_zero


def test_move_backs_off_the_given_distance():
    robot = FakeRobot(x=-1.0)
    trace = Harness("move: {axis: x, distance_m: -0.5}", robot=robot).tick(500, until="done")
    assert trace[-1] is Status.SUCCESS
    assert robot.x == pytest.approx(-1.5, abs=0.01)


def test_wait_holds_still_for_its_time():
    robot = FakeRobot()
    trace = Harness("wait: {seconds: 1.0}", robot=robot).tick(100, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 21
    assert all(c.is_zero for c in robot.commands)


def test_traverse_rail_fails_and_stops_when_the_range_does_not_follow_the_motion():
    robot = _on_rail_robot(x=1.0, length=10.0)
    h = Harness("traverse_rail", robot=robot)
    h.tick(20)
    robot.front_range_stuck = 150.0  # a garbage reading: the wall seems far away, and stays
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.FAILURE and "does not follow the motion" in h.root.feedback_message
    assert robot.command_v.is_zero
    assert robot.x < 4.0  # it gave up within about a metre


def test_traverse_rail_ignores_one_stray_short_reading():
    robot = _on_rail_robot(x=1.0, length=10.0)
    h = Harness("traverse_rail", robot=robot)
    h.tick(20)
    robot.front_range_stuck = 0.3
    assert h.tick(1) == [Status.RUNNING]
    robot.front_range_stuck = None
    assert h.tick(5) == [Status.RUNNING] * 5
