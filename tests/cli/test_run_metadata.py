"""What a run ran: condition, seed, world, controller, mission checksum and version in the JSON
summary and the log's start record; --help names the default condition; the plot's title."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from gh_bt import __version__
from gh_bt.cli import main

ROOT = Path(__file__).resolve().parents[2]
KEYS = ("condition", "seed", "world", "controller", "mission_sha256", "gh_bt_version")


def test_the_summary_and_the_start_record_say_what_ran(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    log = tmp_path / "run.jsonl"
    argv = ["run", "single_rail", "--json", "--seed", "3", "--condition", "day"]
    assert main([*argv, "--controller", "bangbang", "--log", str(log)]) in (0, 1)
    summary = json.loads(capsys.readouterr().out)
    start = json.loads(log.read_text().splitlines()[0])
    assert start["type"] == "start"
    sha = hashlib.sha256((ROOT / "missions" / "single_rail.yaml").read_bytes()).hexdigest()
    want = dict(zip(KEYS, ("day", 3, "layout", "bangbang", sha, __version__), strict=True))
    assert {k: summary[k] for k in KEYS} == want
    assert {k: start[k] for k in KEYS} == want


def test_help_shows_the_default_condition(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "(default: night)" in " ".join(capsys.readouterr().out.split())


def test_the_plot_title_names_controller_and_condition(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import matplotlib.axes

    titles: list[str] = []
    real = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "set_title",
        lambda ax, t, *a, **k: (titles.append(t), real(ax, t, *a, **k))[1],
    )
    plot = tmp_path / "run.png"
    assert main(["run", "single_rail", "--json", "--seed", "1", "--plot", str(plot)]) == 0
    assert plot.stat().st_size > 10_000
    assert any("controller pid" in t and "night" in t for t in titles)
