"""Observers of the tick: what the JSON log, the truth observer and live views hang off.

The executive knows none of them. After every tick it hands each observer a :class:`Tick` (what
happened in it, in order), then the mission's events one by one; at the start and the end of a
run it calls :meth:`TickObserver.on_start` and :meth:`TickObserver.on_end`. Observers are called
in the order they were given; an observer only reads (it never commands the robot).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from gh_bt.messages import BodyVelocity, Correction, RailMeasurement, SensorSnapshot, WheelSet

__all__ = ["StatusChange", "StatusTracker", "Tick", "TickObserver", "WheelChange"]


@dataclass(frozen=True)
class StatusChange:
    """A node whose status changed in this tick."""

    node: str
    status: str
    message: str


class StatusTracker:
    """The nodes of a tree whose status changed since the last call (all start INVALID)."""

    def __init__(self, nodes: Iterable[Behaviour]):
        self.nodes = list(nodes)
        self._last = {id(n): Status.INVALID for n in self.nodes}

    def changes(self) -> tuple[StatusChange, ...]:
        out = []
        for node in self.nodes:
            s = node.status
            if self._last[id(node)] is not s:
                self._last[id(node)] = s
                out.append(StatusChange(node.name, s.value, node.feedback_message))
        return tuple(out)


@dataclass(frozen=True)
class WheelChange:
    """A wheel-set change the tree asked for in this tick and what the robot said."""

    from_set: WheelSet
    to_set: WheelSet
    outcome: str


@dataclass(frozen=True)
class Tick:
    """One tick as it happened, in order.

    Attributes:
        t: executive clock at the start of the tick (s).
        snapshot: the sensor snapshot read.
        frame_rejected: why a depth frame was not used, when one was not.
        correction: the correction asked for and what perception measured, when it ran.
        wheels: the wheel-set change asked for, when there was one.
        status_changes: nodes whose status changed, in tree order.
        requested: the command the tree asked for (None when it wrote none).
        sent: the command the governor let through to the robot.
        reasons: why the governor changed the command (empty when it did not).
    """

    t: float
    snapshot: SensorSnapshot
    frame_rejected: str | None
    correction: tuple[Correction, RailMeasurement] | None
    wheels: WheelChange | None
    status_changes: tuple[StatusChange, ...]
    requested: BodyVelocity | None
    sent: BodyVelocity
    reasons: tuple[str, ...]


class TickObserver:
    """Base of the executive's observers; every hook does nothing unless overridden.

    ``ex`` is the :class:`~gh_bt.executive.loop.Executive` (its ``mission``, ``robot``,
    ``clock``, ``rails``, ``current_rail``, ...), ``summary`` its
    :class:`~gh_bt.executive.record.RunSummary` (this module imports neither: they import it).
    """

    def on_start(self, ex: Any) -> None:
        """The run starts (before the first tick)."""

    def on_tick(self, ex: Any, tick: Tick) -> None:
        """A tick ended (before its events are handed out)."""

    def on_event(self, ex: Any, event: Any) -> None:
        """A mission event (rail started, aligned, entered, ...), in the order emitted."""

    def on_end(self, ex: Any, summary: Any) -> None:
        """The run ended: the robot is stopped and ``summary`` is complete but for what
        observers add (called in order, so a later observer sees what an earlier one added)."""
