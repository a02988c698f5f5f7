"""One ROS 2 context for one gh-bt command: its arguments, its nodes, its spinning.

:class:`Session` initialises a private rclpy context from the user's ``--ros-args`` (remapping
``-r from:=to``, parameters ``-p use_sim_time:=true``, ...), without rclpy's signal handlers:
Ctrl-C stays a ``KeyboardInterrupt`` in the main thread, so the executive can still publish a
zero velocity before the context goes down. The QoS profiles of every topic are here
(docs/ros2.md lists them), and the conversions between ROS stamps and seconds.

Fast DDS: a depth frame (814 KB at 848x480) does not fit Fast DDS's default shared-memory
segment, and best-effort frames that do not fit are mostly lost between processes. Unless a
Fast DDS profile is already set (``FASTDDS_DEFAULT_PROFILES_FILE``), or another middleware is
chosen (``RMW_IMPLEMENTATION``), :func:`use_fastdds_profile` gives gh-bt's participants the
profile :data:`LARGE_FRAMES_PROFILE` (16 MB segment, 4 MB socket buffers), or with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` :data:`LOOPBACK_PROFILE` (the same, and UDP only on
127.0.0.1).

Executor: rclpy's events executor (``rclpy.experimental``, C++), where rclpy has it. The
single-threaded executor builds its wait set again in Python for every wait, about half a
millisecond here with a node's publishers, subscriptions and their QoS events; with ``/clock``
at 100 Hz of simulated time that was half the CPU of both ``gh-bt run --robot ros2`` and
``gh-bt ros2 sim``. ``GH_BT_ROS2_EXECUTOR=single`` asks for the single-threaded one; it is also
used where the events executor is missing or cannot start (it turns on ``faulthandler`` on
``sys.stderr``, which a host that embeds gh-bt may have replaced by an object without a file).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import queue
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.signals import SignalHandlerOptions

from gh_bt.ros2 import Ros2Error

__all__ = [
    "CLOCK_QOS",
    "COMMAND_QOS",
    "LARGE_FRAMES_PROFILE",
    "LATCHED_QOS",
    "LOOPBACK_PROFILE",
    "SENSOR_QOS",
    "STATUS_QOS",
    "EXECUTOR_ENV",
    "Session",
    "counted",
    "interrupts_kept",
    "make_executor",
    "stamp_msg",
    "stamp_s",
    "use_fastdds_profile",
]

log = logging.getLogger(__name__)

#: How many interrupts (Ctrl-C, and the SIGTERM that gh-bt's ROS 2 commands take as one) have
#: been raised through :func:`counted` handlers. A ``KeyboardInterrupt`` raised while rclpy's
#: C++ side converts a message (taking one in the executor's wait, publishing one) is swallowed
#: by pybind11, which raises ``RuntimeError("Unable to convert call argument ...")`` instead:
#: :func:`interrupts_kept` tells such an error from a real one by this count.
_interrupts = [0]


def counted(handler: Any) -> Callable[[int, Any], None]:
    """The signal handler ``handler`` (a function, ``SIG_DFL`` or ``SIG_IGN``), counting for
    :func:`interrupts_kept` each signal on which it raises. ``SIG_DFL`` (and a handler set
    outside Python) raises ``KeyboardInterrupt``; ``SIG_IGN`` still ignores the signal."""

    def handle(signum: int, frame: Any) -> None:
        if handler == signal.SIG_IGN:
            return
        if not callable(handler):
            _interrupts[0] += 1
            raise KeyboardInterrupt
        try:
            handler(signum, frame)
        except BaseException:
            _interrupts[0] += 1
            raise

    return handle


@contextlib.contextmanager
def interrupts_kept() -> Iterator[None]:
    """A ``RuntimeError`` out of the block, when an interrupt was counted (:func:`counted`)
    while it ran, is raised as the ``KeyboardInterrupt`` it replaced."""

    seen = _interrupts[0]
    try:
        yield
    except RuntimeError as exc:
        if _interrupts[0] == seen:
            raise
        raise KeyboardInterrupt from exc


#: images, camera info, range and on-rail readings: best effort, the newest 5, volatile (a
#: best-effort subscriber also takes a reliable publisher's messages)
SENSOR_QOS: QoSProfile = qos_profile_sensor_data
#: /velocity_command and /wheel_set: reliable, keep the last 10
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: /diagnostics, /rail_pose, /ground_boundary, /ground_truth/pose: reliable, the last 10
STATUS_QOS = COMMAND_QOS
#: /gh_bt/tree: reliable and transient-local, so a late subscriber gets the newest tree
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /clock as the simulator publishes it (rclpy's time source subscribes best effort, depth 1)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


#: the Fast DDS profile for large frames on a robot's network
LARGE_FRAMES_PROFILE = Path(__file__).with_name("fastdds_large_frames.xml")
#: the same on the loopback interface only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
LOOPBACK_PROFILE = Path(__file__).with_name("fastdds_loopback.xml")


def use_fastdds_profile() -> Path | None:
    """Point Fast DDS at gh-bt's profile for large frames, unless the user chose a profile or
    another middleware; returns the profile set (None: the user's choice stands). Call it
    before the first node of the process is made."""

    if os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE") or os.environ.get(
        "FASTRTPS_DEFAULT_PROFILES_FILE"
    ):
        return None
    if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return None
    local = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST"
    profile = LOOPBACK_PROFILE if local else LARGE_FRAMES_PROFILE
    os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
    return profile


def stamp_s(stamp: Any) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""

    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def stamp_msg(t: float) -> TimeMsg:
    """The ``builtin_interfaces/Time`` of ``t`` seconds (rounded to the nanosecond)."""

    ns = round(float(t) * 1e9)
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _rcl_reason(exc: BaseException) -> str:
    """rcl's reason without its source locations (``..., at /path/file.c:238``)."""

    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    text = text.removeprefix("failed to initialize rcl: ")
    for cut in (". Error:", ", at /"):
        text = text.split(cut, 1)[0]
    return text


class _Held:
    """What C code wrote to stderr in a block; ``drop()`` to keep it from being written."""

    def __init__(self) -> None:
        self.keep = True

    def drop(self) -> None:
        self.keep = False


@contextlib.contextmanager
def _stderr_held() -> Iterator[_Held]:
    """Hold what C code writes to stderr (fd 2) in the block; write it out at the end unless
    the block called ``drop()``."""

    import sys
    import tempfile

    held = _Held()
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real stderr (embedded): nothing to hold
        yield held
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read()
            if text and held.keep:
                os.write(2, text)


#: the environment variable that chooses the executor: ``events`` (the default) or ``single``
EXECUTOR_ENV = "GH_BT_ROS2_EXECUTOR"


def make_executor(context: Context) -> Executor:
    """The executor of a session's ``context`` (see the module docstring)."""

    choice = os.environ.get(EXECUTOR_ENV, "events").strip().lower() or "events"
    if choice not in ("events", "single"):
        raise Ros2Error(f"{EXECUTOR_ENV}={choice!r}: expected events or single")
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except (ImportError, io.UnsupportedOperation, AttributeError, ValueError) as exc:
            log.debug("the events executor is not available (%s): the single-threaded one", exc)
    return SingleThreadedExecutor(context=context)


class Session:
    """A private rclpy context with its nodes and one executor (:func:`make_executor`).

    Args:
        ros_args: what followed ``--ros-args`` on the command line (remaps, parameters).

    Raises :class:`~gh_bt.ros2.Ros2Error` for arguments rcl refuses.
    """

    def __init__(self, ros_args: Sequence[str] = ()) -> None:
        use_fastdds_profile()
        self.context = Context()
        argv = ["gh-bt", "--ros-args", *ros_args] if ros_args else ["gh-bt"]
        with _stderr_held() as said:
            try:
                rclpy.init(
                    args=argv, context=self.context, signal_handler_options=SignalHandlerOptions.NO
                )
            except Exception as exc:  # rcl's parse errors come as several types
                said.drop()  # rcl's own log line says it again: one line is enough
                raise Ros2Error(f"--ros-args {' '.join(ros_args)}: {_rcl_reason(exc)}") from None
        try:
            self.executor = make_executor(self.context)
        except Ros2Error:
            rclpy.shutdown(context=self.context)
            raise
        # Ctrl-C in the main thread is counted, so that one pybind11 swallowed while the
        # executor took a message still ends the command as an interrupt (interrupts_kept)
        self._sigint: tuple[Any, Any] | None = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGINT)
            ours = counted(previous)
            signal.signal(signal.SIGINT, ours)
            self._sigint = (previous, ours)
        self.nodes: list[Node] = []
        self._thread: threading.Thread | None = None
        self._calls: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._closed = False

    def node(self, name: str) -> Node:
        """A node of this context, spun by :attr:`executor`."""

        try:
            node = Node(name, context=self.context)
        except Exception as exc:  # a parameter of the wrong type (-p use_sim_time:=maybe), ...
            raise Ros2Error(f"node {name}: {_rcl_reason(exc)}") from None
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    @property
    def ok(self) -> bool:
        return not self._closed and self.context.ok()

    def spin_once(self, timeout_s: float) -> None:
        """Run the callbacks that are ready, waiting up to ``timeout_s`` for one."""

        with contextlib.suppress(ExternalShutdownException), interrupts_kept():
            self.executor.spin_once(timeout_sec=max(0.0, timeout_s))

    def spin(self) -> None:
        """Run callbacks until the context is shut down (or Ctrl-C)."""

        while self.ok:
            while not self._calls.empty():
                self._calls.get_nowait()()
            self.spin_once(0.1)

    def call_between_spins(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` in the spinning thread between two waits (at once without one): what
        must not race the executor's wait, such as destroying a subscription."""

        thread = self._thread
        if thread is None or not thread.is_alive() or thread is threading.current_thread():
            fn()
            return
        self._calls.put(fn)
        self.executor.wake()

    def spin_in_background(self) -> None:
        """Run callbacks in a daemon thread until :meth:`close`."""

        if self._thread is None:
            self._thread = threading.Thread(target=self.spin, name="gh-bt-ros2", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop spinning, destroy the nodes and shut the context down (idempotent)."""

        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._sigint is not None and signal.getsignal(signal.SIGINT) is self._sigint[1]:
            signal.signal(signal.SIGINT, self._sigint[0])
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001 - tearing down must go on
            log.debug("executor shutdown failed", exc_info=True)
        for node in self.nodes:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001
                log.debug("destroying %s failed", node.get_name(), exc_info=True)
        if self.context.ok():
            rclpy.shutdown(context=self.context)

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
