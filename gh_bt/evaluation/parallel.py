"""Many trials in worker processes: results in the order of the plan, whatever the scheduling.

``run_trials(specs, jobs)`` farms the trials out to ``jobs`` worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`) and returns the results in the order of
``specs`` whatever the number of jobs. A worker dies of SIGTERM and SIGINT (their default
action, not the parent's handlers); a trial whose worker dies is retried once on a fresh pool,
then reported as an ``error`` result; the pools always end (a normal shutdown, else their
workers are terminated). :class:`Progress` prints a line (or a bar) as trials finish.

Where the trials run is a :class:`Backend`: it runs one *round* of trials and says which were
lost to a dead worker. The retries, the errors and the progress are the runner's, the same for
every backend: the process pools here (the default) and a Ray cluster
(:class:`gh_bt.evaluation.cluster.RayCluster`, ``run_trials(..., backend=cluster)``).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import BrokenExecutor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing.connection import wait as wait_for_exits
from typing import Any, Protocol

from gh_bt.evaluation.metrics import TrialResult
from gh_bt.evaluation.runner import run_trial, trial_result
from gh_bt.evaluation.trials import TrialSpec

__all__ = [
    "Backend",
    "Finish",
    "Item",
    "Progress",
    "ProgressFn",
    "Round",
    "default_jobs",
    "how_it_died",
    "run_item",
    "run_trials",
]

ProgressFn = Callable[[int, int, TrialResult], None]

log = logging.getLogger(__name__)


def default_jobs() -> int:
    """All the cores this process may use."""

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


#: one trial to run: its index in the plan, its spec and the trial function
Item = tuple[int, TrialSpec, Callable[[TrialSpec], TrialResult]]
#: ``finish(i, result)``: trial ``i`` has ended with ``result`` (called in this process)
Finish = Callable[[int, TrialResult], None]


@dataclass
class Round:
    """What a backend's round of trials left undone: the trials that were running when their
    worker died (``died``), those that the breakage kept from starting (``unstarted``), the
    breakage (``broken``; None when every trial of the round ended) and how the worker died,
    in words (``how``: what a lone retry's error reason names)."""

    died: list[int] = field(default_factory=list)
    unstarted: list[int] = field(default_factory=list)
    broken: BaseException | None = None
    how: str = "exit status unknown"


class Backend(Protocol):
    """Where trials run. ``run_round`` runs ``items`` on ``workers`` workers, calls
    ``finish(i, result)`` (in this process) as each trial ends, and returns what a dead worker
    left undone. ``retry=True``: ``items`` is one trial lost to a dead worker, run again alone,
    on a worker other than the one that died. An exception (SystemExit from SIGTERM, Ctrl-C)
    ends the round's work at once and propagates. ``retry_on`` says where a retry runs (the
    error reason of a trial whose retry died too: "on the retry ``retry_on`` too")."""

    retry_on: str

    def run_round(
        self, workers: int, items: Sequence[Item], finish: Finish, *, retry: bool = False
    ) -> Round: ...


def run_item(item: Item) -> tuple[int, Any]:
    """Run one trial (in a worker, whatever the backend); a fault outside the run itself
    (building the robot, say) becomes a trial with status ``error`` and the reason, so that one
    bad trial does not end the evaluation."""

    i, spec, fn = item
    try:
        return i, fn(spec)
    except Exception as exc:  # reported per trial, never hidden
        log.debug(
            "trial %s/%s #%d raised", spec.condition, spec.controller, spec.index, exc_info=True
        )
        return i, trial_result(spec, status="error", reason=f"{type(exc).__name__}: {exc}")


def run_trials(
    specs: Sequence[TrialSpec],
    jobs: int | None = None,
    *,
    progress: ProgressFn | None = None,
    trial_fn: Callable[[TrialSpec], TrialResult] = run_trial,
    backend: Backend | None = None,
) -> list[TrialResult]:
    """Run every trial, ``jobs`` at a time (default: all cores, or the backend's ``workers``);
    results in the order of ``specs``.

    ``trial_fn`` must be a module-level function (it is sent to the worker processes).
    ``progress(done, total, result)`` is called in this process as each trial finishes. A trial
    whose worker process dies (killed, a crash in native code) is retried once on a fresh pool,
    then becomes a result with status ``error``; the other trials still run
    (:func:`_run_parallel`). SIGTERM (as SystemExit) and Ctrl-C stop the workers at once.
    ``backend``: where the trials run (default: process pools of this machine; one job or one
    trial then runs in this process); another backend runs every trial on its workers, with the
    same retries and errors.
    """

    if jobs is None:
        jobs = getattr(backend, "workers", 0) or default_jobs()
    jobs = max(1, int(jobs))
    total = len(specs)
    out: list[TrialResult | None] = [None] * total
    items = [(i, s, trial_fn) for i, s in enumerate(specs)]
    done = 0

    def finish(i: int, res: TrialResult) -> None:
        nonlocal done
        out[i] = res
        done += 1
        if progress:
            progress(done, total, res)

    if backend is None and (jobs == 1 or total <= 1):
        for item in items:
            finish(*run_item(item))
    elif items:
        with _terminate_on_sigterm():
            _run_parallel(items, jobs, finish, backend or _ProcessPools(total))
    return [r for r in out if r is not None]


@contextlib.contextmanager
def _terminate_on_sigterm() -> Iterator[None]:
    """Turn SIGTERM into SystemExit in this process while the pools run, so that the runner
    stops its workers (:meth:`_Pool.stop`) instead of orphaning them. The workers do not keep
    this handler: :func:`_init_worker` restores the default action."""

    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


_Item = Item

#: the signals that stop an evaluation; a worker dies of them at once (their default action)
_STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
#: how long a pool's workers may take to exit after a normal shutdown before they are ended (s)
_EXIT_GRACE_S = 10.0
#: how long a terminated worker may take to die before it is killed (s)
_KILL_GRACE_S = 2.0

#: in a worker process: the evaluation's shared flags, one per trial, set as a trial starts
_started: Any = None


def _init_worker(started: Any) -> None:
    """A worker's initializer: SIGTERM and SIGINT get their default action (the worker dies at
    once, whatever handler the parent had when it forked), then they are unblocked (the parent
    holds them while it starts workers, :func:`_signals_held`). ``started``: the shared
    per-trial started flags."""

    global _started
    _started = started
    for sig in _STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


def _pool_worker(item: _Item) -> tuple[int, Any]:
    """:func:`run_item` in a pool's process; the trial's started flag is set first, so that the
    parent knows which trials were running when a worker died."""

    if _started is not None:
        _started[item[0]] = 1
    return run_item(item)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGTERM and SIGINT blocked in this thread while a pool starts its workers: a new worker
    meets such a signal only after :func:`_init_worker` restored the default action, and this
    process gets it when the block ends."""

    if not hasattr(signal, "pthread_sigmask"):  # not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def how_it_died(exitcode: int | None) -> str:
    """A worker process's exit code in words ("killed by SIGKILL", "exit status 3")."""

    if exitcode is None:
        return "exit status unknown"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit status {exitcode}"


class _Pool:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` processes (context
    ``ctx``) for one round of trials, that always ends: a normal shutdown when its work is done,
    its workers terminated (then killed) when they do not exit or the round is interrupted."""

    def __init__(self, workers: int, ctx: Any, started: Any):
        self.executor = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(started,)
        )
        self.processes: list[Any] = []

    def submit(
        self, items: Sequence[_Item]
    ) -> tuple[dict[Future[tuple[int, Any]], int], list[int], BaseException | None]:
        """Send ``items`` to the workers; returns each future with its trial's index, and,
        when the pool broke while they were being sent (a worker that died at once), the
        indices of those not sent and the pool's error."""

        futures: dict[Future[tuple[int, Any]], int] = {}
        unsent: list[int] = []
        broken: BaseException | None = None
        with _signals_held():  # a fork context starts every worker at the first submit
            for item in items:
                if broken is None:
                    try:
                        futures[self.executor.submit(_pool_worker, item)] = item[0]
                        continue
                    except BrokenExecutor as exc:
                        broken = exc
                unsent.append(item[0])
            # Python < 3.14 has no public way to end an executor's workers: kept for stop()
            self.processes = list((getattr(self.executor, "_processes", None) or {}).values())
        return futures, unsent, broken

    def close(self) -> None:
        """A normal shutdown (:meth:`~concurrent.futures.Executor.shutdown` with ``wait``);
        workers still there :data:`_EXIT_GRACE_S` later are ended, so that it always returns."""

        import threading

        shutdown = threading.Thread(
            target=self.executor.shutdown, name="gh-bt-pool-shutdown", daemon=True
        )
        shutdown.start()
        shutdown.join(_EXIT_GRACE_S)
        if shutdown.is_alive():
            log.warning("evaluation: a worker did not exit when its pool shut down; ending it")
            self._end_workers()
            shutdown.join(_EXIT_GRACE_S)

    def stop(self) -> None:
        """End the workers at once (an interrupted evaluation); waits for none of their trials."""

        self.executor.shutdown(wait=False, cancel_futures=True)
        self._end_workers()

    def exit_codes(self) -> list[int | None]:
        """The workers' exit codes (None: running, or not known); read after :meth:`close`."""

        codes: list[int | None] = []
        for p in self.processes:
            try:
                codes.append(p.exitcode)
            except ValueError:  # closed
                codes.append(None)
        return codes

    def _end_workers(self) -> None:
        for p in self.processes:
            with contextlib.suppress(ValueError, OSError):
                p.terminate()  # SIGTERM: the workers have its default action
        if not self._wait_exit(_KILL_GRACE_S):
            for p in self.processes:
                with contextlib.suppress(ValueError, OSError):
                    p.kill()
            self._wait_exit(_KILL_GRACE_S)

    def _wait_exit(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for every worker to exit; True when they all have."""

        deadline = time.monotonic() + timeout
        while True:
            sentinels = []
            for p in self.processes:
                with contextlib.suppress(ValueError):  # a closed process has exited
                    sentinels.append(p.sentinel)
            if not sentinels:
                return True
            left = deadline - time.monotonic()
            if len(wait_for_exits(sentinels, timeout=max(0.0, left))) == len(sentinels):
                return True
            if left <= 0.0:
                return False


def _run_round(
    pool: _Pool, items: Sequence[_Item], started: Any, finish: Callable[[int, TrialResult], None]
) -> tuple[list[int], list[int], BaseException | None]:
    """Run ``items`` on ``pool``, ``finish(i, result)`` as each trial ends. Returns the trials
    lost when a worker died (those that had started, those that had not) and the pool's error
    (None when every trial ended)."""

    specs = {i: spec for i, spec, _ in items}
    futures, lost, broken = pool.submit(items)  # lost: not sent, the pool broke first
    for fut in as_completed(futures):
        i = futures[fut]
        exc = fut.exception()
        if exc is None:
            finish(*fut.result())
        elif isinstance(exc, BrokenExecutor):
            lost.append(i)
            broken = exc
        else:  # the trial's item or its result could not travel (pickling)
            reason = f"{type(exc).__name__}: {exc}"
            finish(i, trial_result(specs[i], status="error", reason=reason))
    lost.sort()
    return [i for i in lost if started[i]], [i for i in lost if not started[i]], broken


def _run_parallel(items: list[_Item], jobs: int, finish: Finish, backend: Backend) -> None:
    """Run ``items`` (trial ``i`` is ``items[i]``) in rounds of ``jobs`` workers of ``backend``,
    ``finish(i, result)`` as each trial ends.

    A worker that dies (killed, a crash in native code) ends its round (a process pool breaks:
    every trial of it that had not ended is lost). The trials that had not started go on in a
    fresh round; each trial that was running is retried once, alone (a death there is its
    own), and becomes an ``error`` result if its worker dies too. Rounds that break twice in a
    row before any trial starts end the remaining trials as errors. An exception here
    (SystemExit from SIGTERM, KeyboardInterrupt) ends the workers at once and propagates.
    """

    todo = list(items)
    fruitless = 0
    while todo:
        r = backend.run_round(min(jobs, len(todo)), todo, finish)
        if r.broken is None:
            return
        log.warning(
            "evaluation: a worker process died (%s); %d trial(s) to retry alone, %d to rerun",
            r.broken,
            len(r.died),
            len(r.unstarted),
        )
        for i in r.died:
            _retry_alone(items[i], backend, finish)
        fruitless = fruitless + 1 if len(r.unstarted) == len(todo) else 0
        todo = [items[i] for i in r.unstarted]
        if todo and fruitless >= 2:
            reason = f"the worker pool broke before the trial started, twice: {r.broken}"
            for i, spec, _ in todo:
                finish(i, trial_result(spec, status="error", reason=reason))
            return


def _retry_alone(item: _Item, backend: Backend, finish: Finish) -> None:
    """Trial ``item`` again, alone (:meth:`Backend.run_round` with ``retry``); an ``error``
    result naming how the worker died if it dies again."""

    i, spec, _ = item
    r = backend.run_round(1, [item], finish, retry=True)
    if r.broken is None:
        return
    if r.died:
        reason = f"its worker process died ({r.how}), on the retry {backend.retry_on} too"
    else:
        reason = f"the worker pool broke before the retry started ({r.how}): {r.broken}"
    log.warning(
        "evaluation: trial %s/%s #%d: %s", spec.condition, spec.controller, spec.index, reason
    )
    finish(i, trial_result(spec, status="error", reason=reason))


class _ProcessPools:
    """The default :class:`Backend`: each round on a fresh :class:`_Pool` of worker processes
    of this machine, closed after it (stopped if the round raises); a retry on a fresh pool of
    one worker. ``total``: the number of trials of the evaluation (their started flags)."""

    retry_on = "on a fresh pool"

    def __init__(self, total: int):
        self.ctx = multiprocessing.get_context(
            "fork" if sys.platform.startswith("linux") else "spawn"
        )
        self.started = self.ctx.RawArray("b", total)

    def run_round(
        self, workers: int, items: Sequence[_Item], finish: Finish, *, retry: bool = False
    ) -> Round:
        if retry:
            for i, _, _ in items:
                self.started[i] = 0
        pool = _Pool(workers, self.ctx, self.started)
        try:
            died, unstarted, broken = _run_round(pool, items, self.started, finish)
            pool.close()
        except BaseException:
            pool.stop()
            raise
        codes = pool.exit_codes()
        how = how_it_died(codes[0] if len(codes) == 1 else None)
        return Round(died, unstarted, broken, how)


class Progress:
    """A progress bar on a terminal, plain lines otherwise (to ``stream``, normally stderr)."""

    def __init__(self, stream: Any, total: int, *, tty: bool | None = None, width: int = 30):
        self.stream = stream
        self.total = total
        self.tty = stream.isatty() if tty is None else tty
        self.width = width
        self.t0 = time.perf_counter()
        self._last_line = 0.0

    def __call__(self, done: int, total: int, result: TrialResult) -> None:
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / done * (total - done) if done else 0.0
        what = f"{result.condition}/{result.controller} #{result.index} {result.status}"
        if self.tty:
            filled = int(self.width * done / max(total, 1))
            bar = "#" * filled + "-" * (self.width - filled)
            self.stream.write(
                f"\r[{bar}] {done}/{total} {elapsed:5.0f} s, ~{eta:4.0f} s left  {what:<32}"
            )
            if done == total:
                self.stream.write("\n")
        else:
            now = time.perf_counter()
            if done == total or now - self._last_line >= 10.0 or done == 1:
                self._last_line = now
                self.stream.write(
                    f"eval: {done}/{total} trials, {elapsed:.0f} s, ~{eta:.0f} s left ({what})\n"
                )
        self.stream.flush()
