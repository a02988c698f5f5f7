"""The mission parameters (YAML ``params:``): the one table of them and :class:`MissionParams`.

:data:`PARAMS` declares every mission parameter once: its key, type, unit, bounds, default and
meaning (a :class:`~gh_bt.behaviours.schema.Param`). The loader validates ``params:`` (and the
per-controller blocks in it) from it, :class:`MissionParams` takes its fields' defaults from it
(and is checked against it when this module is imported), and docs/missions.md documents it.
Behaviours inherit their defaults from these parameters by name
(:attr:`~gh_bt.behaviours.schema.Param.inherit`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from gh_bt.behaviours.schema import Param
from gh_bt.config import Section

__all__ = ["CONTROLLERS", "NUMERIC_PARAMS", "PARAMS", "MissionParams"]

CONTROLLERS = ("pid", "bangbang")


def _positive(key: str, default: float | None, unit: str, max: float | None, doc: str) -> Param:
    """A numeric mission parameter: finite, > 0 and at most ``max``."""

    return Param(
        key, "number", default, unit=unit, min=0.0, exclusive_min=True, max=max,
        optional=default is None, description=doc,
    )  # fmt: skip


#: Every mission parameter, in the order of the YAML reference (docs/missions.md).
PARAMS: tuple[Param, ...] = (
    Param("controller", "choice", "pid", choices=CONTROLLERS, description="pid (Kalman-filtered PID with the tuned gains) or bangbang (the thesis's eq. 2.9)"),
    Param("gains", "string", "thesis", description="tuned gains file: packaged name (thesis) or a path relative to the mission"),
    _positive("tick_rate_hz", 20.0, "Hz", 200.0, "executive tick rate"),
    _positive("perception_rate_hz", 10.0, "Hz", 200.0, "most depth frames per second taken for a correction; capped by the tick rate"),
    _positive("speed_x_m_s", 0.8, "m/s", 1.45, "speed along the rail and the thesis's speed_x"),
    _positive("speed_y_m_s", 0.2, "m/s", 1.45, "sideways speed on the mecanum wheels, the thesis's speed_y"),
    _positive("speed_yaw_deg_s", 8.0, "deg/s", 90.0, "turning rate, the thesis's speed_yaw"),
    _positive("slow_factor", 0.1, "", 1.0, "the thesis's 0.1: rail entry and X-correction speed (unless set below), bang-bang slow zone"),
    _positive("entry_speed_m_s", None, "m/s", 1.45, "rail entry speed; unset: slow_factor x speed_x_m_s"),
    _positive("x_speed_m_s", None, "m/s", 1.45, "largest X-correction speed; unset: slow_factor x speed_x_m_s"),
    _positive("y_tolerance_px", 6.0, "px", None, "T for CXerror"),
    _positive("yaw_tolerance_px", 6.0, "px", None, "T for VXerror"),
    _positive("x_tolerance_m", 0.02, "m", None, "tolerance of the X-correction"),
    _positive("edge_distance_m", 1.5, "m", 10.0, "X-correction target: aisle edge this far ahead of the robot origin"),
    _positive("rail_end_distance_m", 0.6, "m", 20.0, "the rail end counts as reached at this LiDAR range"),
    _positive("hold_s", 0.4, "s", 60.0, "a correction must stay inside its tolerance this long"),
    _positive("lost_timeout_s", 1.5, "s", 600.0, "a correction fails when its measurement is missing this long"),
    _positive("time_limit_s", 3600.0, "s", None, "the whole mission stops after this long"),
)  # fmt: skip

#: The numeric ones: those a per-controller block (``params: {pid: {...}}``) may replace.
NUMERIC_PARAMS: tuple[Param, ...] = tuple(p for p in PARAMS if p.type == "number")

_DEFAULT: dict[str, Any] = {p.name: p.default for p in PARAMS}


@dataclass(frozen=True)
class MissionParams:
    """Mission-wide parameters (YAML ``params:``); behaviours inherit their defaults from here.

    One field per entry of :data:`PARAMS` (same name, order and default; see there what each
    means). Speeds are the thesis's speed_x / speed_y / speed_yaw; ``slow_factor`` is its 0.1
    (rail entry, X-correction and the bang-bang slow zone). Angles are degrees, as in the YAML.

    ``overrides`` holds the YAML's per-controller blocks (``params: {pid: {...}, bangbang:
    {...}}``): values that apply only while that controller runs, e.g. the tighter tolerances a
    PID can settle in and a bang-bang law cannot. The fields are always the values in effect for
    ``controller``; :meth:`with_controller` switches the controller and its overrides together.
    """

    controller: str = _DEFAULT["controller"]
    gains: str = _DEFAULT["gains"]
    tick_rate_hz: float = _DEFAULT["tick_rate_hz"]
    perception_rate_hz: float = _DEFAULT["perception_rate_hz"]
    speed_x_m_s: float = _DEFAULT["speed_x_m_s"]
    speed_y_m_s: float = _DEFAULT["speed_y_m_s"]
    speed_yaw_deg_s: float = _DEFAULT["speed_yaw_deg_s"]
    slow_factor: float = _DEFAULT["slow_factor"]
    entry_speed_m_s: float | None = _DEFAULT["entry_speed_m_s"]
    x_speed_m_s: float | None = _DEFAULT["x_speed_m_s"]
    y_tolerance_px: float = _DEFAULT["y_tolerance_px"]
    yaw_tolerance_px: float = _DEFAULT["yaw_tolerance_px"]
    x_tolerance_m: float = _DEFAULT["x_tolerance_m"]
    edge_distance_m: float = _DEFAULT["edge_distance_m"]
    rail_end_distance_m: float = _DEFAULT["rail_end_distance_m"]
    hold_s: float = _DEFAULT["hold_s"]
    lost_timeout_s: float = _DEFAULT["lost_timeout_s"]
    time_limit_s: float = _DEFAULT["time_limit_s"]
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

        values = {**{p.name: getattr(self, p.name) for p in NUMERIC_PARAMS}, **self.shared}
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
        """Validate a mission's ``params:`` section against :data:`PARAMS`."""

        values = {p.name: p.read(sec) for p in NUMERIC_PARAMS}
        overrides: dict[str, dict[str, float]] = {}
        for name in CONTROLLERS:
            if not sec.has(name):
                continue
            sub = sec.section(name)
            overrides[name] = {p.name: p.read(sub) for p in NUMERIC_PARAMS if sub.has(p.name)}
            for p in NUMERIC_PARAMS:  # known keys, for the did-you-mean in finish()
                sub.raw(p.name, None)
            sub.finish()
        others = {p.name: p.read(sec) for p in PARAMS if p.type != "number"}
        params = MissionParams(overrides=overrides, shared=values, **others, **values)
        sec.finish()
        return params.with_controller(params.controller)


def _check_fields() -> None:
    """MissionParams has exactly one field per entry of PARAMS, in the same order."""

    fields = [f.name for f in dataclasses.fields(MissionParams)]
    if fields != [*(p.name for p in PARAMS), "overrides", "shared"]:
        raise TypeError(f"MissionParams fields {fields} differ from the PARAMS table")


_check_fields()
