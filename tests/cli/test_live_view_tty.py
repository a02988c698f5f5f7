"""The live tree view in a real 80-column terminal (tmux): every redraw replaces the last one,
so the screen holds the tree once, not stale copies of wrapped lines."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from gh_bt.cli.run import clip

ROOT = Path(__file__).resolve().parents[2]


def test_clip_keeps_colours_whole() -> None:
    assert clip("ab\x1b[33mcdef\x1b[0mgh", 4) == "ab\x1b[33mcd\x1b[0m"
    assert clip("short", 80) == "short"


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")
def test_live_view_on_an_80_column_terminal(tmp_path: Path) -> None:
    session = f"ghbt-{uuid.uuid4().hex[:8]}"
    done = tmp_path / "done"
    command = (
        f"cd {ROOT} && {sys.executable} -m gh_bt run single_rail --seed 1; "
        f"echo $? > {done}; sleep 600"
    )
    subprocess.run(
        ["tmux", "new-session", "-d", "-s", session, "-x", "80", "-y", "40", command], check=True
    )
    try:
        deadline = time.monotonic() + 280
        while not done.exists() and time.monotonic() < deadline:
            time.sleep(0.5)
        assert done.exists(), "the run did not end"
        screen = subprocess.run(
            ["tmux", "capture-pane", "-p", "-J", "-S", "-", "-t", session],
            check=True, capture_output=True, text=True,
        ).stdout  # fmt: skip
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], check=False)
    lines = screen.splitlines()
    assert done.read_text().strip() == "0"
    assert sum(1 for line in lines if line.startswith("{-} one rail")) == 1, screen
    assert sum(1 for line in lines if "--> align_y [" in line) == 1, screen
    assert "single_rail: SUCCESS" in screen
