"""Runs trials: one mission from one randomized arrival in the simulator, measured from truth.

``run_trial(spec)`` is a pure function of its :class:`~gh_bt.evaluation.trials.TrialSpec`: the
simulator is seeded from the spec, so a trial gives the same numbers in any process, in any
order. A trial whose spec says ``calibrate_camera`` is *commissioned* first: its camera is
calibrated on rail 0 (:func:`commission_camera`, a separate simulated robot with the same mount
error) and the mission's robot believes the calibrated camera. Every kind of trial (these, the
fault trials of :mod:`gh_bt.evaluation.faults`) runs through one pipeline, :func:`run_in_sim`,
and starts its result with :func:`trial_result`.

``run_trials(specs, jobs)`` farms the trials out to ``jobs`` worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`) and returns the results in the order of
``specs`` whatever the number of jobs. A worker dies of SIGTERM and SIGINT (their default
action, not the parent's handlers); a trial whose worker dies is retried once on a fresh pool,
then reported as an ``error`` result; the pools always end (a normal shutdown, else their
workers are terminated).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import BrokenExecutor, Future, ProcessPoolExecutor, as_completed
from multiprocessing.connection import wait as wait_for_exits
from typing import Any, TypeVar

from gh_bt.evaluation.metrics import TrialResult, rail_change_time
from gh_bt.evaluation.observer import RunTruth, TruthObserver
from gh_bt.evaluation.trials import TrialSpec
from gh_bt.sim.mount import MountError
from gh_bt.sim.pose import Pose2D

__all__ = [
    "CALIBRATION_FRAMES",
    "CALIBRATION_MIN_RAIL_M",
    "CALIBRATION_RAIL_X_M",
    "Progress",
    "ProgressFn",
    "TrialModel",
    "arrival_pose",
    "commission_camera",
    "default_jobs",
    "how_it_died",
    "make_robot",
    "run_in_sim",
    "run_trial",
    "run_trials",
    "trial_result",
]

ProgressFn = Callable[[int, int, TrialResult], None]
R = TypeVar("R", bound=TrialResult)

log = logging.getLogger(__name__)


def default_jobs() -> int:
    """All the cores this process may use."""

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def arrival_pose(world: Any, standoff_m: float, offset_m: float, yaw_deg: float) -> Pose2D:
    """The start pose in front of rail 0: origin ``standoff_m`` before the aisle edge, rail 0's
    centreline ``offset_m`` to the left of the robot origin (along the robot's y axis), turned
    ``yaw_deg`` (deg, +CCW)."""

    yaw = math.radians(yaw_deg)
    y = world.rail_centre_y(0) - offset_m * math.cos(yaw)
    return Pose2D(world.edge_x_m - standoff_m, y, yaw)


class TrialModel:
    """Changes to the simulated robot for one trial; the default changes nothing.

    What-if experiments (:mod:`gh_bt.evaluation.calibration`) and fault injection subclass it:
    ``world`` and ``description`` may return changed copies, ``mount_error`` the camera's true
    mount error (relative to the description's camera; it is given the trial's as-built one),
    ``wrap`` may put a layer between the executive and the simulator (it must keep ``world``, ``truth``, ``description``,
    ``camera`` and ``clock``), and ``patch`` is a context manager held for the whole run.
    Subclasses must be picklable (they travel to the worker processes).
    """

    name = "as built"

    def world(self, world: Any) -> Any:
        return world

    def description(self, description: Any) -> Any:
        return description

    def mount_error(self, error: MountError) -> MountError:
        return error

    def wrap(self, robot: Any) -> Any:
        return robot

    def patch(self) -> contextlib.AbstractContextManager[Any]:
        return contextlib.nullcontext()


def make_robot(
    mission: Any,
    condition: str,
    seed: int,
    start: Callable[[Any], Pose2D] | None,
    model: TrialModel | None = None,
    *,
    mount_error: MountError | None = None,
    believed: Any = None,
    min_rail_length_m: float = 0.0,
) -> Any:
    """The simulator robot for ``mission`` (world from the mission, else from its layout),
    placed at ``start(world)`` (None: the simulator's default), with ``model``'s changes.

    ``mount_error``: the camera's true mount relative to the description's (passed through
    ``model.mount_error``); ``believed``: the camera the robot believes in (default the
    description's, e.g. a calibrated one). The simulator renders through the true camera.
    ``min_rail_length_m``: rails shorter than this are lengthened (the calibration's stand).
    """

    from gh_bt.description import RobotDescription
    from gh_bt.robots import RobotOptions, build_robot, sim_world

    model = model or TrialModel()
    description = model.description(RobotDescription.load(mission.robot))
    world = model.world(sim_world(mission))
    if world.rail_length_m < min_rail_length_m:
        world = dataclasses.replace(world, rail_length_m=float(min_rail_length_m))
    error = model.mount_error(mount_error or MountError())
    true_mount = error.apply(description.camera.mount)
    camera = believed if believed is not None else description.camera
    robot = build_robot(
        RobotOptions(
            "sim",
            world=world,
            description=description,
            condition=condition,
            seed=seed,
            start=start(world) if start is not None else None,
            camera=camera,
            mount_error=MountError.between(camera.mount, true_mount),
        )
    )
    return model.wrap(robot)


#: depth frames measured by the commissioning calibration of a trial's camera
CALIBRATION_FRAMES = 30
#: where the commissioning calibration stands the robot: rail 0, this far in (m)
CALIBRATION_RAIL_X_M = 3.0
#: the calibration needs this much straight rail (m); a shorter test layout is lengthened for it
CALIBRATION_MIN_RAIL_M = 10.0


def commission_camera(mission: Any, spec: TrialSpec, model: TrialModel | None = None) -> Any:
    """Calibrate trial ``spec``'s camera the way a technician commissions the robot: a
    simulated robot with the trial's mount error (and ``model``'s changes) stands on rail 0,
    :data:`CALIBRATION_RAIL_X_M` in (rails shorter than :data:`CALIBRATION_MIN_RAIL_M`
    lengthened: a technician picks a long straight rail), and :func:`gh_bt.perception.extrinsics.calibrate_on_rail`
    measures :data:`CALIBRATION_FRAMES` frames; returns its
    :class:`~gh_bt.perception.extrinsics.ExtrinsicCalibration` (raises ``CalibrationError``
    when it refuses)."""

    from gh_bt.perception.extrinsics import calibrate_on_rail

    robot = make_robot(
        mission,
        spec.condition,
        spec.calibration_seed,
        None,
        model,
        mount_error=MountError(yaw_deg=spec.mount_yaw_error_deg),
        min_rail_length_m=CALIBRATION_MIN_RAIL_M,
    )
    try:
        robot.place_on_rail(0, CALIBRATION_RAIL_X_M)
        return calibrate_on_rail(robot, CALIBRATION_FRAMES)
    finally:
        robot.close()


def trial_result(
    spec: TrialSpec,
    cls: type[R] = TrialResult,  # type: ignore[assignment]
    **fields: Any,
) -> R:
    """A ``cls`` result of trial ``spec``: its identity and arrival from the spec, then
    ``fields``."""

    return cls(
        condition=spec.condition,
        controller=spec.controller,
        index=spec.index,
        seed=spec.seed,
        start_offset_m=spec.start_offset_m,
        start_yaw_deg=spec.start_yaw_deg,
        **fields,
    )


def run_in_sim(
    spec: TrialSpec,
    mission: Any,
    model: TrialModel,
    result: TrialResult,
    *,
    mount_error: MountError | None = None,
    believed: Any = None,
    log: Any = None,
    settle_s: float = 0.0,
) -> tuple[Any, Any, TruthObserver]:
    """The pipeline of every trial: ``mission`` run on trial ``spec``'s simulated robot (from the
    spec's arrival, with ``model``'s changes, :func:`make_robot`'s ``mount_error`` and
    ``believed`` camera), watched by the truth observer; then the robot left alone ``settle_s``
    more seconds and closed. Fills ``result``'s status, reason, times, rails, rail change time
    and path; returns (the closed robot, the executive's summary, the observer) for the rest.

    ``log``: the executive's JSON-lines log (a path), for looking into one trial.
    """

    from gh_bt.executive import run_mission

    standoff = mission.params.edge_distance_m
    robot = make_robot(
        mission,
        spec.condition,
        spec.seed,
        lambda world: arrival_pose(world, standoff, spec.start_offset_m, spec.start_yaw_deg),
        model,
        mount_error=mount_error,
        believed=believed,
    )
    observer = TruthObserver.for_robot(robot, path_every_s=spec.path_every_s)
    try:
        with model.patch():
            summary = run_mission(
                mission, robot, on_tick=observer, log=log, observers=RunTruth.of(robot)
            )
            if settle_s > 0.0:
                robot.clock.sleep_until(robot.clock.now() + settle_s)
    finally:
        robot.close()
    observer.read_events()  # events of the last tick (a run can end in the middle of one)
    result.status, result.reason = summary.status, summary.reason
    result.sim_time_s, result.wall_time_s = summary.sim_time_s, summary.wall_time_s
    result.rails = observer.samples()
    if summary.status == "success" and observer.t_start is not None:
        t0 = observer.t_start
        result.rail_change_time_s = rail_change_time(result.rails, t0, t0 + summary.sim_time_s)
    result.path = observer.path
    return robot, summary, observer


def run_trial(spec: TrialSpec, model: TrialModel | None = None) -> TrialResult:
    """Run one trial to the end and measure it (never raises for a fault in the run itself).

    ``model`` changes the simulated robot (what-if experiments); None runs it as built.
    """

    from gh_bt.trees import load_mission

    model = model or TrialModel()
    mission = load_mission(spec.mission).with_controller(spec.controller)
    believed = None
    if spec.calibrate_camera:
        believed = commission_camera(mission, spec, model).calibrated
    as_built = MountError(yaw_deg=spec.mount_yaw_error_deg)
    result = trial_result(
        spec,
        mount_yaw_error_deg=model.mount_error(as_built).yaw_deg,
        camera_calibrated=believed is not None,
    )
    robot, summary, observer = run_in_sim(
        spec, mission, model, result, mount_error=as_built, believed=believed
    )
    residual = robot.truth.mount_error  # what the mission's robot did not know
    result.mount_yaw_residual_deg = residual.yaw_deg
    result.mount_y_residual_mm = 1000.0 * residual.y_m
    truth = summary.truth or {}
    result.derailments = int(truth.get("derailments", observer.derailments))
    result.rail_end_contacts = int(truth.get("rail_end_contacts", observer.rail_end_contacts))
    return result


def _worker(item: tuple[int, TrialSpec, Callable[[TrialSpec], TrialResult]]) -> tuple[int, Any]:
    """Run one trial; a fault outside the run itself (building the robot, say) becomes a trial
    with status ``error`` and the reason, so that one bad trial does not end the evaluation."""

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
) -> list[TrialResult]:
    """Run every trial, ``jobs`` at a time (default: all cores); results in the order of ``specs``.

    ``trial_fn`` must be a module-level function (it is sent to the worker processes).
    ``progress(done, total, result)`` is called in this process as each trial finishes. A trial
    whose worker process dies (killed, a crash in native code) is retried once on a fresh pool,
    then becomes a result with status ``error``; the other trials still run
    (:func:`_run_parallel`). SIGTERM (as SystemExit) and Ctrl-C stop the workers at once.
    """

    jobs = default_jobs() if jobs is None else max(1, int(jobs))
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

    if jobs == 1 or total <= 1:
        for item in items:
            finish(*_worker(item))
    else:
        with _terminate_on_sigterm():
            _run_parallel(items, jobs, finish)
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


_Item = tuple[int, TrialSpec, Callable[[TrialSpec], TrialResult]]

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
    """:func:`_worker` in a pool's process; the trial's started flag is set first, so that the
    parent knows which trials were running when a worker died."""

    if _started is not None:
        _started[item[0]] = 1
    return _worker(item)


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

    def submit(self, items: Sequence[_Item]) -> dict[Future[tuple[int, Any]], int]:
        """Send ``items`` to the workers; returns each future with its trial's index."""

        with _signals_held():  # a fork context starts every worker at the first submit
            futures = {self.executor.submit(_pool_worker, item): item[0] for item in items}
            # Python < 3.14 has no public way to end an executor's workers: kept for stop()
            self.processes = list((getattr(self.executor, "_processes", None) or {}).values())
        return futures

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
    futures = pool.submit(items)
    lost: list[int] = []
    broken: BaseException | None = None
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


def _run_parallel(
    items: list[_Item], jobs: int, finish: Callable[[int, TrialResult], None]
) -> None:
    """Run ``items`` (trial ``i`` is ``items[i]``) on pools of ``jobs`` worker processes,
    ``finish(i, result)`` as each trial ends.

    A worker that dies (killed, a crash in native code) breaks its pool. The trials that had not
    started go on on a fresh pool; each trial that was running is retried once, alone on a fresh
    pool of one worker (a death there is its own), and becomes an ``error`` result if that worker
    dies too. Pools that break twice in a row before any trial starts end the remaining trials
    as errors. An exception here (SystemExit from SIGTERM, KeyboardInterrupt) ends the workers at
    once and propagates.
    """

    ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    started = ctx.RawArray("b", len(items))
    todo = list(items)
    fruitless = 0
    while todo:
        died, unstarted, broken = _pool_round(min(jobs, len(todo)), ctx, todo, started, finish)
        if broken is None:
            return
        log.warning(
            "evaluation: a worker process died (%s); %d trial(s) to retry alone, %d to rerun",
            broken,
            len(died),
            len(unstarted),
        )
        for i in died:
            _retry_alone(items[i], ctx, started, finish)
        fruitless = fruitless + 1 if len(unstarted) == len(todo) else 0
        todo = [items[i] for i in unstarted]
        if todo and fruitless >= 2:
            reason = f"the worker pool broke before the trial started, twice: {broken}"
            for i, spec, _ in todo:
                finish(i, trial_result(spec, status="error", reason=reason))
            return


def _pool_round(
    workers: int,
    ctx: Any,
    items: Sequence[_Item],
    started: Any,
    finish: Callable[[int, TrialResult], None],
    codes: list[int | None] | None = None,
) -> tuple[list[int], list[int], BaseException | None]:
    """:func:`_run_round` on a fresh :class:`_Pool` of ``workers``, closed after it (stopped if
    the round raises); the workers' exit codes are appended to ``codes``."""

    pool = _Pool(workers, ctx, started)
    try:
        result = _run_round(pool, items, started, finish)
        pool.close()
    except BaseException:
        pool.stop()
        raise
    if codes is not None:
        codes.extend(pool.exit_codes())
    return result


def _retry_alone(
    item: _Item, ctx: Any, started: Any, finish: Callable[[int, TrialResult], None]
) -> None:
    """Trial ``item`` again, alone on a fresh pool of one worker; an ``error`` result naming
    how the worker died if it dies again."""

    i, spec, _ = item
    started[i] = 0
    codes: list[int | None] = []
    died, unstarted, broken = _pool_round(1, ctx, [item], started, finish, codes)
    if broken is None:
        return
    how = how_it_died(codes[0] if codes else None)
    if died:
        reason = f"its worker process died ({how}), on the retry on a fresh pool too"
    else:
        reason = f"the worker pool broke before the retry started ({how}): {broken}"
    log.warning(
        "evaluation: trial %s/%s #%d: %s", spec.condition, spec.controller, spec.index, reason
    )
    finish(i, trial_result(spec, status="error", reason=reason))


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
