"""Tick-level test support for mission behaviours: a fake robot, a fake clock and a tick helper.

Test a behaviour, a subtree or a whole mission tick by tick, on simulated time, without the
simulator or perception::

    from py_trees.common import Status
    from gh_bt.testing import FakeRobot, tick

    def test_align_y_centres_the_robot():
        robot = FakeRobot(lateral_offset_m=0.10)           # rail 10 cm to the left
        trace = tick("align_y", 400, robot=robot, until=Status.SUCCESS)
        assert trace[-1] is Status.SUCCESS
        assert abs(robot.lateral_offset_m) < 0.01
        assert robot.velocity.is_zero                     # stopped on success

* :class:`FakeRobot` implements :class:`gh_bt.robot.Robot`: a kinematic robot (first-order
  drive lag) in a greenhouse of straight rails laid out like the simulator's (same frames); it
  senses on-rail (proximity sensor over the left pipe) and the front range to the rail-end
  wall; its depth frames are tiny stand-ins (2x2 zeros) that :class:`FakePerception` answers
  from the pose instead of from pixels.
  Faults are switches on it: ``depth_ok``, ``rail_visible``, ``on_rail_stuck``,
  ``front_range_ok``, ``front_range_stuck``, ``sensor_age_s`` (all sensors this old), ``depth_latency_s`` (frames
  stamped this long before they are read).
* :class:`FakePerception` turns the pose into a :class:`~gh_bt.messages.RailMeasurement` with the
  camera's small-signal gains (optionally with noise).
* :class:`ManualClock` (re-exported) is the fake clock; FakeRobot's clock advances its physics
  when slept on, like the simulator's.
* :func:`tick` / :class:`Harness` run a node (YAML text, or a factory ``ctx -> behaviour`` for
  your own classes) through the real :class:`~gh_bt.executive.Executive` step, so the governor,
  the correction requests and the wheel-set changes act exactly as in a mission.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from gh_bt.behaviours.base import MissionContext
from gh_bt.camera import CameraModel
from gh_bt.clock import ManualClock
from gh_bt.description import RobotDescription
from gh_bt.errors import GhBtError
from gh_bt.estimation.sensitivity import cx_gain_px_per_m, vx_gain_px_per_rad
from gh_bt.geometry import THESIS_RAIL_GEOMETRY
from gh_bt.messages import (
    EDGE_NOT_IN_VIEW,
    ZERO_VELOCITY,
    BodyVelocity,
    Correction,
    DepthFrame,
    RailMeasurement,
    SensorSnapshot,
    WheelSet,
)
from gh_bt.trees.loader import loads_mission
from gh_bt.trees.mission import Layout, Mission
from gh_bt.trees.model import MissionParams

__all__ = ["FakePerception", "FakeRobot", "Harness", "ManualClock", "context", "tick"]


class WheelChangeRefused(GhBtError):
    """FakeRobot refuses a wheel-set change while it still moves (like the simulator)."""


WALL_GAP_M = 0.3


class _PhysicsClock(ManualClock):
    """A manual clock that steps its robot's physics when advanced or slept on."""

    def __init__(self, robot: FakeRobot, start: float = 0.0):
        super().__init__(start)
        self._robot = robot

    def advance(self, dt: float) -> None:
        self.sleep_until(self.now() + dt)

    def sleep_until(self, t: float) -> None:
        t0 = self.now()
        while t0 < t - 1e-12:
            h = min(0.01, t - t0)
            self._robot._integrate(h)
            t0 += h
            ManualClock.sleep_until(self, t0)


class FakeRobot:
    """A kinematic robot on straight rails (see the module docstring).

    Args:
        layout: rails, pitch, length and side (world frame as the simulator's: rail k's centre
            line at ``y = k * pitch * side``, rails from x = 0 to x = length, aisle edge x = 0).
        description: robot description (default: the thesis robot).
        x, lateral_offset_m, yaw_deg: start pose: x of the robot origin (m), offset of rail 0's
            centreline from the robot (m, +left) and the robot's yaw (deg, +CCW).
        wheel_set: the wheels it starts on.
        lag_s: first-order drive lag (s); default the description's.
    """

    def __init__(
        self,
        layout: Layout | None = None,
        description: RobotDescription | None = None,
        *,
        x: float = -1.6,
        lateral_offset_m: float = 0.0,
        yaw_deg: float = 0.0,
        wheel_set: WheelSet = WheelSet.OUTER,
        lag_s: float | None = None,
    ):
        self.layout = layout or Layout()
        self.description = description or RobotDescription.load("thesis")
        self.camera: CameraModel = self.description.camera
        self.clock = _PhysicsClock(self)
        self.x = float(x)
        self.y = -float(lateral_offset_m)
        self.yaw = math.radians(yaw_deg)
        self.wheel_set = wheel_set
        self.lag_s = self.description.drive_lag_s if lag_s is None else lag_s
        self.command_v = ZERO_VELOCITY
        self.velocity = ZERO_VELOCITY
        self.commands: list[BodyVelocity] = []
        self.wheel_changes: list[WheelSet] = []
        self.stops = 0
        self.refusals = 0
        self.closed = False
        self.frames = 0
        # fault switches
        self.depth_ok = True
        self.front_range_ok = True
        self.rail_visible = True
        self.on_rail_stuck: bool | None = None
        self.front_range_stuck: float | None = None
        self.sensor_age_s = 0.0
        self.depth_latency_s = 0.0

    # -- ground truth (for tests only) --------------------------------------------------------
    def rail_y(self, k: int) -> float:
        return k * self.layout.rail_pitch_m * self.layout.side

    def nearest_rail(self) -> int:
        k = round(self.y / (self.layout.rail_pitch_m * self.layout.side))
        return int(min(max(k, 0), self.layout.rails - 1))

    @property
    def lateral_offset_m(self) -> float:
        """Offset of the nearest rail's centreline in the robot frame (m, +left)."""

        return (self.rail_y(self.nearest_rail()) - self.y) / math.cos(self.yaw)

    @property
    def boundary_distance_m(self) -> float:
        return (0.0 - self.x) / math.cos(self.yaw)

    def _world(self, px: float, py: float) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * px - s * py, self.y + s * px + c * py

    def true_on_rail(self) -> bool:
        m = self.description.proximity.mount
        sx, sy = self._world(m.x, m.y)
        if not 0.0 <= sx <= self.layout.rail_length_m:
            return False
        pipe = self.rail_y(self.nearest_rail()) + THESIS_RAIL_GEOMETRY.gauge_m / 2.0
        return abs(sy - pipe) < 0.04

    def true_front_range(self) -> float:
        m = self.description.lidar.mount
        lx, _ = self._world(m.x, m.y)
        wall = self.layout.rail_length_m + WALL_GAP_M
        return max(0.0, (wall - lx) / max(math.cos(self.yaw), 1e-6))

    # -- the Robot protocol -------------------------------------------------------------------
    def read(self, depth: bool = False) -> SensorSnapshot:
        now = self.clock.now()
        stamp = now - self.sensor_age_s
        frame = None
        if depth and self.depth_ok:
            self.frames += 1
            frame = DepthFrame(
                np.zeros((2, 2), np.uint16), self.camera, stamp - self.depth_latency_s, self.frames
            )
        on_rail = self.true_on_rail() if self.on_rail_stuck is None else self.on_rail_stuck
        rng = self.true_front_range() if self.front_range_stuck is None else self.front_range_stuck
        if not self.front_range_ok:
            rng = None  # no valid return (timeout, weak signal)
        return SensorSnapshot(now, frame, on_rail, stamp, rng, stamp, self.wheel_set)

    def command(self, velocity: BodyVelocity) -> None:
        self.command_v = velocity
        self.commands.append(velocity)

    def set_wheel_set(self, wheel_set: WheelSet) -> None:
        """Change wheels at rest; while still rolling the robot stops and refuses (as the
        simulator does), so the caller must ask again once it has stopped."""

        if wheel_set is self.wheel_set:
            return
        if not self.at_rest:
            self.stop()
            self.refusals += 1
            raise WheelChangeRefused("cannot change wheels while moving: stop first")
        self.velocity = ZERO_VELOCITY
        self.wheel_set = wheel_set
        if wheel_set is WheelSet.INNER and self.true_on_rail():
            # the flanged rail wheels centre the robot on the pipes and square it to them
            k = self.nearest_rail()
            if abs(self.rail_y(k) - self.y) < 0.1:
                self.y, self.yaw = self.rail_y(k), 0.0
        self.wheel_changes.append(wheel_set)

    def stop(self) -> None:
        self.stops += 1
        self.command_v = ZERO_VELOCITY

    def close(self) -> None:
        self.stop()
        self.closed = True

    # -- physics ----------------------------------------------------------------------------
    def _integrate(self, h: float) -> None:
        a = 1.0 if self.lag_s <= 0 else min(1.0, h / self.lag_s)
        v, c = self.velocity, self.command_v
        if self.wheel_set is WheelSet.INNER:
            c = BodyVelocity(c.vx, 0.0, 0.0)  # rail wheels only run along the rail
        v = BodyVelocity(
            v.vx + a * (c.vx - v.vx), v.vy + a * (c.vy - v.vy), v.wz + a * (c.wz - v.wz)
        )
        if abs(v.vx) < 1e-9 and abs(v.vy) < 1e-9 and abs(v.wz) < 1e-9:
            v = ZERO_VELOCITY
        self.velocity = v
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        self.x += (cy * v.vx - sy * v.vy) * h
        self.y += (sy * v.vx + cy * v.vy) * h
        self.yaw += v.wz * h

    @property
    def at_rest(self) -> bool:
        return (
            self.velocity.is_zero
            or max(abs(self.velocity.vx), abs(self.velocity.vy), abs(self.velocity.wz)) < 1e-3
        )


class FakePerception:
    """Answers correction requests from a :class:`FakeRobot`'s pose (no image processing).

    Args:
        robot: the fake robot.
        noise_px: 1-sigma noise on CXerror and VXerror (px); ``noise_m`` on the boundary (m).
        seed: random seed for the noise.
        nearest_edge_m: an aisle edge nearer than this (m from the robot origin) is below the
            camera's view and reported as not in view, as the real perception does (None: the
            edge is always seen).
    """

    #: its stand-in frames carry no real pixels: the executive does not check them
    reads_pixels = False

    def __init__(
        self,
        robot: FakeRobot,
        noise_px: float = 0.0,
        noise_m: float = 0.0,
        seed: int = 0,
        nearest_edge_m: float | None = None,
    ):
        self.robot = robot
        self.nearest_edge_m = nearest_edge_m
        self.noise_px = noise_px
        self.noise_m = noise_m
        self.rng = np.random.default_rng(seed)
        self.cx_gain = cx_gain_px_per_m(robot.camera)
        self.vx_gain = vx_gain_px_per_rad(robot.camera)
        self.calls: list[Correction | None] = []

    def measure(self, frame: DepthFrame, want: Correction | None = None) -> RailMeasurement:
        self.calls.append(want)
        r = self.robot
        lateral = r.lateral_offset_m
        found = r.rail_visible and abs(lateral) < 0.6 and abs(r.yaw) < math.radians(20)
        boundary = r.boundary_distance_m if r.rail_visible else None
        edge_reason = ""
        near = self.nearest_edge_m
        if boundary is not None and near is not None and boundary < near:
            boundary, edge_reason = None, f"{EDGE_NOT_IN_VIEW} (fake perception)"
        if not found:
            return RailMeasurement(
                frame.stamp, False, 0.0, boundary_distance_m=boundary, reason="rail not visible"
            )
        n = self.rng.normal
        cx_err = self.cx_gain * lateral + (n(0, self.noise_px) if self.noise_px else 0.0)
        vx_err = self.vx_gain * -r.yaw + (n(0, self.noise_px) if self.noise_px else 0.0)
        if boundary is not None and self.noise_m:
            boundary += n(0, self.noise_m)
        w2 = r.camera.width / 2.0
        return RailMeasurement(
            frame.stamp, True, 0.95,
            cx_px=w2 - cx_err, cx_error_px=cx_err, vx_px=w2 - vx_err, vx_error_px=vx_err,
            lateral_offset_m=lateral, yaw_rad=-r.yaw, boundary_distance_m=boundary,
            reason=edge_reason,
        )  # fmt: skip


NodeSource = (
    str | py_trees.behaviour.Behaviour | Callable[[MissionContext], py_trees.behaviour.Behaviour]
)


def context(
    robot: Any, layout: Layout | None = None, params: MissionParams | None = None
) -> MissionContext:
    """A mission context on ``robot``'s clock, for building behaviours by hand::

    robot = FakeRobot()
    ctx = context(robot)
    trace = tick(MyBehaviour("mine", ctx), 50, robot=robot)
    """

    params = params or MissionParams()
    return MissionContext(
        clock=robot.clock,
        description=robot.description,
        layout=layout or getattr(robot, "layout", None) or Layout(),
        params=params,
        gains=_gains(params),
    )


class Harness:
    """Runs one node (or a whole tree) through the executive's tick on a :class:`FakeRobot`.

    Args:
        node: YAML of one node (``"align_y"``, ``"align_y: {tolerance_px: 3}"``, a sequence...),
            a behaviour or tree you built with :func:`context`, or a factory ``ctx -> behaviour``.
        robot: the robot (default: a new :class:`FakeRobot` on ``layout``).
        layout, params: the mission's layout and parameters (default: ``MissionParams()``, the
            PID with the packaged thesis gains).
        perception: default :class:`FakePerception` of the robot.
        subtrees: YAML text of a ``subtrees:`` block body, if the node uses any.
        dt: time between ticks (s); default the mission's tick period.
    """

    def __init__(
        self,
        node: NodeSource,
        *,
        robot: Any = None,
        layout: Layout | None = None,
        params: MissionParams | None = None,
        perception: Any = None,
        subtrees: str = "",
        dt: float | None = None,
        log: Any = None,
    ):
        from gh_bt.executive import Executive

        layout = layout or (robot.layout if isinstance(robot, FakeRobot) else Layout())
        self.robot = robot if robot is not None else FakeRobot(layout)
        params = params or MissionParams()
        self.mission = _mission_for(
            node if isinstance(node, str) else "wait", layout, params, subtrees
        )
        ctx = context(self.robot, layout, params)
        if isinstance(node, py_trees.behaviour.Behaviour):
            tree = node
            # built with context(robot): the executive shares that context (and its blackboard)
            ctx = next((n.ctx for n in node.iterate() if hasattr(n, "ctx")), ctx)
        else:
            tree = None if isinstance(node, str) else node(ctx)
        self.ctx = ctx
        self.perception = perception if perception is not None else FakePerception(self.robot)
        self.executive = Executive(
            self.mission, self.robot, perception=self.perception, tree=tree, ctx=ctx, log=log
        )
        self.dt = dt if dt is not None else self.mission.tick_period_s
        self.trace: list[Status] = []

    @property
    def root(self) -> py_trees.behaviour.Behaviour:
        return self.executive.root

    def tick(self, n: int = 1, until: Status | None = None) -> list[Status]:
        """Tick up to ``n`` times (advancing the clock ``dt`` after each); stop early when the
        root reaches ``until`` (or any of SUCCESS/FAILURE if ``until`` is ``"done"``).
        Returns the statuses of this call's ticks."""

        out: list[Status] = []
        for _ in range(n):
            status = self.executive.step()
            out.append(status)
            self.robot.clock.sleep_until(self.robot.clock.now() + self.dt)
            if until is not None and (
                status == until or (until == "done" and status in (Status.SUCCESS, Status.FAILURE))
            ):
                break
        self.trace.extend(out)
        return out

    def halt(self) -> None:
        """Halt the tree the way a higher-priority branch or the executive's shutdown does, and
        send the robot the zero command the executive sends when nothing runs."""

        self.root.stop(Status.INVALID)
        self.robot.command(ZERO_VELOCITY)


def _gains(params: MissionParams) -> Any:
    if params.controller != "pid":
        return None
    from gh_bt.control.laws import load_gains

    return load_gains(params.gains)


def _mission_for(node: str, layout: Layout, params: MissionParams, subtrees: str) -> Mission:
    import dataclasses

    text = "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\n"
    if subtrees:
        text += "subtrees:\n" + "\n".join("  " + line for line in subtrees.splitlines()) + "\n"
    text += "tree:\n" + "\n".join("  " + line for line in node.splitlines()) + "\n"
    mission = loads_mission(text, "<test node>")
    return dataclasses.replace(mission, layout=layout, params=params)


def tick(
    node: NodeSource,
    n: int = 1,
    *,
    robot: Any = None,
    until: Status | str | None = None,
    **kwargs: Any,
) -> list[Status]:
    """Build ``node`` on a fake robot and tick it up to ``n`` times; returns the status trace.

    ``kwargs`` go to :class:`Harness` (``layout``, ``params``, ``perception``, ``dt``, ...).
    """

    return Harness(node, robot=robot, **kwargs).tick(n, until)  # type: ignore[arg-type]
