"""Rail entry (plain and guided), traverse and escape, tick by tick."""

from __future__ import annotations

import dataclasses

from py_trees.common import Status

from gh_bt.behaviours.base import VELOCITY_COMMAND
from gh_bt.messages import ZERO_VELOCITY, Correction, WheelSet
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.mission import Layout
from gh_bt.trees.model import MissionParams

FRONT_AXLE_X = 0.6  # thesis robot: inner wheelbase 1.2 m / 2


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


def _enter(params: MissionParams, guide: bool) -> tuple[FakeRobot, Harness]:
    # lined up at the origin but turned 1 deg: 16 mm off at the pipe ends if it drives straight
    robot = FakeRobot(x=-1.5, lateral_offset_m=0.0, yaw_deg=1.0)
    node = f"enter_rail: {{guide: {str(guide).lower()}}}"
    h = Harness(node, robot=robot, params=params)
    offsets = []
    for _ in range(2000):
        status = h.tick()[-1]
        if robot.x + FRONT_AXLE_X < 0.0:
            offsets.append(robot.lateral_offset_m)
        if status is not Status.RUNNING:
            break
    assert status is Status.SUCCESS
    h.offset_at_pipes = offsets[-1]  # type: ignore[attr-defined]
    return robot, h


def test_guided_entry_keeps_lining_up_and_meets_the_pipes_driving_straight(pid):
    robot, straight = _enter(pid, guide=False)
    assert abs(straight.offset_at_pipes) > 0.012
    assert set(straight.perception.calls) <= {None}  # no depth asked for without guidance
    robot, guided = _enter(pid, guide=True)
    assert abs(guided.offset_at_pipes) < 0.006
    assert Correction.Y in guided.perception.calls
    # sideways motion ended before the front axle reached the pipe ends
    last_vy = [c.vy for c in robot.commands if c.vx > 0][-5:]
    assert all(vy == 0.0 for vy in last_vy)
    assert robot.command_v.is_zero


def test_guide_is_ignored_by_the_bang_bang_law(pid):
    bb = dataclasses.replace(pid, controller="bangbang")
    robot, h = _enter(bb, guide=True)
    assert all(c.vy == 0.0 for c in robot.commands)
    assert abs(h.offset_at_pipes) > 0.012


def test_traverse_rail_goes_on_after_the_executive_stalls_and_the_watchdog_stops_the_robot():
    # a busy computer: no tick for 1 s while the drives' watchdog stopped the robot; the
    # commands say it drove 0.8 m, the LiDAR that it did not, and neither is a stuck reading
    robot = _on_rail_robot(x=1.0, length=10.0)
    h = Harness("traverse_rail", robot=robot)
    h.tick(40)
    assert robot.command_v.vx > 0.5
    robot.command(ZERO_VELOCITY)  # the watchdog
    robot.clock.sleep_until(robot.clock.now() + 1.0)
    assert h.tick(1) == [Status.RUNNING]
    assert robot.command_v.is_zero  # it starts again from rest, as the drives did
    assert h.tick(3) == [Status.RUNNING] * 3
    assert 0 < robot.command_v.vx < 0.5
    trace = h.tick(2000, until="done")
    assert set(trace[:-1]) == {Status.RUNNING} and trace[-1] is Status.SUCCESS
    assert "rail end" in h.root.feedback_message and robot.command_v.is_zero
