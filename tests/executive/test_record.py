"""The rail records, kept from the mission's typed events, and the summary they go into."""

from __future__ import annotations

import json

from gh_bt.behaviours.events import (
    AlignedY,
    AlignedYaw,
    RailDone,
    RailEntered,
    RailFailed,
    RailStarted,
    RecoveryAttempt,
)
from gh_bt.executive.record import RailBook, RunSummary


def _aligned(cls, **kw):
    base = dict(node="n", error=0.5, lateral_offset_m=0.002, yaw_deg=0.1, boundary_distance_m=None)
    return cls(**{**base, "duration_s": 1.0, **kw})


def _feed(book, *events):
    for ev in events:
        book.on_event(None, ev)


def test_a_rail_is_started_entered_with_the_last_measurements_and_done():
    book = RailBook(2)
    _feed(
        book,
        RailStarted(rail=0, t=1.0),
        _aligned(AlignedY, error=3.0, lateral_offset_m=0.01, t=2.0),
        _aligned(AlignedYaw, yaw_deg=0.4, t=2.5),
        _aligned(AlignedY, error=0.7, lateral_offset_m=0.003, t=3.0),  # the last one counts
        RailEntered(node="enter", distance_m=0.9, t=4.0),
        RecoveryAttempt(node="r", attempt=1, of=2, t=5.0),
        RailDone(rail=0, t=11.25),
    )
    rec = book.rails[0]
    assert (rec.result, rec.time_s, rec.recoveries) == ("done", 10.25, 1)
    assert (rec.entry_offset_m, rec.entry_offset_px, rec.entry_yaw_deg) == (0.003, 0.7, 0.4)
    assert book.current_rail == 0 and book.done == 1
    assert book.rails[1].result == "not reached"


def test_a_failed_rail_keeps_its_reason_and_events_for_unknown_rails_are_ignored():
    book = RailBook(1)
    _feed(book, RailStarted(rail=0, t=0.0), RailFailed(rail=0, reason="align_y: lost", t=2.0))
    _feed(book, RailStarted(rail=5, t=3.0), RailDone(rail=5, t=4.0))
    assert (book.rails[0].result, book.rails[0].reason) == ("failed", "align_y: lost")
    assert book.done == 0 and book.current_rail == 0
    # nothing happens before a rail has started
    fresh = RailBook(1)
    _feed(
        fresh, RailEntered(node="enter", distance_m=1.0), RecoveryAttempt(node="r", attempt=1, of=1)
    )
    assert fresh.rails[0].entry_offset_m is None and fresh.rails[0].recoveries == 0


def test_the_summary_is_plain_json_without_private_fields():
    book = RailBook(1)
    _feed(book, RailStarted(rail=0, t=0.0), RailDone(rail=0, t=1.0))
    s = RunSummary(
        mission="m",
        status="success",
        reason="all done",
        rails_total=1,
        rails_done=book.done,
        sim_time_s=10.0,
        wall_time_s=0.0,
        ticks=200,
        controller="pid",
        rails=book.rails,
        interventions={},
        corrections=3,
    )
    d = json.loads(json.dumps(s.to_dict()))
    assert d["speedup"] is None and d["rails"][0]["result"] == "done"
    assert "_start" not in d["rails"][0] and "path" not in d
    assert s.ok
