"""Fault injection for the simulator: sensors that drop out, freeze, flicker, stick or lie;
wheel commands that are lost or late; a slipping wheel; a greenhouse that is not as laid out.

A :class:`FaultPlan` is a tuple of :class:`Fault` s; :class:`FaultInjector` applies one plan to a
:class:`~gh_bt.sim.robot.SimRobot` (``SimRobot(..., faults=plan)``, or a world file's ``faults:``
list). Every fault has a time window on the simulator clock (``start_s`` .. ``start_s +
duration_s``, s), optionally restricted to where the robot is (``where``: ``anywhere``,
``floor`` or ``rail``), and a strength in kind-specific fields:

======================  ==============================================================  ==========================
kind                    what happens while the fault is active                          strength fields
======================  ==============================================================  ==========================
``depth_dropout``       bursts of no depth frames (``burst_s`` long, every ``period_s``;  ``burst_s``, ``period_s``
                        ``period_s: 0``: the whole window is one burst)
``depth_frozen``        the camera repeats the frame captured when the fault began;     ``restamp``
                        ``restamp: true``: with new stamps and sequence numbers (a driver
                        that re-publishes its last image), else as it was
``proximity_flicker``   each proximity sample inverted with ``probability``               ``probability``
``proximity_stuck``     the proximity output reads ``value`` (fresh stamps)               ``value``
``lidar_timeout``       the LiDAR stops answering: the last reading (and its stamp) stays  -
``lidar_garbage``       each sample, with ``probability``, a random range 0.1..180 m       ``probability``
``lidar_out_of_range``  each sample, with ``probability``, the over-range value (None)     ``probability``
``lidar_long``          every range reads ``offset_m`` too long                           ``offset_m``
``command_loss``        each wheel command lost with ``probability`` (the drive keeps the  ``probability``
                        last one until its 0.5 s watchdog zeroes it)
``command_delay``       wheel commands reach the drives ``delay_s`` late                  ``delay_s``
``wheel_slip``          one wheel (``wheel``: fl, fr, rl, rr on the mecanum set; on the    ``wheel``, ``slip``
                        rail any wheel slows the robot) turns ``slip`` (0..1) of its speed
                        short
``rail_end_closer``     rail end (and its wall) ``offset_m`` closer than the layout says   ``offset_m``
                        (permanent: the window does not apply)
``rail_missing``        rail pair ``rail`` is not there (no pipes; permanent)              ``rail``
======================  ==============================================================  ==========================

Randomness (flicker, garbage, out-of-range, loss) is drawn per sensor sample or command from a
generator keyed by ``(seed, fault number, sample time)``, so a run is deterministic for a seed
and does not depend on how often the executive reads.

In a world file::

    faults:
      - {kind: lidar_garbage, start_s: 20, duration_s: 5, probability: 0.3, where: rail}
      - {kind: wheel_slip, start_s: 3, duration_s: 2, wheel: fl, slip: 0.4}
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gh_bt.config import Section
from gh_bt.errors import ConfigError
from gh_bt.messages import BodyVelocity, DepthFrame, SensorSnapshot

WHERE_CHOICES = ("anywhere", "floor", "rail")
WHEELS = ("fl", "fr", "rl", "rr")
TF03_MIN_M, TF03_MAX_M = 0.10, 180.0

#: kind -> the strength fields it takes (besides start_s, duration_s and where).
KINDS: dict[str, tuple[str, ...]] = {
    "depth_dropout": ("burst_s", "period_s"),
    "depth_frozen": ("restamp",),
    "proximity_flicker": ("probability",),
    "proximity_stuck": ("value",),
    "lidar_timeout": (),
    "lidar_garbage": ("probability",),
    "lidar_out_of_range": ("probability",),
    "lidar_long": ("offset_m",),
    "command_loss": ("probability",),
    "command_delay": ("delay_s",),
    "wheel_slip": ("wheel", "slip"),
    "rail_end_closer": ("offset_m",),
    "rail_missing": ("rail",),
}
#: faults that change the greenhouse itself (permanent, no time window).
GEOMETRY_KINDS = frozenset({"rail_end_closer", "rail_missing"})


@dataclass(frozen=True)
class Fault:
    """One fault (see the module docstring for each kind's meaning).

    Attributes:
        kind: one of :data:`KINDS`.
        start_s: when it begins (s, simulator clock).
        duration_s: how long it lasts (s; ``inf``: to the end).
        where: only while the robot is on the ``floor``, on the ``rail``, or ``anywhere``.
        probability: share of samples or commands affected (0..1).
        burst_s, period_s: depth dropout bursts (s).
        restamp: a frozen depth frame keeps getting new stamps.
        value: the stuck proximity reading.
        offset_m: how much too long the LiDAR reads / how much closer the rail end is (m).
        delay_s: command delay (s).
        wheel: the slipping wheel (fl, fr, rl, rr).
        slip: share of the wheel's speed lost (0..1).
        rail: the missing rail pair (0-based).
    """

    kind: str
    start_s: float = 0.0
    duration_s: float = math.inf
    where: str = "anywhere"
    probability: float = 1.0
    burst_s: float = 1.0
    period_s: float = 0.0
    restamp: bool = False
    value: bool = True
    offset_m: float = 2.0
    delay_s: float = 0.3
    wheel: str = "fl"
    slip: float = 0.5
    rail: int = 0

    def __post_init__(self) -> None:
        problems = []
        if self.kind not in KINDS:
            problems.append(f"unknown fault kind {self.kind!r} (known: {', '.join(KINDS)})")
        if self.where not in WHERE_CHOICES:
            problems.append(f"where must be one of {', '.join(WHERE_CHOICES)}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            problems.append("start_s must be a finite number >= 0")
        if not self.duration_s > 0.0:
            problems.append("duration_s must be > 0")
        if not 0.0 <= self.probability <= 1.0:
            problems.append("probability must be within 0..1")
        if not 0.0 <= self.slip <= 1.0:
            problems.append("slip must be within 0..1")
        if self.wheel not in WHEELS:
            problems.append(f"wheel must be one of {', '.join(WHEELS)}")
        if not (self.burst_s > 0.0 and self.period_s >= 0.0 and math.isfinite(self.period_s)):
            problems.append("burst_s must be > 0 and period_s >= 0")
        if not (math.isfinite(self.offset_m) and self.offset_m >= 0.0):
            problems.append("offset_m must be a finite number >= 0")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0.0):
            problems.append("delay_s must be a finite number >= 0")
        if self.rail < 0:
            problems.append("rail must be >= 0")
        if problems:
            raise ConfigError("; ".join(problems), field=f"faults.{self.kind}")

    def active(self, t: float, mode: str) -> bool:
        """The fault acts at time ``t`` (s) with the robot in ``mode`` (floor/rail/derailed)."""

        if self.kind in GEOMETRY_KINDS:
            return True
        if self.where == "rail" and mode != "rail":
            return False
        if self.where == "floor" and mode == "rail":
            return False
        if not self.start_s <= t < self.start_s + self.duration_s:
            return False
        if self.kind == "depth_dropout" and self.period_s > 0.0:
            return (t - self.start_s) % self.period_s < self.burst_s
        return True

    def describe(self) -> str:
        """One line for logs and reports, e.g. ``lidar_garbage p=0.3 at 20-25 s on the rail``."""

        fields = ", ".join(f"{k}={getattr(self, k)}" for k in KINDS[self.kind])
        if self.kind in GEOMETRY_KINDS:
            return f"{self.kind} ({fields})"
        end = self.start_s + self.duration_s
        window = f"{self.start_s:g}-{end:g} s" if math.isfinite(end) else f"from {self.start_s:g} s"
        where = "" if self.where == "anywhere" else f" on the {self.where}"
        return f"{self.kind} ({fields}) {window}{where}".replace(" ()", "")

    @staticmethod
    def from_section(sec: Section) -> Fault:
        """One fault from a YAML mapping; errors name the file, line and field."""

        kind = sec.string("kind", choices=tuple(KINDS))
        d = Fault(kind)
        values: dict[str, Any] = {
            "kind": kind,
            "start_s": sec.number("start_s", 0.0, min=0.0, unit="s"),
            "where": sec.string("where", "anywhere", choices=WHERE_CHOICES),
        }
        if sec.has("duration_s"):
            values["duration_s"] = sec.positive("duration_s", unit="s")
        readers = {
            "probability": lambda k: sec.number(k, d.probability, min=0.0, max=1.0),
            "burst_s": lambda k: sec.positive(k, d.burst_s, unit="s"),
            "period_s": lambda k: sec.number(k, d.period_s, min=0.0, unit="s"),
            "restamp": lambda k: sec.boolean(k, d.restamp),
            "value": lambda k: sec.boolean(k, d.value),
            "offset_m": lambda k: sec.number(k, d.offset_m, min=0.0, max=500.0, unit="m"),
            "delay_s": lambda k: sec.number(k, d.delay_s, min=0.0, max=10.0, unit="s"),
            "wheel": lambda k: sec.string(k, d.wheel, choices=WHEELS),
            "slip": lambda k: sec.number(k, d.slip, min=0.0, max=1.0),
            "rail": lambda k: sec.integer(k, d.rail, min=0, max=199),
        }
        for key in KINDS[kind]:
            values[key] = readers[key](key)
        sec.finish()
        try:
            return Fault(**values)
        except ConfigError as exc:
            raise ConfigError(exc.message, sec.location, field=sec.path or "faults") from None


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one run (empty: none)."""

    faults: tuple[Fault, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.faults)

    @staticmethod
    def of(*faults: Fault) -> FaultPlan:
        return FaultPlan(tuple(faults))

    @staticmethod
    def from_list(items: Any, sec: Section) -> FaultPlan:
        """The plan from the ``faults:`` value of ``sec`` (a list of mappings)."""

        if items is None:
            return FaultPlan()
        if not isinstance(items, list):
            raise sec.error("faults", "expected a list of faults (each a mapping with a kind)")
        out = []
        for i, item in enumerate(items):
            sub = Section(
                item,
                f"faults[{i}]",
                sec.file,
                sec.error_class,
                location=_item_location(items, i, sec),
            )
            out.append(Fault.from_section(sub))
        return FaultPlan(tuple(out))

    def kinds(self) -> list[str]:
        return [f.kind for f in self.faults]

    def describe(self) -> list[str]:
        return [f.describe() for f in self.faults]

    def apply_to_world(self, world: Any) -> Any:
        """The world as it really is: rail ends closer, rails missing (a changed copy)."""

        for f in self.faults:
            if f.kind == "rail_end_closer":
                length = world.rail_length_m - f.offset_m
                if length <= max(world.edge_x_m, 0.0) + 0.5:
                    raise ConfigError(
                        f"rail_end_closer offset_m={f.offset_m} leaves no rail "
                        f"(layout rail_length_m={world.rail_length_m})",
                        field="faults.rail_end_closer",
                    )
                world = dataclasses.replace(world, rail_length_m=length)
            elif f.kind == "rail_missing":
                if f.rail >= world.rails:
                    raise ConfigError(
                        f"rail_missing rail={f.rail}: the layout has rails 0..{world.rails - 1}",
                        field="faults.rail_missing",
                    )
                missing = tuple(sorted(set(world.missing_rails) | {f.rail}))
                world = dataclasses.replace(world, missing_rails=missing)
        return world


def _item_location(items: Any, i: int, sec: Section) -> Any:
    from gh_bt.yamlio import location_of

    return location_of(items, i) or sec.where("faults")


def _key(t: float) -> int:
    return int(round(t * 1e4))


class FaultInjector:
    """Applies a :class:`FaultPlan` inside a simulated robot (the hooks of ``SimRobot``).

    The simulator calls :meth:`snapshot` on every read, :meth:`submit` / :meth:`due` for every
    wheel command and :meth:`wheel_slip` on every physics step. :attr:`injected` counts, per
    kind, how many samples, frames or commands were changed (what a report calls "faults
    injected"); :attr:`log` keeps the first and last time each fault acted.
    """

    def __init__(self, plan: FaultPlan, seed: int, description: Any) -> None:
        self.plan = plan
        self.seed = int(seed)
        self.injected: dict[str, int] = {}
        self.active_s: dict[int, list[float]] = {}
        self._frozen: dict[int, DepthFrame] = {}
        self._lidar_held: tuple[float | None, float] | None = None
        self._queue: deque[tuple[float, BodyVelocity]] = deque()
        from gh_bt.control.kinematics import Mecanum

        self._mecanum = Mecanum.from_description(description)
        for i, f in enumerate(plan.faults):  # the greenhouse is changed from the start
            if f.kind in GEOMETRY_KINDS:
                self._hit(i, f, 0.0)

    # -- bookkeeping --------------------------------------------------------------------------
    def _hit(self, i: int, f: Fault, t: float) -> None:
        self.injected[f.kind] = self.injected.get(f.kind, 0) + 1
        span = self.active_s.setdefault(i, [t, t])
        span[1] = t

    def _active(self, kinds: Iterable[str], t: float, mode: str) -> list[tuple[int, Fault]]:
        ks = set(kinds)
        return [
            (i, f) for i, f in enumerate(self.plan.faults) if f.kind in ks and f.active(t, mode)
        ]

    def _draw(self, i: int, t: float) -> float:
        """A uniform 0..1 number for fault ``i`` at sample time ``t`` (deterministic)."""

        return float(np.random.default_rng([self.seed, 11, i, _key(t)]).random())

    @property
    def total(self) -> int:
        return sum(self.injected.values())

    # -- sensors ------------------------------------------------------------------------------
    def snapshot(self, snap: SensorSnapshot, mode: str) -> SensorSnapshot:
        """The snapshot as the faulty sensors report it."""

        t = snap.stamp
        depth, on_rail = snap.depth, snap.on_rail
        rng, rng_t = snap.front_range_m, snap.front_range_stamp
        changed = False
        for i, f in self._active(("depth_dropout", "depth_frozen"), t, mode):
            if depth is None:
                break
            if f.kind == "depth_dropout":
                depth = None
            else:
                held = self._frozen.setdefault(i, depth)
                if f.restamp:
                    depth = DepthFrame(held.depth, held.camera, depth.stamp, depth.seq)
                else:
                    depth = held
            self._hit(i, f, t)
            changed = True
        for i in [i for i in self._frozen if not self.plan.faults[i].active(t, mode)]:
            del self._frozen[i]
        for i, f in self._active(("proximity_flicker", "proximity_stuck"), t, mode):
            if f.kind == "proximity_stuck":
                on_rail = f.value
            elif on_rail is not None and self._draw(i, snap.on_rail_stamp) < f.probability:
                on_rail = not on_rail
            else:
                continue
            self._hit(i, f, t)
            changed = True
        lidar = self._active(
            ("lidar_timeout", "lidar_garbage", "lidar_out_of_range", "lidar_long"), t, mode
        )
        timeout = [(i, f) for i, f in lidar if f.kind == "lidar_timeout"]
        if timeout:
            if self._lidar_held is None:
                self._lidar_held = (rng, rng_t)
            rng, rng_t = self._lidar_held
            self._hit(timeout[0][0], timeout[0][1], t)
            changed = True
        else:
            self._lidar_held = None
            for i, f in lidar:
                u = self._draw(i, rng_t)
                if f.kind == "lidar_long" and rng is not None:
                    rng = min(rng + f.offset_m, TF03_MAX_M)
                elif f.kind == "lidar_garbage" and u < f.probability:
                    v = self._draw(i + 1000, rng_t)
                    rng = round(TF03_MIN_M + v * (TF03_MAX_M - TF03_MIN_M), 2)
                elif f.kind == "lidar_out_of_range" and u < f.probability:
                    rng = None
                else:
                    continue
                self._hit(i, f, t)
                changed = True
        if not changed:
            return snap
        return dataclasses.replace(
            snap, depth=depth, on_rail=on_rail, front_range_m=rng, front_range_stamp=rng_t
        )

    # -- wheel commands -----------------------------------------------------------------------
    def submit(self, t: float, v: BodyVelocity, mode: str) -> None:
        """A wheel command sent at ``t``: queued for :meth:`due`, delayed or lost."""

        delay = 0.0
        for i, f in self._active(("command_loss", "command_delay"), t, mode):
            if f.kind == "command_loss":
                if self._draw(i, t) < f.probability:
                    self._hit(i, f, t)
                    return
            else:
                delay = max(delay, f.delay_s)
                self._hit(i, f, t)
        self._queue.append((t + delay, v))

    def due(self, t: float) -> tuple[float, BodyVelocity] | None:
        """The newest command that has reached the drives by ``t`` (its arrival time), if any."""

        out = None
        while self._queue and self._queue[0][0] <= t + 1e-12:
            out = self._queue.popleft()
        return out

    def clear_commands(self) -> None:
        """Forget queued commands (a stop that goes straight to the drives)."""

        self._queue.clear()

    # -- physics ------------------------------------------------------------------------------
    def wheel_slip(self, t: float, mode: str, v: Sequence[float]) -> tuple[float, float, float]:
        """The body velocity the wheels realise with a slipping wheel (vx, vy, wz)."""

        vx, vy, wz = float(v[0]), float(v[1]), float(v[2])
        for i, f in self._active(("wheel_slip",), t, mode):
            if vx == 0.0 and vy == 0.0 and wz == 0.0:
                continue
            if mode == "rail":
                # the rail wheels are coupled along the rail: one slipping slows the robot
                vx *= 1.0 - f.slip / 4.0
            else:
                w = list(self._mecanum.wheel_speeds(vx, vy, wz))
                w[WHEELS.index(f.wheel)] *= 1.0 - f.slip
                vx, vy, wz = self._mecanum.body_velocity(*w)
            self._hit(i, f, t)
        return vx, vy, wz


def parse_kinds(text: str) -> list[str]:
    """``"all"`` or a comma list of kinds -> the kinds; ConfigError naming a bad one."""

    from gh_bt.config import did_you_mean
    from gh_bt.errors import Location

    items = [t.strip() for t in text.split(",") if t.strip()]
    if items == ["all"]:
        return list(KINDS)
    if not items:
        raise ConfigError(
            "--faults needs 'all' or a comma list of fault kinds", Location("<command line>")
        )
    for t in items:
        if t not in KINDS:
            raise ConfigError(
                f"--faults: unknown fault kind {t!r}, expected 'all' or a comma list of "
                f"{', '.join(KINDS)}",
                Location("<command line>"),
                hint=did_you_mean(t, KINDS),
            )
    return list(dict.fromkeys(items))
