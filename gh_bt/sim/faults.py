"""The faults the simulator can inject, and the plan of a run: sensors that drop out, freeze,
flicker, stick or lie; wheel commands that are lost or late; a slipping wheel; a greenhouse that
is not as laid out.

A :class:`FaultPlan` is a tuple of :class:`Fault` s;
:class:`~gh_bt.sim.fault_injector.FaultInjector` applies one plan to a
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
``camera_swap``         the depth camera reconnects as another unit: its frames carry      ``camera``,
                        that unit's intrinsics (``camera``: a camera file; else the        ``focal_change``,
                        focal lengths ``focal_change`` (share) longer and the principal    ``ppx_shift_px``
                        point ``ppx_shift_px`` to the right) and are rendered through them
``proximity_phantom``   the proximity sensor reads on-rail over bare floor (not on the     -
                        rail, not over a pipe), by default for 1 s
``clock_jump``          the sensors' stamps step ``offset_s`` (a driver stamping with the  ``offset_s``
                        system's wall clock, stepped by NTP or by hand); the executive's
                        own clock is monotonic and does not step
``can_bus_off``         the drive bus goes bus-off: every wheel command raises             -
                        :class:`~gh_bt.errors.DriverError` as the CANopen driver does and
                        none reaches the drives, nor does a stop; the drives keep their
                        last set point until their watchdog zeroes it
======================  ==============================================================  ==========================

In a world file::

    faults:
      - {kind: lidar_garbage, start_s: 20, duration_s: 5, probability: 0.3, where: rail}
      - {kind: wheel_slip, start_s: 3, duration_s: 2, wheel: fl, slip: 0.4}
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gh_bt.camera import CameraModel
from gh_bt.config import Section
from gh_bt.errors import ConfigError

WHERE_CHOICES = ("anywhere", "floor", "rail")
WHEELS = ("fl", "fr", "rl", "rr")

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
    "camera_swap": ("camera", "focal_change", "ppx_shift_px"),
    "proximity_phantom": (),
    "clock_jump": ("offset_s",),
    "can_bus_off": (),
}
#: the window (s) of kinds that do not last to the end unless told (``duration_s`` given as
#: infinite, the default, means this)
DEFAULT_DURATION_S: dict[str, float] = {"proximity_phantom": 1.0}
#: what the drive bus's CANopen driver (:mod:`gh_bt.drivers.motors`) says on a bus-off
BUS_OFF_MESSAGE = (
    "drive bus: CAN bus-off (the CAN controller left the bus after too many errors); "
    "every drive stopped"
)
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
        camera: camera file of the unit a ``camera_swap`` reconnects as ("": the described
            camera with ``focal_change`` and ``ppx_shift_px``).
        focal_change: how much longer (share) the new unit's focal lengths are.
        ppx_shift_px: how far right (px) the new unit's principal point is.
        offset_s: the step of the sensors' clock (s; positive: forward).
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
    camera: str = ""
    focal_change: float = 0.03
    ppx_shift_px: float = 6.0
    offset_s: float = 3600.0

    def __post_init__(self) -> None:
        if self.kind in DEFAULT_DURATION_S and math.isinf(self.duration_s):
            object.__setattr__(self, "duration_s", DEFAULT_DURATION_S[self.kind])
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
        if not (math.isfinite(self.focal_change) and -0.5 < self.focal_change < 0.5):
            problems.append("focal_change must be within -0.5..0.5")
        if not math.isfinite(self.ppx_shift_px):
            problems.append("ppx_shift_px must be a finite number")
        if not (math.isfinite(self.offset_s) and self.offset_s != 0.0):
            problems.append("offset_s must be a finite number other than 0")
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
            "camera": lambda k: _camera_file(sec, k),
            "focal_change": lambda k: sec.number(k, d.focal_change, min=-0.49, max=0.49),
            "ppx_shift_px": lambda k: sec.number(k, d.ppx_shift_px, min=-500.0, max=500.0),
            "offset_s": lambda k: sec.number(k, d.offset_s, min=-1e9, max=1e9, unit="s"),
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


def _camera_file(sec: Section, key: str) -> str:
    """The camera file of a ``camera_swap`` ("" when not given), loaded once to refuse a bad
    one at its line."""

    if not sec.has(key):
        return ""
    raw = sec.string(key)
    path = Path(raw).expanduser()
    if not path.is_absolute() and sec.file:
        path = Path(str(sec.file)).parent / path  # relative to the world file
    if not path.is_file():
        raise sec.error(key, f"camera file {raw!r} not found (looked for {path})")
    CameraModel.load(path)  # a bad camera file is refused at its own line
    return str(path)


def _item_location(items: Any, i: int, sec: Section) -> Any:
    from gh_bt.yamlio import location_of

    return location_of(items, i) or sec.where("faults")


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
