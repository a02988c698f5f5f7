"""The latest reading of a sensor read in a background thread, with its age.

:class:`LatestReading` is the base of the drivers' sensor readers (the TF-03 LiDAR readers of
:mod:`gh_bt.drivers.tf03`, the proximity sensor of :mod:`gh_bt.drivers.proximity`): the device
thread stores each new reading under :attr:`LatestReading._lock` in ``_latest``; users ask for
:meth:`~LatestReading.latest` and its :meth:`~LatestReading.age`, so a stale sensor is detectable.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, Generic, Protocol, TypeVar

__all__ = ["LatestReading", "Stamped", "put_keeping_newest"]


def put_keeping_newest(q: queue.SimpleQueue[Any], item: Any, keep: int) -> None:
    """Put ``item`` on ``q`` and drop the oldest items until at most ``keep`` are left: what a
    device thread, the queue's only writer, does with readings nobody took in time. A
    ``SimpleQueue`` takes no Python-level lock, which a Ctrl-C in the reader's ``get`` could
    leave taken (a ``queue.Queue``'s can: the device thread then waits forever). A reader that
    empties the queue meanwhile ends the trimming."""

    q.put(item)
    with contextlib.suppress(queue.Empty):
        while q.qsize() > keep:
            q.get_nowait()


class Stamped(Protocol):
    """A reading with the time it was observed (s, on the reader's clock)."""

    @property
    def stamp(self) -> float: ...


R = TypeVar("R", bound=Stamped)


class LatestReading(Generic[R]):
    """The latest reading (None before the first) and its age on ``clock``."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._lock = threading.Lock()
        self._latest: R | None = None

    def latest(self) -> R | None:
        with self._lock:
            return self._latest

    def age(self, now: float | None = None) -> float:
        """Seconds since the latest reading was observed (inf when there has been none)."""

        reading = self.latest()
        if reading is None:
            return float("inf")
        return (self.clock() if now is None else now) - reading.stamp
