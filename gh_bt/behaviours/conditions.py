"""Conditions: checks that answer SUCCESS or FAILURE and never drive.

``on_rail``, ``off_rail``, ``rail_end_within``, ``is_last_rail`` and ``wheels_are`` answer on the
tick they are asked, from the blackboard. ``aligned_within`` and ``rail_detected`` need a fresh
depth measurement, so they ask for their correction and answer RUNNING (robot held still) until
the result comes in; their terminate contract: zero velocity, request withdrawn.
"""

from __future__ import annotations

from abc import abstractmethod

from py_trees.common import Status

from gh_bt.behaviours.base import (
    FRONT_RANGE,
    ON_RAIL,
    RAIL_INDEX,
    WHEEL_SET,
    Action,
    Condition,
    CorrectionResult,
    MissionContext,
    finite_or_none,
)
from gh_bt.behaviours.schema import Param, metres, register, seconds
from gh_bt.messages import Correction, WheelSet

__all__ = [
    "AlignedWithin",
    "IsLastRail",
    "OffRail",
    "OnRail",
    "RailDetected",
    "RailEndWithin",
    "WheelsAre",
]


@register(
    "on_rail", "condition", "SUCCESS when the proximity sensor says the robot is on the rail."
)
class OnRail(Condition):
    """SUCCESS when ``/on_rail`` is True; FAILURE when False or unknown."""

    def check(self) -> tuple[bool, str]:
        value = self.get(ON_RAIL)
        return value is True, f"on_rail = {value}"


@register(
    "off_rail", "condition", "SUCCESS when the proximity sensor says the robot is off the rail."
)
class OffRail(Condition):
    """SUCCESS when ``/on_rail`` is False; FAILURE when True or unknown."""

    def check(self) -> tuple[bool, str]:
        value = self.get(ON_RAIL)
        return value is False, f"on_rail = {value}"


@register(
    "rail_end_within",
    "condition",
    "SUCCESS when the 1D LiDAR's front range is at most distance_m.",
    params=(metres("distance_m", None, "the distance d", inherit="rail_end_distance_m"),),
)  # fmt: skip
class RailEndWithin(Condition):
    """SUCCESS when ``/front_range`` <= ``distance_m``; FAILURE when farther or unknown."""

    def __init__(self, name: str, ctx: MissionContext, *, distance_m: float):
        super().__init__(name, ctx)
        self.distance_m = distance_m

    def check(self) -> tuple[bool, str]:
        rng = finite_or_none(self.get(FRONT_RANGE))
        if rng is None:
            return False, "no front range"
        return rng <= self.distance_m, f"front range {rng:.2f} m"


@register(
    "is_last_rail",
    "condition",
    "SUCCESS when the current rail (/rail_index) is the layout's last one.",
)
class IsLastRail(Condition):
    """SUCCESS when ``/rail_index`` >= layout.rails - 1 (or unset with a one-rail layout)."""

    def check(self) -> tuple[bool, str]:
        index = self.get(RAIL_INDEX)
        last = self.ctx.layout.rails - 1
        if index is None:
            return last == 0, "no rail index"
        return int(index) >= last, f"rail {int(index) + 1} of {last + 1}"


@register(
    "wheels_are",
    "condition",
    "SUCCESS when the robot is on the given wheel set.",
    params=(Param("wheels", "choice", choices=("inner", "outer"), description="the wheel set"),),
)
class WheelsAre(Condition):
    """SUCCESS when ``/wheel_set`` is ``wheels``; FAILURE otherwise."""

    def __init__(self, name: str, ctx: MissionContext, *, wheels: str):
        super().__init__(name, ctx)
        self.wheels = WheelSet(wheels)

    def check(self) -> tuple[bool, str]:
        value = self.get(WHEEL_SET)
        return value is self.wheels, f"wheels = {getattr(value, 'value', value)}"


class _Measured(Action):
    """Request a correction, hold still, answer from the first fresh result."""

    needs = frozenset({"depth"})
    correction = Correction.Y

    def __init__(self, name: str, ctx: MissionContext, timeout_s: float):
        super().__init__(name, ctx, timeout_s)
        self.last_seq = -1

    def start(self) -> None:
        self.request(self.correction)
        self.last_seq = self.result_seq()

    @abstractmethod
    def judge(self, result: CorrectionResult) -> tuple[bool, str]:
        """(holds, message) from one fresh correction result."""

    def step(self, now: float) -> Status:
        self.drive()
        result = self.fresh_result(self.correction, self.last_seq)
        if result is not None:
            ok, message = self.judge(result)
            return self.succeed(message) if ok else self.fail(message)
        self.feedback_message = "waiting for a measurement"
        return Status.RUNNING


@register(
    "aligned_within",
    "condition",
    "Measure once (holding still) and SUCCESS when the correction's error is within tolerance.",
    params=(
        Param("correction", "choice", choices=("y", "yaw", "x"), description="which error: y (CXerror px), yaw (VXerror px), x (boundary distance - target_m, m)"),
        Param("tolerance", "number", min=0.0, exclusive_min=True, description="largest |error| (px for y and yaw, m for x)"),
        metres("target_m", None, "boundary target for x", inherit="edge_distance_m"),
        seconds("timeout_s", 3.0, "FAILURE when no measurement comes within this time"),
    ),
    needs=("depth",),
)  # fmt: skip
class AlignedWithin(_Measured):
    """SUCCESS when |error| <= tolerance in the first fresh measurement; FAILURE when not, when
    nothing was found, or on ``timeout_s``. Terminate: zero velocity, request withdrawn."""

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        correction: str,
        tolerance: float,
        target_m: float,
        timeout_s: float,
    ):
        self.correction = Correction(correction)
        super().__init__(name, ctx, timeout_s)
        self.tolerance = tolerance
        self.target_m = target_m

    def judge(self, result: CorrectionResult) -> tuple[bool, str]:
        m = result.measurement
        if self.correction is Correction.Y:
            error = m.cx_error_px if m.rail_found else None
        elif self.correction is Correction.YAW:
            error = m.vx_error_px if m.rail_found else None
        else:
            error = None if m.boundary_distance_m is None else m.boundary_distance_m - self.target_m
        if error is None:
            return False, f"not found ({m.reason or 'no measurement'})"
        return abs(error) <= self.tolerance, f"error {error:.3g} (tolerance {self.tolerance:g})"


@register(
    "rail_detected",
    "condition",
    "Measure once (holding still) and SUCCESS when the rail pair is found in the depth image.",
    params=(
        Param("min_confidence", "number", 0.0, min=0.0, max=1.0, description="smallest fit confidence that counts as found"),
        seconds("timeout_s", 3.0, "FAILURE when no measurement comes within this time"),
    ),
    needs=("depth",),
)  # fmt: skip
class RailDetected(_Measured):
    """SUCCESS when the first fresh measurement finds the rail pair with enough confidence;
    FAILURE otherwise or on ``timeout_s``. Terminate: zero velocity, request withdrawn."""

    def __init__(self, name: str, ctx: MissionContext, *, min_confidence: float, timeout_s: float):
        super().__init__(name, ctx, timeout_s)
        self.min_confidence = min_confidence

    def judge(self, result: CorrectionResult) -> tuple[bool, str]:
        m = result.measurement
        ok = m.rail_found and m.confidence >= self.min_confidence
        return (
            ok,
            f"rail found (confidence {m.confidence:.2f})"
            if ok
            else f"no rail ({m.reason or 'not found'})",
        )
