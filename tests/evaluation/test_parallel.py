"""The parallel trial runner never hangs: many small runs, workers that die mid-trial (retried
once on a fresh pool, then an ``error`` result), SIGTERM and Ctrl-C on the parent.

The trials here are tiny module-level functions (the workers are forked from this process, so
they find them); a trial's ``mission`` is a scratch directory where it leaves marker files.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gh_bt.evaluation import parallel
from gh_bt.evaluation.metrics import TrialResult
from gh_bt.evaluation.parallel import how_it_died, run_trials
from gh_bt.evaluation.runner import trial_result
from gh_bt.evaluation.trials import TrialSpec, plan
from tests.evaluation.spec_echo import echo_trial

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the workers fork and find this module's trials"
)


def _mark(spec: TrialSpec, what: str) -> None:
    """Leave ``<what>-<index>-<pid>`` in the trial's scratch directory."""

    (Path(spec.mission) / f"{what}-{spec.index}-{os.getpid()}").touch()


def _marks(directory: Path, what: str, index: int | str = "*") -> list[Path]:
    return sorted(directory.glob(f"{what}-{index}-*"))


def handlers_trial(spec: TrialSpec) -> TrialResult:
    """A trial that reports its worker's SIGTERM and SIGINT handling in its reason."""

    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    parts = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        default = signal.getsignal(sig) == signal.SIG_DFL
        parts.append(f"{sig.name} {'default' if default else 'handled'}")
        parts.append(f"{sig.name} {'blocked' if sig in blocked else 'unblocked'}")
    return trial_result(spec, status="success", reason=", ".join(parts))


def killed_trial(spec: TrialSpec) -> TrialResult:
    """Trial 1 kills its own worker (SIGKILL) every time it runs, once trial 0 is running too;
    the first run of trial 0 lasts until the death of the pool ends it mid-trial."""

    _mark(spec, "started")
    directory = Path(spec.mission)
    if spec.index == 1:
        deadline = time.monotonic() + 10.0
        while not _marks(directory, "started", 0) and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGKILL)
    if spec.index == 0 and len(_marks(directory, "started", 0)) == 1:
        time.sleep(20.0)
    return echo_trial(spec)


def exits_once_trial(spec: TrialSpec) -> TrialResult:
    """Trial 2's worker exits (os._exit(3), no cleanup) the first time the trial runs."""

    _mark(spec, "started")
    if spec.index == 2 and len(_marks(Path(spec.mission), "started", 2)) == 1:
        os._exit(3)
    return echo_trial(spec)


def always_exits_trial(spec: TrialSpec) -> TrialResult:
    """Trial 0's worker exits with status 3 every time."""

    if spec.index == 0:
        os._exit(3)
    return echo_trial(spec)


def unpicklable_trial(spec: TrialSpec) -> TrialResult:
    """Trial 1's result cannot travel back from its worker (a lambda in it)."""

    t = echo_trial(spec)
    if spec.index == 1:
        t.path = [lambda: None]  # type: ignore[list-item]
    return t


def sleeping_trial(spec: TrialSpec) -> TrialResult:
    """A trial that leaves its worker's pid and then runs for a minute."""

    _mark(spec, "worker")
    time.sleep(60.0)
    return echo_trial(spec)


def _dying_initializer(started: object) -> None:
    """An initializer whose worker exits before it can run a trial."""

    os._exit(1)


def _specs(directory: Path, trials: int) -> list[TrialSpec]:
    return plan(str(directory), trials, ["night"], ["pid"], seed=3)


def _rows(results: list[TrialResult]) -> list[object]:
    return [(t.status, t.reason, t.to_rows()) for t in results]


@pytest.mark.timeout(120)
def test_thirty_small_parallel_runs_all_end_with_the_serial_results(tmp_path: Path) -> None:
    specs = _specs(tmp_path, 5)
    serial = _rows(run_trials(specs, 1, trial_fn=echo_trial))
    done: list[int] = []
    for _ in range(30):
        done.clear()
        out = run_trials(specs, 2, progress=lambda d, n, r: done.append(d), trial_fn=echo_trial)
        assert _rows(out) == serial
        assert done == [1, 2, 3, 4, 5]


@pytest.mark.timeout(60)
def test_workers_die_of_sigterm_and_sigint_whatever_the_parent_handles(tmp_path: Path) -> None:
    previous = signal.signal(signal.SIGINT, lambda *_: None)  # the parent handles both
    try:
        out = run_trials(_specs(tmp_path, 2), 2, trial_fn=handlers_trial)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert {t.reason for t in out} == {
        "SIGTERM default, SIGTERM unblocked, SIGINT default, SIGINT unblocked"
    }


@pytest.mark.timeout(60)
def test_a_worker_killed_mid_trial_is_retried_once_then_an_error_and_the_rest_run(
    tmp_path: Path,
) -> None:
    specs = _specs(tmp_path, 6)
    done: list[int] = []
    out = run_trials(specs, 2, progress=lambda d, n, r: done.append(d), trial_fn=killed_trial)
    assert [t.status for t in out] == ["success", "error"] + ["success"] * 4
    assert out[1].reason == (
        "its worker process died (killed by SIGKILL), on the retry on a fresh pool too"
    )
    assert out[1].index == 1 and out[1].seed == specs[1].seed
    expected = _rows([echo_trial(s) for s in specs])
    assert [r for k, r in enumerate(_rows(out)) if k != 1] == expected[:1] + expected[2:]
    assert done == [1, 2, 3, 4, 5, 6]
    # trial 1 ran twice (once more on a fresh pool); trial 0, caught in the broken pool, was
    # retried alone and completed; the others ran once
    runs = [len(_marks(tmp_path, "started", s.index)) for s in specs]
    assert runs == [2, 2, 1, 1, 1, 1]


@pytest.mark.timeout(60)
def test_a_worker_that_exits_once_costs_nothing_but_the_retry(tmp_path: Path) -> None:
    specs = _specs(tmp_path, 5)
    out = run_trials(specs, 2, trial_fn=exits_once_trial)
    assert _rows(out) == _rows([echo_trial(s) for s in specs])
    assert len(_marks(tmp_path, "started", 2)) == 2


@pytest.mark.timeout(60)
def test_a_worker_that_always_exits_gives_an_error_with_its_exit_status(tmp_path: Path) -> None:
    specs = _specs(tmp_path, 4)
    out = run_trials(specs, 2, trial_fn=always_exits_trial)
    assert [t.status for t in out] == ["error", "success", "success", "success"]
    assert out[0].reason == (
        "its worker process died (exit status 3), on the retry on a fresh pool too"
    )


@pytest.mark.timeout(60)
def test_a_result_that_cannot_travel_is_an_error_of_that_trial_only(tmp_path: Path) -> None:
    out = run_trials(_specs(tmp_path, 4), 2, trial_fn=unpicklable_trial)
    assert [t.status for t in out] == ["success", "error", "success", "success"]
    assert "pickle" in out[1].reason.lower()


@pytest.mark.timeout(60)
def test_pools_that_break_before_any_trial_starts_end_the_run_with_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(parallel, "_init_worker", _dying_initializer)
    out = run_trials(_specs(tmp_path, 3), 2, trial_fn=echo_trial)
    assert [t.status for t in out] == ["error"] * 3
    assert all("before the trial started" in t.reason for t in out)


def test_exit_codes_in_words() -> None:
    assert how_it_died(-9) == "killed by SIGKILL"
    assert how_it_died(3) == "exit status 3"
    assert how_it_died(None) == "exit status unknown"


_PARENT = """
import sys
sys.path.insert(0, {root!r})
from gh_bt.evaluation.parallel import run_trials
from gh_bt.evaluation.trials import plan
from tests.evaluation.test_parallel import sleeping_trial
run_trials(plan({directory!r}, 2, ["night"], ["pid"], seed=3), 2, trial_fn=sleeping_trial)
"""


def _gone(pid: int) -> bool:
    """The process has exited (a zombie waiting for its new parent counts as gone)."""

    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")


@pytest.mark.timeout(120)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_sigterm_or_ctrl_c_on_the_parent_ends_it_and_its_workers_promptly(
    tmp_path: Path, sig: signal.Signals
) -> None:
    code = _PARENT.format(root=str(ROOT), directory=str(tmp_path))
    parent = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90.0
        while len(_marks(tmp_path, "worker")) < 2:
            assert parent.poll() is None, parent.stderr.read().decode() if parent.stderr else ""
            assert time.monotonic() < deadline, "the trials did not start"
            time.sleep(0.05)
        workers = [int(p.name.rsplit("-", 1)[1]) for p in _marks(tmp_path, "worker")]
        t0 = time.monotonic()
        parent.send_signal(sig)
        rc = parent.wait(timeout=15.0)
        assert time.monotonic() - t0 < 10.0
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if parent.stderr is not None:
            parent.stderr.close()
    assert rc == (128 + signal.SIGTERM if sig == signal.SIGTERM else -signal.SIGINT)
    deadline = time.monotonic() + 5.0
    while not all(_gone(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert all(_gone(pid) for pid in workers)
