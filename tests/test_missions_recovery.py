"""The default mission recovers what it can and stops safely, with a clear summary, when it cannot."""

from __future__ import annotations

from pathlib import Path

from gh_bt.executive import run_mission
from gh_bt.testing import FakePerception, FakeRobot
from gh_bt.trees import load_mission

THESIS = Path(__file__).resolve().parents[1] / "missions" / "thesis.yaml"


def _run(fault):
    """Run the thesis mission on the fake robot; ``fault(ex, robot)`` is called every tick."""

    mission = load_mission(THESIS)
    robot = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.02, yaw_deg=1.0)
    commands_on_stale = []

    def on_tick(ex):
        fault(ex, robot)
        if not robot.command_v.is_zero and any(r.startswith("stale") for r in ex.last_reasons):
            commands_on_stale.append(ex.clock.now())

    s = run_mission(mission, robot, perception=FakePerception(robot, 0.5, 0.003), on_tick=on_tick)
    assert not commands_on_stale  # never a non-zero command while a needed sensor is stale
    assert robot.command_v.is_zero  # whatever happened, the robot ends stopped
    return s, robot


def _running(ex, name):
    tip = ex.root.tip()
    return tip is not None and tip.name == name


def test_a_depth_dropout_during_the_x_correction_is_waited_out():
    state = {"t0": None}

    def fault(ex, robot):
        if ex.current_rail == 1 and _running(ex, "approach_edge") and state["t0"] is None:
            state["t0"] = ex.clock.now()
        t0 = state["t0"]
        robot.depth_ok = not (t0 is not None and t0 <= ex.clock.now() < t0 + 2.5)

    s, _ = _run(fault)
    assert s.status == "success", s.reason
    assert s.rails[1].recoveries >= 1 and s.rails_done == 4


def test_a_lidar_dropout_on_the_rail_holds_the_robot_then_it_goes_on():
    state = {"t0": None, "x": []}

    def fault(ex, robot):
        if (
            ex.current_rail == 0
            and _running(ex, "traverse_rail")
            and robot.x > 8
            and state["t0"] is None
        ):
            state["t0"] = ex.clock.now()
        t0 = state["t0"]
        robot.front_range_ok = not (t0 is not None and t0 <= ex.clock.now() < t0 + 2.0)
        if not robot.front_range_ok:
            state["x"].append(robot.x)

    s, _ = _run(fault)
    assert s.status == "success", s.reason
    assert s.rails[0].recoveries == 1
    moved = state["x"][-1] - state["x"][0]
    assert moved < 0.3  # stopped within its braking distance while blind


def test_a_missing_rail_stops_the_mission_with_where_and_why():
    def fault(ex, robot):
        robot.rail_visible = ex.current_rail != 2

    s, robot = _run(fault)
    assert s.status == "failure"
    assert s.rails_done == 2 and [r.result for r in s.rails][:3] == ["done", "done", "failed"]
    reason = s.rails[2].reason
    assert (
        reason.startswith("align_y: lost the y measurement") and "rail_detected: no rail" in reason
    )
    assert s.rails[2].recoveries == 1  # the re-detection was tried (and found nothing)
    assert s.reason == reason
    assert robot.wheel_set.value == "outer" and not robot.true_on_rail()
