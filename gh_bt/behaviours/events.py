"""Typed mission events and marks.

A mission event says that something happened in the mission (a rail started, the robot entered
the rail, a correction aligned, a recovery ran): one frozen dataclass per kind of event, created
by the behaviour or node it happened in and handed to
:meth:`~gh_bt.behaviours.base.MissionContext.emit`, which stamps it with the executive's clock.
The executive hands the events to its observers (the rail records, the JSON log, the truth
observer) in order; they dispatch on the event's type. :meth:`Event.to_dict` is the event's
record in the JSON log (``{"t": ..., "event": KIND, ...fields}``, the fields in the order
declared here).

:class:`Marks` are what one behaviour leaves for a later one: when a motion of a kind last
ended (``approach_edge: {expect: after_escape}`` reads when the last rail escape ended).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar

__all__ = [
    "Aligned",
    "AlignedX",
    "AlignedY",
    "AlignedYaw",
    "Emit",
    "Event",
    "Marks",
    "RailDone",
    "RailEnd",
    "RailEntered",
    "RailEscaped",
    "RailFailed",
    "RailStarted",
    "RecoveryAttempt",
    "Shifted",
    "WheelsChanged",
]


@dataclass(frozen=True, kw_only=True)
class Event:
    """A mission event.

    Attributes:
        kind: the event's name in the log (a class constant).
        t: executive clock time it was emitted (s, rounded to 0.1 ms), set by ``emit``.
    """

    kind: ClassVar[str] = ""
    t: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The event as the JSON log writes it: ``t``, ``event`` (the kind), then its fields."""

        out: dict[str, Any] = {"t": self.t, "event": self.kind}
        for f in fields(self):
            if f.name != "t":
                out[f.name] = getattr(self, f.name)
        return out


#: What takes an event: :meth:`~gh_bt.behaviours.base.MissionContext.emit`.
Emit = Callable[[Event], None]


@dataclass(frozen=True, kw_only=True)
class RailStarted(Event):
    """``for_each_rail`` (or the executive, for a tree without it) starts rail ``rail``."""

    kind: ClassVar[str] = "rail_started"
    rail: int


@dataclass(frozen=True, kw_only=True)
class RailDone(Event):
    """Rail ``rail`` was driven to the end of its subtree."""

    kind: ClassVar[str] = "rail_done"
    rail: int


@dataclass(frozen=True, kw_only=True)
class RailFailed(Event):
    """Rail ``rail`` failed (``reason``: where and why, or ``halted``)."""

    kind: ClassVar[str] = "rail_failed"
    rail: int
    reason: str


@dataclass(frozen=True, kw_only=True)
class RecoveryAttempt(Event):
    """The recovery node ``node`` runs its recovery for the ``attempt``-th time of ``of``."""

    kind: ClassVar[str] = "recovery"
    node: str
    attempt: int
    of: int


@dataclass(frozen=True, kw_only=True)
class RailEntered(Event):
    """``enter_rail`` found the rail under the proximity sensor after ``distance_m``."""

    kind: ClassVar[str] = "rail_entered"
    node: str
    distance_m: float


@dataclass(frozen=True, kw_only=True)
class RailEnd(Event):
    """``traverse_rail`` reached the rail end (front range ``front_range_m``) after ``distance_m``."""

    kind: ClassVar[str] = "rail_end"
    node: str
    front_range_m: float
    distance_m: float


@dataclass(frozen=True, kw_only=True)
class RailEscaped(Event):
    """``escape_rail`` left the rail after ``distance_m``."""

    kind: ClassVar[str] = "rail_escaped"
    node: str
    distance_m: float


@dataclass(frozen=True, kw_only=True)
class WheelsChanged(Event):
    """``set_wheels`` has the robot on the ``wheels`` wheel set."""

    kind: ClassVar[str] = "wheels"
    node: str
    wheels: str


@dataclass(frozen=True, kw_only=True)
class Shifted(Event):
    """``shift_to_next_rail`` moved ``distance_m`` sideways (signed, +left)."""

    kind: ClassVar[str] = "shifted"
    node: str
    distance_m: float


@dataclass(frozen=True, kw_only=True)
class Aligned(Event):
    """A correction succeeded: its error and what the last measurement said (rounded).

    Attributes:
        node: the correction's node name.
        error: the error the law ended on (px, or m for X).
        lateral_offset_m, yaw_deg, boundary_distance_m: the last measurement's, None when it
            had none.
        duration_s: how long the correction ran.
    """

    node: str
    error: float | None
    lateral_offset_m: float | None
    yaw_deg: float | None
    boundary_distance_m: float | None
    duration_s: float


@dataclass(frozen=True, kw_only=True)
class AlignedY(Aligned):
    """``align_y`` succeeded."""

    kind: ClassVar[str] = "aligned_y"


@dataclass(frozen=True, kw_only=True)
class AlignedYaw(Aligned):
    """``align_yaw`` succeeded."""

    kind: ClassVar[str] = "aligned_yaw"


@dataclass(frozen=True, kw_only=True)
class AlignedX(Aligned):
    """``approach_edge`` succeeded."""

    kind: ClassVar[str] = "aligned_x"


@dataclass
class Marks:
    """What one behaviour leaves for a later one (executive clock times, s).

    Attributes:
        rail_escaped: when the last rail escape ended, None before the first.
    """

    rail_escaped: float | None = None
