"""``gh-bt bench``'s real-time factor: the median of several runs of the same mission, with every
run's wall time shown, since one run on a shared machine can be a third slower than the next."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import gh_bt.executive
from gh_bt.cli.bench import format_report
from gh_bt.evaluation.bench import bench_realtime

SINGLE = Path(__file__).resolve().parents[2] / "missions" / "single_rail.yaml"
MACHINE = {"cpu": "x", "cores": 2, "usable_cores": 2, "platform": "p", "python": "3", "numpy": "2"}


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> str:
    """``missions/single_rail.yaml`` on a 3 m rail (the same steps in less robot time)."""

    text = SINGLE.read_text()
    assert "rail_length_m: 10.0" in text
    path = tmp_path_factory.mktemp("bench") / "single_rail_3m.yaml"
    path.write_text(text.replace("rail_length_m: 10.0", "rail_length_m: 3.0"))
    return str(path)


@pytest.fixture(scope="module")
def one_run(short: str) -> tuple[dict, object]:
    """``bench_realtime`` with one run of the short mission: its row and the run's summary."""

    real = gh_bt.executive.run_mission
    summaries: list = []

    def run(*args, **kwargs):
        summaries.append(real(*args, **kwargs))
        return summaries[-1]

    patch = pytest.MonkeyPatch()
    patch.setattr(gh_bt.executive, "run_mission", run)
    try:
        row = bench_realtime(short, runs=1)
    finally:
        patch.undo()
    assert len(summaries) == 1
    return row, summaries[0]


def _report(r: dict) -> str:
    return format_report({"machine": {**MACHINE, "load_average": [0, 0, 0]}, "results": [r]})


def test_one_run_is_reported_as_it_ran(one_run: tuple[dict, object]) -> None:
    r, _ = one_run
    assert r["status"] == "success" and r["runs"] == 1 and r["runs_wall_s"] == [r["wall_time_s"]]
    assert r["realtime_factor"] == pytest.approx(r["sim_time_s"] / r["wall_time_s"], rel=0.01)
    assert r["realtime_factor_best"] == r["realtime_factor"]
    assert "median of" not in _report(r) and "target >= 50x" in _report(r)


def test_of_three_runs_the_median_is_reported_and_every_run_is_shown(
    short: str, one_run: tuple[dict, object], monkeypatch: pytest.MonkeyPatch
) -> None:
    # three runs of the same mission (the same work) that took 30, 10 and 20 s: the summary of
    # the run above, given those wall times
    _, summary = one_run
    walls = iter([30.0, 10.0, 20.0])
    monkeypatch.setattr(
        gh_bt.executive,
        "run_mission",
        lambda *a, **k: dataclasses.replace(summary, wall_time_s=next(walls)),
    )
    r = bench_realtime(short, runs=3)
    assert r["runs"] == 3 and r["runs_wall_s"] == [30.0, 10.0, 20.0] and r["wall_time_s"] == 20.0
    assert r["realtime_factor"] == pytest.approx(r["sim_time_s"] / 20.0, rel=0.01)
    assert r["realtime_factor_best"] == pytest.approx(r["sim_time_s"] / 10.0, rel=0.01)
    assert "median of 3 runs of 30.0, 10.0, 20.0 s" in _report(r)
