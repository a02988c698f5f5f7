"""Typed mission events: each one's log record is exactly the dict the JSON log has always had,
emit stamps them with the clock, and the executive's observers get them in order."""

from __future__ import annotations

import io
import json

import pytest
from py_trees.common import Status

from gh_bt.behaviours import events
from gh_bt.behaviours.events import (
    AlignedX,
    AlignedY,
    AlignedYaw,
    Event,
    Marks,
    RailDone,
    RailEnd,
    RailEntered,
    RailEscaped,
    RailFailed,
    RailStarted,
    RecoveryAttempt,
    Shifted,
    WheelsChanged,
)
from gh_bt.testing import FakeRobot, Harness, context

ALIGNED = dict(
    node="align", error=1.5, lateral_offset_m=0.01, yaw_deg=None, boundary_distance_m=1.6,
    duration_s=2.35,
)  # fmt: skip

#: every event kind with an example and the log record it has always had (key order included)
EXAMPLES = [
    (RailStarted(rail=1, t=1.5), {"t": 1.5, "event": "rail_started", "rail": 1}),
    (RailDone(rail=1, t=2.0), {"t": 2.0, "event": "rail_done", "rail": 1}),
    (RailFailed(rail=0, reason="halted"), {"t": 0.0, "event": "rail_failed", "rail": 0, "reason": "halted"}),
    (RecoveryAttempt(node="r", attempt=1, of=2), {"t": 0.0, "event": "recovery", "node": "r", "attempt": 1, "of": 2}),
    (RailEntered(node="e", distance_m=1.234), {"t": 0.0, "event": "rail_entered", "node": "e", "distance_m": 1.234}),
    (RailEnd(node="t", front_range_m=0.6, distance_m=18.2), {"t": 0.0, "event": "rail_end", "node": "t", "front_range_m": 0.6, "distance_m": 18.2}),
    (RailEscaped(node="x", distance_m=19.0), {"t": 0.0, "event": "rail_escaped", "node": "x", "distance_m": 19.0}),
    (WheelsChanged(node="w", wheels="inner"), {"t": 0.0, "event": "wheels", "node": "w", "wheels": "inner"}),
    (Shifted(node="s", distance_m=-1.6), {"t": 0.0, "event": "shifted", "node": "s", "distance_m": -1.6}),
    (AlignedY(**ALIGNED), {"t": 0.0, "event": "aligned_y", **ALIGNED}),
    (AlignedYaw(**ALIGNED), {"t": 0.0, "event": "aligned_yaw", **ALIGNED}),
    (AlignedX(**ALIGNED), {"t": 0.0, "event": "aligned_x", **ALIGNED}),
]  # fmt: skip


@pytest.mark.parametrize("event, record", EXAMPLES, ids=lambda e: getattr(e, "kind", ""))
def test_every_event_gives_exactly_its_log_record(event, record):
    assert json.dumps(event.to_dict()) == json.dumps(record)


def test_every_event_kind_is_covered_and_named_once():
    kinds = [
        cls
        for cls in vars(events).values()
        if isinstance(cls, type) and issubclass(cls, Event) and cls.kind
    ]
    assert {type(e) for e, _ in EXAMPLES} == set(kinds)
    assert len({cls.kind for cls in kinds}) == len(kinds)
    with pytest.raises(AttributeError):
        RailDone(rail=1).rail = 2  # type: ignore[misc]  (frozen)


def test_emit_stamps_the_event_with_the_clock():
    robot = FakeRobot()
    ctx = context(robot)
    robot.clock.advance(1.23456)
    ctx.emit(RailStarted(rail=3))
    assert ctx.events == [RailStarted(rail=3, t=1.2346)]
    assert Marks().rail_escaped is None


def test_the_log_and_the_rail_records_get_the_events_of_a_run():
    text = io.StringIO()
    robot = FakeRobot(x=-1.5)
    h = Harness("sequence: [enter_rail, {set_wheels: {wheels: inner}}]", robot=robot, log=text)
    assert h.tick(2000, until="done")[-1] is Status.SUCCESS
    records = [json.loads(line) for line in text.getvalue().splitlines()]
    logged = [r for r in records if r["type"] == "event"]
    assert [r["event"] for r in logged] == ["rail_entered", "wheels"]
    assert list(logged[0]) == ["type", "t", "event", "node", "distance_m"]
    assert logged[1]["wheels"] == "inner"
