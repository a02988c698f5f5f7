"""Watches a mission run tick by tick and records ground truth at the moments the thesis measures.

:class:`RunTruth` (at the end of this module) adds the simulator's truth to a run's rail records
and summary, for every run in the simulator.

:class:`TruthObserver` is an ``on_tick`` callback for :class:`gh_bt.executive.Executive`. After
every tick it looks at the status of the correction and rail-entry behaviours; on a status change
it reads the robot's *true* pose (simulator only) and turns it into the measures of
:mod:`gh_bt.evaluation.metrics` with :func:`gh_bt.sim.truth.ground_truth`:

==========================  =============================  ========================================
behaviour                   status change                  recorded (rail k = the current rail)
==========================  =============================  ========================================
``align_y``                 starts (first time on rail k)  ``y_start_mm``
``enter_rail``              starts                         one entry attempt
``enter_rail``              SUCCESS                        entry time (and entered, no simulator)
``escape_rail``             SUCCESS                        escape time (a rail change starts)
``approach_edge``           SUCCESS                        ``x_error_mm`` = truth - target
``align_yaw``               starts (first time after the   ``yaw_before_deg``
                            X-correction of rail k)
``align_yaw``               SUCCESS (after that start)     ``yaw_after_deg``
==========================  =============================  ========================================

``y_entry_mm`` is taken at the moment the rail is entered: when the simulator reports the
physical entry (its ``rail_entry`` or ``derailment`` event: the front rail wheels reaching the
pipe ends, with the true lateral error then), converted to this project's sign (the rail
centreline's offset in the robot frame, +left). Without simulator events (a fake robot) it is the
true offset when ``enter_rail`` succeeds. Likewise a rail counts as *entered* when the
simulator reports a ``rail_entry`` on it (a ``derailment`` is a failed entry); without simulator
events, when ``enter_rail`` succeeds. Entry *attempts* are the starts of ``enter_rail``.

The entry and escape times give the trial's rail-change time
(:func:`gh_bt.evaluation.metrics.rail_change_time`); :attr:`TruthObserver.t_start` is the time of
the first tick.

Rail-end contacts and derailments come from the simulator's own bookkeeping when it keeps any
(``truth.summary()`` keys ``rail_end_contacts`` / ``derailments``); otherwise they are counted
here from geometry: the robot's front reaching the end wall, and, on the inner wheels, the rail
centreline more than a pipe radius away from the robot's.

The observer only reads; it never commands the robot.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

from py_trees.common import Status

from gh_bt.behaviours.corrections.align_y import AlignY
from gh_bt.behaviours.corrections.align_yaw import AlignYaw
from gh_bt.behaviours.corrections.approach_edge import ApproachEdge
from gh_bt.behaviours.events import AlignedX, RailEntered
from gh_bt.behaviours.rail import EnterRail, EscapeRail
from gh_bt.evaluation.metrics import RailSample
from gh_bt.executive.observer import TickObserver
from gh_bt.messages import WheelSet
from gh_bt.sim.pose import Pose2D
from gh_bt.sim.truth import ground_truth
from gh_bt.sim.world import World

log = logging.getLogger(__name__)

_WATCHED = (AlignY, AlignYaw, ApproachEdge, EnterRail, EscapeRail)


class TruthObserver:
    """Records ground truth per rail during a run (see the module docstring).

    Args:
        world: the simulated greenhouse (rail positions, aisle edge, end wall).
        truth: the robot's ground truth: ``pose`` (a :class:`Pose2D`, read every tick) and,
            when the simulator keeps them, ``events`` (its :class:`~gh_bt.sim.robot.SimEvent`
            list) and ``on_rail`` (carried by the rail).
        robot_length_m, robot_width_m: body size (m), for the rail-end contact check.
        path_every_s: keep the true pose this often (s, robot clock) in :attr:`path`; 0 = never.
        wheel_set: returns the wheel set in use now (default: read from the executive's
            blackboard each tick).
    """

    def __init__(
        self,
        world: World,
        truth: Any,
        *,
        robot_length_m: float,
        robot_width_m: float,
        path_every_s: float = 0.0,
        wheel_set: Callable[[], WheelSet | None] | None = None,
    ):
        self.world = world
        self.truth = truth
        self._events_seen = 0
        self.half_length = robot_length_m / 2.0
        self.half_width = robot_width_m / 2.0
        self.path_every_s = path_every_s
        self.wheel_set = wheel_set
        self.rails: dict[int, RailSample] = {}
        self.path: list[tuple[float, float, float]] = []
        self.derailments = 0
        self.rail_end_contacts = 0
        self._nodes: list[Any] | None = None
        self._last: dict[int, Status] = {}
        self._next_path_t = -math.inf
        self._in_contact = False
        self._derailed = False
        self.t_start: float | None = None

    # -- the on_tick callback -----------------------------------------------------------------

    @classmethod
    def for_robot(cls, robot: Any, *, path_every_s: float = 0.0) -> TruthObserver:
        """The observer of a :class:`~gh_bt.sim.SimRobot`: its world, truth and body size."""

        return cls(
            robot.world,
            robot.truth,
            robot_length_m=robot.description.length_m,
            robot_width_m=robot.description.width_m,
            path_every_s=path_every_s,
        )

    def __call__(self, ex: Any) -> None:
        if self._nodes is None:
            self._nodes = [n for n in ex.nodes if isinstance(n, _WATCHED)]
            self._last = {id(n): Status.INVALID for n in self._nodes}
        now = ex.clock.now()
        if self.t_start is None:
            self.t_start = now
        rail = ex.current_rail if ex.current_rail is not None else 0
        pose = self.truth.pose
        self.read_events()
        for node in self._nodes:
            before, after = self._last[id(node)], node.status
            if after is before:
                continue
            self._last[id(node)] = after
            started = after is Status.RUNNING
            self.on_change(node, started, after is Status.SUCCESS, rail, pose, now)
        wheels = self.wheel_set() if self.wheel_set is not None else _bb_wheels(ex)
        self.check_contacts(pose, rail, wheels)
        if self.path_every_s > 0 and now >= self._next_path_t:
            self._next_path_t = now + self.path_every_s
            self.path.append((round(pose.x, 4), round(pose.y, 4), round(pose.yaw, 5)))

    # -- what is recorded ---------------------------------------------------------------------
    def sample(self, rail: int) -> RailSample:
        if rail not in self.rails:
            self.rails[rail] = RailSample(rail=rail)
        return self.rails[rail]

    def on_change(
        self, node: Any, started: bool, succeeded: bool, rail: int, pose: Pose2D, now: float
    ) -> None:
        """Record what a status change of ``node`` means on rail ``rail`` at true ``pose``."""

        s = self.sample(rail)
        gt = ground_truth(self.world, pose, rail)
        if isinstance(node, AlignY):
            if started and s.y_start_mm is None:
                s.y_start_mm = 1000.0 * gt.lateral_offset_m
        elif isinstance(node, EnterRail):
            if started:
                s.entry_attempts += 1
            elif succeeded:
                if not hasattr(self.truth, "events"):
                    s.y_entry_mm = 1000.0 * gt.lateral_offset_m
                    s.entered = True
                s.entry_t = now
        elif isinstance(node, EscapeRail):
            if succeeded:
                s.escape_t = now
        elif isinstance(node, ApproachEdge):
            if succeeded:
                s.x_error_mm = 1000.0 * (gt.boundary_distance_m - float(node.target_m))
        elif isinstance(node, AlignYaw):
            if started and s.yaw_before_deg is None and s.x_error_mm is not None:
                s.yaw_before_deg = gt.yaw_deg
            elif succeeded and s.yaw_before_deg is not None:
                s.yaw_after_deg = gt.yaw_deg

    def read_events(self) -> None:
        """Take the Y error at entry from the simulator's new entry/derailment events."""

        events = getattr(self.truth, "events", None)
        if events is None:
            return
        for ev in events[self._events_seen :]:
            if ev.kind in ("rail_entry", "derailment"):
                # the simulator gives the robot's offset from the rail (+left); the measure is
                # the rail's offset seen from the robot, along the robot's y axis
                offset = -ev.lateral_error_m / math.cos(ev.yaw_error_rad)
                s = self.sample(ev.rail_index)
                s.y_entry_mm = 1000.0 * offset
                s.entered = s.entered or ev.kind == "rail_entry"
        self._events_seen = len(events)

    def check_contacts(self, pose: Pose2D, rail: int, wheels: WheelSet | None) -> None:
        """Count rail-end contacts and derailments (rising edges) from the true pose."""

        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        w = self.world
        front = max(
            pose.x + c * self.half_length - s * dy for dy in (-self.half_width, self.half_width)
        )
        contact = front >= w.wall_x_m
        if contact and not self._in_contact:
            self.rail_end_contacts += 1
        self._in_contact = contact
        derailed = False
        if wheels is WheelSet.INNER:
            offset = w.rail_centre_y(rail) - pose.y
            derailed = abs(offset) > w.pipe_radius_m
        if derailed and not self._derailed:
            self.derailments += 1
        self._derailed = derailed

    def samples(self) -> list[RailSample]:
        return [self.rails[k] for k in sorted(self.rails)]


def _bb_wheels(ex: Any) -> WheelSet | None:
    from gh_bt.behaviours.base import WHEEL_SET

    try:
        value = ex.bb.get(WHEEL_SET)
    except (KeyError, AttributeError):
        return None
    return value if isinstance(value, WheelSet) else None


class RunTruth(TickObserver):
    """Adds the simulator's ground truth to a run's records (the executive itself knows none).

    * each rail record's ``truth_entry_offset_m``: the true lateral offset at the simulator's
      last rail-entry (or derailment) event, else the offset to that rail at the moment
      ``rail_entered`` is emitted;
    * the summary's ``truth`` (the simulator's own counts: entries, derailments, exits,
      rail-end contacts);
    * with ``path=True``, the summary's ``path``: the true pose (x, y, yaw) after every tick.

    Args:
        truth: the robot's ground truth (``pose``, ``events``, ``relative_to(rail)``,
            ``summary()``), as a :class:`~gh_bt.sim.SimRobot` carries it.
        path: keep the true pose of every tick (for the path plot).
    """

    def __init__(self, truth: Any, *, path: bool = False):
        self.truth = truth
        self.keep_path = path
        self.path: list[tuple[float, float, float]] = []
        #: (rail, true x, true y) where each X-correction stopped
        self.stops: list[tuple[int, float, float]] = []

    @classmethod
    def of(cls, robot: Any, *, path: bool = False) -> list[RunTruth]:
        """The observers to give an executive for ``robot``: one when it carries simulator
        truth, none on hardware."""

        truth = getattr(robot, "truth", None)
        return [] if truth is None else [cls(truth, path=path)]

    def on_tick(self, ex: Any, tick: Any) -> None:
        if self.keep_path:
            pose = self.truth.pose
            self.path.append((float(pose.x), float(pose.y), float(pose.yaw)))

    def on_event(self, ex: Any, event: Any) -> None:
        rail = ex.current_rail
        if isinstance(event, AlignedX) and rail is not None:
            pose = self.truth.pose
            self.stops.append((rail, float(pose.x), float(pose.y)))
        if isinstance(event, RailEntered) and rail is not None:
            offset = self.entry_offset_m(rail)
            if offset is not None:
                ex.rails[rail].truth_entry_offset_m = round(offset, 4)

    def entry_offset_m(self, rail: int) -> float | None:
        """The true lateral offset at the last rail entry (or derailment) event, else the
        offset relative to ``rail`` now."""

        for ev in reversed(getattr(self.truth, "events", ())):
            if ev.kind in ("rail_entry", "derailment"):
                return float(ev.lateral_error_m)
        try:
            return float(self.truth.relative_to(rail).lateral_offset_m)
        except (ValueError, AttributeError):
            return None

    def on_end(self, ex: Any, summary: Any) -> None:
        try:
            summary.truth = dict(self.truth.summary())
        except Exception:  # evaluation extras must never hide the run's own result
            log.exception("reading the simulator's truth summary failed")
        summary.path = self.path
        summary.stops = self.stops
