"""``pause_for_spraying``: stand still on the rail while the spraying boom runs.

Importing this module registers the behaviour; gh-bt imports it through the entry point in
this package's pyproject.toml, or with ``gh-bt --plugin greenhouse_spraying.behaviours``.
"""

from __future__ import annotations

from py_trees.common import Status

from gh_bt.behaviours.base import Action, MissionContext
from gh_bt.behaviours.schema import Param, register, seconds

__all__ = ["PauseForSpraying"]


@register(
    "pause_for_spraying",
    "action",
    "Stand still on the rail while the spraying boom runs, then go on.",
    params=(
        seconds("duration_s", 5.0, "how long the boom sprays while the robot stands still"),
        Param(
            "on_rail_only",
            "boolean",
            True,
            description="fail when the robot is not on the rail (the boom must be over the crop)",
        ),
    ),
    needs=("on_rail",),
)
class PauseForSpraying(Action):
    """Hold zero velocity for ``duration_s`` seconds of the executive's clock.

    On every tick:

    * FAILURE when ``on_rail_only`` is set and the robot is not on the rail (or the proximity
      reading is missing): spraying off the rail would wet the aisle;
    * SUCCESS once ``duration_s`` has passed since the first tick;
    * RUNNING otherwise, commanding zero velocity.

    Halted (a timeout or a parallel above it ends it, or the run is stopped): the base class
    commands zero velocity and withdraws any correction request; the feedback says how long
    it sprayed.
    """

    def __init__(
        self, name: str, ctx: MissionContext, *, duration_s: float, on_rail_only: bool
    ) -> None:
        super().__init__(name, ctx, None)
        self.duration_s = duration_s
        self.on_rail_only = on_rail_only

    def step(self, now: float) -> Status:
        if self.on_rail_only and self.get("/on_rail") is not True:
            return self.fail("not on the rail: no spraying here")
        self.drive()  # zero: stand still
        if self.elapsed() >= self.duration_s - 1e-9:  # clock sums of dt are not exact
            return self.succeed(f"sprayed for {self.duration_s:g} s")
        self.feedback_message = f"spraying: {self.elapsed():.1f} of {self.duration_s:g} s"
        return Status.RUNNING

    def stop_action(self, new_status: Status) -> None:
        if new_status is Status.INVALID:
            self.feedback_message = f"halted after {self.elapsed():.1f} s of spraying"
