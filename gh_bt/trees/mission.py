"""Mission data: the greenhouse layout, the mission-wide parameters and the loaded tree spec.

A :class:`Mission` is what :func:`gh_bt.trees.load_mission` returns: pure, validated data. Build a
runnable py_trees tree from it with :meth:`Mission.build` (a fresh tree every call).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gh_bt.config import Section
from gh_bt.errors import Location

CONTROLLERS = ("pid", "bangbang")


@dataclass(frozen=True)
class Layout:
    """The greenhouse as the mission sees it.

    Attributes:
        rails: number of rail pairs to drive (>= 1).
        rail_pitch_m: distance between neighbouring rail-pair centrelines (m).
        rail_length_m: length of each rail (m).
        next_rail: side of the next rail seen from the robot facing the rails: "left" or "right".
    """

    rails: int = 4
    rail_pitch_m: float = 1.6
    rail_length_m: float = 20.0
    next_rail: str = "left"

    @property
    def side(self) -> int:
        """+1 when the next rail is to the left (+y), -1 when it is to the right."""

        return 1 if self.next_rail == "left" else -1

    @staticmethod
    def from_section(sec: Section) -> Layout:
        layout = Layout(
            rails=sec.integer("rails", min=1, max=1000),
            rail_pitch_m=sec.number("rail_pitch_m", min=0.5, max=10.0, unit="m"),
            rail_length_m=sec.number("rail_length_m", min=1.0, max=500.0, unit="m"),
            next_rail=sec.string("next_rail", "left", choices=("left", "right")),
        )
        sec.finish()
        return layout


#: (key, unit, max) of the numeric mission parameters, in the order of the YAML reference
NUMERIC_PARAMS: tuple[tuple[str, str, float | None], ...] = (
    ("tick_rate_hz", "Hz", 200.0),
    ("perception_rate_hz", "Hz", 200.0),
    ("speed_x_m_s", "m/s", 1.45),
    ("speed_y_m_s", "m/s", 1.45),
    ("speed_yaw_deg_s", "deg/s", 90.0),
    ("slow_factor", "", 1.0),
    ("entry_speed_m_s", "m/s", 1.45),
    ("x_speed_m_s", "m/s", 1.45),
    ("y_tolerance_px", "px", None),
    ("yaw_tolerance_px", "px", None),
    ("x_tolerance_m", "m", None),
    ("edge_distance_m", "m", 10.0),
    ("rail_end_distance_m", "m", 20.0),
    ("hold_s", "s", 60.0),
    ("lost_timeout_s", "s", 600.0),
    ("time_limit_s", "s", None),
)


@dataclass(frozen=True)
class MissionParams:
    """Mission-wide parameters (YAML ``params:``); behaviours inherit their defaults from here.

    Speeds are the thesis's speed_x / speed_y / speed_yaw; ``slow_factor`` is its 0.1 (rail entry,
    X-correction and the bang-bang slow zone). Angles are degrees, as in the YAML.

    ``overrides`` holds the YAML's per-controller blocks (``params: {pid: {...}, bangbang:
    {...}}``): values that apply only while that controller runs, e.g. the tighter tolerances a
    PID can settle in and a bang-bang law cannot. The fields are always the values in effect for
    ``controller``; :meth:`with_controller` switches the controller and its overrides together.
    """

    controller: str = "pid"
    gains: str = "thesis"
    tick_rate_hz: float = 20.0
    perception_rate_hz: float = 10.0
    speed_x_m_s: float = 0.8
    speed_y_m_s: float = 0.2
    speed_yaw_deg_s: float = 8.0
    slow_factor: float = 0.1
    #: rail entry speed (m/s); None: slow_factor x speed_x_m_s, as in the thesis
    entry_speed_m_s: float | None = None
    #: largest X-correction speed (m/s); None: slow_factor x speed_x_m_s, as in the thesis
    x_speed_m_s: float | None = None
    y_tolerance_px: float = 6.0
    yaw_tolerance_px: float = 6.0
    x_tolerance_m: float = 0.02
    edge_distance_m: float = 1.5
    rail_end_distance_m: float = 0.6
    hold_s: float = 0.4
    lost_timeout_s: float = 1.5
    time_limit_s: float = 3600.0
    overrides: dict[str, dict[str, float]] = field(default_factory=dict, compare=False)
    #: the shared values the active overrides replaced (to undo them on a controller switch)
    shared: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

    @property
    def entry_speed(self) -> float:
        """The rail entry speed in effect (m/s)."""

        if self.entry_speed_m_s is not None:
            return self.entry_speed_m_s
        return self.slow_factor * self.speed_x_m_s

    @property
    def x_speed(self) -> float:
        """The largest X-correction speed in effect (m/s)."""

        if self.x_speed_m_s is not None:
            return self.x_speed_m_s
        return self.slow_factor * self.speed_x_m_s

    def with_controller(self, controller: str) -> MissionParams:
        """The same parameters for ``controller``: its overrides in effect, the other's undone."""

        values = {**{k: getattr(self, k) for k, _, _ in NUMERIC_PARAMS}, **self.shared}
        active = self.overrides.get(controller, {})
        shared = {k: values[k] for k in active}
        return dataclasses.replace(
            self, controller=controller, **{**values, **active}, shared=shared
        )

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("shared", None)
        return d

    @staticmethod
    def from_section(sec: Section) -> MissionParams:
        d = MissionParams()
        values = {
            key: sec.positive(key, getattr(d, key), unit=unit, max=mx)
            for key, unit, mx in NUMERIC_PARAMS
        }
        overrides: dict[str, dict[str, float]] = {}
        for name in CONTROLLERS:
            if not sec.has(name):
                continue
            sub = sec.section(name)
            overrides[name] = {
                key: sub.positive(key, unit=unit, max=mx)
                for key, unit, mx in NUMERIC_PARAMS
                if sub.has(key)
            }
            for key, _, _ in NUMERIC_PARAMS:  # known keys, for the did-you-mean in finish()
                sub.raw(key, None)
            sub.finish()
        params = MissionParams(
            controller=sec.string("controller", d.controller, choices=CONTROLLERS),
            gains=sec.string("gains", d.gains),
            overrides=overrides,
            shared=values,
            **values,
        )
        sec.finish()
        return params.with_controller(params.controller)


@dataclass(frozen=True)
class NodeSpec:
    """One validated node of a mission tree.

    Attributes:
        kind: "behaviour" or a composite/decorator keyword (sequence, selector, parallel, retry,
            timeout, repeat, for_each_rail, inverter, guard, recovery).
        type: the behaviour type name for behaviours, else the same as ``kind``.
        name: display name (unique enough for logs: defaults to the type).
        options: validated YAML values (behaviour parameters in YAML units, or the node's
            options such as ``memory`` or ``times``).
        children: child specs in order (guard: condition, child; recovery: child, recover).
        location: where the node stands in the mission file.
        subtree: name of the subtree this node was expanded from, "" when none.
    """

    kind: str
    type: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)
    children: tuple[NodeSpec, ...] = ()
    location: Location | None = None
    subtree: str = ""

    def iterate(self):  # type: ignore[no-untyped-def]
        yield self
        for child in self.children:
            yield from child.iterate()

    def count(self) -> int:
        return sum(1 for _ in self.iterate())


@dataclass(frozen=True)
class Mission:
    """A validated mission file.

    Attributes:
        name: mission name (``name:`` in the file, else the file stem).
        source: the file it came from.
        layout: the greenhouse layout.
        robot: robot description: a built-in name or a path (resolved against the mission file).
        world: optional world file for the simulator (else the world is built from the layout).
        params: mission-wide parameters.
        tree: the root node spec (subtrees expanded).
        subtrees: names of the subtrees the file defines.
        description: free text from the file.
    """

    name: str
    source: Path
    layout: Layout
    robot: str
    params: MissionParams
    tree: NodeSpec
    world: Path | None = None
    subtrees: tuple[str, ...] = ()
    description: str = ""

    def with_controller(self, controller: str | None) -> Mission:
        """The same mission with ``params.controller`` replaced (the CLI's ``--controller``)."""

        if controller is None:
            return self
        return dataclasses.replace(self, params=self.params.with_controller(controller))

    @property
    def tick_period_s(self) -> float:
        return 1.0 / self.params.tick_rate_hz

    def build(self, ctx: Any) -> Any:
        """A fresh py_trees tree for this mission, bound to the :class:`MissionContext`."""

        from gh_bt.trees.build import build_tree

        return build_tree(self.tree, ctx)

    def summary_line(self) -> str:
        lay = self.layout
        return (
            f"{self.name}: {lay.rails} rail{'s' if lay.rails != 1 else ''} x "
            f"{lay.rail_length_m:g} m, pitch "
            f"{lay.rail_pitch_m:g} m, next rail {lay.next_rail}, controller "
            f"{self.params.controller}, {self.tree.count()} nodes"
        )
