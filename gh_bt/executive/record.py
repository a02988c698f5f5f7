"""What a run leaves behind: one :class:`RailRecord` per rail and the :class:`RunSummary`.

:class:`RailBook` keeps the rail records from the mission's events as they arrive (rail started,
done or failed, aligned, entered, recovery): it is one of the executive's observers.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from gh_bt.behaviours.events import (
    AlignedY,
    AlignedYaw,
    Event,
    RailDone,
    RailEntered,
    RailFailed,
    RailStarted,
    RecoveryAttempt,
)
from gh_bt.executive.observer import TickObserver

__all__ = ["RailBook", "RailRecord", "RunSummary", "run_metadata", "summarize"]


@dataclass
class RailRecord:
    """What happened on one rail (for the summary).

    Attributes:
        index: 0-based rail index.
        result: "done", "failed", "interrupted" (Ctrl-C while on it) or "not reached"/"running".
        time_s: time from the rail's start to its end (s, executive clock).
        entry_offset_m: lateral offset measured by the last Y-correction before entering (m).
        entry_offset_px: the CXerror it ended with (px).
        entry_yaw_deg: the rail's yaw as the last Yaw-correction before the entry measured it
            (deg, +CCW), when there was one.
        truth_entry_offset_m: simulator only: true lateral offset when the rail was entered
            (filled in by the evaluation's truth observer).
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
    ``truth`` and ``path`` are filled by the evaluation's truth observer in the simulator.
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
    #: simulator only: (rail, true x, true y) where each X-correction stopped (the path plot)
    stops: list[tuple[int, float, float]] = field(default_factory=list, repr=False)
    #: what was run (:func:`run_metadata`): condition, seed, world, controller, mission_sha256,
    #: gh_bt_version; in the JSON summary and the log's start record
    run_info: dict[str, Any] = field(default_factory=dict)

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
            **{k: v for k, v in self.run_info.items() if k != "controller"},
        }


class RailBook(TickObserver):
    """The rail records of one run, kept from the mission's events.

    Args:
        rails: how many rails the layout has.
    """

    def __init__(self, rails: int):
        self.rails = [RailRecord(i) for i in range(rails)]
        #: the rail being driven (index), None before the first
        self.current_rail: int | None = None
        self._last_entry: AlignedY | None = None
        self._last_yaw: float | None = None

    @property
    def done(self) -> int:
        return sum(1 for r in self.rails if r.result == "done")

    def interrupted(self) -> None:
        """The run was interrupted (Ctrl-C): the rail it was driving reads ``interrupted``, not
        ``failed`` (its node reports itself halted)."""

        if self.current_rail is None:
            return
        rec = self.rails[self.current_rail]
        if rec.result == "running" or (
            rec.result == "failed" and rec.reason in ("halted", "interrupted")
        ):
            rec.result, rec.reason = "interrupted", "interrupted"

    def on_event(self, ex: Any, event: Event) -> None:
        if isinstance(event, RailStarted) and event.rail < len(self.rails):
            self.current_rail = event.rail
            rec = self.rails[event.rail]
            rec.result, rec._start = "running", event.t
        elif isinstance(event, RailDone | RailFailed) and event.rail < len(self.rails):
            rec = self.rails[event.rail]
            rec.result = "done" if isinstance(event, RailDone) else "failed"
            rec.time_s = round(event.t - rec._start, 3)
            rec.reason = event.reason if isinstance(event, RailFailed) else ""
        elif isinstance(event, AlignedY):
            self._last_entry = event
        elif isinstance(event, AlignedYaw):
            self._last_yaw = event.yaw_deg
        elif isinstance(event, RailEntered) and self.current_rail is not None:
            rec = self.rails[self.current_rail]
            last = self._last_entry
            rec.entry_offset_m = last.lateral_offset_m if last is not None else None
            rec.entry_offset_px = last.error if last is not None else None
            rec.entry_yaw_deg = self._last_yaw
        elif isinstance(event, RecoveryAttempt) and self.current_rail is not None:
            self.rails[self.current_rail].recoveries += 1


def run_metadata(
    mission: Any,
    *,
    condition: str | None = None,
    seed: int | None = None,
    world: str | None = None,
    controller: str | None = None,
) -> dict[str, Any]:
    """What a run ran, for its summary and its log: the simulator's ``condition``, ``seed`` and
    ``world`` (a world file, or ``"layout"`` when the simulator built it from the mission's
    layout; all None on a real robot), the ``controller``, the mission file's SHA-256 and
    gh-bt's version."""

    import hashlib

    from gh_bt import __version__

    source = Path(mission.source)
    digest = hashlib.sha256(source.read_bytes()).hexdigest() if source.is_file() else None
    return {
        "condition": condition,
        "seed": seed,
        "world": world,
        "controller": controller or mission.params.controller,
        "mission_sha256": digest,
        "gh_bt_version": __version__,
    }


def summarize(ex: Any, status: str, reason: str, sim_time_s: float) -> RunSummary:
    """The summary of executive ``ex``'s run so far (``wall_time_s`` and ``cpu_time_s`` are
    the caller's to set; observers add what they know at the end)."""

    mission = ex.mission
    return RunSummary(
        mission=mission.name,
        status=status,
        reason=reason,
        rails_total=mission.layout.rails,
        rails_done=ex.book.done,
        sim_time_s=sim_time_s,
        wall_time_s=0.0,
        ticks=ex.ticks,
        controller=mission.params.controller,
        rails=ex.book.rails,
        interventions=dict(ex.governor.counts),
        corrections=ex.corrections,
        unsafe_commands=ex.unsafe_commands,
        rejected_frames=dict(ex.rejected_frames),
        run_info=dict(getattr(ex, "run_info", {})),
    )
