"""Metric computations: RMSE/max pooling, and the truth observer on scripted truth sequences."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from py_trees.common import Status

from gh_bt.clock import ManualClock
from gh_bt.evaluation.metrics import (
    RailSample,
    TrialResult,
    max_abs,
    rail_change_time,
    rmse,
    summarise,
)
from gh_bt.evaluation.observer import TruthObserver
from gh_bt.messages import WheelSet
from gh_bt.sim.pose import Pose2D
from gh_bt.sim.world import World
from gh_bt.testing import Harness

SEQUENCE = """sequence:
  children:
    - align_y
    - enter_rail
    - escape_rail
    - approach_edge: {target_m: 1.5}
    - align_yaw"""


def test_rmse_and_max_of_known_values():
    assert rmse([3.0, -4.0]) == pytest.approx(math.sqrt(12.5))
    assert max_abs([3.0, -4.0, 1.0]) == 4.0
    assert rmse([]) is None and max_abs([]) is None


def _trial(controller: str, index: int, rails: list[RailSample], **kw) -> TrialResult:
    t = TrialResult("day", controller, index, seed=index, start_offset_m=0.1, start_yaw_deg=1.0)
    t.rails = rails
    t.status = kw.get("status", "success")
    t.derailments = kw.get("derailments", 0)
    t.rail_end_contacts = kw.get("contacts", 0)
    return t


def test_summarise_pools_rails_of_all_trials_and_counts_missing():
    a = _trial(
        "pid",
        0,
        [
            RailSample(0, y_entry_mm=3.0, x_error_mm=-6.0, entry_attempts=1, entered=True),
            RailSample(1, y_entry_mm=-4.0, x_error_mm=None, entry_attempts=2, entered=True),
        ],
    )  # fmt: skip
    b = _trial(
        "pid",
        1,
        [RailSample(0, y_entry_mm=0.0, x_error_mm=8.0, entry_attempts=1, entered=False)],
        status="failure",
        derailments=1,
        contacts=2,
    )
    a.rail_change_time_s = 20.0
    g = summarise([a, b])
    y = g.stats["y"]
    assert y.rmse == pytest.approx(math.sqrt((9 + 16 + 0) / 3)) and y.max == 4.0 and y.n == 3
    x = g.stats["x"]
    assert x.rmse == pytest.approx(math.sqrt((36 + 64) / 2)) and x.n == 2 and x.missing == 1
    assert g.entry_attempts == 4 and g.entries == 2 and g.entry_success_rate == 0.5
    assert g.derailments == 1 and g.rail_end_contacts == 2
    assert g.completed == 1 and g.trials == 2
    assert g.rail_change_time_s == 20.0 and g.rail_change_trials == 1


def test_summarise_refuses_mixed_groups():
    with pytest.raises(ValueError):
        summarise([_trial("pid", 0, []), _trial("bangbang", 0, [])])


class _Script:
    """A fake executive: real behaviour nodes whose statuses the test sets, a manual clock."""

    def __init__(self):
        h = Harness(SEQUENCE)
        self.nodes = h.executive.nodes
        by = {type(n).__name__: n for n in self.nodes}
        self.align_y, self.enter, self.escape = by["AlignY"], by["EnterRail"], by["EscapeRail"]
        self.edge, self.yaw = by["ApproachEdge"], by["AlignYaw"]
        self.clock = ManualClock(-10.0)
        self.current_rail: int | None = None
        self.bb = SimpleNamespace(get=lambda key: None)


def _observe(world: World, script: _Script, steps):
    """Run the observer over ``steps``: (t, pose, {node: status}, rail, wheels)."""

    truth = SimpleNamespace(pose=Pose2D())
    state = {"wheels": WheelSet.OUTER}
    obs = TruthObserver(
        world,
        truth,
        robot_length_m=1.83,
        robot_width_m=0.88,
        path_every_s=1.0,
        wheel_set=lambda: state["wheels"],
    )
    for t, pose, statuses, rail, wheels in steps:
        script.clock.sleep_until(t)
        script.current_rail = rail
        truth.pose, state["wheels"] = pose, wheels
        for node, status in statuses.items():
            node.status = status
        obs(script)
    return obs


def test_observer_records_truth_at_the_measured_moments():
    world = World.from_layout(2, 1.6, 10.0, "left")
    s = _Script()
    R, S, OUT, IN = Status.RUNNING, Status.SUCCESS, WheelSet.OUTER, WheelSet.INNER
    deg = math.radians
    y1 = world.rail_centre_y(1)
    steps = [
        # a square-up on arrival is not the thesis's Yaw-correction (that follows the X one)
        (-5.0, Pose2D(-1.5, -0.10, deg(3.0)), {s.yaw: R}, 0, OUT),
        (-1.0, Pose2D(-1.5, -0.10, deg(2.0)), {s.yaw: S}, 0, OUT),
        (0.0, Pose2D(-1.5, -0.10, deg(2.0)), {s.align_y: R, s.yaw: Status.INVALID}, 0, OUT),
        (5.0, Pose2D(-1.5, -0.003, deg(2.0)), {s.align_y: S, s.enter: R}, 0, OUT),
        (8.0, Pose2D(-0.3, -0.004, deg(0.5)), {s.enter: S}, 0, OUT),
        (9.0, Pose2D(0.0, 0.0, 0.0), {s.escape: R}, 0, IN),
        (30.0, Pose2D(-0.35, 0.0, 0.0), {s.escape: S, s.edge: R}, 0, IN),
        (40.0, Pose2D(-1.52, 0.0, deg(2.2)), {s.edge: S, s.yaw: R}, 0, OUT),
        (44.0, Pose2D(-1.52, 0.0, deg(-0.3)), {s.yaw: S}, 0, OUT),
        # rail 1: a new entry, 30 s after the escape of rail 0
        (50.0, Pose2D(-1.5, y1 + 0.02, 0.0), {s.align_y: R, s.enter: Status.INVALID}, 1, OUT),
        (55.0, Pose2D(-1.5, y1, 0.0), {s.align_y: S, s.enter: R}, 1, OUT),
        (60.0, Pose2D(-0.3, y1 - 0.002, 0.0), {s.enter: S}, 1, OUT),
    ]
    obs = _observe(world, s, steps)
    r0, r1 = obs.samples()
    assert r0.y_start_mm == pytest.approx(100.0 / math.cos(deg(2.0)))
    assert r0.y_entry_mm == pytest.approx(4.0 / math.cos(deg(0.5)))
    assert r0.entry_attempts == 1 and r0.entered
    assert r0.x_error_mm == pytest.approx(1000 * (1.52 / math.cos(deg(2.2)) - 1.5))
    assert r0.yaw_before_deg == pytest.approx(-2.2)
    assert r0.yaw_after_deg == pytest.approx(0.3)
    assert (r0.entry_t, r0.escape_t) == (8.0, 30.0)
    assert r1.y_start_mm == pytest.approx(-20.0)
    assert r1.y_entry_mm == pytest.approx(2.0)
    assert r1.entry_t == 60.0 and r1.escape_t is None
    assert obs.t_start == -5.0
    assert obs.derailments == 0 and obs.rail_end_contacts == 0
    assert len(obs.path) == len(steps)


def test_observer_counts_each_rail_end_contact_and_derailment_once():
    world = World.from_layout(1, 1.6, 10.0, "left")
    s = _Script()
    front_at_wall = world.wall_x_m - 1.83 / 2
    IN = WheelSet.INNER
    steps = [
        (0.0, Pose2D(front_at_wall - 0.2, 0.0, 0.0), {}, 0, IN),
        (1.0, Pose2D(front_at_wall + 0.01, 0.0, 0.0), {}, 0, IN),  # touches the wall
        (2.0, Pose2D(front_at_wall + 0.02, 0.0, 0.0), {}, 0, IN),  # still touching: same one
        (3.0, Pose2D(front_at_wall - 0.5, 0.0, 0.0), {}, 0, IN),
        (4.0, Pose2D(front_at_wall + 0.0, 0.0, 0.0), {}, 0, IN),  # a second contact
        (5.0, Pose2D(5.0, 0.04, 0.0), {}, 0, IN),  # 40 mm off the pipes on the rail wheels
        (6.0, Pose2D(5.1, 0.05, 0.0), {}, 0, IN),
        (7.0, Pose2D(5.2, 0.05, 0.0), {}, 0, WheelSet.OUTER),  # on the floor: not a derailment
    ]
    obs = _observe(world, s, steps)
    assert obs.rail_end_contacts == 2
    assert obs.derailments == 1


def test_rail_change_time_is_the_off_rail_time_per_rail_driven():
    rails = [
        RailSample(0, entry_t=10.0, escape_t=60.0),
        RailSample(1, entry_t=90.0, escape_t=140.0),
        RailSample(2, entry_t=170.0),  # entered, never escaped: not a rail driven
    ]
    # 200 s in all, 100 s on the rails, 2 rails driven
    assert rail_change_time(rails, 0.0, 200.0) == pytest.approx(50.0)
    assert rail_change_time([RailSample(0, entry_t=5.0)], 0.0, 10.0) is None


def test_trial_rows_flatten_every_rail():
    t = _trial("pid", 3, [RailSample(0, y_entry_mm=1.0), RailSample(1, x_error_mm=2.0)])
    rows = t.to_rows()
    assert [r["rail"] for r in rows] == [0, 1]
    assert all(r["trial"] == 3 and r["controller"] == "pid" for r in rows)
    assert rows[0]["rail_change_time_s"] is None


def test_the_y_error_at_entry_comes_from_the_simulators_entry_event():
    """The pipes centre the robot as it climbs on: the error is the one at the physical entry."""

    world = World.from_layout(2, 1.6, 10.0, "left")
    s = _Script()
    truth = SimpleNamespace(pose=Pose2D(-1.5, 0.0, 0.0), events=())
    obs = TruthObserver(world, truth, robot_length_m=1.83, robot_width_m=0.88)
    s.current_rail = 0
    s.enter.status = Status.RUNNING
    obs(s)
    # the front rail wheels reach the pipe ends 12 mm right of the centreline, yaw 1 deg
    entry = SimpleNamespace(kind="rail_entry", rail_index=0, lateral_error_m=-0.012,
                            yaw_error_rad=math.radians(1.0))  # fmt: skip
    truth.events, truth.pose = (entry,), Pose2D(-0.5, 0.0, 0.0)
    obs(s)
    s.enter.status = Status.SUCCESS
    obs(s)
    # a later derailment on rail 1 is an entry attempt whose error counts too
    bad = SimpleNamespace(kind="derailment", rail_index=1, lateral_error_m=0.07, yaw_error_rad=0.0)
    truth.events = (entry, bad)
    obs(s)
    r0, r1 = obs.samples()
    assert r0.y_entry_mm == pytest.approx(12.0 / math.cos(math.radians(1.0)))
    assert r0.entered and r0.entry_attempts == 1
    assert r1.y_entry_mm == pytest.approx(-70.0) and not r1.entered
