"""Trials as Ray tasks: :func:`gh_bt.evaluation.parallel.run_trials` on a Ray cluster.

::

    with RayCluster(address=None, cpus=2) as cluster:       # a local Ray on 127.0.0.1
        results = run_trials(specs, cluster.workers, backend=cluster)

:class:`RayCluster` is a :class:`~gh_bt.evaluation.parallel.Backend`: it runs a round of trials
as Ray tasks (one CPU each, at most ``workers`` at a time, ``finish`` called in this process as
each ends) and reports the trials whose worker died; the runner retries each of them once, alone,
and makes it an ``error`` if its worker dies again, exactly as with the process pools. Ray's own
task retries are off (``max_retries=0``), so that a trial runs at most twice whatever the backend.

With no address it starts a local Ray with ``cpus`` CPUs that listens on 127.0.0.1 only, with no
dashboard and no usage statistics, and ends it (every process it started) on exit. With an
address it joins that cluster (``ray start --head`` / ``ray start --address``, or KubeRay) and
only disconnects on exit; its nodes need gh-bt installed and the mission's files at the same
paths. Ray is imported only here, and only when a cluster is entered (``pip install
'gh-bt[cluster]'``); without it :class:`ClusterError` says what to install. Ray's messages
stay off this process's stdout (its worker-death notices go to stderr), so ``--json`` output
stays clean.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from gh_bt.errors import GhBtError
from gh_bt.evaluation.parallel import Finish, Item, Round, run_item
from gh_bt.evaluation.runner import trial_result

__all__ = ["INSTALL_HINT", "ClusterError", "RayCluster", "check_ray", "import_ray"]

log = logging.getLogger(__name__)

#: what to install for ``--cluster ray``
INSTALL_HINT = "pip install 'gh-bt[cluster]'"
#: how often a round looks up from waiting for its tasks (s): Ctrl-C and SIGTERM act this fast
_WAIT_S = 0.5
#: environment of a local Ray, set while it runs: loopback addresses only (Ray otherwise binds
#: the node's reachable address), no usage statistics sent (unless the user chose otherwise)
_LOCAL_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
_LOCAL_ENV_DEFAULTS = {"RAY_USAGE_STATS_ENABLED": "0"}


class ClusterError(GhBtError):
    """Ray is missing, or the cluster cannot be started, joined or kept to this machine."""


def check_ray() -> None:
    """:class:`ClusterError` with what to install when Ray is missing; Ray is not imported (a
    local Ray's settings must be in place when it is, :meth:`RayCluster.start`)."""

    import importlib.util

    try:
        found = importlib.util.find_spec("ray") is not None
    except (ImportError, ValueError):  # ValueError: a "ray" module without a spec
        found = False
    if not found:
        raise ClusterError(f"--cluster ray needs Ray, which is not installed: {INSTALL_HINT}")


def import_ray() -> Any:
    """The ``ray`` module; :class:`ClusterError` with what to install when it is missing."""

    try:
        import ray
    except ImportError:
        raise ClusterError(
            f"--cluster ray needs Ray, which is not installed: {INSTALL_HINT}"
        ) from None
    return ray


class RayCluster:
    """A Ray cluster to run trials on, for the duration of a ``with`` block.

    ``address``: a running cluster to join (``HOST:PORT`` of its head, ``ray://HOST:10001`` for
    Ray Client, or ``auto``); None starts a local Ray of ``cpus`` CPUs (default: all cores).
    ``workers``: how many trials run at a time (``cpus``; on a joined cluster its CPUs unless
    ``cpus`` is given).
    """

    retry_on = "on another Ray worker"

    def __init__(self, address: str | None = None, cpus: int | None = None):
        self.address = address
        self.cpus = cpus
        self.workers = 0
        self._ray: Any = None
        self._task: Any = None
        self._stack = contextlib.ExitStack()

    # the cluster ---------------------------------------------------------------------------

    def __enter__(self) -> RayCluster:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start the local Ray or join the cluster (:class:`ClusterError` when it cannot)."""

        try:
            self._start()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Disconnect; a local Ray ends with every process it started. Idempotent."""

        self._task = None
        self._stack.close()

    def _start(self) -> None:
        from gh_bt.evaluation.parallel import default_jobs

        local = self.address is None
        if local:
            self._stack.enter_context(_environment(_LOCAL_ENV, _LOCAL_ENV_DEFAULTS))
        ray = import_ray()
        if ray.is_initialized():
            raise ClusterError("--cluster ray: this process is already connected to a Ray cluster")
        # Ray's driver prints worker-death notices to sys.stdout: they go to stderr instead
        self._stack.enter_context(contextlib.redirect_stdout(sys.stderr))
        kwargs: dict[str, Any] = {
            "log_to_driver": False,  # the workers' output stays in Ray's log files
            "logging_level": logging.WARNING,
        }
        if local:
            cpus = self.cpus or default_jobs()
            kwargs.update(num_cpus=cpus, include_dashboard=False, _node_ip_address="127.0.0.1")
        where = "start a local Ray" if local else f"join the Ray cluster at {self.address}"
        if not local:
            _check_reachable(str(self.address))  # Ray would retry an unreachable head for ever
        try:
            with _sigterm_kept():  # ray.init installs its own SIGTERM handler
                # "local": a new Ray even when RAY_ADDRESS or a running one on this machine
                # would be found by the default
                ray.init(address=self.address or "local", **kwargs)
        except Exception as exc:
            with contextlib.suppress(Exception):
                ray.shutdown()  # whatever it had started
            raise ClusterError(f"--cluster ray: cannot {where}: {_first_line(exc)}") from None
        self._stack.callback(ray.shutdown)  # a local Ray: ends every process it started
        self._ray = ray
        if local:
            address = ray.get_runtime_context().gcs_address
            if not address.startswith("127.0.0.1:"):
                raise ClusterError(
                    f"--cluster ray: the local Ray listens on {address}, not on 127.0.0.1 "
                    "(was Ray imported before with other settings?)"
                )
            self.workers = cpus
        else:
            self.workers = self.cpus or int(ray.cluster_resources().get("CPU", 0))
            if self.workers < 1:
                raise ClusterError(f"--cluster ray: the cluster at {self.address} has no CPUs")
        # Ray's own retries off: the runner retries a trial whose worker died, once
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_item)
        log.info(
            "evaluation: Ray cluster %s, %d workers",
            address if local else self.address,
            self.workers,
        )

    # the backend ---------------------------------------------------------------------------

    def run_round(
        self, workers: int, items: Sequence[Item], finish: Finish, *, retry: bool = False
    ) -> Round:
        """Run ``items`` as Ray tasks, at most ``workers`` at a time; ``finish`` as each ends.
        A task whose worker (or node) died is reported in the round's ``died``; the others run
        on (a Ray worker's death is its own task's). A task that fails otherwise (its trial or
        result cannot travel, say) is an ``error`` result of that trial. An exception here
        cancels the round's tasks and propagates."""

        if self._task is None:
            raise RuntimeError("RayCluster.run_round outside its with block")
        ray = self._ray
        died_errors = _death_errors(ray)
        queue = list(items)
        specs = {i: spec for i, spec, _ in items}
        pending: dict[Any, int] = {}
        out = Round()
        try:
            with _sigterm_between_waits() as check_sigterm:
                while queue or pending:
                    while queue and len(pending) < workers:
                        item = queue.pop(0)
                        pending[self._task.remote(item)] = item[0]
                    ready, _ = ray.wait(list(pending), num_returns=1, timeout=_WAIT_S)
                    check_sigterm()
                    for ref in ready:
                        i = pending.pop(ref)
                        try:
                            result = ray.get(ref)
                        except died_errors as exc:
                            out.died.append(i)
                            out.broken = exc
                            out.how = type(exc).__name__
                            continue
                        except ray.exceptions.RayError as exc:
                            cause = getattr(exc, "cause", None) or exc
                            reason = f"{type(cause).__name__}: {_first_line(cause)}"
                            finish(i, trial_result(specs[i], status="error", reason=reason))
                            continue
                        finish(*result)
        except BaseException:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise
        out.died.sort()
        return out


def _death_errors(ray: Any) -> tuple[type[BaseException], ...]:
    """Ray's exceptions for a task whose worker process or node died under it."""

    names = ("WorkerCrashedError", "NodeDiedError", "LocalRayletDiedError", "OutOfMemoryError")
    return tuple(getattr(ray.exceptions, n) for n in names if hasattr(ray.exceptions, n))


#: how long the head of a cluster to join may take to accept a connection (s)
_CONNECT_TIMEOUT_S = 10.0


def _check_reachable(address: str) -> None:
    """:class:`ClusterError` unless ``HOST:PORT`` accepts a TCP connection within
    :data:`_CONNECT_TIMEOUT_S` (``auto`` and ``ray://`` addresses are left to Ray)."""

    import socket

    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ClusterError(f"--ray-address must be HOST:PORT, ray://HOST:PORT or auto: {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), _CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise ClusterError(
            f"--cluster ray: no Ray cluster answers at {address}: {exc.strerror or exc}"
        ) from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


@contextlib.contextmanager
def _environment(values: dict[str, str], defaults: dict[str, str]) -> Any:
    """``values`` set (and ``defaults`` where unset) in the environment, then restored."""

    keys = {**defaults, **values}
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update(values)
    for k, v in defaults.items():
        os.environ.setdefault(k, v)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _sigterm_between_waits() -> Any:
    """SIGTERM noted while a round waits on Ray, then raised as ``SystemExit(128 + SIGTERM)``
    by the check this yields (called between waits): an exception raised by a handler inside
    Ray's wait comes out of it as ``SystemExit(1)``, losing the signal. Off the main thread the
    check does nothing."""

    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    got: list[int] = []

    def check() -> None:
        if got:
            raise SystemExit(128 + got[0])

    old = signal.signal(signal.SIGTERM, lambda signum, frame: got.append(signum))
    try:
        yield check
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def _sigterm_kept() -> Any:
    """This process's SIGTERM handler as it was before the block (``ray.init`` replaces it)."""

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGTERM)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
