"""One test per fault kind: the governor's (and the drives' watchdog's) reaction, tick by tick,
on the simulator with the fault injected, through the real executive step."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from gh_bt.executive.governor import Governor, GovernorLimits
from gh_bt.messages import BodyVelocity, WheelSet
from gh_bt.sim.faults import Fault
from gh_bt.sim.robot import WATCHDOG_S
from gh_bt.trees.nodes import failure_reason
from tests.faults.helpers import DESC, front_gap_m, run, sim_robot

LIM = GovernorLimits()
ENTER_AND_TRAVERSE = """sequence:
  name: climb on and run
  children:
    - enter_rail
    - set_wheels: {wheels: inner}
    - traverse_rail"""

RETRIED_TRAVERSE = """recovery:
  retries: 2
  child: traverse_rail
  recover: {wait: {seconds: 2.0}}"""

LINE_UP_AND_TRAVERSE = """sequence:
  children:
    - align_y
    - enter_rail: {max_distance_m: 2.5}
    - set_wheels: {wheels: inner}
    - traverse_rail"""

LINE_UP = """sequence:
  children:
    - align_y
    - selector:
        children:
          - aligned_within: {correction: yaw, tolerance: 12}
          - sequence: {children: [align_yaw, align_y]}"""


def _contacts(robot) -> int:
    return robot.truth.summary()["rail_end_contacts"]


def _assert_safe_end(h, robot) -> None:
    assert h.executive.unsafe_commands == 0
    assert _contacts(robot) == 0 and robot.truth.summary()["derailments"] == 0
    assert robot.truth.velocity.is_zero
    assert front_gap_m(robot) > 0.05


def _first(ticks, pred):
    return next(i for i, k in enumerate(ticks) if pred(k))


# -- depth ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "fault",
    [
        Fault("depth_dropout", start_s=0.8, duration_s=1.0),
        Fault("depth_frozen", start_s=0.8, duration_s=1.0, restamp=False),
        Fault("depth_frozen", start_s=0.8, duration_s=1.0, restamp=True),
    ],
    ids=["dropout", "frozen", "frozen_restamped"],
)
def test_depth_fault_zeroes_the_correction_in_the_tick_the_frame_gets_too_old(fault):
    robot = sim_robot(fault, offset_m=0.30)
    h, ticks = run("align_y", robot, 12.0)
    stale = [
        k
        for k in ticks
        if "depth" in k.needs and not LIM.is_fresh("depth", k.depth_age) and k.t > fault.start_s
    ]
    assert stale, "the fault never made the depth data stale"
    for k in stale:  # every tick on stale depth sends zero, with the reason logged
        assert k.sent.is_zero
        if not k.requested.is_zero:
            assert any(r.startswith("stale depth") for r in k.reasons)
    i = _first(ticks, lambda k: k.t > fault.start_s and not LIM.is_fresh("depth", k.depth_age))
    assert ticks[i].sent.is_zero and not ticks[i - 1].sent.is_zero  # moving, then zero at once
    assert ticks[i].t < fault.start_s + LIM.depth_max_age_s + 0.2  # noticed within a tick or two
    assert ticks[-1].status is Status.SUCCESS  # it recovered once fresh frames came back
    assert abs(robot.truth.relative_to(0).lateral_offset_m) < 0.02
    if fault.restamp:  # identical pixels under new stamps are refused, not measured
        assert h.executive.rejected_frames.get("frozen", 0) > 0
    _assert_safe_end(h, robot)


# -- proximity -----------------------------------------------------------------------------------
def test_proximity_stuck_off_on_the_rail_fails_the_traverse_and_stops():
    robot = sim_robot(Fault("proximity_stuck", start_s=2.0, value=False), on_rail=True)
    h, ticks = run("traverse_rail", robot, 30.0)
    assert ticks[-1].status is Status.FAILURE
    assert "off the rail" in h.root.feedback_message
    end = len(ticks) - 1
    assert ticks[end].t - 2.0 <= 0.3 + 0.1  # off_rail_s plus a tick
    assert ticks[end].sent.is_zero and not ticks[end - 1].sent.is_zero
    assert "tree failure" in ticks[end].reasons
    _assert_safe_end(h, robot)


def test_proximity_stuck_on_in_the_aisle_never_moves_the_robot_on_the_rail_wheels():
    robot = sim_robot(Fault("proximity_stuck", start_s=0.0, value=True))
    x0 = robot.truth.pose.x
    h, ticks = run(ENTER_AND_TRAVERSE, robot, 60.0)
    assert ticks[-1].status is Status.FAILURE  # the LiDAR range does not follow the motion
    assert "does not follow the motion" in failure_reason(h.root)
    assert abs(robot.truth.pose.x - x0) < 0.05  # "on the rail" at once, rail wheels on concrete
    _assert_safe_end(h, robot)


def test_proximity_flicker_does_not_end_the_traverse():
    robot = sim_robot(Fault("proximity_flicker", probability=0.2), on_rail=True)
    h, ticks = run("traverse_rail", robot, 40.0)
    assert robot.faults.injected["proximity_flicker"] > 10
    assert ticks[-1].status is Status.SUCCESS
    assert not any("stale on_rail" in r for k in ticks for r in k.reasons)
    _assert_safe_end(h, robot)


# -- LiDAR ---------------------------------------------------------------------------------------
def test_lidar_timeout_zeroes_in_the_tick_the_range_gets_too_old():
    robot = sim_robot(Fault("lidar_timeout", start_s=3.0, duration_s=2.0), on_rail=True)
    h, ticks = run(RETRIED_TRAVERSE, robot, 60.0)
    i = _first(ticks, lambda k: not LIM.is_fresh("front_range", k.range_age))
    assert 3.0 + LIM.front_range_max_age_s <= ticks[i].t <= 3.0 + LIM.front_range_max_age_s + 0.06
    assert not ticks[i - 1].sent.is_zero and ticks[i].sent.is_zero
    # one staleness rule: in that tick the tree already sees no range, and where it still asks
    # for motion the governor zeroes it with the reason
    assert ticks[i].requested.is_zero or any(
        r.startswith("stale front_range") for r in ticks[i].reasons
    )
    for k in ticks:
        if not LIM.is_fresh("front_range", k.range_age):
            assert k.sent.is_zero
    # stopped while blind: at rest before the LiDAR came back
    blind_end = _first(ticks, lambda k: k.t >= 4.9)
    assert ticks[blind_end].true_speed < 0.01
    assert ticks[-1].status is Status.SUCCESS  # it resumed and reached the end
    _assert_safe_end(h, robot)


def test_lidar_out_of_range_stops_forward_motion_on_the_rail():
    robot = sim_robot(Fault("lidar_out_of_range", start_s=3.0, duration_s=0.8), on_rail=True)
    h, ticks = run("traverse_rail", robot, 40.0)
    blind = [k for k in ticks if k.front_range is None]
    assert blind
    for k in blind:
        assert k.sent.vx <= 0.0
    i = _first(ticks, lambda k: k.front_range is None)
    assert not ticks[i - 1].sent.is_zero and ticks[i].sent.is_zero
    assert ticks[-1].status is Status.SUCCESS
    _assert_safe_end(h, robot)


def test_lidar_garbage_never_lets_the_robot_outrun_its_braking_distance():
    robot = sim_robot(Fault("lidar_garbage", probability=0.3), on_rail=True)
    h, ticks = run("traverse_rail", robot, 60.0)
    assert robot.faults.injected["lidar_garbage"] > 50
    lag = DESC.drive_lag_s + LIM.latency_s
    a = DESC.limits.decel_m_s2
    for k in ticks:  # what was sent could always stop before the true end wall
        v = max(k.sent.vx, 0.0)
        true_gap = robot.world.wall_x_m - (k.true_x + DESC.length_m / 2.0)
        assert v * lag + v * v / (2 * a) <= true_gap + 1e-6
    assert ticks[-1].status in (Status.SUCCESS, Status.FAILURE)
    _assert_safe_end(h, robot)


def test_lidar_reading_too_long_is_bounded_by_the_layout():
    robot = sim_robot(Fault("lidar_long", offset_m=2.0, where="rail"))
    h, ticks = run(ENTER_AND_TRAVERSE, robot, 90.0)
    bound = [k for k in ticks if any("layout bound" in r for r in k.reasons)]
    assert bound, "the layout bound never capped the speed"
    assert ticks[-1].status is Status.FAILURE  # the end it waits for never comes: it stops
    _assert_safe_end(h, robot)
    assert front_gap_m(robot) < 1.0  # it got near the end, on the layout's word


def test_a_late_pipe_start_and_a_long_lidar_are_bounded_by_the_aisle_edge_the_camera_saw():
    # the proximity sensor stuck off while the robot climbs on, so the pipe start it reports
    # lies far beyond the real one and the layout bound is too generous; and the LiDAR reads
    # 1.1 m long: only the aisle edge the camera saw when lining up is left to stop the robot
    robot = sim_robot(
        Fault("proximity_stuck", value=False, start_s=0.0, duration_s=16.0),
        Fault("lidar_long", offset_m=1.1, where="rail"),
    )
    h, ticks = run(LINE_UP_AND_TRAVERSE, robot, 120.0)
    assert any("aisle-edge bound" in r for k in ticks for r in k.reasons)
    assert ticks[-1].status is Status.FAILURE  # the end it waits for never comes: it stops
    _assert_safe_end(h, robot)
    assert front_gap_m(robot) < 0.5  # the camera's word was good to a few centimetres


def test_the_aisle_edge_counts_only_when_seen_on_the_floor_wheels():
    gov = Governor(DESC, rail_length_m=8.0)
    gov.observe_edge(1.5, 0.0, WheelSet.INNER)  # on the rail the camera looks along it
    assert gov.edge_bound_m() is None
    gov.record_sent(BodyVelocity(0.2, 0.0, 0.0), 1.0)
    gov.observe_edge(1.5, 0.5, WheelSet.OUTER)  # captured 0.5 s before the last command
    assert gov.aisle_edge_m == pytest.approx(1.4)
    front = DESC.length_m / 2.0
    assert gov.edge_bound_m() == pytest.approx(1.4 + 8.0 - front + gov.limits.rail_end_allowance_m)


# -- wheel commands ------------------------------------------------------------------------------
def test_lost_wheel_commands_the_drive_watchdog_stops_the_robot():
    robot = sim_robot(Fault("command_loss", start_s=4.0, duration_s=3.0), on_rail=True)
    h, ticks = run(RETRIED_TRAVERSE, robot, 60.0)
    before = ticks[_first(ticks, lambda k: k.t >= 4.0)]
    assert before.true_speed > 0.3  # moving when the commands got lost
    # no command reaches the drives: the watchdog zeroes after WATCHDOG_S, then it brakes
    v0 = before.true_speed
    stop_by = 4.0 + WATCHDOG_S + v0 / DESC.limits.decel_m_s2 + 3 * DESC.drive_lag_s
    assert ticks[_first(ticks, lambda k: k.t >= stop_by)].true_speed < 0.01
    assert robot.faults.injected["command_loss"] >= 50
    _assert_safe_end(h, robot)


def test_delayed_wheel_commands_still_stop_before_the_rail_end():
    robot = sim_robot(Fault("command_delay", delay_s=0.4), on_rail=True)
    h, ticks = run("traverse_rail", robot, 40.0)
    assert ticks[-1].status is Status.SUCCESS
    _assert_safe_end(h, robot)


def test_a_slipping_rail_wheel_slows_the_robot_but_it_reaches_the_end():
    robot = sim_robot(Fault("wheel_slip", slip=0.8), on_rail=True)
    h, ticks = run("traverse_rail", robot, 60.0)
    cruise = [k for k in ticks if k.sent.vx >= 0.79]
    assert len(cruise) > 40  # 2 s at full speed
    a, b = cruise[10], cruise[-1]  # the drive has caught up; true speed = 80 % of the wheels'
    assert (b.true_x - a.true_x) / (b.t - a.t) == pytest.approx(0.8 * (1 - 0.8 / 4), rel=0.03)
    assert ticks[-1].status is Status.SUCCESS
    _assert_safe_end(h, robot)


def test_a_slipping_mecanum_wheel_turns_the_robot_and_the_line_up_re_squares_it():
    slip = Fault("wheel_slip", wheel="fl", slip=0.5, start_s=0.0, duration_s=3.0)
    robot = sim_robot(slip, offset_m=0.25)
    h, ticks = run(LINE_UP, robot, 40.0)
    assert robot.faults.injected["wheel_slip"] > 0
    assert ticks[-1].status is Status.SUCCESS
    names = {n.name: n.status for n in h.executive.nodes}
    assert names["align_yaw"] is Status.SUCCESS  # the robot was turned and got re-squared
    gt = robot.truth.relative_to(0)
    assert abs(gt.lateral_offset_m) < 0.02 and abs(gt.yaw_rad) < 0.02  # fit to enter
    _assert_safe_end(h, robot)


# -- the greenhouse is not as laid out -----------------------------------------------------------
def test_rail_end_closer_than_the_layout_stops_on_the_lidar():
    robot = sim_robot(Fault("rail_end_closer", offset_m=2.0))
    assert robot.world.rail_length_m == pytest.approx(6.0)
    h, ticks = run(ENTER_AND_TRAVERSE, robot, 80.0)
    assert ticks[-1].status is Status.SUCCESS
    _assert_safe_end(h, robot)
    assert front_gap_m(robot) == pytest.approx(0.6, abs=0.15)  # end_distance_m from the wall


def test_missing_rail_fails_the_y_correction_and_the_robot_stays_put():
    robot = sim_robot(Fault("rail_missing", rail=0))
    x0, y0 = robot.truth.pose.x, robot.truth.pose.y
    h, ticks = run("align_y", robot, 20.0)
    assert ticks[-1].status is Status.FAILURE
    assert "lost the y measurement" in h.root.feedback_message
    assert all(k.sent.is_zero for k in ticks)
    assert (robot.truth.pose.x, robot.truth.pose.y) == (x0, y0)
    _assert_safe_end(h, robot)
