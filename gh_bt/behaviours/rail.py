"""Rail behaviours of the flowchart: the rail entry (optionally guided by the Y-correction's
PID), the run along the rail to its end, and the escape off it.

Terminate contract (every action here): on SUCCESS, FAILURE or halt the robot is told to stop
(zero ``/velocity_command``); the guided entry also withdraws its correction request.

Distances without a sensor (the escape's slow-down point, where the guided entry stops moving
sideways) are dead reckoning: :class:`gh_bt.behaviours.motion.Ramp`, the integral of the
commanded speed.
"""

from __future__ import annotations

import statistics
from collections import deque

from py_trees.common import Status

from gh_bt.behaviours.base import (
    FRONT_RANGE,
    ON_RAIL,
    WHEEL_SET,
    Action,
    MissionContext,
    finite_or_none,
)
from gh_bt.behaviours.corrections.align_y import entry_offset_m
from gh_bt.behaviours.events import RailEnd, RailEntered, RailEscaped
from gh_bt.behaviours.motion import RANGE_NOISE_ALLOWANCE_M, RESPONSE_LATENCY_S, Ramp
from gh_bt.behaviours.schema import Param, metres, pixels, register, seconds, speed
from gh_bt.control.braking import stopping_speed
from gh_bt.control.laws import LawSpec, error_gain, make_law
from gh_bt.messages import Correction, WheelSet

__all__ = ["EnterRail", "EscapeRail", "TraverseRail", "rail_time_limit", "rail_timeout"]


class _Held:
    """How long a reading has held without a break (the proximity sensor's debounce)."""

    def __init__(self) -> None:
        self.since: float | None = None

    def reset(self) -> None:
        self.since = None

    def seconds(self, holds: bool, now: float) -> float | None:
        """How long it has held at ``now`` (0 on its first tick); None while it does not."""

        if not holds:
            self.since = None
            return None
        if self.since is None:
            self.since = now
        return now - self.since


def rail_timeout(description: str) -> Param:
    """``timeout_s`` of a run along the whole rail (see :func:`rail_time_limit`)."""

    return seconds(
        "timeout_s", None, description, optional=True, derived="3 x rail_length / speed + 30 s"
    )


def rail_time_limit(ctx: MissionContext, speed_m_s: float, timeout_s: float | None) -> float:
    """``timeout_s``, or when it is None the time of a run along the whole rail at
    ``speed_m_s``: 3 x rail_length / speed + 30 s."""

    if timeout_s is None:
        return 3.0 * ctx.layout.rail_length_m / speed_m_s + 30.0
    return timeout_s


@register(
    "enter_rail",
    "action",
    "Rail entry: forward slowly on the outer wheels until the proximity sensor says on-rail.",
    params=(
        Param(
            "speed_m_s", "number", unit="m/s", min=0.0, exclusive_min=True, optional=True,
            derived="entry_speed_m_s, else slow_factor x speed_x_m_s", description="entry speed (the thesis's 0.1 x speed_x)",
        ),
        seconds("debounce_s", 0.1, "the sensor must say on-rail this long"),
        metres("max_distance_m", 4.0, "fail when no rail was found within this distance"),
        seconds("timeout_s", 90.0, "fail when not on the rail within this time"),
        Param("guide", "boolean", False, description="with the PID: keep lining up (vy) on the predicted entry offset while approaching the pipe ends"),
        Param("guide_stop_m", "number", 0.15, unit="m", min=0.0, description="stop guiding when the front axle is this far (dead-reckoned) from the pipe ends"),
        Param("controller", "choice", choices=("pid", "bangbang"), inherit="controller", description="control law: the guidance runs with pid only"),
        speed("guide_speed_m_s", "speed_y_m_s", "largest sideways speed of the guidance (the thesis's speed_y)"),
        pixels("guide_tolerance_px", None, "the Y-correction's T the guidance's PID works with (it integrates within 5 T)", inherit="y_tolerance_px"),
        metres("edge_distance_m", None, "distance from the robot origin to the pipe ends (the aisle edge) at the start, as approach_edge left it", max=10.0, inherit="edge_distance_m"),
    ),
    needs=("on_rail",),
    extra_needs=("depth",),
    thesis="Fig. 2-22 step 2",
)  # fmt: skip
class EnterRail(Action):
    """Drive forward at the entry speed until ``/on_rail`` is True for ``debounce_s``.

    With ``guide`` and the PID controller it also keeps lining up while it approaches: the
    Y-correction's Kalman filter and PID (the same gains) act on the offset the robot will have
    when its front rail wheels reach the pipe ends (as ``align_y`` does), so that wheel slip on
    the way in is corrected too; sideways motion stops ``guide_stop_m`` before the pipe ends (by
    dead reckoning from ``edge_distance_m``), so the robot meets the pipes driving straight. The
    thesis (and the bang-bang law) drives straight in. The governor checks the depth frames' age
    too while it guides.
    SUCCESS: on the rail (debounced); emits ``rail_entered``.
    FAILURE: on the inner wheels already, no rail within ``max_distance_m``, or ``timeout_s``.
    Terminate: zero velocity.
    """

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_m_s: float | None,
        debounce_s: float,
        max_distance_m: float,
        timeout_s: float,
        guide: bool = False,
        guide_stop_m: float = 0.15,
        controller: str = "pid",
        guide_speed_m_s: float | None = None,
        guide_tolerance_px: float | None = None,
        edge_distance_m: float | None = None,
    ):
        super().__init__(name, ctx, timeout_s)
        self.speed = speed_m_s if speed_m_s is not None else ctx.params.entry_speed
        self.debounce_s = debounce_s
        self.max_distance_m = max_distance_m
        self.ramp = Ramp(ctx.description.limits.accel_m_s2)
        self.on_rail = _Held()
        self.guide: _EntryGuide | None = None
        if guide and controller == "pid":
            if guide_speed_m_s is None or guide_tolerance_px is None or edge_distance_m is None:
                raise ValueError(
                    "a guided entry needs guide_speed_m_s, guide_tolerance_px and edge_distance_m"
                )
            self.guide = _EntryGuide(
                ctx, guide_stop_m, guide_speed_m_s, guide_tolerance_px, edge_distance_m
            )

    def start(self) -> None:
        self.ramp.reset(self.started)
        self.on_rail.reset()
        if self.guide is not None:
            self.guide.start(self)

    def step(self, now: float) -> Status:
        if self.get(WHEEL_SET) is WheelSet.INNER:
            return self.fail("already on the inner wheels; enter_rail drives on the outer wheels")
        held = self.on_rail.seconds(self.get(ON_RAIL) is True, now)
        if held is not None and held >= self.debounce_s:
            self.ctx.emit(RailEntered(node=self.name, distance_m=round(self.ramp.travelled, 3)))
            return self.succeed(f"on the rail after {self.ramp.travelled:.2f} m")
        if self.ramp.travelled > self.max_distance_m:
            return self.fail(
                f"no rail under the proximity sensor after {self.ramp.travelled:.2f} m"
            )
        v = self.ramp.step(now, self.speed)
        vy = self.guide.step(self, now, self.ramp.travelled) if self.guide is not None else 0.0
        self.drive(vx=v, vy=vy)
        self.feedback_message = f"entering, {self.ramp.travelled:.2f} m"
        return Status.RUNNING


class _EntryGuide:
    """``enter_rail``'s guidance: the Y-correction's PID on the predicted entry offset.

    It needs the depth frames fresh from the start of every entry until it stops guiding
    (:meth:`Action.need`)."""

    def __init__(
        self,
        ctx: MissionContext,
        stop_m: float,
        speed_m_s: float,
        tolerance_px: float,
        edge_distance_m: float,
    ):
        self.ctx = ctx
        self.stop_m = stop_m
        self.edge_distance_m = edge_distance_m
        self.front_axle_x_m = ctx.description.inner.wheelbase_m / 2.0
        self.gain = error_gain(Correction.Y, ctx.description)
        spec = LawSpec(
            Correction.Y,
            "pid",
            speed_m_s,
            tolerance_px,
            0.0,  # the bang-bang slow zone: the PID has none
            ctx.description.limits.accel_m_s2,
            2.0 * tolerance_px,
        )
        self.law = make_law(spec, ctx.description, ctx.gains)
        self.last_seq = -1
        self.guiding = True

    def start(self, action: Action) -> None:
        action.request(Correction.Y)
        action.need("depth")  # every entry guides on fresh frames, not only the first
        self.law.reset(action.now())
        self.guiding = True
        self.last_seq = action.result_seq()

    def step(self, action: Action, now: float, travelled: float) -> float:
        """The sideways command (m/s) for this tick."""

        reach = self.edge_distance_m - self.front_axle_x_m - travelled
        if not self.guiding or reach <= self.stop_m:
            if self.guiding:  # from here on straight ahead, without perception
                self.guiding = False
                action.request(None)
                action.need()
            return 0.0
        error = None
        stamp = now
        result = action.fresh_result(Correction.Y, self.last_seq)
        if result is not None:
            self.last_seq = result.seq
            m = result.measurement
            stamp = m.stamp
            if m.rail_found and m.lateral_offset_m is not None and m.yaw_rad is not None:
                error = self.gain * entry_offset_m(m, reach)
        return self.law.update(error, stamp, now)


@register(
    "traverse_rail",
    "action",
    "On the rail: forward on the inner wheels until the 1D LiDAR says the rail end is within end_distance_m.",
    params=(
        speed("speed_m_s", "speed_x_m_s", "rail speed (the thesis's speed_x)", max=1.45),
        metres("end_distance_m", None, "stop when the front range is at most this (LiDAR to the rail-end wall)", inherit="rail_end_distance_m"),
        Param("decel_fraction", "number", 0.6, min=0.05, max=1.0, description="slow down for the end at this fraction of the robot's decel limit"),
        Param("creep_m_s", "number", 0.05, unit="m/s", min=0.0, exclusive_min=True, description="slowest approach speed near the end"),
        seconds("off_rail_s", 0.3, "fail when the proximity sensor says off-rail this long"),
        seconds("lost_timeout_s", None, "fail when the LiDAR gives no range this long", inherit="lost_timeout_s"),
        rail_timeout("fail when the end is not reached within this time"),
    ),
    needs=("on_rail", "front_range"),
    thesis="Fig. 2-22 step 3",
)  # fmt: skip
class TraverseRail(Action):
    """Drive along the rail, slowing so it stops at ``end_distance_m`` from the end.

    Speed: ``min(speed, stopping_speed(range - end_distance), ramp)``, at least ``creep_m_s``.
    Plausibility, so that a wrong LiDAR reading cannot send it into the rail end: the range it
    slows for is never more than the layout allows (rail length + 1 m, minus 97 % of the
    dead-reckoned distance driven; a rail longer than the layout says is then finished at creep
    speed), and after every 0.5 m driven the range must have shrunk by at least half of that
    (less what the drive lag keeps it behind, less 10 cm of noise), else it fails (a stuck or
    wrong reading); a stall of the executive (a tick gap over 0.25 s, after which the drives'
    watchdog may have stopped the robot) starts that check again and the speed from rest.
    Speed and that check use the median of the last five ranges, so a stray garbage reading
    changes neither. SUCCESS: front range <= ``end_distance_m`` on two
    ticks in a row (one stray short reading does not end the rail); emits ``rail_end``.
    FAILURE: not on the inner wheels; off the rail for ``off_rail_s`` (derailed); no LiDAR range
    for ``lost_timeout_s``; a range that does not follow the motion; ``timeout_s``.
    Terminate: zero velocity.
    """

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_m_s: float,
        end_distance_m: float,
        decel_fraction: float,
        creep_m_s: float,
        off_rail_s: float,
        lost_timeout_s: float,
        timeout_s: float | None,
    ):
        super().__init__(name, ctx, rail_time_limit(ctx, speed_m_s, timeout_s))
        self.speed = speed_m_s
        self.end_distance_m = end_distance_m
        lim = ctx.description.limits
        self.decel = decel_fraction * lim.decel_m_s2
        self.creep = min(creep_m_s, speed_m_s)
        self.off_rail_s = off_rail_s
        self.lost_timeout_s = lost_timeout_s
        self.ramp = Ramp(lim.accel_m_s2)
        self.off_rail = _Held()
        self.last_range_t = 0.0
        self.at_end = 0
        self.layout_range_m = ctx.layout.rail_length_m + 1.0
        self.recent: deque[float] = deque(maxlen=5)  # the last ranges, for the median
        # (travelled, range, speed) at the last plausibility check
        self.check: tuple[float, float, float] | None = None

    def start(self) -> None:
        self.ramp.reset(self.started)
        self.off_rail.reset()
        self.last_range_t = self.started
        self.at_end = 0
        self.check = None
        self.recent.clear()

    def step(self, now: float) -> Status:
        if self.get(WHEEL_SET) is not WheelSet.INNER:
            return self.fail("not on the inner (rail) wheels; run set_wheels inner first")
        off = self.off_rail.seconds(self.get(ON_RAIL) is False, now)
        if off is not None and off >= self.off_rail_s:
            return self.fail("the proximity sensor says off the rail (derailed?)")
        if self.ramp.stalled(now):
            # the executive stalled: the robot may have stopped on its watchdog, so the distance
            # the commands say it drove is an upper bound; the check starts again from here
            self.ramp.step(now, 0.0)
            self.check = None
        rng = finite_or_none(self.get(FRONT_RANGE))
        if rng is None:
            if now - self.last_range_t > self.lost_timeout_s:
                return self.fail(f"no LiDAR range for {now - self.last_range_t:.1f} s")
            self.ramp.step(now, 0.0)
            self.ramp.v = 0.0
            self.feedback_message = "waiting for a LiDAR range"
            return Status.RUNNING
        self.last_range_t = now
        self.recent.append(rng)
        self.at_end = self.at_end + 1 if rng <= self.end_distance_m else 0
        if self.at_end >= 2:
            self.ctx.emit(
                RailEnd(
                    node=self.name,
                    front_range_m=round(rng, 3),
                    distance_m=round(self.ramp.travelled, 3),
                )
            )
            return self.succeed(f"rail end at {rng:.2f} m")
        # a stray reading (garbage on the wire, a leaf in the beam) does not move the median of
        # the last five (the governor still brakes on every short raw reading)
        med = statistics.median(self.recent)
        travelled = self.ramp.travelled
        lag = self.ctx.description.drive_lag_s
        if self.check is None:
            self.check = (travelled, med, self.ramp.v)
        elif travelled - self.check[0] >= 0.5:
            driven, shrunk = travelled - self.check[0], self.check[1] - med
            # the robot follows the commanded speed through the drive lag (and a tick or two of
            # latency): speeding up it lags (v1 - v0) * lag behind the commanded distance
            behind = (self.ramp.v - self.check[2]) * (lag + RESPONSE_LATENCY_S)
            if shrunk < 0.5 * (driven - behind) - RANGE_NOISE_ALLOWANCE_M:
                return self.fail(
                    f"the LiDAR range does not follow the motion ({shrunk:+.2f} m over "
                    f"{driven:.2f} m driven): stuck or wrong reading"
                )
            self.check = (travelled, med, self.ramp.v)
        plausible = min(med, self.layout_range_m - 0.97 * travelled)
        v_end = max(self.creep, stopping_speed(plausible - self.end_distance_m, self.decel, lag))
        v = self.ramp.step(now, min(self.speed, v_end))
        self.drive(vx=v)
        self.feedback_message = f"range {rng:.2f} m, {v:.2f} m/s"
        return Status.RUNNING


@register(
    "escape_rail",
    "action",
    "Rail escape: backward on the inner wheels until the proximity sensor says off-rail.",
    params=(
        speed("speed_m_s", "speed_x_m_s", "backward speed (the thesis's speed_x)", max=1.45),
        Param("slow_speed_m_s", "number", unit="m/s", min=0.0, exclusive_min=True, optional=True, derived="0.3 x speed_m_s", description="speed for the last metres before the rail start"),
        Param("slow_after_m", "number", unit="m", min=0.0, optional=True, derived="rail_length_m - 3 m", description="dead-reckoned distance after which it slows down"),
        seconds("debounce_s", 0.1, "the sensor must say off-rail this long"),
        rail_timeout("fail when not off the rail within this time"),
    ),
    needs=("on_rail",),
    thesis="Fig. 2-22 step 4",
)  # fmt: skip
class EscapeRail(Action):
    """Drive backward along the rail until ``/on_rail`` is False for ``debounce_s``.

    SUCCESS: off the rail (debounced); emits ``rail_escaped``.
    FAILURE: ``timeout_s``.
    Terminate: zero velocity.
    """

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_m_s: float,
        slow_speed_m_s: float | None,
        slow_after_m: float | None,
        debounce_s: float,
        timeout_s: float | None,
    ):
        super().__init__(name, ctx, rail_time_limit(ctx, speed_m_s, timeout_s))
        self.speed = speed_m_s
        self.slow_speed = min(
            speed_m_s, slow_speed_m_s if slow_speed_m_s is not None else 0.3 * speed_m_s
        )
        self.slow_after = (
            slow_after_m if slow_after_m is not None else max(0.0, ctx.layout.rail_length_m - 3.0)
        )
        self.debounce_s = debounce_s
        lim = ctx.description.limits
        self.ramp = Ramp(min(lim.accel_m_s2, lim.decel_m_s2))
        self.off_rail = _Held()

    def start(self) -> None:
        self.ramp.reset(self.started)
        self.off_rail.reset()

    def step(self, now: float) -> Status:
        off = self.off_rail.seconds(self.get(ON_RAIL) is False, now)
        if off is not None and off >= self.debounce_s:
            self.ctx.emit(RailEscaped(node=self.name, distance_m=round(self.ramp.travelled, 3)))
            self.ctx.marks.rail_escaped = now
            return self.succeed(f"off the rail after {self.ramp.travelled:.2f} m")
        target = self.speed if self.ramp.travelled < self.slow_after else self.slow_speed
        if self.ramp.v > target and not self.ramp.stalled(now):  # slowing down, as the ramp may
            dt = 0.0 if self.ramp.last_t is None else now - self.ramp.last_t
            self.ramp.step(now, self.ramp.v)
            self.ramp.v = max(target, self.ramp.v - self.ramp.accel * dt)
            v = self.ramp.v
        else:
            v = self.ramp.step(now, target)
        self.drive(vx=-v)
        self.feedback_message = f"escaping, {self.ramp.travelled:.2f} m"
        return Status.RUNNING
