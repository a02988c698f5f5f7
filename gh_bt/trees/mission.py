"""A loaded mission: the greenhouse layout and :class:`Mission`, the validated file.

A :class:`Mission` is what :func:`gh_bt.trees.load_mission` returns: pure, validated data (its
parameters are :class:`~gh_bt.trees.model.MissionParams`, its tree a
:class:`~gh_bt.trees.kinds.NodeSpec`). Build a runnable py_trees tree from it with
:meth:`Mission.build` (a fresh tree every call).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gh_bt.behaviours.base import MissionContext
from gh_bt.clock import Clock
from gh_bt.config import Section
from gh_bt.description import RobotDescription
from gh_bt.errors import Location
from gh_bt.geometry import (
    THESIS_RAIL_GEOMETRY,
    RailGeometry,
    load_rail_geometry,
    rail_geometry_from_section,
)
from gh_bt.trees.build import build_tree
from gh_bt.trees.kinds import NodeSpec
from gh_bt.trees.model import MissionParams

__all__ = ["Layout", "Mission"]


@dataclass(frozen=True)
class Layout:
    """The greenhouse as the mission sees it.

    Attributes:
        rails: number of rail pairs to drive (>= 1).
        rail_pitch_m: distance between neighbouring rail-pair centrelines (m).
        rail_length_m: length of each rail (m).
        next_rail: side of the next rail seen from the robot facing the rails: "left" or "right".
        rail_geometry: the site's pipe rail (gauge, pipe diameter, pipe-centre height): what
            perception, the simulator's world, the rail-wheel check and evaluation use.
        rail_geometry_from: where it came from: ``"mission"`` (a mapping in the file), the
            path of a rail-geometry file, or None (absent: the thesis's values).
        rail_geometry_where: where ``rail_geometry`` is written (for messages), else None.
    """

    rails: int = 4
    rail_pitch_m: float = 1.6
    rail_length_m: float = 20.0
    next_rail: str = "left"
    rail_geometry: RailGeometry = THESIS_RAIL_GEOMETRY
    rail_geometry_from: str | None = None
    rail_geometry_where: Location | None = dataclasses.field(default=None, compare=False)

    @property
    def side(self) -> int:
        """+1 when the next rail is to the left (+y), -1 when it is to the right."""

        return 1 if self.next_rail == "left" else -1

    @staticmethod
    def from_section(sec: Section) -> Layout:
        """The ``layout:`` section. ``next_rail`` may be left out only with one rail: on a
        greenhouse whose next rail is on the right, a default would drive the wrong way."""

        rails = sec.integer("rails", min=1, max=1000)
        pitch = sec.number("rail_pitch_m", min=0.5, max=10.0, unit="m")
        length = sec.number("rail_length_m", min=1.0, max=500.0, unit="m")
        if rails > 1 and not sec.has("next_rail"):
            sec.raw("next_rail", None)
            sec.finish()  # a misspelt next_rail explains the missing one better
            raise sec.error(
                "next_rail",
                f"missing required field 'next_rail' (with {rails} rails, the side on which the "
                "next rail lies, seen from the robot facing the rails: left or right)",
            )
        next_rail = sec.string("next_rail", "left", choices=("left", "right"))
        geometry, source = _rail_geometry(sec)
        layout = Layout(
            rails=rails,
            rail_pitch_m=pitch,
            rail_length_m=length,
            next_rail=next_rail,
            rail_geometry=geometry,
            rail_geometry_from=source,
            rail_geometry_where=sec.where("rail_geometry") if source else None,
        )
        sec.finish()
        return layout

    def rail_geometry_line(self) -> str:
        """The site's rail in words, and where it came from (``gh-bt show``)."""

        g = self.rail_geometry
        text = (
            f"gauge {g.gauge_m:g} m, pipes {1e3 * g.pipe_diameter_m:g} mm across, centres "
            f"{g.pipe_height_m:g} m above the floor"
        )
        if self.rail_geometry_from is None:
            return f"{text} (the thesis's defaults: layout.rail_geometry is not set)"
        if self.rail_geometry_from == "mission":
            return f"{text} (layout.rail_geometry)"
        return f"{text} (from {self.rail_geometry_from})"


def _rail_geometry(sec: Section) -> tuple[RailGeometry, str | None]:
    """``layout.rail_geometry``: a mapping of the three keys, or the path (relative to the
    mission file) of a file with them; absent, the thesis's rail."""

    if not sec.has("rail_geometry"):
        return THESIS_RAIL_GEOMETRY, None
    value = sec.raw("rail_geometry")
    if isinstance(value, str):
        path = sec.path_value("rail_geometry")
        if not path.is_file():
            raise sec.error(
                "rail_geometry",
                f"rail geometry file {value!r} not found (looked for {path.resolve()})",
                hint="gh-bt survey --write FILE measures one",
            )
        return load_rail_geometry(path, sec.error_class), str(path)
    if not isinstance(value, dict):
        raise sec.error(
            "rail_geometry",
            "expected a mapping {gauge_m, pipe_diameter_m, pipe_height_m} or the path of a "
            "rail-geometry file",
        )
    return rail_geometry_from_section(sec.section("rail_geometry")), "mission"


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

        return build_tree(self.tree, ctx)

    def gains(self) -> Any:
        """The tuned PID gains the mission uses (None when no node runs the PID controller)."""

        uses_pid = self.params.controller == "pid" or any(
            n.options.get("controller") == "pid" for n in self.tree.iterate()
        )
        if not uses_pid:
            return None
        from gh_bt.control.laws import load_gains

        return load_gains(self.params.gains, self.source)

    def context(self, clock: Clock, description: RobotDescription) -> MissionContext:
        """The services a tree of this mission needs (clock, robot, layout, parameters, gains),
        in a blackboard namespace of its own."""

        return MissionContext(
            clock=clock,
            description=description,
            layout=self.layout,
            params=self.params,
            gains=self.gains(),
        )

    def summary_line(self) -> str:
        lay = self.layout
        return (
            f"{self.name}: {lay.rails} rail{'s' if lay.rails != 1 else ''} x "
            f"{lay.rail_length_m:g} m, pitch "
            f"{lay.rail_pitch_m:g} m, next rail {lay.next_rail}, controller "
            f"{self.params.controller}, {self.tree.count()} nodes"
        )
