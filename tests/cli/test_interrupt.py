"""Ctrl-C: while the command's libraries load (one line, exit 130) and in the middle of a run
without a terminal (the rail being driven reads ``interrupted``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_ctrl_c_while_importing_is_one_line_and_exit_130(tmp_path: Path) -> None:
    # a module whose import is interrupted stands for the seconds the libraries take to load
    (tmp_path / "slow_to_import.py").write_text("raise KeyboardInterrupt\n")
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
    proc = subprocess.run(
        [sys.executable, "-m", "gh_bt", "--plugin", "slow_to_import", "run", "thesis.yaml"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 130
    assert proc.stderr == "gh-bt: interrupted\n" and proc.stdout == ""


def test_ctrl_c_mid_run_without_a_terminal_reads_interrupted() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "gh_bt", "run", "missions/thesis.yaml", "--seed", "3"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        proc.stderr.readline()  # the progress line of t = 0
        second = proc.stderr.readline()  # t = 30 s: on rail 1
        assert second.startswith("t=") and "rail 1/4" in second, second
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1 and "Traceback" not in err
    assert "STOPPED (interrupted)" in out
    rail_1 = next(line for line in out.splitlines() if line.strip().startswith("1 "))
    assert rail_1.split()[1] == "interrupted", out


def test_the_summary_of_an_interrupted_run(tmp_path: Path) -> None:
    from gh_bt.executive import Executive
    from gh_bt.testing import FakePerception, FakeRobot
    from gh_bt.trees import load_mission

    mission = load_mission(ROOT / "missions" / "thesis.yaml")
    robot = FakeRobot(mission.layout)
    ticks = []

    def interrupt_at_tick_30(ex: object) -> None:
        ticks.append(1)
        if len(ticks) == 30:
            raise KeyboardInterrupt

    ex = Executive(mission, robot, perception=FakePerception(robot), on_tick=interrupt_at_tick_30)
    summary = ex.run()
    doc = json.loads(json.dumps(summary.to_dict()))
    assert (doc["status"], doc["reason"]) == ("stopped", "interrupted")
    assert doc["rails"][0]["result"] == "interrupted"
    assert [r["result"] for r in doc["rails"][1:]] == ["not reached"] * 3
