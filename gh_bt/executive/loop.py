"""The executive: ticks a mission tree on the robot's clock, with the safety governor in the loop.

One tick (:meth:`Executive.step`), the way the thesis's ROS 2 graph flows (Fig. 2-21): read the
sensors and publish them on the blackboard (a reading older than the governor's limit as None);
answer the correction request (:mod:`gh_bt.executive.corrector`); zero ``/velocity_command`` and
tick the tree once; apply a wheel-set request; pass the command through the
:class:`~gh_bt.executive.governor.Governor` to the robot; hand the
:class:`~gh_bt.executive.observer.Tick` and the tick's mission events to the observers (the rail
records, the JSON log, the truth observer, live views).

:meth:`Executive.run` repeats that at ``tick_rate_hz`` on ``robot.clock`` (the simulator's clock
advances the world when slept on; the hardware's is the wall) until the tree succeeds or fails,
the mission's time limit passes, an e-stop is raised, or anything raises; every way out ends with
the tree halted and ``robot.stop()``. It returns a :class:`~gh_bt.executive.record.RunSummary`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import py_trees
from py_trees.common import Access, Status

from gh_bt.behaviours.base import (
    BLACKBOARD_KEYS,
    CAMERA_INFO,
    CORRECTION_REQUEST,
    CORRECTION_RESULT,
    DEPTH_IMAGE,
    FRONT_RANGE,
    ON_RAIL,
    VELOCITY_COMMAND,
    WHEEL_SET,
    WHEEL_SET_REQUEST,
    MissionContext,
)
from gh_bt.behaviours.events import RailDone, RailFailed, RailStarted
from gh_bt.errors import GhBtError
from gh_bt.executive.corrector import Corrector, Perception
from gh_bt.executive.governor import Governor, GovernorLimits, stale_inputs
from gh_bt.executive.log import LogObserver
from gh_bt.executive.observer import StatusTracker, Tick, TickObserver, WheelChange
from gh_bt.executive.record import RailBook, RunSummary, run_metadata, summarize
from gh_bt.jit import is_interrupt
from gh_bt.messages import ZERO_VELOCITY, BodyVelocity
from gh_bt.robot import Robot
from gh_bt.trees.mission import Mission
from gh_bt.trees.nodes import ForEachRail, failure_reason

__all__ = ["Executive", "run_mission"]

log = logging.getLogger(__name__)


class Executive:
    """Ticks one mission tree on one robot (see the module docstring).

    Args:
        mission: the validated mission.
        robot: anything implementing :class:`gh_bt.robot.Robot`.
        perception: object with ``measure(frame, want)``; default
            ``RailPerception(robot.camera, geometry=mission.layout.rail_geometry)``.
        log: JSON-lines target (path or text stream), or None.
        governor_limits: sensor ages and the rail-end margin for the governor.
        on_tick: called after every tick with the executive (live views, progress lines).
        observers: :class:`~gh_bt.executive.observer.TickObserver` s, called in order after
            the rail records and before the log.
        tree, ctx: run a tree built elsewhere (gh_bt.testing) instead of the mission's.
        run_info: what the caller knows of the run (``condition``, ``seed``, ``world``) for the
            summary and the log (:func:`~gh_bt.executive.record.run_metadata`).
    """

    def __init__(
        self,
        mission: Mission,
        robot: Robot,
        *,
        perception: Perception | None = None,
        log: str | Path | IO[str] | None = None,
        governor_limits: GovernorLimits | None = None,
        on_tick: Callable[[Executive], None] | None = None,
        observers: Sequence[TickObserver] = (),
        tree: py_trees.behaviour.Behaviour | None = None,
        ctx: MissionContext | None = None,
        run_info: dict[str, Any] | None = None,
    ):
        self.mission = mission
        #: what is run (the summary's and the log's condition, seed, world, ...: run_metadata)
        self.run_info = run_metadata(mission, **(run_info or {}))
        self.robot = robot
        self.clock = robot.clock
        if perception is None:
            from gh_bt.perception.rail_perception import RailPerception

            perception = RailPerception(robot.camera, geometry=mission.layout.rail_geometry)
        self.perception = perception
        self.corrector = Corrector(perception, robot.camera)
        self.governor = Governor(
            robot.description, governor_limits, rail_length_m=mission.layout.rail_length_m
        )
        self.ctx = ctx or mission.context(self.clock, robot.description)
        # the run's keys, in the context's namespace (other runs do not see them; see close())
        self.bb = self.ctx.board(None, "executive")
        for key in BLACKBOARD_KEYS:
            self.bb.register_key(key, access=Access.WRITE)
        for key in (CORRECTION_REQUEST, WHEEL_SET_REQUEST, CORRECTION_RESULT, DEPTH_IMAGE):
            self.bb.set(key, None)
        self.bb.set(CAMERA_INFO, robot.camera)
        self.root = tree if tree is not None else mission.build(self.ctx)
        self.nodes = list(self.root.iterate())
        self._statuses = StatusTracker(self.nodes)
        self.book = RailBook(mission.layout.rails)
        self.observers: list[TickObserver] = [self.book, *observers]
        if log is not None:
            self.observers.append(LogObserver(log))
        self.on_tick = on_tick
        self.ticks = 0
        #: non-zero commands sent while a sensor the running actions need was stale (an audit
        #: of the governor from the data stamps; must stay 0)
        self.unsafe_commands = 0
        self.last_command = ZERO_VELOCITY
        self.last_reasons: tuple[str, ...] = ()
        self._stop_reason: str | None = None
        self.start_time = self.clock.now()
        # a tree without for_each_rail drives one rail: the executive keeps its record
        self._implicit_rail = not any(isinstance(n, ForEachRail) for n in self.nodes)

    @property
    def rails(self) -> list[Any]:  # the RailRecord of every rail of the layout
        return self.book.rails

    @property
    def current_rail(self) -> int | None:  # the rail being driven (0-based), None before
        return self.book.current_rail

    @property
    def rejected_frames(self) -> dict[str, int]:  # depth frames not used, by kind
        return self.corrector.frames.rejected

    @property
    def corrections(self) -> int:  # correction results computed so far
        return self.corrector.corrections

    # -- control ---------------------------------------------------------------------------
    def estop(self, reason: str = "e-stop") -> None:
        """Stop at once (the governor zeroes every command) and end the run after this tick."""

        self.governor.estop(reason)
        self._stop_reason = reason
        try:
            self.robot.stop()
        except Exception:  # stop() must never raise, but an e-stop must not fail either
            log.exception("robot.stop() raised during an e-stop")

    # -- one tick --------------------------------------------------------------------------
    def step(self) -> Status:
        """One tick: sensors, requested perception, tree, governor, robot. Returns the root status."""

        now = self.clock.now()
        bb = self.bb
        request = bb.get(CORRECTION_REQUEST)
        rate_hz = self.ctx.frame_rate_hz(self.mission.params.perception_rate_hz)
        snap = self.robot.read(depth=self.corrector.wants_frame(request, now, rate_hz))
        # stale data is no data: behaviours see None once a reading is older than the
        # governor's limit (a LiDAR that stopped answering must not look like a stuck range)
        lim = self.governor.limits
        fresh_rail = lim.is_fresh("on_rail", now - snap.on_rail_stamp)
        fresh_range = lim.is_fresh("front_range", now - snap.front_range_stamp)
        bb.set(ON_RAIL, snap.on_rail if fresh_rail else None)
        bb.set(FRONT_RANGE, snap.front_range_m if fresh_range else None)
        bb.set(WHEEL_SET, snap.wheel_set)
        answer = self.corrector.answer(request, snap.depth, now)
        if answer.frame is not None:
            bb.set(DEPTH_IMAGE, answer.frame)
        if answer.result is not None:
            bb.set(CORRECTION_RESULT, answer.result)
            edge = answer.result.measurement.boundary_distance_m
            if edge is not None:
                self.governor.observe_edge(edge, answer.result.measurement.stamp, snap.wheel_set)
        depth_stamp = self.corrector.depth_stamp
        bb.set(VELOCITY_COMMAND, ZERO_VELOCITY)
        self.root.tick_once()
        self.ticks += 1
        status = self.root.status
        wheels = self._apply_wheel_request(snap.wheel_set)
        command = bb.get(VELOCITY_COMMAND)
        needs = self.ctx.needs()
        decision = self.governor.filter(
            command,
            snap,
            needs=needs,
            depth_stamp=depth_stamp,
            tree_failed=status == Status.FAILURE,
            now=now,
        )
        sent, reasons = decision.command, decision.reasons
        stale = stale_inputs(snap, needs, depth_stamp, now, lim)
        if stale and not sent.is_zero:
            self.unsafe_commands += 1
            log.error("unsafe command %s sent on stale %s", sent, ", ".join(s[0] for s in stale))
        try:
            self.robot.command(sent)
        except GhBtError as exc:  # the robot disagrees with the mission about its state
            self.estop(f"the robot refused a command: {exc}")
            sent, reasons = ZERO_VELOCITY, (*reasons, f"robot refused the command: {exc}")
            self.governor.counts["robot refused the command"] += 1
        self.last_command = sent
        self.last_reasons = reasons
        tick = Tick(
            t=now,
            snapshot=snap,
            frame_rejected=answer.rejected,
            correction=None if answer.result is None else (request, answer.result.measurement),
            wheels=wheels,
            status_changes=self._statuses.changes(),
            requested=command if isinstance(command, BodyVelocity) else None,
            sent=sent,
            reasons=reasons,
        )
        for obs in self.observers:
            obs.on_tick(self, tick)
        self._hand_out_events()
        if self.on_tick is not None:
            self.on_tick(self)
        return status

    def _apply_wheel_request(self, current: Any) -> WheelChange | None:
        """Pass a wheel-set request from the tree to the robot (a robot that still rolls
        refuses; ``set_wheels`` keeps asking each tick)."""

        wanted = self.bb.get(WHEEL_SET_REQUEST)
        if wanted is None or wanted is current:
            return None
        try:
            self.robot.set_wheel_set(wanted)
            outcome = "done"
        except GhBtError as exc:
            outcome = f"refused: {exc}"
        return WheelChange(current, wanted, outcome)

    def _hand_out_events(self) -> None:
        events = self.ctx.events
        for ev in events:
            for obs in self.observers:
                obs.on_event(self, ev)
        events.clear()

    # -- the loop --------------------------------------------------------------------------
    def run(self, time_limit_s: float | None = None) -> RunSummary:
        """Tick until the tree ends; always halts the tree and stops the robot at the end."""

        limit = self.mission.params.time_limit_s if time_limit_s is None else time_limit_s
        period = self.mission.tick_period_s
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        t0 = self.start_time = self.clock.now()
        status_text, reason = "failure", ""
        for obs in self.observers:
            obs.on_start(self)
        if self._implicit_rail:
            self.ctx.emit(RailStarted(rail=0))
        try:
            next_t = t0
            while True:
                status = self.step()
                if status == Status.SUCCESS:
                    status_text, reason = "success", "all done"
                    break
                if status == Status.FAILURE:
                    status_text, reason = "failure", failure_reason(self.root)
                    break
                if self._stop_reason is not None:
                    status_text, reason = "stopped", self._stop_reason
                    break
                if self.clock.now() - t0 > limit:
                    status_text, reason = "stopped", f"time limit {limit:g} s reached"
                    break
                next_t = max(next_t + period, self.clock.now())
                self.clock.sleep_until(next_t)
        except (KeyboardInterrupt, Exception) as exc:  # the robot stopped and a summary
            if is_interrupt(exc):  # Ctrl-C, also during a compiled loop's call (gh_bt.jit)
                status_text, reason = "stopped", "interrupted"
            else:
                log.exception("the executive stopped on an exception")
                status_text, reason = "error", f"{type(exc).__name__}: {exc}"
        finally:
            if self._implicit_rail:
                done = status_text == "success"
                self.ctx.emit(RailDone(rail=0) if done else RailFailed(rail=0, reason=reason))
            self._shutdown()
            if status_text == "stopped" and reason == "interrupted":
                self.book.interrupted()
        summary = summarize(self, status_text, reason, self.clock.now() - t0)
        summary.wall_time_s = time.perf_counter() - wall0
        summary.cpu_time_s = time.process_time() - cpu0
        for obs in self.observers:
            obs.on_end(self, summary)
        self.close()
        return summary

    def close(self) -> None:
        """Take the run's keys off the blackboard (:meth:`run` does it; no tick after it)."""

        self.ctx.release(self.nodes, self.bb)

    def _shutdown(self) -> None:
        try:
            if self.root.status == Status.RUNNING:
                self.root.stop(Status.INVALID)
        except Exception:
            log.exception("halting the tree raised")
        try:
            self.robot.stop()
        except Exception:
            log.exception("robot.stop() raised")
        self.last_command = ZERO_VELOCITY
        self._hand_out_events()


def run_mission(
    mission: Mission,
    robot: Robot,
    *,
    perception: Perception | None = None,
    log: str | Path | IO[str] | None = None,
    governor_limits: GovernorLimits | None = None,
    on_tick: Callable[[Executive], None] | None = None,
    observers: Sequence[TickObserver] = (),
    time_limit_s: float | None = None,
) -> RunSummary:
    """Run ``mission`` on ``robot`` to the end and return the summary (the Python API).

    Never raises for a fault during the run: an exception ends the run with status ``error`` and
    the robot stopped. Bad missions are refused earlier, by :func:`gh_bt.trees.load_mission`.
    """

    ex = Executive(
        mission,
        robot,
        perception=perception,
        log=log,
        governor_limits=governor_limits,
        on_tick=on_tick,
        observers=observers,
    )
    return ex.run(time_limit_s)
