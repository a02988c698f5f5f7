"""The simulated clock: sleeping on it advances the simulated world.

The executive loop calls ``clock.sleep_until(t)`` between ticks on the robot and in the
simulator alike; here that call runs the physics up to ``t`` and returns at once, so a mission
runs as fast as the computer allows while every behaviour sees consistent simulated time.
"""

from __future__ import annotations

from collections.abc import Callable


class SimClock:
    """A :class:`gh_bt.clock.Clock` whose time moves only when the world is advanced.

    Args:
        advance: called as ``advance(t)`` to run the simulation from ``now()`` to ``t`` (s);
            it must leave the world at time ``t``.
        start: initial time (s).
    """

    def __init__(self, advance: Callable[[float], None], start: float = 0.0) -> None:
        self._advance = advance
        self._t = float(start)

    def now(self) -> float:
        return self._t

    def sleep_until(self, t: float) -> None:
        """Run the world up to ``t`` (s); at once if ``t`` is not in the future."""

        t = float(t)
        if t > self._t:
            self._advance(t)
            self._t = t

    def advance(self, dt: float) -> None:
        """Run the world for ``dt`` seconds (dt >= 0)."""

        if dt < 0:
            raise ValueError("a clock cannot go backwards")
        self.sleep_until(self._t + dt)
