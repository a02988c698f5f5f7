"""The mission commands: validate, show, behaviours, run (docs/missions.md: test_docs.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from gh_bt.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_behaviours_json_lists_every_type_with_typed_parameters(capsys):
    assert main(["behaviours", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = {b["name"] for b in data["behaviours"]}
    flowchart = {
        "align_y", "enter_rail", "set_wheels", "traverse_rail", "escape_rail",
        "approach_edge", "align_yaw", "shift_to_next_rail",
    }  # fmt: skip
    assert flowchart | {"on_rail", "rail_end_within", "aligned_within", "is_last_rail"} <= names
    align = next(b for b in data["behaviours"] if b["name"] == "align_yaw")
    speed = next(p for p in align["params"] if p["name"] == "speed_deg_s")
    assert speed["type"] == "number" and speed["unit"] == "deg/s"
    assert speed["inherit"] == "params.speed_yaw_deg_s"
    assert {n["name"] for n in data["node_types"]} >= {"retry", "timeout", "for_each_rail", "guard"}


def _bad(tmp_path) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text("layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\ntree:\n  align_yw\n")
    return path


@pytest.mark.parametrize("command", ["validate", "show", "run"])
def test_a_bad_mission_gives_one_line_and_exit_2(tmp_path, capsys, command):
    assert main([command, str(_bad(tmp_path))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "bad.yaml:3:3" in err[0] and "did you mean align_yaw?" in err[0]


def test_validate_reports_every_file_and_fails_if_any_is_bad(tmp_path, capsys):
    good = ROOT / "missions" / "thesis_bangbang.yaml"
    assert main(["validate", str(good), str(_bad(tmp_path))]) == 2
    out = capsys.readouterr()
    assert out.out.startswith("ok  ") and "thesis_bangbang" in out.out
    assert out.err.count("gh-bt: error:") == 1


def test_the_installed_command_exits_2_without_a_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "gh_bt", "run", str(_bad(tmp_path)), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("gh-bt: error: ") and proc.stderr.count("\n") == 1
    error = json.loads(proc.stdout)["error"]  # with --json: one object on stdout
    assert error["file"].endswith("bad.yaml") and (error["line"], error["column"]) == (3, 3)


@pytest.mark.parametrize(
    "fmt,marker", [("ascii", "-->"), ("unicode", "drive the rail"), ("dot", "digraph")]
)
def test_show_prints_the_tree(capsys, fmt, marker):
    assert main(["show", str(ROOT / "missions" / "thesis_bangbang.yaml"), "--format", fmt]) == 0
    out = capsys.readouterr().out
    assert marker in out and "align_yaw" in out


def test_run_stops_at_the_time_limit_with_a_summary_and_exit_1(capsys):
    path = ROOT / "missions" / "single_rail.yaml"
    assert main(["run", str(path), "--json", "--time-limit", "3"]) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "stopped" and "time limit" in summary["reason"]
    assert 3.0 <= summary["sim_time_s"] < 3.2
    assert summary["rails"][0]["result"] == "failed"


@pytest.mark.parametrize("args", [["--time-limit", "-1"], ["--world", "nowhere.yaml"]])
def test_run_refuses_bad_arguments_with_exit_2(capsys, args):
    path = ROOT / "missions" / "single_rail.yaml"
    assert main(["run", str(path), "--json", *args]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1
    assert set(json.loads(captured.out)["error"]) == {"file", "line", "column", "field", "message"}


def test_live_view_redraws_the_tree_on_a_terminal_and_prints_progress_otherwise():
    import io

    from gh_bt.cli.run import LiveView
    from gh_bt.executive import Executive
    from gh_bt.testing import FakePerception, FakeRobot
    from gh_bt.trees import loads_mission

    mission = loads_mission(
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\n"
        "params: {controller: bangbang}\n"
        "tree: {sequence: [align_y, {wait: {seconds: 40}}]}\n"
    )
    for tty in (True, False):
        robot = FakeRobot(mission.layout, lateral_offset_m=0.05)
        out = io.StringIO()
        view = LiveView(out, tty, every_s=0.0)
        ex = Executive(mission, robot, perception=FakePerception(robot), on_tick=view)
        assert ex.run().ok
        text = out.getvalue()
        if tty:
            assert "\x1b[F" in text and "align_y" in text and "wait" in text
        else:
            lines = text.splitlines()
            assert 1 <= len(lines) <= 3 and all(line.startswith("t=") for line in lines)
