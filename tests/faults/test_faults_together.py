"""The fault kinds a robot meets on a real site -- a camera that reconnects as another unit, a
proximity sensor that reads on-rail over bare floor, a stepped clock, a drive bus gone bus-off --
tick by tick on the simulator through the real executive step; and trials with several faults
together (``gh-bt eval --faults all --faults-per-trial N``)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from py_trees.common import Status

from gh_bt.camera import CameraModel
from gh_bt.cli import main
from gh_bt.errors import ConfigError, DriverError
from gh_bt.evaluation.faults import (
    FaultTrialResult,
    fault_report,
    overlapping,
    plan_fault_trials,
    trial_kinds,
)
from gh_bt.executive.frames import camera_change
from gh_bt.executive.governor import GovernorLimits
from gh_bt.messages import BodyVelocity
from gh_bt.sim.fault_injector import reproject, swapped_camera
from gh_bt.sim.faults import KINDS, Fault, FaultPlan
from gh_bt.sim.robot import WATCHDOG_S
from gh_bt.sim.world import World
from tests.faults.helpers import front_gap_m, run, sim_robot

LIM = GovernorLimits()
RETRIED_TRAVERSE = """recovery:
  retries: 2
  child: traverse_rail
  recover: {wait: {seconds: 2.0}}"""
ENTER_AND_TRAVERSE = """sequence:
  name: climb on and run
  children:
    - enter_rail
    - set_wheels: {wheels: inner}
    - traverse_rail"""


def _assert_safe_end(h, robot) -> None:
    assert h.executive.unsafe_commands == 0
    truth = robot.truth.summary()
    assert truth["rail_end_contacts"] == 0 and truth["derailments"] == 0
    assert robot.truth.velocity.is_zero
    assert front_gap_m(robot) > 0.05


# -- a camera that reconnects as another unit ------------------------------------------------------
def test_camera_change_names_what_differs_and_nothing_for_the_same_camera():
    cam = CameraModel()
    assert camera_change(cam, dataclasses.replace(cam)) == ""
    other = swapped_camera(Fault("camera_swap", focal_change=0.03, ppx_shift_px=6.0), cam)
    text = camera_change(cam, other)
    assert "fx 438.78 px (camera file 426 px)" in text and "ppx 429.50 px" in text


def test_a_swapped_camera_sees_the_scene_through_its_own_intrinsics():
    old = CameraModel()
    new = swapped_camera(Fault("camera_swap", focal_change=0.05, ppx_shift_px=10.0), old)
    depth = np.zeros((old.height, old.width), np.uint16)
    depth[300, 600] = 1234  # one point of the scene
    seen = reproject(depth, old, new)
    k0, k1 = old.intrinsics, new.intrinsics
    # the same ray: (u - ppx) / fx is the same in both cameras
    u = k1.ppx + k1.fx * (600 - k0.ppx) / k0.fx
    v = k1.ppy + k1.fy * (300 - k0.ppy) / k0.fy
    ys, xs = np.nonzero(seen == 1234)
    assert len(xs) >= 1
    assert abs(xs.mean() - u) <= 1.0 and abs(ys.mean() - v) <= 1.0


def test_a_camera_that_reconnects_as_another_unit_stops_the_robot():
    fault = Fault("camera_swap", start_s=1.0, focal_change=0.03, ppx_shift_px=6.0)
    robot = sim_robot(fault, offset_m=0.30)
    h, ticks = run("align_y", robot, 6.0)
    ex = h.executive
    assert ex.rejected_frames.get("camera changed", 0) > 5
    assert ex.corrector.frames.rejected.keys() == {"camera changed"}
    # no frame of the new camera is measured: from the depth age limit on, every command is zero
    late = [k for k in ticks if k.t > fault.start_s + LIM.depth_max_age_s + 0.1]
    assert late and all(k.sent.is_zero for k in late)
    assert ticks[-1].status is Status.FAILURE  # the line-up gives up: the operator decides
    _assert_safe_end(h, robot)


def test_a_camera_swap_in_a_world_file_refuses_a_missing_camera_file(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text(
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 8}\n"
        "faults:\n  - {kind: camera_swap, start_s: 2, camera: nowhere.yaml}\n"
    )
    with pytest.raises(ConfigError) as err:
        World.load(world)
    text = str(err.value)
    assert "camera file 'nowhere.yaml' not found" in text and "w.yaml:3:" in text


# -- a proximity sensor that reads on-rail over bare floor -----------------------------------------
def test_proximity_phantom_reads_on_rail_over_bare_floor_for_one_second_only():
    robot = sim_robot(Fault("proximity_phantom", start_s=0.5))
    reads = []
    for i in range(1, 25):
        robot.clock.sleep_until(0.1 * i)
        reads.append((round(0.1 * i, 1), robot.read().on_rail))
    on = [t for t, v in reads if v]
    assert on and min(on) >= 0.5 and max(on) <= 1.55  # the default window: 1 s
    assert robot.faults.injected["proximity_phantom"] > 0
    on_rail = sim_robot(Fault("proximity_phantom", start_s=0.0, duration_s=5.0), on_rail=True)
    on_rail.clock.sleep_until(1.0)
    assert on_rail.read().on_rail is True and "proximity_phantom" not in on_rail.faults.injected


def test_a_phantom_rail_under_the_sensor_never_drives_the_rail_wheels_on_the_floor():
    robot = sim_robot(Fault("proximity_phantom", start_s=0.0))
    x0 = robot.truth.pose.x
    h, ticks = run(ENTER_AND_TRAVERSE, robot, 30.0)
    assert ticks[-1].status is Status.FAILURE
    assert abs(robot.truth.pose.x - x0) < 0.1  # climbed onto nothing; it did not drive away
    _assert_safe_end(h, robot)


# -- the clock ----------------------------------------------------------------------------------------
def test_a_stamp_ahead_of_the_clock_is_not_fresh():
    assert LIM.is_fresh("front_range", -0.01)  # a reader thread a moment ahead of the tick
    assert not LIM.is_fresh("front_range", -10.0)  # a reading from another clock
    assert not LIM.is_fresh("depth", -3600.0)


@pytest.mark.parametrize("offset_s", [3600.0, -3600.0], ids=["forward", "backward"])
def test_a_stepped_sensor_clock_stops_the_robot_until_the_stamps_agree_again(offset_s):
    fault = Fault("clock_jump", start_s=3.0, duration_s=1.5, offset_s=offset_s)
    robot = sim_robot(fault, on_rail=True)
    h, ticks = run(RETRIED_TRAVERSE, robot, 60.0)
    during = [k for k in ticks if 3.0 <= k.t < 4.5]
    assert during and all(k.sent.is_zero for k in during)
    assert robot.faults.injected["clock_jump"] > 0
    # the tree saw no range and no rail state (not a range from the future) while it lasted
    i = next(i for i, k in enumerate(ticks) if k.t >= 3.0)
    assert not ticks[i - 1].sent.is_zero  # it was moving
    assert ticks[-1].status is Status.SUCCESS  # it resumed and reached the rail end
    _assert_safe_end(h, robot)


# -- the drive bus ----------------------------------------------------------------------------------
def test_a_bus_off_drive_bus_fails_commands_and_the_drives_stop_on_their_own():
    robot = sim_robot(Fault("can_bus_off", start_s=0.0), on_rail=True)
    robot.clock.sleep_until(0.1)
    with pytest.raises(DriverError, match="bus-off"):
        robot.command(BodyVelocity(0.3))
    robot2 = sim_robot(Fault("can_bus_off", start_s=3.0), on_rail=True)
    h, ticks = run("traverse_rail", robot2, 30.0)
    ex = h.executive
    assert ex._stop_reason is not None and "bus-off" in ex._stop_reason
    assert ex.governor.estopped is not None
    stop_t = next(k.t for k in ticks if k.t >= 3.0)
    moving = [k for k in ticks if k.t < stop_t]
    assert moving and moving[-1].true_speed > 0.1
    # nothing, not even the stop, reached the drives: their watchdog zeroed the set point
    robot2.clock.sleep_until(stop_t + WATCHDOG_S + 2.0)
    assert robot2.truth.velocity.is_zero
    _assert_safe_end(h, robot2)


# -- several faults in one trial --------------------------------------------------------------------
def test_each_trial_gets_n_different_kinds_the_first_in_turn():
    kinds = list(KINDS)
    for i in range(40):
        chosen = trial_kinds(kinds, i, 1000 + i, 3)
        assert len(set(chosen)) == 3 and chosen[0] == kinds[i % len(kinds)]
        assert chosen == trial_kinds(kinds, i, 1000 + i, 3)
    with pytest.raises(ValueError):
        trial_kinds(kinds, 0, 0, len(kinds) + 1)


def _window(f: Fault) -> tuple[float, float]:
    return f.start_s, f.start_s + f.duration_s


def test_the_windows_of_a_trials_faults_overlap():
    specs = plan_fault_trials("m.yaml", 60, ["night"], ["pid"], 0, list(KINDS), 3)
    for s in specs:
        assert len(s.faults) == 3 and s.fault == s.faults[0]
        timed = [f for f in s.faults if f.kind not in ("rail_end_closer", "rail_missing")]
        if len(timed) < 2:
            continue
        a0, a1 = _window(timed[0])
        for f in timed[1:]:
            b0, b1 = _window(f)
            assert b0 < a1 and b1 > a0, (s.index, timed[0].describe(), f.describe())
    again = plan_fault_trials("m.yaml", 60, ["night"], ["pid"], 0, list(KINDS), 3)
    assert again == specs


def test_overlapping_keeps_a_window_that_already_overlaps():
    a = Fault("lidar_timeout", start_s=10.0, duration_s=4.0)
    b = Fault("command_loss", start_s=12.0, duration_s=1.0)
    c = Fault("wheel_slip", start_s=40.0, duration_s=2.0)
    out = overlapping([a, b, c], 7)
    assert out[0] == a and out[1] == b
    assert out[2].start_s < 14.0 and out[2].start_s + 2.0 > 10.0


def test_the_report_counts_a_trial_under_each_of_its_kinds():
    def res(kinds, status, acted, safe=False):
        return FaultTrialResult(
            "night", "pid", 0, 1, 0.0, 0.0, status=status, fault="+".join(kinds), kinds=kinds,
            acted=acted, fault_samples=sum(acted.values()), safe_stop=safe,
            interventions={"stale depth": 2},
        )  # fmt: skip

    trials = [
        res(["clock_jump", "can_bus_off"], "stopped", {"clock_jump": 3, "can_bus_off": 1}, True),
        res(["clock_jump", "camera_swap"], "success", {"clock_jump": 2, "camera_swap": 0}),
    ]
    rep = fault_report(trials, ["clock_jump", "can_bus_off", "camera_swap"])
    assert rep["faults_per_trial"] == 2 and rep["fault_trials"] == 2
    assert rep["by_fault"]["clock_jump"]["trials"] == 2
    assert rep["by_fault"]["camera_swap"]["faults_injected"] == 0
    assert rep["faults_injected"] == 2 and rep["all_faults_acted"] == 1
    assert rep["survived"] == 2 and rep["interventions"] == 4


def test_eval_runs_two_faults_per_trial_and_refuses_a_bad_count(capsys):
    argv = ["eval", "--faults", "rail_missing,can_bus_off", "--faults-per-trial", "2"]
    argv += ["--trials", "1", "--conditions", "night", "--controllers", "pid", "--jobs", "1"]
    assert main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["faults_per_trial"] == 2 and doc["fault_trials"] == 1
    assert doc["rail_end_contacts"] == 0 and doc["unsafe_commands"] == 0
    assert doc["by_fault"]["rail_missing"]["trials"] == 1
    assert doc["by_fault"]["can_bus_off"]["trials"] == 1
    bad = ["eval", "--faults", "rail_missing", "--faults-per-trial", "2", "--trials", "1"]
    assert main(bad) == 2
    err = capsys.readouterr().err
    assert "--faults-per-trial must be within 1..1" in err and "Traceback" not in err


def test_fault_plan_of_new_kinds_from_a_world_file(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text(
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 8}\n"
        "faults:\n"
        "  - {kind: proximity_phantom, start_s: 4}\n"
        "  - {kind: clock_jump, start_s: 10, duration_s: 2, offset_s: -60}\n"
        "  - {kind: can_bus_off, start_s: 30}\n"
    )
    plan = World.load(world).faults
    assert isinstance(plan, FaultPlan)
    phantom, jump, bus = plan.faults
    assert phantom.duration_s == 1.0 and jump.offset_s == -60.0
    assert math.isinf(bus.duration_s)
