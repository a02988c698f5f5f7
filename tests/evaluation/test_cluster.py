"""``gh-bt eval --cluster ray``: the trials as Ray tasks on a local Ray of 2 CPUs give the
results of ``--jobs 2``; a worker killed mid-trial is retried once, then its trial is an
``error``; the local Ray leaves no process behind; without Ray, one line says what to install.

Ray's workers import this module (they run in the repository's root, where the tests package
is): the trials here are module-level functions; a trial's ``mission`` is a scratch directory
where it leaves marker files.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from gh_bt.cli import main
from gh_bt.evaluation.metrics import TrialResult
from gh_bt.evaluation.trials import TrialSpec, plan
from tests.evaluation.spec_echo import echo_trial

ROOT = Path(__file__).resolve().parents[2]
needs_ray = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None or not sys.platform.startswith("linux"),
    reason="needs Ray (pip install 'gh-bt[cluster]') on Linux (/proc)",
)

#: the smallest mission that measures something: line up (Y) and climb onto the rail
ENTRY_MISSION = """\
layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}
tree:
  sequence:
    children:
      - align_y
      - enter_rail: {max_distance_m: 2.5}
"""


def _mark(spec: TrialSpec, what: str) -> None:
    (Path(spec.mission) / f"{what}-{spec.index}-{os.getpid()}").touch()


def _marks(directory: Path, what: str, index: int | str = "*") -> list[Path]:
    return sorted(directory.glob(f"{what}-{index}-*"))


def killed_trial(spec: TrialSpec) -> TrialResult:
    """Trial 1 kills its own worker (SIGKILL) every time it runs, trial 2 the first time."""

    _mark(spec, "started")
    if spec.index == 1 or (spec.index == 2 and len(_marks(Path(spec.mission), "started", 2)) == 1):
        os.kill(os.getpid(), signal.SIGKILL)
    return echo_trial(spec)


def _descendants() -> set[int]:
    """The live processes below this one (zombies count as gone)."""

    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if fields[0] not in ("Z", "X"):
            parents[int(stat.parent.name)] = int(fields[1])
    found: set[int] = set()
    frontier = {os.getpid()}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def _all_gone(pids: set[int], within_s: float = 15.0) -> set[int]:
    """Those of ``pids`` still alive after waiting up to ``within_s``."""

    deadline = time.monotonic() + within_s
    left = pids & _descendants()
    while left and time.monotonic() < deadline:
        time.sleep(0.1)
        left = pids & _descendants()
    return left


def _trial_rows(out: Path) -> list[dict[str, str]]:
    """``trials.csv`` of ``--out`` ``out`` without the wall time each trial took."""

    with open(out / "trials.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]


@needs_ray
@pytest.mark.timeout(180)
def test_cluster_ray_gives_the_results_of_jobs_2_with_clean_json_and_no_process_left(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)
    mission = tmp_path / "entry.yaml"
    mission.write_text(ENTRY_MISSION, encoding="utf-8")
    args = ["eval", "--mission", str(mission), "--trials", "2", "--conditions", "day"]
    args += ["--controllers", "bangbang", "--camera-calibration", "none", "--json", "--jobs", "2"]
    assert main([*args, "--out", str(tmp_path / "pool")]) == 0
    pool = json.loads(capsys.readouterr().out)
    before = _descendants()
    assert main([*args, "--cluster", "ray", "--out", str(tmp_path / "ray")]) == 0
    out = capsys.readouterr()
    ray = json.loads(out.out)  # stdout holds the JSON object alone
    assert "eval: 2/2 trials" in out.err  # progress as the trials finish
    assert ray["results"] == pool["results"] and ray["checks"] == pool["checks"]
    assert ray["jobs"] == pool["jobs"] == 2
    assert [r["samples"]["y"] for r in ray["results"]] != [0]  # something was measured
    assert _trial_rows(tmp_path / "ray") == _trial_rows(tmp_path / "pool")
    assert not _all_gone(_descendants() - before)  # the local Ray ended every process


@needs_ray
@pytest.mark.timeout(180)
def test_a_ray_worker_killed_mid_trial_is_retried_once_then_an_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gh_bt.evaluation.cluster import RayCluster
    from gh_bt.evaluation.parallel import run_trials

    monkeypatch.chdir(ROOT)
    specs = plan(str(tmp_path), 5, ["night"], ["pid"], seed=3)
    done: list[int] = []
    before = _descendants()
    with RayCluster(cpus=2) as cluster:
        assert cluster.workers == 2
        out = run_trials(  # jobs: the cluster's workers
            specs,
            progress=lambda d, n, r: done.append(d),
            trial_fn=killed_trial,
            backend=cluster,
        )
    assert [t.status for t in out] == ["success", "error", "success", "success", "success"]
    assert out[1].reason == (
        "its worker process died (WorkerCrashedError), on the retry on another Ray worker too"
    )
    assert out[1].index == 1 and out[1].seed == specs[1].seed
    rows = [(t.status, t.reason, t.to_rows()) for t in out]
    expected = [(t.status, t.reason, t.to_rows()) for t in map(echo_trial, specs)]
    assert rows[:1] + rows[2:] == expected[:1] + expected[2:]
    assert done == [1, 2, 3, 4, 5]
    # trial 1 ran twice and died twice; trial 2 died once and completed on its retry
    assert [len(_marks(tmp_path, "started", s.index)) for s in specs] == [1, 2, 2, 1, 1]
    workers = {int(p.name.rsplit("-", 1)[1]) for p in _marks(tmp_path, "started")}
    assert workers and workers != {os.getpid()}  # the trials ran in Ray's worker processes
    assert not _all_gone(_descendants() - before)


def test_without_ray_cluster_ray_says_in_one_line_what_to_install(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails, as when not installed
    assert main(["eval", "--trials", "1", "--cluster", "ray"]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "gh-bt: error: --cluster ray needs Ray, which is not installed: "
        "pip install 'gh-bt[cluster]'"
    ]


def test_ray_address_without_cluster_ray_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--ray-address", "127.0.0.1:6379"]) == 2
    assert "--ray-address needs --cluster ray" in capsys.readouterr().err
