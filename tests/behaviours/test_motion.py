"""Wheel change, shift, move and wait, tick by tick (the rail behaviours: test_rail.py)."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from gh_bt.behaviours.base import WHEEL_SET_REQUEST
from gh_bt.messages import WheelSet
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.mission import Layout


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
