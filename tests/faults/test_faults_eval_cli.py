"""``gh-bt eval --faults``: the report keys, and bad arguments refused with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

from gh_bt.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_eval_faults_reports_the_safety_counts(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the default fault mission is relative to the repository
    argv = ["eval", "--faults", "rail_missing", "--trials", "1", "--conditions", "night"]
    argv += ["--controllers", "pid", "--jobs", "1", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("results", "faults_injected", "missions_completed", "safe_stops"):
        assert key in doc
    assert doc["faults_injected"] == 1 and doc["safe_stops"] == 1
    assert doc["rail_end_contacts"] == 0 and doc["derailments"] == 0
    assert doc["unsafe_commands"] == 0 and doc["every_fault_survived"]
    assert Path(doc["mission_file"]).samefile(ROOT / "missions" / "fault_trial.yaml")  # packaged
    assert doc["by_fault"]["rail_missing"]["survived"] == 1


def test_eval_faults_refuses_an_unknown_kind(capsys):
    assert main(["eval", "--faults", "wheel_slp", "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean wheel_slip" in err[0]
