"""Conditions answer from the blackboard on the tick they are asked, or after one measurement."""

from __future__ import annotations

from py_trees.common import Status

from gh_bt.messages import WheelSet
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.mission import Layout


def test_on_rail_and_off_rail_follow_the_proximity_sensor():
    robot = FakeRobot(x=1.0)
    assert Harness("on_rail", robot=robot).tick() == [Status.SUCCESS]
    assert Harness("off_rail", robot=robot).tick() == [Status.FAILURE]
    robot.on_rail_stuck = False
    assert Harness("on_rail", robot=robot).tick() == [Status.FAILURE]
    assert Harness("off_rail", robot=robot).tick() == [Status.SUCCESS]
    robot.on_rail_stuck = None
    robot.x = -2.0
    assert Harness("on_rail", robot=robot).tick() == [Status.FAILURE]


def test_rail_end_within_reads_the_front_range():
    robot = FakeRobot(Layout(rails=1, rail_length_m=10.0), x=8.0)  # range 10.3 - 8.915 = 1.385
    assert Harness("rail_end_within: {distance_m: 1.5}", robot=robot).tick() == [Status.SUCCESS]
    assert Harness("rail_end_within: {distance_m: 1.2}", robot=robot).tick() == [Status.FAILURE]


def test_is_last_rail_follows_for_each_rail():
    # for_each_rail over 3 rails; the child records is_last_rail's answer per rail
    robot = FakeRobot(Layout(rails=3))
    h = Harness(
        "for_each_rail:\n  child:\n    selector:\n      - inverter: {child: is_last_rail}\n      - wait: {seconds: 0.1}",
        robot=robot,
        layout=Layout(rails=3),
    )
    trace = h.tick(50, until="done")
    assert trace[-1] is Status.SUCCESS
    # rails 1 and 2 are not the last: the inverter succeeds at once; rail 3 waits 0.1 s
    assert len(trace) == 2 + 3
    assert [r.result for r in h.executive.rails] == ["done", "done", "done"]


def test_wheels_are():
    robot = FakeRobot(wheel_set=WheelSet.INNER)
    assert Harness("wheels_are: {wheels: inner}", robot=robot).tick() == [Status.SUCCESS]
    assert Harness("wheels_are: {wheels: outer}", robot=robot).tick() == [Status.FAILURE]


def test_aligned_within_measures_once_while_holding_still():
    robot = FakeRobot(lateral_offset_m=0.05)  # about 21 px
    h = Harness("aligned_within: {correction: y, tolerance: 30}", robot=robot)
    assert h.tick(5, until="done") == [Status.RUNNING, Status.SUCCESS]
    assert all(c.is_zero for c in robot.commands)
    h = Harness("aligned_within: {correction: y, tolerance: 10}", robot=robot)
    assert h.tick(5, until="done") == [Status.RUNNING, Status.FAILURE]


def test_rail_detected_and_its_timeout():
    robot = FakeRobot()
    assert Harness("rail_detected", robot=robot).tick(5, until="done")[-1] is Status.SUCCESS
    robot.rail_visible = False
    assert Harness("rail_detected", robot=robot).tick(5, until="done")[-1] is Status.FAILURE
    robot.depth_ok = False  # no frames at all: the timeout decides
    trace = Harness("rail_detected: {timeout_s: 1.0}", robot=robot).tick(100, until="done")
    assert trace[-1] is Status.FAILURE and len(trace) in (21, 22)
