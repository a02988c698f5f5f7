"""Driving behaviours of the flowchart that need no perception: the wheel-set change, the shift
to the next rail, and the generic move and wait used by recoveries (the rail entry, traverse and
escape are in :mod:`gh_bt.behaviours.rail`).

Terminate contract (every action here): on SUCCESS, FAILURE or halt the robot is told to stop
(zero ``/velocity_command``); nothing else is left running. ``set_wheels`` leaves its wheel-set
request in place (the change it asked for is not undone).

Distances without a sensor (shift, move) are dead reckoning: the
integral of the commanded speed, which the robot's first-order drive lag delays but does not
shorten; each such action waits ``settle_s`` at the end so the robot has caught up.
"""

from __future__ import annotations

import math

from py_trees.common import Status

from gh_bt.behaviours.base import (
    WHEEL_SET,
    WHEEL_SET_REQUEST,
    Action,
    MissionContext,
)
from gh_bt.behaviours.events import Shifted, WheelsChanged
from gh_bt.behaviours.schema import Param, register, seconds, speed
from gh_bt.messages import WheelSet

__all__ = [
    "MOVE_TIMEOUT",
    "RANGE_NOISE_ALLOWANCE_M",
    "RESPONSE_LATENCY_S",
    "SETTLE",
    "Move",
    "Ramp",
    "SetWheels",
    "ShiftToNextRail",
    "Wait",
]


#: a gap between two ticks longer than this (s) is a stall of the executive: the drives'
#: watchdog (0.3 s on the CANopen drives by default, 0.5 s in the simulator) may have stopped the
#: robot meanwhile, so what it drove is no longer known from the commands
STALL_S = 0.25


class Ramp:
    """Dead-reckoned 1-D motion with an acceleration limit (for shift, move and escape).

    After a stall (a step more than :data:`STALL_S` after the last) it starts again from rest, as
    the drives may have: the distance of the gap is counted at the last speed (an upper bound, so
    a move ends short rather than long) and the speed ramps up again from zero.
    """

    def __init__(self, accel: float):
        self.accel = accel
        self.v = 0.0
        self.travelled = 0.0
        self.last_t: float | None = None

    def reset(self, now: float) -> None:
        self.v = 0.0
        self.travelled = 0.0
        self.last_t = now

    def stalled(self, now: float) -> bool:
        """Whether a step at ``now`` would follow a stall (see the class)."""

        return self.last_t is not None and now - self.last_t > STALL_S

    def step(self, now: float, target_speed: float, remaining: float | None = None) -> float:
        """Advance to ``now``; returns the new speed magnitude (m/s)."""

        dt = 0.0 if self.last_t is None else max(0.0, now - self.last_t)
        self.last_t = now
        self.travelled += self.v * dt
        if dt > STALL_S:
            self.v = 0.0
            return 0.0
        v = min(target_speed, self.v + self.accel * dt) if dt > 0 else self.v
        if remaining is not None:
            left = remaining - self.travelled
            # brake so the commanded distance ends at the target (v^2 = 2 a s)
            v = min(v, math.sqrt(2.0 * self.accel * max(left, 0.0)))
        self.v = max(0.0, v)
        return self.v


SETTLE = seconds("settle_s", 0.6, "wait at rest at the end so the drive has caught up")
MOVE_TIMEOUT = seconds(
    "timeout_s", None, "fail when not done within this time", optional=True,
    derived="3 x distance / speed + 20 s",
)  # fmt: skip
#: command-to-wheel latency (s) allowed for when checking that the LiDAR follows the motion
RESPONSE_LATENCY_S = 0.1
#: two TF-03 readings differ by about 4 cm (1 sigma) in noise; the check allows 2.5 sigma
RANGE_NOISE_ALLOWANCE_M = 0.10


@register(
    "set_wheels",
    "action",
    "Change kinematics: carry the robot on the inner (rail) or outer (mecanum) wheels.",
    params=(
        Param("wheels", "choice", choices=("inner", "outer"), description="the wheel set to use"),
        seconds("settle_s", 0.6, "stand still this long before asking (the drive must be at rest)"),
        seconds("timeout_s", 5.0, "fail when the robot has not switched within this time"),
    ),
    thesis="Fig. 2-22 steps 2 and 4",
)  # fmt: skip
class SetWheels(Action):
    """Ask the executive to switch wheel sets (``/wheel_set_request``); wait until done.

    The robot is held at rest meanwhile; the request goes out after ``settle_s`` at rest (the
    executive repeats it every tick while the robot refuses). SUCCESS: ``/wheel_set`` equals the
    wanted set (at once if it already does). FAILURE: ``timeout_s``. Terminate: zero velocity; the request stays.
    """

    def __init__(
        self, name: str, ctx: MissionContext, *, wheels: str, settle_s: float, timeout_s: float
    ):
        super().__init__(name, ctx, timeout_s)
        self.wheels = WheelSet(wheels)
        self.settle_s = settle_s

    def step(self, now: float) -> Status:
        if self.get(WHEEL_SET) is self.wheels:
            self.ctx.emit(WheelsChanged(node=self.name, wheels=self.wheels.value))
            return self.succeed(f"on the {self.wheels.value} wheels")
        self.drive()
        if self.elapsed() < self.settle_s - 1e-9:
            self.feedback_message = "standing still before the wheel change"
            return Status.RUNNING
        self.bb.set(WHEEL_SET_REQUEST, self.wheels)
        self.feedback_message = f"switching to the {self.wheels.value} wheels"
        return Status.RUNNING


class _DeadReckoned(Action):
    """Move a dead-reckoned distance along one axis with a trapezoidal profile, then settle."""

    axis = "y"

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        distance: float,
        speed: float,
        settle_s: float,
        timeout_s: float | None,
    ):
        if timeout_s is None:
            timeout_s = 3.0 * abs(distance) / speed + 20.0
        super().__init__(name, ctx, timeout_s)
        self.distance = distance
        self.speed = speed
        self.settle_s = settle_s
        self.ramp = Ramp(0.8 * ctx.description.limits.accel_m_s2)
        self.done_at: float | None = None

    def start(self) -> None:
        self.ramp.reset(self.started)
        self.done_at = None

    def step(self, now: float) -> Status:
        if self.get(WHEEL_SET) is WheelSet.INNER and self.axis == "y":
            return self.fail("sideways motion needs the outer (mecanum) wheels")
        total = abs(self.distance)
        v = self.ramp.step(now, self.speed, total) if self.done_at is None else 0.0
        if self.done_at is None and (
            total - self.ramp.travelled < 1e-3 or (v == 0.0 and self.ramp.travelled > 0)
        ):
            self.done_at = now
        if self.done_at is not None:
            self.drive()
            if now - self.done_at >= self.settle_s:
                self.on_done()
                return self.succeed(
                    f"moved {math.copysign(self.ramp.travelled, self.distance):+.2f} m along {self.axis}"
                )
            return Status.RUNNING
        signed = math.copysign(v, self.distance)
        self.drive(vx=signed) if self.axis == "x" else self.drive(vy=signed)
        self.feedback_message = f"{self.ramp.travelled:.2f} of {total:.2f} m"
        return Status.RUNNING

    def on_done(self) -> None:
        pass


@register(
    "shift_to_next_rail",
    "action",
    "Move sideways on the mecanum wheels by the rail pitch towards layout.next_rail (dead reckoning; the next align_y fixes the rest).",
    params=(
        Param("distance_m", "number", unit="m", min=0.0, exclusive_min=True, max=20.0, optional=True, derived="layout.rail_pitch_m", description="how far to move sideways"),
        speed("speed_m_s", "speed_y_m_s", "largest sideways speed"),
        Param("direction", "choice", "auto", choices=("auto", "left", "right"), description="auto: layout.next_rail"),
        SETTLE,
        MOVE_TIMEOUT,
    ),
    thesis="Fig. 2-22 step 7",
)  # fmt: skip
class ShiftToNextRail(_DeadReckoned):
    """Translate sideways by the rail pitch (+y for a next rail on the left).

    SUCCESS: the commanded distance is done and the robot has settled; emits ``shifted``.
    FAILURE: on the inner wheels, or ``timeout_s``. Terminate: zero velocity.
    """

    axis = "y"

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        distance_m: float | None,
        speed_m_s: float,
        direction: str,
        settle_s: float,
        timeout_s: float | None,
    ):
        side = ctx.layout.side if direction == "auto" else (1 if direction == "left" else -1)
        distance = distance_m if distance_m is not None else ctx.layout.rail_pitch_m
        super().__init__(
            name,
            ctx,
            distance=side * distance,
            speed=speed_m_s,
            settle_s=settle_s,
            timeout_s=timeout_s,
        )

    def on_done(self) -> None:
        self.ctx.emit(Shifted(node=self.name, distance_m=round(self.distance, 3)))


@register(
    "move",
    "action",
    "Move a set distance along x (forward/backward) or y (left/right) on the outer wheels, dead-reckoned: for recoveries such as backing off.",
    params=(
        Param("axis", "choice", "x", choices=("x", "y"), description="robot axis to move along"),
        Param("distance_m", "number", unit="m", min=-20.0, max=20.0, description="signed distance (+ forward / left)"),
        Param("speed_m_s", "number", 0.15, unit="m/s", min=0.0, exclusive_min=True, max=1.45, description="largest speed"),
        SETTLE,
        MOVE_TIMEOUT,
    ),
)  # fmt: skip
class Move(_DeadReckoned):
    """Move ``distance_m`` along ``axis``. SUCCESS when done and settled; FAILURE on
    ``timeout_s`` (or y motion on the inner wheels). Terminate: zero velocity."""

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        axis: str,
        distance_m: float,
        speed_m_s: float,
        settle_s: float,
        timeout_s: float | None,
    ):
        self.axis = axis
        super().__init__(
            name, ctx, distance=distance_m, speed=speed_m_s, settle_s=settle_s, timeout_s=timeout_s
        )


@register(
    "wait",
    "action",
    "Stand still for a time on the executive's clock.",
    params=(seconds("seconds", 1.0, "how long to wait"),),
)
class Wait(Action):
    """Hold zero velocity for ``seconds``. SUCCESS after that; never fails. Terminate: zero."""

    def __init__(self, name: str, ctx: MissionContext, *, seconds: float):
        super().__init__(name, ctx, None)
        self.seconds = seconds

    def step(self, now: float) -> Status:
        self.drive()
        if self.elapsed() >= self.seconds - 1e-9:  # clock sums of dt are not exact
            return self.succeed(f"waited {self.seconds:g} s")
        return Status.RUNNING
