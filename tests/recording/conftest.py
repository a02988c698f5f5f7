"""Shared fixtures: one short simulated run recorded with ``gh-bt run --record --log``, and
``gh-bt`` as a subprocess.

The mission looks at every correction in about two seconds of robot time: the X-correction
(stopped by its timeout, so the yaw correction runs after it), the yaw and the Y correction.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("mcap_ros2")

REPO = Path(__file__).resolve().parents[2]

LOOK_MISSION = """\
name: look
description: A short look at every correction (X, yaw, Y) for the recording tests.
layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10.0, next_rail: left}
params: {controller: pid, edge_distance_m: 1.2}
tree:
  sequence:
    name: look
    children:
      - selector:
          name: edge or square
          children:
            - approach_edge: {timeout_s: 0.5}
            - align_yaw
      - align_y
"""


@dataclass(frozen=True)
class Recorded:
    """A finished recorded run: the MCAP file, the JSON-lines log and the summary."""

    mcap: Path
    log: list[dict]
    summary: dict
    mission: Path


def gh_bt(*args: str, timeout: float = 180.0, **kw: object) -> subprocess.CompletedProcess:
    """``gh-bt ARGS`` as a subprocess of this Python, from the repository."""

    return subprocess.run(
        [sys.executable, "-m", "gh_bt", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,  # type: ignore[arg-type]
    )


@pytest.fixture(scope="session")
def look_mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mission") / "look.yaml"
    path.write_text(LOOK_MISSION, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def recorded(tmp_path_factory: pytest.TempPathFactory, look_mission: Path) -> Recorded:
    """The look mission run with ``--record --log --json`` through the CLI's ``main`` in this
    process (the recording tests read its files; the subprocess runs are the ones about how a
    process ends)."""

    from gh_bt.cli import main

    out = tmp_path_factory.mktemp("recorded")
    mcap, log = out / "run.mcap", out / "run.jsonl"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(
            ["run", str(look_mission), "--record", str(mcap), "--log", str(log), "--json",
             "--time-limit", "6"]
        )  # fmt: skip
    assert code == 0, printed.getvalue()
    records = [json.loads(line) for line in log.read_text().splitlines()]
    return Recorded(mcap, records, json.loads(printed.getvalue().splitlines()[-1]), look_mission)
