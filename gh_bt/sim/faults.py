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
import functools
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gh_bt.camera import CameraModel, Intrinsics
from gh_bt.config import Section
from gh_bt.errors import ConfigError, DriverError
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


def swapped_camera(f: Fault, camera: CameraModel) -> CameraModel:
    """The camera a ``camera_swap`` fault reconnects as: the file's (with the described mount:
    the new unit sits in the same bracket), else ``camera`` with longer focal lengths and a
    shifted principal point."""

    if f.camera:
        new = CameraModel.load(f.camera)
        return dataclasses.replace(new, mount=camera.mount)
    k = camera.intrinsics
    scale = 1.0 + f.focal_change
    return dataclasses.replace(
        camera,
        intrinsics=dataclasses.replace(
            k, fx=k.fx * scale, fy=k.fy * scale, ppx=k.ppx + f.ppx_shift_px
        ),
    )


def reproject(depth: np.ndarray, old: CameraModel, new: CameraModel) -> np.ndarray:
    """The depth image ``old`` saw, as ``new`` sees it from the same place (pinhole, nearest
    pixel; what ``new`` sees outside ``old``'s view is invalid, 0). The z-depth along a ray is
    the same for both cameras, so pixel values are kept."""

    rows, cols, inside = _reprojection(old.intrinsics, new.intrinsics)
    return np.where(inside, depth[rows, cols], 0).astype(depth.dtype)


@functools.lru_cache(maxsize=8)
def _reprojection(old: Intrinsics, new: Intrinsics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column in ``old``'s image of every pixel of ``new``'s, and which are inside."""

    u = np.arange(new.width, dtype=np.float64)
    v = np.arange(new.height, dtype=np.float64)
    cols = np.rint(old.ppx + old.fx * (u - new.ppx) / new.fx).astype(np.int64)
    rows = np.rint(old.ppy + old.fy * (v - new.ppy) / new.fy).astype(np.int64)
    inside = ((rows >= 0) & (rows < old.height))[:, None] & ((cols >= 0) & (cols < old.width))
    rows2 = np.broadcast_to(np.clip(rows, 0, old.height - 1)[:, None], inside.shape)
    cols2 = np.broadcast_to(np.clip(cols, 0, old.width - 1)[None, :], inside.shape)
    return rows2, cols2, inside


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
        #: the last command that reached the drives (arrival time, command): what they hold
        #: while the bus is off
        self._delivered: tuple[float, BodyVelocity] | None = None
        self._mode = "floor"
        self._swapped: dict[int, CameraModel] = {}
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
        self._mode = mode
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
        for i, f in self._active(("camera_swap",), t, mode):
            if depth is None:
                break
            new = self._swapped.get(i)
            if new is None:
                new = self._swapped[i] = swapped_camera(f, depth.camera)
            pixels = reproject(depth.depth, depth.camera, new)
            depth = DepthFrame(pixels, new, depth.stamp, depth.seq)
            self._hit(i, f, t)
            changed = True
        for i, f in self._active(
            ("proximity_flicker", "proximity_stuck", "proximity_phantom"), t, mode
        ):
            if f.kind == "proximity_phantom":
                if mode == "rail" or on_rail is not False:
                    continue  # it reads on-rail over bare floor only
                on_rail = True
            elif f.kind == "proximity_stuck":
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
        for i, f in self._active(("clock_jump",), t, mode):
            dt = f.offset_s
            on_rail_t = snap.on_rail_stamp + dt
            if depth is not None:
                depth = DepthFrame(depth.depth, depth.camera, depth.stamp + dt, depth.seq)
            rng_t = rng_t + dt
            self._hit(i, f, t)
            return dataclasses.replace(
                snap,
                depth=depth,
                on_rail=on_rail,
                on_rail_stamp=on_rail_t,
                front_range_m=rng,
                front_range_stamp=rng_t,
            )
        if not changed:
            return snap
        return dataclasses.replace(
            snap, depth=depth, on_rail=on_rail, front_range_m=rng, front_range_stamp=rng_t
        )

    # -- wheel commands -----------------------------------------------------------------------
    def submit(self, t: float, v: BodyVelocity, mode: str) -> None:
        """A wheel command sent at ``t``: queued for :meth:`due`, delayed or lost."""

        self._mode = mode
        for i, f in self._active(("can_bus_off",), t, mode):
            self._hit(i, f, t)
            raise DriverError(BUS_OFF_MESSAGE)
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

        if self._active(("can_bus_off",), t, self._mode):
            # nothing reaches the drives, not even a stop: they hold the last set point
            # until their own watchdog zeroes it
            self._queue.clear()
            return self._delivered
        out = None
        while self._queue and self._queue[0][0] <= t + 1e-12:
            out = self._queue.popleft()
        if out is not None:
            self._delivered = out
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
