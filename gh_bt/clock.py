"""Clocks. The executive owns time and hands a clock to everything that waits or times out.

``WallClock`` runs on ``time.monotonic``; ``ManualClock`` is advanced by hand (tests); the
simulator's clock (``gh_bt.sim``) advances the simulated world when slept on. Behaviours only ever
call :meth:`Clock.now`.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    def now(self) -> float:
        """Seconds on this clock (monotonic, arbitrary origin)."""
        ...

    def sleep_until(self, t: float) -> None:
        """Return once ``now() >= t`` (at once if it already is)."""
        ...


class WallClock:
    """Monotonic wall time, for the real robot."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        remaining = t - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)


class ManualClock:
    """A clock that only moves when told: ``advance(dt)`` or ``sleep_until(t)``."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)

    def now(self) -> float:
        return self._t

    def advance(self, dt: float) -> None:
        if dt < 0:
            raise ValueError("a clock cannot go backwards")
        self._t += dt

    def sleep_until(self, t: float) -> None:
        self._t = max(self._t, float(t))
