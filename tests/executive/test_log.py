"""The JSON-lines log: the records of one tick in the order they happen, events as they were."""

from __future__ import annotations

import io
import json
from pathlib import Path

from gh_bt.behaviours.events import RailStarted
from gh_bt.executive import Executive
from gh_bt.executive.log import LogObserver
from gh_bt.testing import FakePerception, FakeRobot
from gh_bt.trees import load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_every_tick_writes_its_records_in_order_and_the_run_starts_and_ends():
    mission = load_mission(MISSIONS / "single_rail.yaml").with_controller("bangbang")
    robot = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.03)
    out = io.StringIO()
    s = Executive(mission, robot, perception=FakePerception(robot), log=out).run()
    assert s.ok
    records = [json.loads(line) for line in out.getvalue().splitlines()]
    assert records[0]["type"] == "start" and records[0]["mission"] == mission.name
    assert records[-1]["type"] == "end" and records[-1]["status"] == "success"
    order = {"correction": 0, "wheels": 1, "status": 2, "command": 3, "governor": 4}
    tick: list[int] = []
    for r in records[1:-1]:
        if r["type"] == "event":
            continue
        rank = order[r["type"]]
        if tick and rank < tick[-1]:  # a new tick starts with a lower-ranked record
            assert tick[-1] >= order["command"], tick  # every tick ends with its command
            tick = []
        tick.append(rank)
    commands = [r for r in records if r["type"] == "command"]
    assert len(commands) == s.ticks
    times = [r["t"] for r in records if "t" in r]
    assert times == sorted(times)


def test_an_event_is_written_as_its_own_record():
    out = io.StringIO()
    obs = LogObserver(out)
    obs.on_event(None, RailStarted(rail=2, t=1.5))
    assert json.loads(out.getvalue()) == {
        "type": "event",
        "t": 1.5,
        "event": "rail_started",
        "rail": 2,
    }
