"""The recorder: a tick observer that hands each tick to a writer thread.

On the tick, :class:`Recorder` only captures (see :mod:`gh_bt.recording.channels`) and puts the
capture on a queue; it measures what that costs (:attr:`Recorder.tick_times`). A writer thread
turns the captures into messages and gives them to its sinks: an MCAP file
(:class:`~gh_bt.recording.mcap_file.McapFile`) and/or the live Foxglove server
(:class:`~gh_bt.recording.live.FoxgloveServer`).

A sink that fails (a full disk, a file that cannot be written) is dropped with one warning and
the mission goes on. :meth:`Recorder.close` (called at the end of the run, again by the command
line on any way out, and at interpreter exit) drains the queue and closes every sink, so an
MCAP file always ends with its summary and indexes; a second Ctrl-C while it drains stops
converting and closes the file with what it has.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

from gh_bt.executive.observer import Tick, TickObserver
from gh_bt.recording.channels import EventItem, Item, StartItem, TickItem, Translator
from gh_bt.recording.tree_text import TreeShape

__all__ = ["Recorder", "Sink", "TimedPerception", "build_recorder"]

log = logging.getLogger(__name__)

_STOP = object()

#: the writer's pause between batches of captures (s)
BATCH_S = 0.01


class Sink(Protocol):
    """Where the writer thread puts messages (an MCAP file, a live server)."""

    @property
    def describe(self) -> str: ...

    def wants(self, topic: str) -> bool: ...

    def write(self, topic: str, log_ns: int, msg: dict[str, Any]) -> None: ...

    def close(self) -> None: ...

    def abort(self) -> None: ...


class TimedPerception:
    """Wraps a perception and keeps how long its last ``measure`` took (``latency_ms`` in the
    recorded ``/diagnostics``); everything else is the wrapped perception's."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.last_latency_s: float | None = None

    def measure(self, frame: Any, want: Any = None) -> Any:
        t0 = time.perf_counter()
        m = self.inner.measure(frame, want)
        self.last_latency_s = time.perf_counter() - t0
        return m

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class Recorder(TickObserver):
    """Records a run to its sinks off the tick path (see the module docstring).

    Args:
        sinks: where the messages go (at least one).
        true_pose: returns the simulator's true pose (``x``, ``y``, ``yaw`` in the world) for
            ``world -> base_link_true``; None off the simulator. Read on every tick.
        max_backlog_frames: depth frames the writer may fall behind by (each holds its image).
        wait_when_behind: then wait for the writer (a simulated run, which only slows down);
            otherwise stop recording with one warning (a real robot: the mission goes on).
    """

    def __init__(
        self,
        sinks: Sequence[Sink],
        *,
        true_pose: Callable[[], Any] | None = None,
        max_backlog_frames: int = 128,
        wait_when_behind: bool = True,
    ):
        self.sinks: list[Sink] = list(sinks)
        self.true_pose = true_pose
        self.wait_when_behind = wait_when_behind
        # Frames handed to the writer and frames it is done with: each count is written by one
        # thread only and read by the other, so no lock is shared between the tick and the
        # writer (a Ctrl-C inside the tick could leave a lock taken, and the writer waiting for
        # it forever: a semaphore once did).
        self._max_frames = int(max_backlog_frames)
        self._frames_in = 0
        self._frames_out = 0
        self._behind = False
        #: how long each ``on_tick`` took on the tick thread (s)
        self.tick_times: list[float] = []
        #: the warnings given (one per sink that failed)
        self.warnings: list[str] = []
        #: CPU time the writer thread used (s), once closed
        self.writer_cpu_s = 0.0
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._shape: TreeShape | None = None
        self._translator: Translator | None = None
        self._perception: Any = None
        self._active = bool(self.sinks)
        self._abandon = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="gh-bt-recorder", daemon=True)
        self._thread.start()
        atexit.register(self.close)

    # -- the tick thread ---------------------------------------------------------------------
    def _pose(self) -> tuple[float, float, float] | None:
        if self.true_pose is None:
            return None
        p = self.true_pose()
        return (float(p.x), float(p.y), float(p.yaw))

    def on_start(self, ex: Any) -> None:
        self._shape = TreeShape(ex.root)
        self._perception = ex.perception
        params = getattr(ex.perception, "params", None)
        self._translator = Translator(self._shape, params, self._wanted)
        item = StartItem(ex.clock.now(), ex.robot.camera, self._pose(), self._shape.capture())
        self._queue.put(item)

    def on_tick(self, ex: Any, tick: Tick) -> None:
        if not self._active or self._shape is None:
            return
        t0 = time.perf_counter()
        tree = self._shape.capture() if tick.status_changes else None
        if tick.correction is None:
            item = TickItem(tick, self._pose(), tree)
        else:
            while self._frames_in - self._frames_out >= self._max_frames:
                if not self.wait_when_behind:
                    self._behind, self._active = True, False  # the writer stops all (see _run)
                    self._queue.put(None)
                    return
                if not self._thread.is_alive():
                    return
                time.sleep(0.001)
            tip = ex.root.tip()
            latency = getattr(self._perception, "last_latency_s", None)
            running = "" if tip is None else tip.name
            item = TickItem(tick, self._pose(), tree, running, ex.current_rail, latency)
            self._frames_in += 1
        self._queue.put(item)
        self.tick_times.append(time.perf_counter() - t0)

    def on_event(self, ex: Any, event: Any) -> None:
        if self._active:
            self._queue.put(EventItem(float(getattr(event, "t", ex.clock.now())), event))

    def on_end(self, ex: Any, summary: Any) -> None:
        self.close()

    # -- the writer thread -------------------------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        return any(s.wants(topic) for s in self.sinks)

    def _drop(self, sink: Sink, exc: BaseException) -> None:
        """One warning, the sink closed as far as it can be, the mission goes on."""

        text = f"{sink.describe} stopped: {exc}; the mission goes on"
        self.warnings.append(text)
        log.warning("%s", text)
        self.sinks.remove(sink)
        self._active = bool(self.sinks)
        sink.abort()

    def _stop_all(self, why: str) -> None:
        """Close every sink (valid files) with one warning; the mission goes on."""

        for sink in tuple(self.sinks):
            text = f"{sink.describe} stopped: {why}; the mission goes on"
            self.warnings.append(text)
            log.warning("%s", text)
            self.sinks.remove(sink)
            try:
                sink.close()
            except Exception:
                sink.abort()

    def _items(self) -> Iterator[Item | None]:
        """The queued captures in order, taken in batches: after each batch the writer sleeps
        :data:`BATCH_S`, so it wakes at most ~100 times a second however fast the run ticks
        (fewer hand-overs of the interpreter lock between the tick and the writer)."""

        while True:
            batch = [self._queue.get()]
            with contextlib.suppress(queue.Empty):
                while len(batch) < 1000:
                    batch.append(self._queue.get_nowait())
            for item in batch:
                if item is _STOP:
                    return
                yield item
            time.sleep(BATCH_S)

    def _run(self) -> None:
        last_ns = 0
        for item in self._items():
            frame = isinstance(item, TickItem) and item.tick.correction is not None
            try:
                if self._behind and self.sinks:
                    self._stop_all("the writer fell too far behind (the disk is too slow)")
                if self._abandon or not self.sinks or self._translator is None or item is None:
                    continue
                outs = self._translator.translate(item)  # type: ignore[arg-type]
            except Exception:  # one bad item must not lose the rest of the recording
                log.exception("recording: a %s could not be converted", type(item).__name__)
                continue
            finally:
                if frame:
                    self._frames_out += 1
            for topic, t, msg in outs:
                ns = max(last_ns, round(t * 1e9))  # log times never go backwards
                last_ns = ns
                for sink in tuple(self.sinks):
                    try:
                        if sink.wants(topic):
                            sink.write(topic, ns, msg)
                    except Exception as exc:
                        self._drop(sink, exc)
        for sink in tuple(self.sinks):
            try:
                sink.close()
            except Exception as exc:
                self.warnings.append(f"{sink.describe}: closing failed: {exc}")
                log.warning("%s: closing failed: %s", sink.describe, exc)
        self.writer_cpu_s = time.thread_time()

    # -- the end -----------------------------------------------------------------------------
    def close(self) -> None:
        """Write what is queued, close every sink and stop the writer thread (idempotent)."""

        if self._closed:
            return
        self._closed = True
        self._active = False
        atexit.unregister(self.close)
        self._queue.put(_STOP)
        try:
            self._thread.join()
        except KeyboardInterrupt:  # a second Ctrl-C: close the file with what it has
            self._abandon = True
            self._thread.join()
            raise

    @property
    def backlog(self) -> int:
        """Captures waiting for the writer thread."""

        return self._queue.qsize()


def build_recorder(
    record: str | None,
    *,
    overlay: bool = True,
    foxglove: tuple[str, int] | None = None,
    true_pose: Callable[[], Any] | None = None,
    simulated: bool = True,
) -> Recorder | None:
    """The recorder for ``gh-bt run --record/--foxglove``, or None when it has nothing to do.

    A recording file that cannot be created gives one warning and no file (the mission goes
    on); a live view that cannot listen raises :class:`~gh_bt.errors.GhBtError`. A simulated
    run waits for a lagging writer; a real one stops recording instead (:class:`Recorder`).
    """

    from gh_bt.recording.live import FoxgloveServer
    from gh_bt.recording.mcap_file import McapFile

    sinks: list[Sink] = []
    if foxglove is not None:
        sinks.append(FoxgloveServer(*foxglove))
    if record is not None:
        try:
            sinks.append(McapFile(record, overlay=overlay))
        except OSError as exc:
            log.warning(
                "recording to %s stopped: %s; the mission goes on", record, exc.strerror or exc
            )
    if not sinks:
        return None
    return Recorder(sinks, true_pose=true_pose, wait_when_behind=simulated)
