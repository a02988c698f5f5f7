"""Every mission in missions/ validates; the single-rail mission runs to success in the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gh_bt.cli import main
from gh_bt.trees import load_mission

MISSIONS = sorted((Path(__file__).resolve().parents[1] / "missions").glob("*.yaml"))


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_every_mission_validates(path, capsys):
    mission = load_mission(path)  # robot, gains and world files too
    assert mission.tree.count() >= 8
    assert main(["validate", str(path)]) == 0
    assert capsys.readouterr().out.startswith("ok  ")


def test_single_rail_runs_to_success_in_the_simulator(tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    plot = tmp_path / "run.png"
    path = MISSIONS[0].parent / "single_rail.yaml"
    rc = main(["run", str(path), "--json", "--log", str(log), "--plot", str(plot), "--seed", "3"])
    out = capsys.readouterr().out
    summary = json.loads(out)
    assert rc == 0, summary
    assert summary["status"] == "success"
    assert summary["rails_total"] == summary["rails_done"] == 1
    assert summary["sim_time_s"] > 20 and summary["wall_time_s"] > 0
    assert summary["truth"]["derailments"] == 0 and summary["truth"]["rail_end_contacts"] == 0
    assert summary["truth"]["rail_entries"] == 1 and summary["truth"]["rail_exits"] == 1
    rail = summary["rails"][0]
    assert rail["result"] == "done" and abs(rail["truth_entry_offset_m"]) < 0.04
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert records[0]["type"] == "start" and records[-1]["type"] == "end"
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
