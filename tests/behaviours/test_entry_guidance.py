"""The PID's entry-offset prediction (align_y), guided rail entry (enter_rail: guide) and the
X-correction's plausibility gate after a rail escape (approach_edge: expect: after_escape)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from py_trees.common import Status

from gh_bt.messages import Correction
from gh_bt.testing import FakePerception, FakeRobot, Harness
from gh_bt.trees.model import MissionParams

FRONT_AXLE_X = 0.6  # thesis robot: inner wheelbase 1.2 m / 2


def entry_offset(robot: FakeRobot) -> float:
    """Rail 0's offset from the robot origin when the front axle reaches the pipe ends (m)."""

    reach = robot.boundary_distance_m - FRONT_AXLE_X
    return robot.lateral_offset_m + reach * math.tan(-robot.yaw)


@pytest.fixture
def pid(gains_file):
    return MissionParams(controller="pid", gains=str(gains_file), y_tolerance_px=2.0)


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


class LyingPerception(FakePerception):
    """Below the camera's view (edge nearer than 1.2 m) it reports a gap in the crop 0.8 m
    beyond the true edge as the edge, as a frame with a missing plant can."""

    def measure(self, frame, want=None):
        m = super().measure(frame, want)
        if m.boundary_distance_m is None and "not in view" in m.reason:
            m = dataclasses.replace(
                m, boundary_distance_m=self.robot.boundary_distance_m + 0.8, reason=""
            )
        return m


@pytest.mark.parametrize("controller", ["pid", "bangbang"])
def test_after_an_escape_a_reading_far_from_the_expected_edge_is_ignored(gains_file, controller):
    params = MissionParams(controller=controller, gains=str(gains_file), x_tolerance_m=0.01)

    def run(expect: str) -> FakeRobot:
        robot = FakeRobot(x=-0.62)  # just escaped: the edge is under the proximity sensor
        perception = LyingPerception(robot, nearest_edge_m=1.2)
        node = f"approach_edge: {{target_m: 1.5, expect: {expect}}}"
        h = Harness(node, robot=robot, params=params, perception=perception)
        h.ctx.marks["rail_escaped"] = 0.0
        assert h.tick(4000, until="done")[-1] is Status.SUCCESS
        return robot

    fooled = run("none")
    assert fooled.boundary_distance_m < 1.0  # stopped on the gap, 0.7 m short
    gated = run("after_escape")
    assert abs(gated.boundary_distance_m - 1.5) < 0.03


def test_the_escape_prior_is_used_once_not_on_a_retry(gains_file):
    params = MissionParams(controller="pid", gains=str(gains_file))
    robot = FakeRobot(x=-1.3)
    h = Harness("approach_edge: {target_m: 1.5, expect: after_escape}", robot=robot, params=params)
    h.ctx.marks["rail_escaped"] = 0.0
    h.tick(2)
    assert h.root.prior
    h.halt()
    h.tick(2)  # started again: the robot has moved since the escape
    assert not h.root.prior
    assert h.tick(4000, until="done")[-1] is Status.SUCCESS
    assert abs(robot.boundary_distance_m - 1.5) < 0.03
