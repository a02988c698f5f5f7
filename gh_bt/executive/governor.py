"""The safety governor: the last word on every velocity command, independent of any mission.

:meth:`Governor.filter` takes the tree's command and the tick's sensor snapshot and returns the
command that may go to the wheels, with the reasons of any intervention. In order:

1. **e-stop** (latched by :meth:`Governor.estop` until :meth:`Governor.release`): zero.
2. **tree failure** or an exception in the tick: zero.
3. **invalid command** (NaN or infinite component): zero.
4. **stale sensors**: any sensor the running behaviours need (``on_rail``, ``front_range``,
   ``depth``) older than its limit, stamped ahead of the clock (a stamp from a wall clock
   that was stepped), or unknown: zero, within the tick it is noticed. The executive's clock
   is monotonic (:class:`~gh_bt.clock.WallClock`): a step of the system's wall clock moves
   no deadline and no age.
5. **speed limits** of the robot description (floor or rail speed, yaw rate): clamp.
6. **rail end**: on the inner wheels, forward speed is capped to the speed from which the robot
   stops ``stop_margin_m`` before the rail end (command latency and drive lag, then the
   description's deceleration limit); with no valid fresh range, forward motion on the rail is
   zero. This holds whatever the mission asks, so no mission can drive into a rail end.
   The distance is the smaller of the LiDAR's front range and the *layout bound*: the rail
   length the layout gives (``rail_length_m``, when known), minus the distance driven since the
   proximity sensor found the pipe start (dead reckoning of the commands sent), minus how far
   the front stands ahead of the sensor, plus ``rail_end_allowance_m``; and the *aisle-edge
   bound*: the same rail length counted from where the camera last saw the pipes start (the
   ground boundary of a Y- or X-correction on the floor wheels, see :meth:`Governor.observe_edge`),
   minus the distance driven since. So a LiDAR that reads too long (a stuck, biased or garbage
   reading) cannot let the robot run into the end wall, nor can it together with a proximity
   sensor that found the pipe start late: the three come from three different sensors.

Every intervention is returned in :class:`Decision` and counted in :attr:`Governor.counts`; the
executive logs each one with its reason.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from gh_bt.control.braking import stopping_speed
from gh_bt.description import RobotDescription
from gh_bt.messages import ZERO_VELOCITY, BodyVelocity, SensorSnapshot, WheelSet

__all__ = ["SENSORS", "Decision", "Governor", "GovernorLimits", "stale_inputs"]


#: The sensors whose age the governor checks, in the order it reports them.
SENSORS: tuple[str, ...] = ("on_rail", "front_range", "depth")


@dataclass(frozen=True)
class GovernorLimits:
    """Ages (s) after which a sensor counts as stale, and the rail-end stop margin (m).

    Defaults: the proximity sensor runs at 50 Hz and the LiDAR at 100 Hz, so 0.2 s is several
    missed readings; depth at 30 fps plus perception, 0.5 s.
    """

    on_rail_max_age_s: float = 0.2
    front_range_max_age_s: float = 0.2
    depth_max_age_s: float = 0.5
    stop_margin_m: float = 0.25
    #: command to wheels: one tick plus the bus (s), added to the drive lag in the braking distance
    latency_s: float = 0.1
    #: how far past the pipe end (layout length) the robot front may come (m): the end wall or
    #: post stands at least this far beyond the pipe ends
    rail_end_allowance_m: float = 0.30
    #: how far (s) a reading's stamp may lie ahead of the executive clock and still count (the
    #: reader threads stamp a reading a moment after the tick read the clock); a stamp further
    #: ahead comes from another clock (a driver on the system's wall clock after a step) and
    #: says nothing about the reading's age
    future_stamp_s: float = 0.05

    def max_age_s(self, sensor: str) -> float:
        """The age limit (s) of ``sensor`` (one of :data:`SENSORS`)."""

        return {
            "on_rail": self.on_rail_max_age_s,
            "front_range": self.front_range_max_age_s,
            "depth": self.depth_max_age_s,
        }[sensor]

    def is_fresh(self, sensor: str, age_s: float) -> bool:
        """The one staleness rule: data is fresh while its age is at most the sensor's limit
        (no slack: an age that clock arithmetic puts a hair above the limit is stale, the safe
        side) and its stamp is not ahead of the clock by more than :attr:`future_stamp_s`
        (a reading stamped in the future, e.g. by a driver on a wall clock that was stepped
        forward, would otherwise look fresh for as long as the step, even after the sensor
        stopped). Everything that asks whether a reading may still be used -- the governor,
        the executive's blackboard, the audit -- asks this."""

        return -self.future_stamp_s <= age_s <= self.max_age_s(sensor)


@dataclass(frozen=True)
class Decision:
    """The governed command and why it differs from the requested one (empty: it does not)."""

    command: BodyVelocity
    reasons: tuple[str, ...] = ()

    @property
    def intervened(self) -> bool:
        return bool(self.reasons)


class Governor:
    """See the module docstring. One governor per executive run."""

    def __init__(
        self,
        description: RobotDescription,
        limits: GovernorLimits | None = None,
        *,
        rail_length_m: float | None = None,
    ):
        self.description = description
        self.limits = limits or GovernorLimits()
        self.rail_length_m = rail_length_m
        self.estopped: str | None = None
        self.counts: Counter[str] = Counter()
        #: dead-reckoned distance (m) since the proximity sensor found the pipe start; None
        #: before a rail entry was seen or after the robot left the rail
        self.on_rail_distance_m: float | None = None
        #: distance (m) along robot x from the robot origin to where the pipes start, from the
        #: camera's last ground boundary on the floor wheels and dead-reckoned since; None
        #: before the camera saw one
        self.aisle_edge_m: float | None = None
        self._last: tuple[float, float] | None = None  # (time, vx sent) of the previous tick
        self._prev_on_rail: bool | None = None

    def rail_end_bound_m(self) -> float | None:
        """Distance (m) the robot front may still travel before the rail end by the layout, or
        None when unknown (no layout length or no rail entry seen)."""

        if self.rail_length_m is None or self.on_rail_distance_m is None:
            return None
        d = self.description
        front_ahead = d.length_m / 2.0 - d.proximity.mount.x
        return (
            self.rail_length_m
            - self.on_rail_distance_m
            - front_ahead
            + self.limits.rail_end_allowance_m
        )

    def edge_bound_m(self) -> float | None:
        """Distance (m) the robot front may still travel before the rail end counted from the
        aisle edge the camera saw, or None when unknown (no layout length or no edge seen)."""

        if self.rail_length_m is None or self.aisle_edge_m is None:
            return None
        front_ahead = self.description.length_m / 2.0
        return (
            self.aisle_edge_m + self.rail_length_m - front_ahead + self.limits.rail_end_allowance_m
        )

    def observe_edge(self, distance_m: float, stamp: float, wheel_set: WheelSet) -> None:
        """The camera saw the aisle edge (where the pipes start) ``distance_m`` ahead of the robot
        origin in a frame captured at ``stamp`` (the executive clock). On the rail wheels the
        camera looks along the rail, not at its start, so only a floor-wheel sighting counts;
        the motion since the capture (at the last speed sent) is taken off."""

        if wheel_set is not WheelSet.OUTER or not math.isfinite(distance_m):
            return
        since = 0.0
        if self._last is not None:
            t0, vx = self._last
            since = vx * max(0.0, t0 - stamp)
        self.aisle_edge_m = distance_m - since

    def _track(self, snapshot: SensorSnapshot, t: float) -> None:
        """Dead-reckon the distance along the rail from the commands sent (see module doc)."""

        if self._last is not None:
            t0, vx = self._last
            driven = vx * max(0.0, t - t0)
            if self.on_rail_distance_m is not None:
                self.on_rail_distance_m += driven
            if self.aisle_edge_m is not None:
                self.aisle_edge_m -= driven
        on = snapshot.on_rail
        if on is True and self._prev_on_rail is False and snapshot.wheel_set is WheelSet.OUTER:
            self.on_rail_distance_m = 0.0  # the sensor just found the pipe start
        elif on is False and snapshot.wheel_set is WheelSet.OUTER:
            self.on_rail_distance_m = None  # off the rail on the floor wheels
        if on is not None:
            self._prev_on_rail = on

    def record_sent(self, command: BodyVelocity, t: float) -> None:
        """Remember what went to the wheels at ``t`` (for the dead reckoning)."""

        self._last = (t, command.vx)

    def estop(self, reason: str = "e-stop") -> None:
        """Latch an emergency stop: every command is zero until :meth:`release`."""

        self.estopped = reason

    def release(self) -> None:
        self.estopped = None

    def _zero(self, reason: str) -> Decision:
        self.counts[reason.split(":")[0]] += 1
        return Decision(ZERO_VELOCITY, (reason,))

    def filter(
        self,
        command: BodyVelocity | None,
        snapshot: SensorSnapshot,
        *,
        needs: frozenset[str] = frozenset(),
        depth_stamp: float | None = None,
        tree_failed: bool = False,
        now: float | None = None,
    ) -> Decision:
        """The command allowed this tick.

        Args:
            command: what the tree asked for (None counts as zero).
            snapshot: this tick's sensor snapshot.
            needs: sensors the running behaviours depend on.
            depth_stamp: capture time of the newest correction result's frame (s), if any.
            tree_failed: the tree failed or raised this tick.
            now: the executive clock (s); default ``snapshot.stamp``.
        """

        t = snapshot.stamp if now is None else now
        self._track(snapshot, t)
        decision = self._decide(command, snapshot, needs, depth_stamp, tree_failed, t)
        self.record_sent(decision.command, t)
        return decision

    def _decide(
        self,
        command: BodyVelocity | None,
        snapshot: SensorSnapshot,
        needs: frozenset[str],
        depth_stamp: float | None,
        tree_failed: bool,
        t: float,
    ) -> Decision:
        if self.estopped is not None:
            return self._zero(f"e-stop: {self.estopped}")
        if tree_failed:
            return self._zero("tree failure")
        if command is None:
            return Decision(ZERO_VELOCITY)
        if not all(math.isfinite(c) for c in (command.vx, command.vy, command.wz)):
            return self._zero("invalid command: not finite")
        lim = self.limits
        if command.is_zero:
            return Decision(ZERO_VELOCITY)
        stale = stale_inputs(snapshot, needs, depth_stamp, t, lim)
        if stale:
            name, age, limit = stale[0]
            return self._zero(f"stale {name}: {age:.2f} s old (limit {limit:g} s)")

        reasons: list[str] = []
        d = self.description.limits
        on_rail_wheels = snapshot.wheel_set is WheelSet.INNER
        v_max = d.rail_speed_m_s if on_rail_wheels else d.floor_speed_m_s
        vx, vy, wz = command.vx, command.vy, command.wz
        if on_rail_wheels and (vy != 0.0 or wz != 0.0):
            vy = wz = 0.0
            reasons.append("rail wheels: sideways and turning commands zeroed")
        speed = math.hypot(vx, vy)
        if speed > v_max:
            scale = v_max / speed
            vx, vy = vx * scale, vy * scale
            reasons.append(f"speed limit {v_max:g} m/s")
        if abs(wz) > d.yaw_rate_rad_s:
            wz = math.copysign(d.yaw_rate_rad_s, wz)
            reasons.append(f"yaw rate limit {math.degrees(d.yaw_rate_rad_s):g} deg/s")
        if on_rail_wheels and vx > 0.0:
            rng = snapshot.front_range_m
            age = t - snapshot.front_range_stamp
            if rng is None or not math.isfinite(rng) or not lim.is_fresh("front_range", age):
                vx = 0.0
                reasons.append("no fresh front range on the rail: forward motion zeroed")
            else:
                dist, what = rng, "range"
                for bound, name in (
                    (self.rail_end_bound_m(), "layout bound"),
                    (self.edge_bound_m(), "aisle-edge bound"),
                ):
                    if bound is not None and bound < dist:
                        dist, what = bound, name
                lag = self.description.drive_lag_s + lim.latency_s
                cap = stopping_speed(dist - lim.stop_margin_m, d.decel_m_s2, lag)
                if vx > cap:
                    vx = cap
                    reasons.append(
                        f"rail end: forward capped to {cap:.2f} m/s at {dist:.2f} m ({what})"
                    )
        for r in reasons:
            self.counts[r.split(":")[0]] += 1
        return Decision(BodyVelocity(vx, vy, wz), tuple(reasons))


def stale_inputs(
    snapshot: SensorSnapshot,
    needs: frozenset[str],
    depth_stamp: float | None,
    now: float,
    limits: GovernorLimits,
) -> list[tuple[str, float, float]]:
    """The sensors in ``needs`` whose data may not be used at ``now``, in :data:`SENSORS` order,
    each as ``(sensor, age_s, limit_s)``.

    A reading is usable while :meth:`GovernorLimits.is_fresh` says so and its value is known (an
    unknown on-rail state is never usable; its stamp's age is reported). With no depth result
    at all the age is infinite. The governor zeroes the command on the first stale sensor; the
    executive audits every command it sent against the same rule."""

    ages = {
        "on_rail": now - snapshot.on_rail_stamp,
        "front_range": now - snapshot.front_range_stamp,
        "depth": math.inf if depth_stamp is None else now - depth_stamp,
    }
    unknown = {"on_rail": snapshot.on_rail is None}
    return [
        (name, ages[name], limits.max_age_s(name))
        for name in SENSORS
        if name in needs and (unknown.get(name, False) or not limits.is_fresh(name, ages[name]))
    ]
