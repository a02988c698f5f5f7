"""Shared helpers of the fault tests: a simulated robot with faults, run tick by tick through the
real executive step (gh_bt.testing.Harness), with every tick recorded."""

from __future__ import annotations

import math
from dataclasses import dataclass

from py_trees.common import Status

from gh_bt.behaviours.base import VELOCITY_COMMAND
from gh_bt.description import RobotDescription
from gh_bt.messages import ZERO_VELOCITY, BodyVelocity
from gh_bt.sim import Pose2D, SimRobot, World
from gh_bt.sim.faults import Fault, FaultPlan
from gh_bt.testing import Harness
from gh_bt.trees.mission import Layout

DESC = RobotDescription.load("thesis")
RAIL_LENGTH_M = 8.0
LAYOUT = Layout(rails=1, rail_pitch_m=1.6, rail_length_m=RAIL_LENGTH_M, next_rail="left")


@dataclass(frozen=True)
class Tick:
    """One executive tick as the test sees it."""

    t: float
    status: Status
    requested: BodyVelocity
    sent: BodyVelocity
    reasons: tuple[str, ...]
    on_rail_age: float
    range_age: float
    front_range: float | None
    depth_age: float  # since the capture of the newest frame perception used (inf: none)
    needs: frozenset[str]
    true_x: float
    true_speed: float


def sim_robot(
    *faults: Fault, on_rail: bool = False, x: float = 0.5, seed: int = 3, offset_m: float = 0.0
) -> SimRobot:
    """A simulated thesis robot in an 8 m one-rail greenhouse with ``faults``; on the rail at
    world ``x`` (inner wheels) or 1.5 m before the aisle edge, rail ``offset_m`` to its left."""

    world = World.from_layout(1, 1.6, RAIL_LENGTH_M, "left")
    robot = SimRobot(
        world,
        DESC,
        seed=seed,
        start=Pose2D(-1.5, -offset_m, 0.0),
        faults=FaultPlan(tuple(faults)),
    )
    if on_rail:
        robot.place_on_rail(0, x)
    return robot


def run(
    node: str, robot: SimRobot, seconds: float, *, perception: object | None = None
) -> tuple[Harness, list[Tick]]:
    """Tick ``node`` on ``robot`` for up to ``seconds`` (stops at SUCCESS/FAILURE plus 1 s of
    ticks with nothing running, to see the robot come to rest). Returns every tick."""

    if perception is None:
        from gh_bt.perception.rail_perception import RailPerception

        perception = RailPerception(robot.camera)
    h = Harness(node, robot=robot, layout=LAYOUT, perception=perception)
    ex = h.executive
    ticks: list[Tick] = []
    while robot.clock.now() < seconds:
        needs = ex.ctx.needs()
        status = ex.step()
        t = robot.clock.now()
        snap = robot.read()  # the same clock time: what this tick's snapshot said
        depth = ex.corrector.depth_stamp
        ticks.append(
            Tick(
                t,
                status,
                ex.bb.get(VELOCITY_COMMAND) or ZERO_VELOCITY,
                ex.last_command,
                ex.last_reasons,
                t - snap.on_rail_stamp,
                t - snap.front_range_stamp,
                snap.front_range_m,
                math.inf if depth is None else t - depth,
                needs | ex.ctx.needs(),
                robot.truth.pose.x,
                abs(robot.truth.velocity.vx),
            )
        )
        robot.clock.sleep_until(t + h.dt)
        if status in (Status.SUCCESS, Status.FAILURE):
            break
    robot.stop()  # what the executive does at the end of every run
    robot.clock.sleep_until(robot.clock.now() + 2.0)
    return h, ticks


def front_gap_m(robot: SimRobot) -> float:
    """True distance from the robot's front to the end wall (m)."""

    return robot.world.wall_x_m - (robot.truth.pose.x + DESC.length_m / 2.0)
