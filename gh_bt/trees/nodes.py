"""Control-flow nodes that py_trees does not have in a clock-driven form.

* :class:`ClockTimeout` -- py_trees' ``Timeout`` reads ``time.monotonic()``; this one reads the
  executive's clock, so it works on simulated time.
* :class:`ForEachRail` -- runs its child once per rail, publishing the rail index.
* :class:`Recovery` -- Nav2's RecoveryNode: tick the child; when it fails, run the recovery and,
  if that succeeds, try the child again, up to ``retries`` times.
"""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
from py_trees.common import Access, Status

from gh_bt.behaviours.base import RAIL_INDEX, MissionContext
from gh_bt.behaviours.events import Emit, RailDone, RailFailed, RailStarted, RecoveryAttempt
from gh_bt.clock import Clock

__all__ = ["ClockTimeout", "ForEachRail", "Recovery", "failure_reason"]


class ClockTimeout(py_trees.decorators.Decorator):
    """Fail the child if it runs longer than ``seconds`` on the executive's clock.

    * initialise: notes the start time.
    * update: RUNNING while the child runs and the time is not up; FAILURE (and the child is
      halted by the decorator's stop) once ``clock.now() - start > seconds``; otherwise the
      child's SUCCESS or FAILURE.
    * terminate: nothing of its own; the halted child stops the robot (its own contract).
    """

    def __init__(
        self, name: str, child: py_trees.behaviour.Behaviour, seconds: float, clock: Clock
    ):
        super().__init__(name=name, child=child)
        self.seconds = float(seconds)
        self.clock = clock
        self.start = 0.0

    def initialise(self) -> None:
        self.start = self.clock.now()
        self.feedback_message = ""

    def update(self) -> Status:
        elapsed = self.clock.now() - self.start
        if self.decorated.status == Status.RUNNING and elapsed > self.seconds:
            self.feedback_message = f"timed out after {elapsed:.1f} s (limit {self.seconds:g} s)"
            return Status.FAILURE
        return self.decorated.status


class ForEachRail(py_trees.decorators.Decorator):
    """Run the child once for every rail, from ``first`` to ``rails - 1``.

    ``rails`` is the layout's (``ctx.layout.rails``). The current index is written to
    ``/rail_index`` before the child runs for that rail, and the context's
    :meth:`~gh_bt.behaviours.base.MissionContext.emit` is told when a rail starts, is done or fails
    (:class:`~gh_bt.behaviours.events.RailStarted`, ``RailDone``, ``RailFailed``).

    * SUCCESS when the child has succeeded for the last rail.
    * FAILURE as soon as the child fails for any rail.
    * RUNNING otherwise (the child is re-initialised for the next rail on the next tick).
    """

    def __init__(
        self,
        name: str,
        child: py_trees.behaviour.Behaviour,
        ctx: MissionContext,
        first: int = 0,
    ):
        super().__init__(name=name, child=child)
        self.rails = int(ctx.layout.rails)
        self.first = int(first)
        self.emit: Emit = ctx.emit
        self.index = self.first
        self.bb = ctx.board(self, name)
        self.bb.register_key(RAIL_INDEX, access=Access.WRITE)

    def initialise(self) -> None:
        self.index = self.first
        self._start_rail()

    def _start_rail(self) -> None:
        self.bb.set(RAIL_INDEX, self.index)
        self.feedback_message = f"rail {self.index + 1} of {self.rails}"
        self.emit(RailStarted(rail=self.index))

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.FAILURE:
            self.emit(RailFailed(rail=self.index, reason=failure_reason(self.decorated)))
            return Status.FAILURE
        if status == Status.SUCCESS:
            self.emit(RailDone(rail=self.index))
            self.index += 1
            if self.index >= self.rails:
                self.feedback_message = f"all {self.rails} rails done"
                return Status.SUCCESS
            self._start_rail()
            return Status.RUNNING
        return status

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self.emit(RailFailed(rail=self.index, reason="halted"))


def failure_reason(node: py_trees.behaviour.Behaviour) -> str:
    """Where and why ``node`` failed: every failed leaf under it with its message, in tree
    order (e.g. the action and then its failed recovery), else the node's own message."""

    leaves = [
        f"{n.name}: {n.feedback_message}"
        for n in node.iterate()
        if n.status == Status.FAILURE and not n.children and n.feedback_message
    ]
    if leaves:
        return "; ".join(leaves)
    return node.feedback_message or f"{node.name} failed"


class Recovery(py_trees.composites.Selector):
    """Nav2's RecoveryNode: ``child`` with a ``recover`` action and a retry budget.

    A selector with memory in spirit (and to py_trees' displays): the fallback runs only after
    the child failed, but then the child is tried again.

    * Tick ``child``. SUCCESS -> SUCCESS; RUNNING -> RUNNING.
    * ``child`` FAILURE: if ``retries`` recoveries were used up -> FAILURE; else tick
      ``recover`` (same tick). Its FAILURE -> FAILURE; its SUCCESS -> RUNNING, and ``child`` is
      tried afresh on the next tick.
    * Halt (INVALID) stops whichever child runs.
    """

    def __init__(
        self,
        name: str,
        child: py_trees.behaviour.Behaviour,
        recover: py_trees.behaviour.Behaviour,
        retries: int,
        emit: Emit | None = None,
    ):
        super().__init__(name, memory=True, children=[child, recover])
        self.retries = int(retries)
        self.used = 0
        self.emit = emit

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            for c in self.children:
                if c.status != Status.INVALID:
                    c.stop(Status.INVALID)
            self.used = 0
            self.current_child = self.children[0]
            self.initialise()
        child, recover = self.children
        if self.current_child is child:
            yield from child.tick()
            if child.status == Status.RUNNING:
                self.status = Status.RUNNING
                yield self
                return
            if child.status == Status.SUCCESS:
                self.stop(Status.SUCCESS)
                yield self
                return
            if self.used >= self.retries:
                self.feedback_message = f"{child.name} failed after {self.used} recoveries"
                self.stop(Status.FAILURE)
                yield self
                return
            self.used += 1
            self.feedback_message = f"recovering ({self.used} of {self.retries})"
            if self.emit is not None:
                self.emit(RecoveryAttempt(node=self.name, attempt=self.used, of=self.retries))
            self.current_child = recover
        yield from recover.tick()
        if recover.status == Status.FAILURE:
            self.feedback_message = f"recovery {recover.name} failed"
            self.stop(Status.FAILURE)
        elif recover.status == Status.SUCCESS:
            child.stop(Status.INVALID)
            self.current_child = child
            self.status = Status.RUNNING
        else:
            self.status = Status.RUNNING
        yield self

    def stop(self, new_status: Status = Status.INVALID) -> None:
        py_trees.composites.Composite.stop(self, new_status)
