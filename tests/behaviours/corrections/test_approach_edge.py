"""approach_edge tick by tick on the fake robot: backing up to the target, searching while the
edge is below the view, and the plausibility gate after a rail escape (expect: after_escape)."""

from __future__ import annotations

import dataclasses

import pytest
from py_trees.common import Status

from gh_bt.messages import Correction
from gh_bt.testing import FakePerception, FakeRobot, Harness
from gh_bt.trees.model import MissionParams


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


class LyingPerception(FakePerception):
    """Below the camera's view (edge nearer than 1.2 m) it reports a gap in the crop 0.8 m
    beyond the true edge as the edge, as a frame with a missing plant can."""

    def measure(self, frame, want=None):
        m = super().measure(frame, want)
        if m.boundary_distance_m is None and m.edge_not_in_view:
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
        h.ctx.marks.rail_escaped = 0.0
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
    h.ctx.marks.rail_escaped = 0.0
    h.tick(2)
    assert h.root.prior
    h.halt()
    h.tick(2)  # started again: the robot has moved since the escape
    assert not h.root.prior
    assert h.tick(4000, until="done")[-1] is Status.SUCCESS
    assert abs(robot.boundary_distance_m - 1.5) < 0.03
