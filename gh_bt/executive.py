"""The executive: ticks a mission tree on the robot's clock, with the safety governor in the loop.

One tick (:meth:`Executive.step`), the way the thesis's ROS 2 graph flows (Fig. 2-21):

1. read the sensors (``robot.read(depth=...)``: a depth frame only while a correction is
   requested, at most at the running correction's ``frame_rate_hz``, by default
   ``params.perception_rate_hz``) and publish them on the blackboard (``/on_rail``, ``/front_range``, ...);
2. run only the requested perception (``perception.measure(frame, want)``) and publish the
   ``/correction_result``;
3. zero ``/velocity_command`` and tick the tree once;
4. apply a wheel-set request; pass the command through the :class:`~gh_bt.governor.Governor`;
   send it to the robot.

:meth:`Executive.run` repeats that at ``tick_rate_hz`` on ``robot.clock`` (the simulator's clock
advances the world when slept on; the hardware's is the wall) until the tree succeeds or fails,
the mission's time limit passes, an e-stop is raised, or anything raises; every way out ends with
the tree halted and ``robot.stop()``. It returns a :class:`RunSummary`.

The JSON-lines log (``log=``) holds one object per line: ``start``, ``status`` (every status
change of every node), ``correction`` (every result), ``command`` (every tick: requested and sent
velocity), ``governor`` (every intervention with its reasons), ``event`` (rail started, entered,
done, aligned, recovery, ...), ``wheels`` and ``end`` with the summary.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import py_trees
from py_trees.common import Access, Status

from gh_bt.behaviours.base import (
    CAMERA_INFO,
    CORRECTION_REQUEST,
    CORRECTION_RESULT,
    DEPTH_IMAGE,
    FRONT_RANGE,
    ON_RAIL,
    RAIL_INDEX,
    VELOCITY_COMMAND,
    WHEEL_SET,
    WHEEL_SET_REQUEST,
    CorrectionResult,
    MissionContext,
)
from gh_bt.errors import GhBtError
from gh_bt.governor import Governor, GovernorLimits
from gh_bt.messages import ZERO_VELOCITY, BodyVelocity, Correction, DepthFrame, RailMeasurement
from gh_bt.robot import Robot
from gh_bt.trees.mission import Mission
from gh_bt.trees.nodes import ForEachRail, failure_reason

log = logging.getLogger(__name__)


class Perception:
    """What the executive calls for a correction (``gh_bt.perception.RailPerception`` is one)."""

    def measure(self, frame: DepthFrame, want: Correction | None = None) -> RailMeasurement: ...


@dataclass
class RailRecord:
    """What happened on one rail (for the summary).

    Attributes:
        index: 0-based rail index.
        result: "done", "failed" or "not reached"/"running".
        time_s: time from the rail's start to its end (s, executive clock).
        entry_offset_m: lateral offset measured by the last Y-correction before entering (m).
        entry_offset_px: the CXerror it ended with (px).
        entry_yaw_deg: the rail's yaw as the last Yaw-correction before the entry measured it
            (deg, +CCW), when there was one.
        truth_entry_offset_m: simulator only: true lateral offset when the rail was entered.
        recoveries: recovery attempts during this rail.
        reason: why it failed, when it did.
    """

    index: int
    result: str = "not reached"
    time_s: float | None = None
    entry_offset_m: float | None = None
    entry_offset_px: float | None = None
    entry_yaw_deg: float | None = None
    truth_entry_offset_m: float | None = None
    recoveries: int = 0
    reason: str = ""
    _start: float = field(default=0.0, repr=False)


@dataclass
class RunSummary:
    """The end of a run. ``status``: success, failure, stopped (e-stop/interrupt/time limit) or
    error (an exception; ``reason`` holds it).

    ``sim_time_s`` is the robot clock's elapsed time (simulated or wall), ``wall_time_s`` the
    real time the run took; their ratio is the speed-up over real time. ``cpu_time_s`` is the
    process CPU time of the run (on a busy machine wall time grows, CPU time does not).
    """

    mission: str
    status: str
    reason: str
    rails_total: int
    rails_done: int
    sim_time_s: float
    wall_time_s: float
    ticks: int
    controller: str
    rails: list[RailRecord]
    interventions: dict[str, int]
    corrections: int
    truth: dict[str, Any] = field(default_factory=dict)
    unsafe_commands: int = 0
    rejected_frames: dict[str, int] = field(default_factory=dict)
    cpu_time_s: float = 0.0
    path: list[tuple[float, float, float]] = field(default_factory=list, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "success"

    @property
    def speedup(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        rails = []
        for r in self.rails:
            d = asdict(r)
            d.pop("_start", None)
            rails.append(d)
        return {
            "mission": self.mission,
            "status": self.status,
            "reason": self.reason,
            "rails_total": self.rails_total,
            "rails_done": self.rails_done,
            "sim_time_s": round(self.sim_time_s, 3),
            "wall_time_s": round(self.wall_time_s, 3),
            "speedup": round(self.speedup, 1) if math.isfinite(self.speedup) else None,
            "cpu_time_s": round(self.cpu_time_s, 3),
            "ticks": self.ticks,
            "controller": self.controller,
            "corrections": self.corrections,
            "interventions": dict(self.interventions),
            "unsafe_commands": self.unsafe_commands,
            "rejected_frames": dict(self.rejected_frames),
            "rails": rails,
            "truth": self.truth,
        }


class JsonLog:
    """JSON-lines writer (one object per line) to a path or an open text stream."""

    def __init__(self, target: str | Path | IO[str]):
        if isinstance(target, str | Path):
            self._fh: IO[str] = open(target, "w", encoding="utf-8")  # noqa: SIM115
            self._own = True
        else:
            self._fh = target
            self._own = False

    def write(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(record, default=_json_default, separators=(",", ":")) + "\n")

    def close(self) -> None:
        if self._own:
            self._fh.close()
        else:
            self._fh.flush()


def _json_default(value: Any) -> Any:
    if hasattr(value, "value"):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


def _vel(v: BodyVelocity) -> list[float]:
    return [round(v.vx, 4), round(v.vy, 4), round(v.wz, 4)]


def _measurement_dict(m: RailMeasurement) -> dict[str, Any]:
    out = {k: v for k, v in asdict(m).items() if v is not None and v != ""}
    for k, v in out.items():
        if isinstance(v, float):
            out[k] = round(v, 4)
    return out


class Executive:
    """Ticks one mission tree on one robot (see the module docstring).

    Args:
        mission: the validated mission.
        robot: anything implementing :class:`gh_bt.robot.Robot`.
        perception: object with ``measure(frame, want)``; default
            ``gh_bt.perception.RailPerception(robot.camera)``.
        log: JSON-lines target (path or text stream), or None.
        governor_limits: sensor ages and the rail-end margin for the governor.
        on_tick: called after every tick with the executive (live views, progress lines).
        record_path: keep the robot's true pose per tick for plots (simulator only).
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
        record_path: bool = False,
        tree: py_trees.behaviour.Behaviour | None = None,
        ctx: MissionContext | None = None,
    ):
        """``tree``/``ctx``: run a tree built elsewhere (gh_bt.testing) instead of the mission's."""

        self.mission = mission
        self.robot = robot
        self.clock = robot.clock
        if perception is None:
            from gh_bt.perception.rail_perception import RailPerception

            perception = RailPerception(robot.camera)
        self.perception = perception
        # pixel checks guard the image pipeline; a perception that does not read the pixels
        # (gh_bt.testing's stand-in frames) says so with reads_pixels = False
        self._check_frames = bool(
            getattr(
                perception,
                "reads_pixels",
                type(perception).__module__.startswith("gh_bt.perception"),
            )
        )
        self.governor = Governor(
            robot.description, governor_limits, rail_length_m=mission.layout.rail_length_m
        )
        self.ctx = ctx or MissionContext(
            clock=self.clock,
            description=robot.description,
            layout=mission.layout,
            params=mission.params,
            gains=_gains_for(mission),
        )
        py_trees.blackboard.Blackboard.clear()
        self.bb = py_trees.blackboard.Client(name="executive")
        for key in (
            ON_RAIL,
            FRONT_RANGE,
            CAMERA_INFO,
            DEPTH_IMAGE,
            CORRECTION_RESULT,
            WHEEL_SET,
            VELOCITY_COMMAND,
            RAIL_INDEX,
        ):
            self.bb.register_key(key, access=Access.WRITE)
        for key in (CORRECTION_REQUEST, WHEEL_SET_REQUEST):
            self.bb.register_key(key, access=Access.WRITE)
        self.bb.set(CORRECTION_REQUEST, None)
        self.bb.set(WHEEL_SET_REQUEST, None)
        self.bb.set(CORRECTION_RESULT, None)
        self.bb.set(CAMERA_INFO, robot.camera)
        self.bb.set(DEPTH_IMAGE, None)
        self.root = tree if tree is not None else mission.build(self.ctx)
        self.nodes = list(self.root.iterate())
        self._last_status = {id(n): Status.INVALID for n in self.nodes}
        self.log = JsonLog(log) if log is not None else None
        self.on_tick = on_tick
        self.record_path = record_path
        self.path: list[tuple[float, float, float]] = []
        self.ticks = 0
        self.corrections = 0
        self._seq = 0
        self._last_frame: tuple[int, float] | None = None
        self._last_pixels: np.ndarray | None = None
        #: non-zero commands sent while a sensor the running actions need was stale (an audit
        #: of the governor from the data stamps; must stay 0)
        self.unsafe_commands = 0
        #: depth frames not used: identical pixels to the previous one (frozen camera), wrong
        #: size or type
        self.rejected_frames: dict[str, int] = {}
        self._depth_stamp: float | None = None
        self._last_depth_t = -math.inf
        self.last_command = ZERO_VELOCITY
        self.last_reasons: tuple[str, ...] = ()
        self.rails = [RailRecord(i) for i in range(mission.layout.rails)]
        self.current_rail: int | None = None
        self._stop_reason: str | None = None
        self._last_entry: dict[str, Any] = {}
        self._last_yaw: float | None = None
        self.start_time = self.clock.now()
        # a tree without for_each_rail drives one rail: the executive keeps its record
        self._implicit_rail = not any(isinstance(n, ForEachRail) for n in self.nodes)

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
        period = 1.0 / self.ctx.frame_rate_hz(self.mission.params.perception_rate_hz)
        want_depth = request is not None and now - self._last_depth_t >= period - 1e-9
        if want_depth:
            self._last_depth_t = now
        snap = self.robot.read(depth=want_depth)
        # stale data is no data: behaviours see None once a reading is older than the
        # governor's limit (a LiDAR that stopped answering must not look like a stuck range)
        lim = self.governor.limits
        fresh_rail = now - snap.on_rail_stamp <= lim.on_rail_max_age_s + 1e-9
        fresh_range = now - snap.front_range_stamp <= lim.front_range_max_age_s + 1e-9
        bb.set(ON_RAIL, snap.on_rail if fresh_rail else None)
        bb.set(FRONT_RANGE, snap.front_range_m if fresh_range else None)
        bb.set(WHEEL_SET, snap.wheel_set)
        frame = self._usable_frame(snap.depth, now) if request is not None else None
        if frame is not None:
            key = (frame.seq, frame.stamp)
            bb.set(DEPTH_IMAGE, frame)
            if key != self._last_frame:
                self._last_frame = key
                m = self.perception.measure(frame, request)
                self._seq += 1
                self.corrections += 1
                bb.set(CORRECTION_RESULT, CorrectionResult(request, m, self._seq, now))
                self._depth_stamp = m.stamp
                if self.log:
                    self.log.write(
                        {
                            "t": round(now, 4),
                            "type": "correction",
                            "want": request.value,
                            **_measurement_dict(m),
                        }
                    )
        elif request is None:
            self._depth_stamp = None
        bb.set(VELOCITY_COMMAND, ZERO_VELOCITY)
        self.root.tick_once()
        self.ticks += 1
        status = self.root.status

        wanted = bb.get(WHEEL_SET_REQUEST)
        if wanted is not None and wanted is not snap.wheel_set:
            try:
                self.robot.set_wheel_set(wanted)
                outcome = "done"
            except GhBtError as exc:  # e.g. still rolling: set_wheels keeps asking each tick
                outcome = f"refused: {exc}"
            if self.log:
                self.log.write(
                    {
                        "t": round(now, 4),
                        "type": "wheels",
                        "from": snap.wheel_set.value,
                        "to": wanted.value,
                        "outcome": outcome,
                    }
                )
        command = bb.get(VELOCITY_COMMAND)
        needs = self.ctx.needs()
        decision = self.governor.filter(
            command,
            snap,
            needs=needs,
            depth_stamp=self._depth_stamp,
            tree_failed=status == Status.FAILURE,
            now=now,
        )
        sent, reasons = decision.command, decision.reasons
        stale = stale_inputs(snap, needs, self._depth_stamp, now, self.governor.limits)
        if stale and not sent.is_zero:
            self.unsafe_commands += 1
            log.error("unsafe command %s sent on stale %s", sent, ", ".join(stale))
        try:
            self.robot.command(sent)
        except GhBtError as exc:  # the robot disagrees with the mission about its state
            self.estop(f"the robot refused a command: {exc}")
            sent, reasons = ZERO_VELOCITY, (*reasons, f"robot refused the command: {exc}")
            self.governor.counts["robot refused the command"] += 1
        self.last_command = sent
        self.last_reasons = reasons
        self._after_tick(now, command, sent, reasons)
        return status

    def _usable_frame(self, frame: DepthFrame | None, now: float) -> DepthFrame | None:
        """The frame if perception may use it: the camera's size, uint16, and not a repeat of
        the previous frame's pixels under a new stamp (a frozen camera: real depth frames are
        never bit-identical, sensor noise sees to that). Rejections are counted and logged."""

        if frame is None or not self._check_frames:
            return frame
        cam = self.robot.camera
        depth = frame.depth
        why = None
        if not isinstance(depth, np.ndarray) or depth.dtype != np.uint16:
            why = "not a uint16 depth image"
        elif depth.shape != (cam.height, cam.width):
            why = f"size {depth.shape[::-1]} is not the camera's ({cam.width}, {cam.height})"
        elif (frame.seq, frame.stamp) != self._last_frame:
            last = self._last_pixels
            if last is not None and last is not depth and np.array_equal(last, depth):
                why = "frozen: same pixels as the previous frame"
            elif last is depth and self._last_frame is not None:
                why = "frozen: the previous frame again under a new stamp"
            self._last_pixels = depth
        if why is None:
            return frame
        kind = why.split(":")[0]
        self.rejected_frames[kind] = self.rejected_frames.get(kind, 0) + 1
        if self.log:
            self.log.write({"t": round(now, 4), "type": "frame_rejected", "reason": why})
        return None

    def _after_tick(
        self, now: float, requested: Any, sent: BodyVelocity, reasons: tuple[str, ...]
    ) -> None:
        t = round(now, 4)
        lg = self.log
        for node in self.nodes:
            s = node.status
            if self._last_status[id(node)] is not s:
                self._last_status[id(node)] = s
                if lg:
                    lg.write(
                        {
                            "t": t,
                            "type": "status",
                            "node": node.name,
                            "status": s.value,
                            "message": node.feedback_message,
                        }
                    )
        if lg:
            lg.write(
                {
                    "t": t,
                    "type": "command",
                    "requested": _vel(requested) if isinstance(requested, BodyVelocity) else None,
                    "sent": _vel(sent),
                }
            )
            if reasons:
                lg.write({"t": t, "type": "governor", "reasons": list(reasons)})
        if self.ctx.events:
            for ev in self.ctx.events:
                self._on_event(ev)
                if lg:
                    lg.write({"type": "event", **ev})
            self.ctx.events.clear()
        if self.record_path:
            truth_pose = _true_pose(self.robot)
            if truth_pose is not None:
                self.path.append(truth_pose)
        if self.on_tick is not None:
            self.on_tick(self)

    def _on_event(self, ev: dict[str, Any]) -> None:
        kind = ev["event"]
        rail = ev.get("rail")
        if kind == "rail_started" and rail is not None and rail < len(self.rails):
            self.current_rail = rail
            rec = self.rails[rail]
            rec.result, rec._start = "running", ev["t"]
        elif kind in ("rail_done", "rail_failed") and rail is not None and rail < len(self.rails):
            rec = self.rails[rail]
            rec.result = "done" if kind == "rail_done" else "failed"
            rec.time_s = round(ev["t"] - rec._start, 3)
            rec.reason = ev.get("reason", "")
        elif kind == "aligned_y":
            self._last_entry = ev
        elif kind == "aligned_yaw":
            self._last_yaw = ev.get("yaw_deg")
        elif kind == "rail_entered" and self.current_rail is not None:
            rec = self.rails[self.current_rail]
            rec.entry_offset_m = self._last_entry.get("lateral_offset_m")
            rec.entry_offset_px = self._last_entry.get("error")
            rec.entry_yaw_deg = self._last_yaw
            truth = _true_offset(self.robot, self.current_rail)
            if truth is not None:
                rec.truth_entry_offset_m = round(truth, 4)
        elif kind == "recovery" and self.current_rail is not None:
            self.rails[self.current_rail].recoveries += 1

    # -- the loop --------------------------------------------------------------------------
    def run(self, time_limit_s: float | None = None) -> RunSummary:
        """Tick until the tree ends; always halts the tree and stops the robot at the end."""

        limit = self.mission.params.time_limit_s if time_limit_s is None else time_limit_s
        period = self.mission.tick_period_s
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        t0 = self.start_time = self.clock.now()
        status_text, reason = "failure", ""
        if self.log:
            self.log.write(
                {
                    "t": round(t0, 4),
                    "type": "start",
                    "mission": self.mission.name,
                    "layout": asdict(self.mission.layout),
                    "params": self.mission.params.as_dict(),
                }
            )
        if self._implicit_rail:
            self.ctx.emit("rail_started", rail=0)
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
        except KeyboardInterrupt:
            status_text, reason = "stopped", "interrupted"
        except Exception as exc:  # any fault ends with the robot stopped and a summary
            log.exception("the executive stopped on an exception")
            status_text, reason = "error", f"{type(exc).__name__}: {exc}"
        finally:
            if self._implicit_rail:
                if status_text == "success":
                    self.ctx.emit("rail_done", rail=0)
                else:
                    self.ctx.emit("rail_failed", rail=0, reason=reason)
            self._shutdown()
        summary = self._summary(
            status_text, reason, self.clock.now() - t0, time.perf_counter() - wall0
        )
        summary.cpu_time_s = time.process_time() - cpu0
        if self.log:
            self.log.write({"t": round(self.clock.now(), 4), "type": "end", **summary.to_dict()})
            self.log.close()
        return summary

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
        for ev in self.ctx.events:
            self._on_event(ev)
            if self.log:
                self.log.write({"type": "event", **ev})
        self.ctx.events.clear()

    def _summary(self, status: str, reason: str, sim_s: float, wall_s: float) -> RunSummary:
        done = sum(1 for r in self.rails if r.result == "done")
        return RunSummary(
            mission=self.mission.name,
            status=status,
            reason=reason,
            rails_total=self.mission.layout.rails,
            rails_done=done,
            sim_time_s=sim_s,
            wall_time_s=wall_s,
            ticks=self.ticks,
            controller=self.mission.params.controller,
            rails=self.rails,
            interventions=dict(self.governor.counts),
            corrections=self.corrections,
            truth=_truth_summary(self.robot),
            unsafe_commands=self.unsafe_commands,
            rejected_frames=dict(self.rejected_frames),
            path=self.path,
        )


def stale_inputs(
    snap: Any, needs: frozenset[str], depth_stamp: float | None, now: float, limits: GovernorLimits
) -> list[str]:
    """The sensors in ``needs`` whose data is older than its limit at ``now`` (or missing):
    the executive's audit of every command sent, independent of the governor's own checks."""

    out = []
    if "on_rail" in needs and (
        snap.on_rail is None or now - snap.on_rail_stamp > limits.on_rail_max_age_s + 1e-9
    ):
        out.append("on_rail")
    if (
        "front_range" in needs
        and now - snap.front_range_stamp > limits.front_range_max_age_s + 1e-9
    ):
        out.append("front_range")
    if "depth" in needs and (
        depth_stamp is None or now - depth_stamp > limits.depth_max_age_s + 1e-9
    ):
        out.append("depth")
    return out


def _gains_for(mission: Mission) -> Any:
    uses_pid = mission.params.controller == "pid" or any(
        n.options.get("controller") == "pid" for n in mission.tree.iterate()
    )
    if not uses_pid:
        return None
    from gh_bt.behaviours.laws import load_gains

    return load_gains(mission.params.gains, mission.source)


def _true_pose(robot: Any) -> tuple[float, float, float] | None:
    """The simulator's true pose (x, y, yaw), for plots; None on hardware."""

    truth = getattr(robot, "truth", None)
    pose = getattr(truth, "pose", None)
    if pose is None:
        return None
    return (float(pose.x), float(pose.y), float(pose.yaw))


def _true_offset(robot: Any, rail: int) -> float | None:
    """Simulator only: the true lateral offset at the last rail entry (or derailment) event,
    else the offset relative to ``rail`` now; None on hardware."""

    truth = getattr(robot, "truth", None)
    if truth is None:
        return None
    for ev in reversed(getattr(truth, "events", ())):
        if getattr(ev, "kind", "") in ("rail_entry", "derailment"):
            return float(ev.lateral_error_m)
    fn = getattr(truth, "relative_to", None)
    if fn is None:
        return None
    try:
        return float(fn(rail).lateral_offset_m)
    except (ValueError, AttributeError):
        return None


def _truth_summary(robot: Any) -> dict[str, Any]:
    truth = getattr(robot, "truth", None)
    fn = getattr(truth, "summary", None)
    if fn is None:
        return {}
    try:
        return dict(fn())
    except Exception:  # evaluation extras must never hide the run's own result
        log.exception("reading the simulator's truth summary failed")
        return {}


def run_mission(
    mission: Mission,
    robot: Robot,
    *,
    perception: Perception | None = None,
    log: str | Path | IO[str] | None = None,
    governor_limits: GovernorLimits | None = None,
    on_tick: Callable[[Executive], None] | None = None,
    record_path: bool = False,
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
        record_path=record_path,
    )
    return ex.run(time_limit_s)
