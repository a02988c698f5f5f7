"""The simulated greenhouse: rail pairs, concrete aisle, crop canopy and end walls.

World frame (the team's shared convention): origin on the floor at the aisle-side start of rail
pair 0's centreline; x along the rails into the crop row, y left, z up. Rail pair ``k``'s
centreline is at ``y = k * rail_pitch_m * s`` with ``s = +1`` when ``next_rail`` is "left" and
``-1`` when "right". Each pair is two steel pipes (diameter ``pipe_diameter_m``) with centres at
``y_k +/- gauge_m / 2`` and height ``pipe_height_m``, running from ``x = 0`` to
``x = rail_length_m``. The end wall stands at ``x = rail_length_m + end_gap_m``. The aisle edge
(ground boundary) is the line ``x = edge_x_m``: concrete everywhere for ``x < edge_x_m``; beyond
it the crop canopy fills the space between working paths, starting ``canopy_offset_m`` either
side of each rail centreline.

A world file (YAML, every field optional except ``layout``)::

    layout:
      rails: 4               # number of rail pairs
      rail_pitch_m: 1.60     # centreline to centreline of neighbouring pairs
      rail_length_m: 30.0
      next_rail: left        # side of rail 0 on which rail 1 lies
    rails:
      gauge_m: 0.55
      pipe_diameter_m: 0.051
      pipe_height_m: 0.10    # pipe centre above the floor
    aisle:
      edge_x_m: 0.0          # the ground boundary
    end_wall:
      gap_m: 0.30            # from the rail ends to the wall
      height_m: 3.0
    canopy:
      offset_m: 0.42         # rail centreline to the canopy face
      face_jitter_m: 0.03    # how far the face wanders behind offset_m
      height_m: 2.0
      plant_spacing_m: 0.50
      gap_fraction: 0.08     # plants missing
      hole_fraction: 0.20    # face cells where the view goes deeper into the canopy
      leaf_reach_m: 0.14     # hanging leaves reach this far into the working path
      leaf_density: 0.12     # share of the leaf layer covered by leaves
    leaves:
      floor_density: 0.04    # share of the working-path floor with fallen leaves
      rail_density: 0.05     # share of pipe length with a leaf lying on it
    seed: 1                  # layout of plants and leaves
    faults:                  # optional fault injection (gh_bt/sim/faults.py, docs/faults.md)
      - {kind: lidar_garbage, start_s: 20, duration_s: 5, probability: 0.3}
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gh_bt.config import Section
from gh_bt.errors import ConfigError
from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry

__all__ = [
    "CANOPY_BEYOND_PIPES_M",
    "NEXT_RAIL_CHOICES",
    "World",
    "lateral_distance_to_rail",
]

NEXT_RAIL_CHOICES = ("left", "right")
#: A world built for a site's rail (:meth:`World.with_geometry`) keeps its canopy face at least
#: this far (m) beyond the pipes' outer surface: the plants stand beside the pipes, not on them
#: (the default world's face, 0.42 m from the centreline, is 0.1195 m beyond its pipes).
CANOPY_BEYOND_PIPES_M = 0.115


@dataclass(frozen=True)
class World:
    """Geometry and clutter of one simulated greenhouse (SI units). See the module docstring."""

    rails: int = 4
    rail_pitch_m: float = 1.60
    rail_length_m: float = 30.0
    next_rail: str = "left"
    gauge_m: float = THESIS_RAIL_GEOMETRY.gauge_m
    pipe_diameter_m: float = THESIS_RAIL_GEOMETRY.pipe_diameter_m
    pipe_height_m: float = THESIS_RAIL_GEOMETRY.pipe_height_m
    edge_x_m: float = 0.0
    end_gap_m: float = 0.30
    wall_height_m: float = 3.0
    canopy_offset_m: float = 0.42
    canopy_face_jitter_m: float = 0.03
    canopy_height_m: float = 2.0
    plant_spacing_m: float = 0.50
    gap_fraction: float = 0.08
    hole_fraction: float = 0.20
    leaf_reach_m: float = 0.14
    leaf_density: float = 0.12
    floor_leaf_density: float = 0.04
    rail_leaf_density: float = 0.05
    seed: int = 1
    #: rail pairs that are in the layout but not in the greenhouse (fault injection)
    missing_rails: tuple[int, ...] = ()
    #: faults the simulator injects (a :class:`gh_bt.sim.faults.FaultPlan`), from ``faults:``
    faults: Any = dataclasses.field(default=None, compare=False)
    source: str = dataclasses.field(default="<built-in>", compare=False)

    def __post_init__(self) -> None:
        problems = []
        if self.rails < 1:
            problems.append("rails must be >= 1")
        if self.next_rail not in NEXT_RAIL_CHOICES:
            problems.append(f"next_rail must be left or right, got {self.next_rail!r}")
        if self.pipe_diameter_m <= 0 or self.gauge_m <= self.pipe_diameter_m:
            problems.append("gauge_m must exceed pipe_diameter_m > 0")
        if self.pipe_height_m < self.pipe_diameter_m / 2:
            problems.append("pipe_height_m must keep the pipe above the floor")
        if self.canopy_offset_m - self.leaf_reach_m <= self.gauge_m / 2 - self.pipe_diameter_m:
            problems.append("canopy_offset_m - leaf_reach_m must stay outside the pipes")
        if self.rails > 1 and self.rail_pitch_m <= 2 * (
            self.canopy_offset_m + self.canopy_face_jitter_m
        ):
            problems.append("rail_pitch_m must exceed twice canopy_offset_m + face_jitter_m")
        if self.rail_length_m <= 0 or self.end_gap_m < 0:
            problems.append("rail_length_m must be > 0 and end_gap_m >= 0")
        if self.edge_x_m >= self.rail_length_m:
            problems.append("edge_x_m must lie before the rail ends")
        for name in (
            "gap_fraction",
            "hole_fraction",
            "leaf_density",
            "floor_leaf_density",
            "rail_leaf_density",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                problems.append(f"{name} must be within 0..1")
        if any(not 0 <= k < self.rails for k in self.missing_rails):
            problems.append(f"missing_rails must be within 0..{self.rails - 1}")
        if problems:
            raise ConfigError("; ".join(problems), field="world")

    # -- derived geometry ------------------------------------------------------------------
    @property
    def side_sign(self) -> float:
        """+1 when rail k+1 lies to the left (+y) of rail k, -1 when to the right."""

        return 1.0 if self.next_rail == "left" else -1.0

    @property
    def pipe_radius_m(self) -> float:
        return self.pipe_diameter_m / 2.0

    @property
    def pipe_top_m(self) -> float:
        """Height of the pipe tops above the floor (m)."""

        return self.pipe_height_m + self.pipe_radius_m

    @property
    def geometry(self) -> RailGeometry:
        """The rails' geometry (gauge, pipe diameter, pipe-centre height)."""

        return RailGeometry(self.gauge_m, self.pipe_diameter_m, self.pipe_height_m)

    @property
    def wall_x_m(self) -> float:
        """x of the end wall face (m)."""

        return self.rail_length_m + self.end_gap_m

    def rail_centre_y(self, k: int) -> float:
        """y of rail pair k's centreline (m)."""

        return k * self.rail_pitch_m * self.side_sign

    def pipe_centres_y(self, k: int) -> tuple[float, float]:
        """y of rail pair k's two pipe centres (right, left) (m)."""

        yc = self.rail_centre_y(k)
        return yc - self.gauge_m / 2.0, yc + self.gauge_m / 2.0

    def all_pipe_centres_y(self) -> list[float]:
        """Every pipe that is really there (rails in ``missing_rails`` have none)."""

        return [
            y
            for k in range(self.rails)
            if k not in self.missing_rails
            for y in self.pipe_centres_y(k)
        ]

    def has_rail(self, k: int) -> bool:
        """Rail pair k exists (it is in the layout and not missing)."""

        return 0 <= k < self.rails and k not in self.missing_rails

    def rail_index_near(self, y: float) -> int:
        """The rail pair whose centreline is nearest to lateral position y (m)."""

        k = round(y * self.side_sign / self.rail_pitch_m)
        return int(min(max(k, 0), self.rails - 1))

    # -- construction ----------------------------------------------------------------------
    def with_geometry(self, geometry: RailGeometry) -> World:
        """This world on a site's rail: its gauge, pipe diameter and pipe-centre height.

        The canopy face moves out where the pipes would otherwise reach within
        :data:`CANOPY_BEYOND_PIPES_M` of it (``canopy_offset_m`` becomes at least
        ``gauge / 2 + radius + CANOPY_BEYOND_PIPES_M``); on the thesis's rail nothing else
        changes.
        """

        offset = max(
            self.canopy_offset_m,
            geometry.gauge_m / 2.0 + geometry.pipe_radius_m + CANOPY_BEYOND_PIPES_M,
        )
        return dataclasses.replace(
            self,
            gauge_m=geometry.gauge_m,
            pipe_diameter_m=geometry.pipe_diameter_m,
            pipe_height_m=geometry.pipe_height_m,
            canopy_offset_m=offset,
        )

    @staticmethod
    def from_layout(
        rails: int = 4,
        rail_pitch_m: float = 1.60,
        rail_length_m: float = 30.0,
        next_rail: str = "left",
        geometry: RailGeometry | None = None,
        **overrides: Any,
    ) -> World:
        """A world from the layout numbers; ``overrides`` set any other :class:`World` field.

        ``geometry``, when given, is the site's rail (see :meth:`with_geometry`); it may not be
        combined with ``gauge_m``, ``pipe_diameter_m`` or ``pipe_height_m`` overrides.
        """

        names = {f.name for f in dataclasses.fields(World)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ConfigError(f"unknown world field(s): {', '.join(unknown)}", field="world")
        both = sorted(set(overrides) & {"gauge_m", "pipe_diameter_m", "pipe_height_m"})
        if geometry is not None and both:
            raise ConfigError(
                f"geometry and {', '.join(both)} both given: pass the rail geometry once",
                field="world",
            )
        world = World(
            rails=int(rails),
            rail_pitch_m=float(rail_pitch_m),
            rail_length_m=float(rail_length_m),
            next_rail=next_rail,
            **overrides,
        )
        return world if geometry is None else world.with_geometry(geometry)

    @staticmethod
    def load(path: str | Path, geometry: RailGeometry | None = None) -> World:
        """Read a world file; errors name the file, line and field. ``geometry`` (the
        mission's rail) applies when the file has no ``rails:`` section of its own (a file
        that has one sets the simulated rail, e.g. to try a wrong site file)."""

        sec = Section.from_file(path, ConfigError)
        own_rails = sec.has("rails")
        world = World.from_section(sec)
        return world if geometry is None or own_rails else world.with_geometry(geometry)

    @staticmethod
    def from_section(sec: Section) -> World:
        d = World()
        lay = sec.section("layout")
        values: dict[str, Any] = {}
        try:
            values["rails"] = lay.integer("rails", min=1, max=200)
            values["rail_pitch_m"] = lay.positive("rail_pitch_m", unit="m", max=20.0)
            values["rail_length_m"] = lay.positive("rail_length_m", unit="m", max=500.0)
            values["next_rail"] = lay.string("next_rail", d.next_rail, choices=NEXT_RAIL_CHOICES)
        except ConfigError as exc:
            if "missing required field" in exc.message:
                for key in ("rails", "rail_pitch_m", "rail_length_m", "next_rail"):
                    lay.raw(key, None)
                lay.finish()  # a misspelt key explains the missing one better
            raise
        lay.finish()
        r = sec.section("rails", {})
        values["gauge_m"] = r.positive("gauge_m", d.gauge_m, unit="m", max=3.0)
        values["pipe_diameter_m"] = r.positive("pipe_diameter_m", d.pipe_diameter_m, unit="m")
        values["pipe_height_m"] = r.positive("pipe_height_m", d.pipe_height_m, unit="m", max=1.0)
        r.finish()
        a = sec.section("aisle", {})
        values["edge_x_m"] = a.number("edge_x_m", d.edge_x_m, unit="m")
        a.finish()
        w = sec.section("end_wall", {})
        values["end_gap_m"] = w.number("gap_m", d.end_gap_m, min=0.0, max=20.0, unit="m")
        values["wall_height_m"] = w.positive("height_m", d.wall_height_m, unit="m")
        w.finish()
        c = sec.section("canopy", {})
        values["canopy_offset_m"] = c.positive("offset_m", d.canopy_offset_m, unit="m")
        values["canopy_face_jitter_m"] = c.number(
            "face_jitter_m", d.canopy_face_jitter_m, min=0.0, max=0.5, unit="m"
        )
        values["canopy_height_m"] = c.positive("height_m", d.canopy_height_m, unit="m")
        values["plant_spacing_m"] = c.positive("plant_spacing_m", d.plant_spacing_m, unit="m")
        values["gap_fraction"] = c.number("gap_fraction", d.gap_fraction, min=0.0, max=1.0)
        values["hole_fraction"] = c.number("hole_fraction", d.hole_fraction, min=0.0, max=1.0)
        values["leaf_reach_m"] = c.number(
            "leaf_reach_m", d.leaf_reach_m, min=0.0, max=1.0, unit="m"
        )
        values["leaf_density"] = c.number("leaf_density", d.leaf_density, min=0.0, max=1.0)
        c.finish()
        lv = sec.section("leaves", {})
        values["floor_leaf_density"] = lv.number(
            "floor_density", d.floor_leaf_density, min=0.0, max=1.0
        )
        values["rail_leaf_density"] = lv.number(
            "rail_density", d.rail_leaf_density, min=0.0, max=1.0
        )
        lv.finish()
        values["seed"] = sec.integer("seed", d.seed, min=0, max=2**31 - 1)
        if sec.has("faults"):
            from gh_bt.sim.faults import FaultPlan

            values["faults"] = FaultPlan.from_list(sec.raw("faults"), sec)
        sec.finish()
        try:
            world = World(**values, source=sec.file)
        except ConfigError as exc:
            raise ConfigError(exc.message, sec.location, field="world") from None
        if world.faults:  # refuse a fault this layout cannot have, at the fault's line
            from gh_bt.sim.faults import FaultPlan
            from gh_bt.yamlio import location_of

            for i, f in enumerate(world.faults.faults):
                try:
                    FaultPlan.of(f).apply_to_world(world)
                except ConfigError as exc:
                    where = location_of(sec.raw("faults"), i) or sec.location
                    raise ConfigError(exc.message, where, field=f"faults[{i}]") from None
        return world

    def to_dict(self) -> dict[str, Any]:
        """The world as a world-file mapping (round-trips through :meth:`from_section`)."""

        return {
            "layout": {
                "rails": self.rails,
                "rail_pitch_m": self.rail_pitch_m,
                "rail_length_m": self.rail_length_m,
                "next_rail": self.next_rail,
            },
            "rails": {
                "gauge_m": self.gauge_m,
                "pipe_diameter_m": self.pipe_diameter_m,
                "pipe_height_m": self.pipe_height_m,
            },
            "aisle": {"edge_x_m": self.edge_x_m},
            "end_wall": {"gap_m": self.end_gap_m, "height_m": self.wall_height_m},
            "canopy": {
                "offset_m": self.canopy_offset_m,
                "face_jitter_m": self.canopy_face_jitter_m,
                "height_m": self.canopy_height_m,
                "plant_spacing_m": self.plant_spacing_m,
                "gap_fraction": self.gap_fraction,
                "hole_fraction": self.hole_fraction,
                "leaf_reach_m": self.leaf_reach_m,
                "leaf_density": self.leaf_density,
            },
            "leaves": {
                "floor_density": self.floor_leaf_density,
                "rail_density": self.rail_leaf_density,
            },
            "seed": self.seed,
        }


def lateral_distance_to_rail(world: World, y: float) -> float:
    """Signed lateral distance (m, +left in world) from the nearest rail centreline to y."""

    return y - world.rail_centre_y(world.rail_index_near(y))
