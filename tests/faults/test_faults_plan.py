"""The fault plan: how faults are written (world YAML or code), when they act, that a run is
deterministic for a seed, and what the geometry faults do to the greenhouse."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gh_bt.errors import ConfigError
from gh_bt.evaluation.faults import (
    FaultTrialResult,
    draw_fault,
    fault_report,
    plan_fault_trials,
)
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet
from gh_bt.sim import Pose2D, SimRobot, World
from gh_bt.sim.fault_injector import FaultInjector
from gh_bt.sim.faults import KINDS, Fault, FaultPlan, parse_kinds
from gh_bt.sim.sensors import steel_distance
from tests.faults.helpers import DESC, sim_robot


def test_faults_in_a_world_file(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text(
        "layout: {rails: 2, rail_pitch_m: 1.6, rail_length_m: 10}\n"
        "faults:\n"
        "  - {kind: lidar_garbage, start_s: 20, duration_s: 5, probability: 0.3, where: rail}\n"
        "  - {kind: wheel_slip, wheel: rr, slip: 0.4}\n"
        "  - {kind: rail_missing, rail: 1}\n"
    )
    world = World.load(path)
    f0, f1, f2 = world.faults.faults
    assert (f0.kind, f0.start_s, f0.duration_s, f0.probability, f0.where) == (
        "lidar_garbage",
        20.0,
        5.0,
        0.3,
        "rail",
    )
    assert (f1.wheel, f1.slip, f1.duration_s) == ("rr", 0.4, math.inf)
    robot = SimRobot(world, DESC)  # SimRobot applies the world's faults
    assert robot.world.missing_rails == (1,)
    assert robot.faults is not None and robot.faults.plan == world.faults


def test_fault_windows_and_where():
    f = Fault("lidar_timeout", start_s=2.0, duration_s=1.0, where="rail")
    assert [f.active(t, "rail") for t in (1.9, 2.0, 2.9, 3.0)] == [False, True, True, False]
    assert not f.active(2.5, "floor")
    bursts = Fault("depth_dropout", start_s=1.0, duration_s=10.0, burst_s=0.5, period_s=2.0)
    assert [bursts.active(t, "floor") for t in (1.2, 1.7, 3.1, 3.6, 11.2)] == [
        True,
        False,
        True,
        False,
        False,
    ]
    assert Fault("rail_missing").active(0.0, "floor")  # geometry: always


@pytest.mark.parametrize(
    "kwargs,fragment",
    [
        ({"kind": "lidar_garbag"}, "unknown fault kind"),
        ({"kind": "command_loss", "probability": 2.0}, "probability"),
        ({"kind": "wheel_slip", "wheel": "front"}, "wheel"),
        ({"kind": "depth_dropout", "duration_s": 0.0}, "duration_s"),
        ({"kind": "depth_dropout", "where": "sky"}, "where"),
    ],
)
def test_bad_faults_in_code_are_refused(kwargs, fragment):
    with pytest.raises(ConfigError, match=fragment):
        Fault(**kwargs)


def test_parse_kinds():
    assert parse_kinds("all") == list(KINDS)
    assert parse_kinds("lidar_timeout, wheel_slip,lidar_timeout") == ["lidar_timeout", "wheel_slip"]
    with pytest.raises(ConfigError, match="did you mean wheel_slip"):
        parse_kinds("wheel_slp")


def _snap(t: float) -> SensorSnapshot:
    return SensorSnapshot(t, None, True, t, 5.0, t, WheelSet.INNER)


def test_random_faults_are_deterministic_for_a_seed_and_independent_of_read_rate():
    plan = FaultPlan.of(
        Fault("lidar_garbage", probability=0.5), Fault("proximity_flicker", probability=0.3)
    )
    a = FaultInjector(plan, 7, DESC)
    b = FaultInjector(plan, 7, DESC)
    c = FaultInjector(plan, 8, DESC)
    ts = [k * 0.01 for k in range(200)]
    ra = [a.snapshot(_snap(t), "rail") for t in ts]
    rb = [b.snapshot(_snap(t), "rail") for t in ts for _ in range(2)][::2]  # read twice
    rc = [c.snapshot(_snap(t), "rail") for t in ts]
    assert ra == rb
    assert ra != rc
    hit = sum(s.front_range_m != 5.0 for s in ra) / len(ts)
    flips = sum(s.on_rail is False for s in ra) / len(ts)
    assert 0.35 < hit < 0.65 and 0.18 < flips < 0.42


def test_whole_runs_are_identical_for_the_same_seed():
    def run(seed):
        r = sim_robot(Fault("command_loss", probability=0.5), Fault("wheel_slip"), seed=seed)
        r.command(BodyVelocity(0.2, 0.1, 0.05))
        out = []
        for _ in range(40):
            r.clock.sleep_until(r.clock.now() + 0.05)
            r.command(BodyVelocity(0.2, 0.1, 0.05))
            out.append(r.truth.pose)
        return out, dict(r.faults.injected)

    assert run(1) == run(1)
    assert run(1)[0] != run(2)[0]


def test_delayed_commands_arrive_late_and_lost_ones_not_at_all():
    r = sim_robot(Fault("command_delay", delay_s=0.3))
    r.command(BodyVelocity(0.2))
    r.clock.sleep_until(0.25)
    assert r.truth.velocity.vx == 0.0  # not there yet
    r.clock.sleep_until(0.5)
    assert r.truth.velocity.vx > 0.0
    lost = sim_robot(Fault("command_loss", probability=1.0))
    lost.command(BodyVelocity(0.2))
    lost.clock.sleep_until(1.0)
    assert lost.truth.velocity.vx == 0.0 and lost.faults.injected["command_loss"] == 1


def test_a_slipping_mecanum_wheel_turns_and_shifts_the_robot():
    r = sim_robot(Fault("wheel_slip", wheel="fl", slip=0.5))
    for _ in range(40):
        r.command(BodyVelocity(0.3))
        r.clock.sleep_until(r.clock.now() + 0.05)
    # fl slower: the robot drifts left and turns left (mecanum forward kinematics)
    assert r.truth.pose.y > 0.01 and r.truth.pose.yaw > 0.005


def test_missing_rail_has_no_pipes_no_sensing_and_no_entry():
    world = World.from_layout(2, 1.6, 10.0, "left")
    plan = FaultPlan.of(Fault("rail_missing", rail=0))
    real = plan.apply_to_world(world)
    assert real.all_pipe_centres_y() == list(world.pipe_centres_y(1))
    assert math.isinf(steel_distance(real, 2.0, 0.275, 0.145))
    assert steel_distance(real, 2.0, 1.6 + 0.275, 0.145) < 0.03
    robot = SimRobot(world, DESC, start=Pose2D(-1.5, 0.0, 0.0), faults=plan)
    for _ in range(160):  # drive straight over where the pipe ends would be
        robot.command(BodyVelocity(0.3))
        robot.clock.sleep_until(robot.clock.now() + 0.05)
    assert robot.truth.pose.x > 0.5
    assert robot.truth.summary()["rail_entries"] == 0
    assert robot.truth.summary()["derailments"] == 0
    assert robot.read().on_rail is False


def test_rail_end_closer_moves_the_wall_and_the_lidar_sees_it():
    robot = sim_robot(Fault("rail_end_closer", offset_m=2.5), on_rail=True, x=1.0)
    assert robot.world.rail_length_m == pytest.approx(5.5)
    expected = robot.world.wall_x_m - (1.0 + DESC.lidar.mount.x)
    assert robot.read().front_range_m == pytest.approx(expected, abs=0.15)


def test_frozen_depth_frames_repeat_the_first_frame():
    r = sim_robot(Fault("depth_frozen", start_s=0.2, duration_s=1.0, restamp=True))
    r.clock.sleep_until(0.3)
    f1 = r.read(depth=True).depth
    r.clock.sleep_until(0.6)
    f2 = r.read(depth=True).depth
    assert f2.stamp > f1.stamp and f2.depth is f1.depth
    r.clock.sleep_until(1.5)
    f3 = r.read(depth=True).depth
    assert not np.array_equal(f3.depth, f1.depth)


def test_every_kind_draws_a_valid_fault_deterministically():
    for kind in KINDS:
        assert draw_fault(kind, 5) == draw_fault(kind, 5)
        assert draw_fault(kind, 5).kind == kind
    n = len(KINDS)
    specs = plan_fault_trials("m.yaml", 2 * n, ["night"], ["pid"], 0, list(KINDS))
    assert [s.fault.kind for s in specs[:n]] == list(KINDS)
    assert [s.fault.kind for s in specs[n:]] == list(KINDS)


def test_fault_report_counts_survivals_and_what_was_not():
    def res(kind, status, samples=5, contacts=0, safe=False, unsafe=0):
        return FaultTrialResult(
            "night", "pid", 0, 1, 0.0, 0.0, status=status, fault=kind, fault_samples=samples,
            rail_end_contacts=contacts, safe_stop=safe, unsafe_commands=unsafe,
        )  # fmt: skip

    trials = [
        res("lidar_timeout", "success"),
        res("lidar_timeout", "failure", safe=True),
        res("rail_missing", "failure", samples=0, safe=True),
        res("wheel_slip", "success", contacts=1),
        res("wheel_slip", "error", unsafe=2),
    ]
    rep = fault_report(trials, ["lidar_timeout", "rail_missing", "wheel_slip"])
    assert rep["missions_completed"] == 1 and rep["safe_stops"] == 2
    assert rep["faults_injected"] == 4 and rep["rail_end_contacts"] == 1
    assert rep["unsafe_commands"] == 2 and rep["errors"] == 1
    assert rep["by_fault"]["lidar_timeout"]["survived"] == 2
    assert rep["by_fault"]["wheel_slip"]["survived"] == 0
    assert not rep["every_fault_survived"] and len(rep["not_survived"]) == 2


def test_geometry_faults_change_a_copy_of_the_world():
    world = World.from_layout(1, 1.6, 8.0)
    real = FaultPlan.of(Fault("rail_end_closer", offset_m=1.0)).apply_to_world(world)
    assert world.rail_length_m == 8.0 and real.rail_length_m == 7.0
    assert dataclasses.replace(real, rail_length_m=8.0) == world
