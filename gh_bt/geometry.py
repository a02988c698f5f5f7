"""The site's rail geometry: how far apart the two pipes of a rail are, how thick, how high.

Pipe-rail systems differ between greenhouses: the gauge (centre to centre) is 0.50 to 0.60 m
where they are used, the pipes 45 to 51 mm across, their centres 0.05 to 0.20 m above the floor.
:class:`RailGeometry` is the one value that perception, the simulator, the rail-wheel check and
evaluation read; :data:`THESIS_RAIL_GEOMETRY` holds the thesis's (0.55 m, 51 mm, 0.10 m).

A mission's ``layout.rail_geometry`` (a mapping, or the path of a YAML file with the same keys)
and ``--rail-geometry FILE`` are read by :func:`rail_geometry_from_section` and
:func:`load_rail_geometry`, with errors that name the file, line and field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gh_bt.config import ConfigError, Section
from gh_bt.errors import InputError

__all__ = [
    "DIAMETER_RANGE_M",
    "GAUGE_RANGE_M",
    "HEIGHT_MAX_M",
    "THESIS_RAIL_GEOMETRY",
    "RailGeometry",
    "load_rail_geometry",
    "rail_geometry_from_section",
]

#: accepted gauge, centre to centre (m)
GAUGE_RANGE_M = (0.40, 0.70)
#: accepted outer pipe diameter (m)
DIAMETER_RANGE_M = (0.030, 0.080)
#: highest accepted pipe-centre height above the floor (m); the lowest is the pipe radius
HEIGHT_MAX_M = 0.30


@dataclass(frozen=True)
class RailGeometry:
    """One site's pipe rail.

    Attributes:
        gauge_m: centre-to-centre distance of the two pipes (m).
        pipe_diameter_m: outer diameter of each pipe (m).
        pipe_height_m: height of the pipe centres above the floor (m).
    """

    gauge_m: float = 0.55
    pipe_diameter_m: float = 0.051
    pipe_height_m: float = 0.10

    @property
    def pipe_radius_m(self) -> float:
        return self.pipe_diameter_m / 2.0

    @property
    def pipe_top_m(self) -> float:
        """Height of the pipe tops above the floor (m)."""

        return self.pipe_height_m + self.pipe_radius_m

    def as_dict(self) -> dict[str, float]:
        return {
            "gauge_m": self.gauge_m,
            "pipe_diameter_m": self.pipe_diameter_m,
            "pipe_height_m": self.pipe_height_m,
        }


#: the thesis's rail: gauge 0.55 m, pipes 51 mm across, centres 0.10 m above the floor
THESIS_RAIL_GEOMETRY = RailGeometry()


def rail_geometry_from_section(sec: Section) -> RailGeometry:
    """Read ``gauge_m``, ``pipe_diameter_m`` and ``pipe_height_m`` (all required) from a YAML
    mapping, each checked against the accepted ranges; unknown keys are refused."""

    gauge = sec.number("gauge_m", min=GAUGE_RANGE_M[0], max=GAUGE_RANGE_M[1], unit="m")
    diameter = sec.number(
        "pipe_diameter_m", min=DIAMETER_RANGE_M[0], max=DIAMETER_RANGE_M[1], unit="m"
    )
    height = sec.number("pipe_height_m", min=diameter / 2.0, max=HEIGHT_MAX_M, unit="m")
    sec.finish()
    return RailGeometry(gauge, diameter, height)


def load_rail_geometry(
    path: str | Path, error_class: type[InputError] = ConfigError
) -> RailGeometry:
    """Read a rail-geometry file (the three keys; ``gh-bt survey --write`` writes one)."""

    return rail_geometry_from_section(Section.from_file(path, error_class))
