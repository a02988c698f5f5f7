"""The executive loop, tick by tick on the fake robot: the governor in the loop, the run."""

from __future__ import annotations

import io
import json
from pathlib import Path

from py_trees.common import Status

from gh_bt.description import RobotDescription
from gh_bt.errors import MissionError
from gh_bt.executive import Executive, run_mission
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet
from gh_bt.testing import FakePerception, FakeRobot, Harness
from gh_bt.trees import parse_mission
from gh_bt.trees.mission import Layout
from gh_bt.yamlio import load_yaml

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
DESC = RobotDescription.load("thesis")


def _snap(t=10.0, wheel=WheelSet.INNER, rng=5.0, age=0.0, on_rail=True):
    return SensorSnapshot(t, None, on_rail, t - age, rng, t - age, wheel)


# -- governor in the loop, tick by tick -----------------------------------------------------------
def test_stale_proximity_sensor_stops_rail_entry_within_one_tick():
    robot = FakeRobot(x=-1.5)
    h = Harness("enter_rail", robot=robot)
    h.tick(20)
    assert robot.command_v.vx > 0
    robot.sensor_age_s = 0.3  # the proximity reading stops updating
    h.tick(1)
    assert robot.command_v.is_zero
    assert any(r.startswith("stale on_rail") for r in h.executive.last_reasons)
    robot.sensor_age_s = 0.0  # fresh again: the behaviour drives on
    h.tick(1)
    assert robot.command_v.vx > 0


def test_lost_depth_frames_stop_a_correction_then_it_fails():
    robot = FakeRobot(lateral_offset_m=0.2)
    h = Harness("align_y", robot=robot)
    h.tick(5)
    assert robot.command_v.vy > 0
    robot.depth_ok = False
    sent = []
    for _ in range(40):
        status = h.tick(1)[0]
        sent.append(robot.command_v)
        if status is not Status.RUNNING:
            break
    assert status is Status.FAILURE  # lost for lost_timeout_s = 1.5 s
    zero_from = next(i for i, c in enumerate(sent) if c.is_zero)
    assert zero_from <= 11  # stale after 0.5 s at 20 Hz
    assert all(c.is_zero for c in sent[zero_from:])


def test_no_front_range_on_the_rail_holds_the_robot():
    robot = FakeRobot(Layout(rails=1, rail_length_m=10.0), x=1.0, wheel_set=WheelSet.INNER)
    h = Harness("traverse_rail", robot=robot)
    h.tick(10)
    assert robot.command_v.vx > 0
    robot.sensor_age_s = 0.5
    h.tick(1)
    assert robot.command_v.is_zero


def test_estop_ends_the_run_with_the_robot_stopped():
    robot = FakeRobot(x=-1.5)
    mission = _mission("single_rail.yaml").with_controller("bangbang")
    calls = {"n": 0}

    def press(ex):
        calls["n"] += 1
        if calls["n"] == 30:
            ex.estop("operator pressed the e-stop")

    s = run_mission(mission, robot, perception=FakePerception(robot), on_tick=press)
    assert s.status == "stopped" and "e-stop" in s.reason
    assert robot.command_v.is_zero and robot.stops >= 1
    assert s.ticks == 30


class _Broken(FakePerception):
    def measure(self, frame, want=None):
        raise RuntimeError("perception crashed")


def test_an_exception_ends_the_run_with_the_robot_stopped_and_a_summary():
    robot = FakeRobot(x=-1.5, lateral_offset_m=0.1)
    mission = _mission("single_rail.yaml").with_controller("bangbang")
    robot.command(BodyVelocity(0.3))
    s = run_mission(mission, robot, perception=_Broken(robot))
    assert s.status == "error" and "perception crashed" in s.reason
    assert robot.command_v.is_zero and robot.stops >= 1


def _mission(name: str):
    path = MISSIONS / name
    return parse_mission(load_yaml(path, MissionError), str(path))


# -- the whole loop ---------------------------------------------------------------------------------
def test_full_thesis_path_on_the_fake_robot_with_a_complete_log():
    mission = _mission("thesis_bangbang.yaml")
    robot = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.06, yaw_deg=1.5)
    out = io.StringIO()
    s = run_mission(mission, robot, perception=FakePerception(robot, 1.0, 0.005, seed=1), log=out)
    assert s.status == "success", s.reason
    assert s.rails_done == s.rails_total == 4
    assert [r.result for r in s.rails] == ["done"] * 4
    assert all(r.entry_offset_m is not None and abs(r.entry_offset_m) < 0.02 for r in s.rails)
    assert robot.nearest_rail() == 3 and robot.wheel_set is WheelSet.OUTER
    assert robot.wheel_changes.count(WheelSet.INNER) == 4
    assert robot.command_v.is_zero
    records = [json.loads(line) for line in out.getvalue().splitlines()]
    types = {r["type"] for r in records}
    assert {"start", "status", "correction", "command", "event", "wheels", "end"} <= types
    assert records[-1]["type"] == "end" and records[-1]["status"] == "success"
    commands = [r for r in records if r["type"] == "command"]
    assert len(commands) == s.ticks
    events = [r["event"] for r in records if r["type"] == "event"]
    assert events.count("rail_done") == 4 and events.count("shifted") == 3
    d = s.to_dict()
    for key in ("status", "rails_total", "rails_done", "sim_time_s", "wall_time_s", "rails"):
        assert key in d
    json.dumps(d)


def test_perception_runs_only_while_a_correction_is_requested():
    mission = _mission("single_rail.yaml").with_controller("bangbang")
    robot = FakeRobot(mission.layout, x=-1.5)
    perception = FakePerception(robot)
    ex = Executive(mission, robot, perception=perception)
    s = ex.run()
    assert s.ok
    assert 0 < len(perception.calls) < s.ticks / 2  # not while entering, traversing, escaping
    assert robot.frames == len(perception.calls)


def test_a_failing_mission_stops_safely_and_says_where_and_why():
    mission = _mission("single_rail.yaml").with_controller("bangbang")
    robot = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.35)  # rail too far to see well
    robot.rail_visible = False
    s = run_mission(mission, robot, perception=FakePerception(robot))
    assert s.status == "failure"
    assert s.reason.startswith("align_yaw: lost")  # the first step of single_rail
    assert robot.command_v.is_zero


# -- two executives in one process --------------------------------------------------------------
def test_two_executives_in_one_process_keep_their_blackboards_apart():
    import py_trees

    mission = _mission("single_rail.yaml").with_controller("bangbang")
    near = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.02)
    far = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=-0.08)
    a = Executive(mission, near, perception=FakePerception(near))
    b = Executive(mission, far, perception=FakePerception(far))
    assert a.ctx.namespace != b.ctx.namespace
    for _ in range(40):  # interleaved ticks, as a ROS 2 node beside a simulator would run them
        a.step()
        near.clock.sleep_until(near.clock.now() + mission.tick_period_s)
        b.step()
        far.clock.sleep_until(far.clock.now() + mission.tick_period_s)
    ra = a.bb.get("/correction_result").measurement.cx_error_px
    rb = b.bb.get("/correction_result").measurement.cx_error_px
    assert ra != rb  # each tree saw its own robot's rail
    sa, sb = a.run(), b.run()
    assert sa.ok and sb.ok
    left = [k for k in py_trees.blackboard.Blackboard.storage if k.startswith(a.ctx.namespace)]
    assert left == []  # a finished run takes its keys off the process's blackboard
