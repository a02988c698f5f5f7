"""The registry of behaviour types and their typed parameter schemas.

Every behaviour a mission can name is registered here with a :class:`BehaviourType`: its name,
kind (action or condition), a one-line summary, the sensors it needs (the safety governor checks
their age while it runs) and a tuple of :class:`Param`. The loader validates a mission against
the registry, ``gh-bt behaviours`` prints it, and ``docs/missions.md`` is generated from it.
Every behaviour module registers itself with :func:`register`; the mission trees read the
registry through :func:`gh_bt.behaviours.registry`. The same :class:`Param` also declares the
options of the control nodes (:mod:`gh_bt.trees.kinds`) and the mission parameters
(:mod:`gh_bt.trees.model`).

Parameter values in YAML carry their unit in the name (``speed_m_s``, ``timeout_s``,
``rate_deg_s``); a :class:`Param` with ``si_scale`` converts YAML text units (degrees) to SI
(radians) when the behaviour is built. A parameter with ``inherit`` takes its default from the
mission's ``params:`` section, so a technician sets a speed once for the whole mission.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from gh_bt.config import Section

__all__ = [
    "DEG",
    "PARAM_TYPES",
    "REGISTRY",
    "SENSORS",
    "BehaviourType",
    "Param",
    "metres",
    "pixels",
    "register",
    "seconds",
    "speed",
]

PARAM_TYPES = ("number", "integer", "boolean", "string", "choice")
#: The sensors a behaviour can need fresh (the safety governor checks their age while it runs).
SENSORS = ("on_rail", "front_range", "depth")


@dataclass(frozen=True)
class Param:
    """One typed parameter: of a behaviour type, of a control node or of the mission.

    Attributes:
        name: key in the mission YAML.
        type: one of :data:`PARAM_TYPES`.
        default: value when the mission gives none (YAML units); None with ``inherit`` or
            ``derived`` set means "taken from the mission parameters".
        unit: unit of the YAML value ("m/s", "s", "px", "deg/s", ...), "" when unitless.
        description: one sentence for the docs.
        min, max: inclusive range (``exclusive_min`` makes the lower bound strict).
        choices: allowed strings for ``choice``.
        inherit: name of the mission parameter that provides the default.
        derived: how the default is derived when it is not a single mission parameter (text).
        si_scale: factor from the YAML unit to SI (``pi/180`` for degrees).
        optional: the value may be null (None), meaning "not used".
    """

    name: str
    type: str
    default: Any = None
    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None
    exclusive_min: bool = False
    choices: tuple[str, ...] = ()
    inherit: str | None = None
    derived: str | None = None
    si_scale: float = 1.0
    optional: bool = False

    def __post_init__(self) -> None:
        if self.type not in PARAM_TYPES:
            raise ValueError(f"unknown parameter type {self.type!r}")

    @property
    def required(self) -> bool:
        """True when a mission must give this parameter (no default of any kind)."""

        return self.default is None and not (self.inherit or self.derived or self.optional)

    def read(self, sec: Section) -> Any:
        """This parameter's value in ``sec`` (YAML units), checked against its type and bounds;
        its default when ``sec`` does not have it (a missing required one is an error)."""

        default = () if self.required else (self.default,)
        if self.type == "number":
            return sec.number(
                self.name,
                *default,
                min=self.min,
                max=self.max,
                exclusive_min=self.exclusive_min,
                unit=self.unit or None,
            )
        if self.type == "integer":
            return sec.integer(
                self.name,
                *default,
                min=None if self.min is None else int(self.min),
                max=None if self.max is None else int(self.max),
            )
        if self.type == "boolean":
            return sec.boolean(self.name, *default)
        if self.type == "choice":
            return sec.string(self.name, *default, choices=self.choices)
        return sec.string(self.name, *default)

    def default_text(self) -> str:
        if self.required:
            return "required"
        if self.inherit:
            return f"params.{self.inherit}"
        if self.derived:
            return self.derived
        if self.default is None:
            return "none"
        return str(self.default).lower() if isinstance(self.default, bool) else str(self.default)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "type": self.type,
            "default": self.default,
            "unit": self.unit,
            "description": self.description,
        }
        if self.inherit:
            out["inherit"] = f"params.{self.inherit}"
        if self.derived:
            out["derived"] = self.derived
        if self.min is not None:
            out["min"] = self.min
            out["exclusive_min"] = self.exclusive_min
        if self.max is not None:
            out["max"] = self.max
        if self.choices:
            out["choices"] = list(self.choices)
        return out


def speed(name: str, inherit: str | None, description: str, **kw: Any) -> Param:
    """A speed parameter in m/s: finite and strictly positive."""

    return Param(
        name, "number", unit="m/s", min=0.0, exclusive_min=True, inherit=inherit,
        description=description, **kw,
    )  # fmt: skip


def seconds(name: str, default: float | None, description: str, **kw: Any) -> Param:
    """A duration parameter in s: finite and strictly positive."""

    return Param(
        name, "number", default, unit="s", min=0.0, exclusive_min=True,
        description=description, **kw,
    )  # fmt: skip


def metres(name: str, default: float | None, description: str, **kw: Any) -> Param:
    """A distance parameter in m: finite and strictly positive."""

    return Param(
        name, "number", default, unit="m", min=0.0, exclusive_min=True,
        description=description, **kw,
    )  # fmt: skip


def pixels(name: str, default: float | None, description: str, **kw: Any) -> Param:
    """An image-error parameter in px (a tolerance T): finite and strictly positive."""

    return Param(
        name, "number", default, unit="px", min=0.0, exclusive_min=True,
        description=description, **kw,
    )  # fmt: skip


DEG = math.pi / 180.0


@dataclass(frozen=True)
class BehaviourType:
    """A registered behaviour type.

    Attributes:
        name: the name missions use (``align_y``).
        kind: "action" or "condition".
        summary: one line for the docs.
        cls: the py_trees behaviour class, built as ``cls(name, ctx, **si_params)``.
        params: the parameter schema.
        needs: sensors (of :data:`SENSORS`) whose age the governor checks while it runs.
        extra_needs: sensors it needs only while it uses them: a running action adds them with
            :meth:`~gh_bt.behaviours.base.Action.need` (the guided ``enter_rail``: depth).
        thesis: where the thesis describes it (flowchart step), "" when it is the project's.
    """

    name: str
    kind: str
    summary: str
    cls: type
    params: tuple[Param, ...] = ()
    needs: frozenset[str] = field(default_factory=frozenset)
    thesis: str = ""
    extra_needs: frozenset[str] = field(default_factory=frozenset)

    def param(self, name: str) -> Param | None:
        for p in self.params:
            if p.name == name:
                return p
        return None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "kind": self.kind,
            "summary": self.summary,
            "thesis": self.thesis,
            "needs": sorted(self.needs),
        }
        if self.extra_needs:
            out["extra_needs"] = sorted(self.extra_needs)
        out["params"] = [p.to_dict() for p in self.params]
        return out


#: Every behaviour type by name. Filled by :func:`register` when a behaviour module is imported
#: (:func:`gh_bt.behaviours.registry` imports the built-in ones first).
REGISTRY: dict[str, BehaviourType] = {}


def register(
    name: str,
    kind: str,
    summary: str,
    params: tuple[Param, ...] = (),
    needs: tuple[str, ...] = (),
    thesis: str = "",
    extra_needs: tuple[str, ...] = (),
) -> Callable[[type], type]:
    """Class decorator that adds a behaviour class to :data:`REGISTRY` under ``name``.

    Sets the class's ``needs`` and ``extra_needs`` (frozensets of :data:`SENSORS`)."""

    if kind not in ("action", "condition"):
        raise ValueError(f"kind must be action or condition, got {kind!r}")
    unknown = sorted((set(needs) | set(extra_needs)) - set(SENSORS))
    if unknown:
        raise ValueError(f"unknown sensors {unknown}: expected some of {', '.join(SENSORS)}")

    def deco(cls: type) -> type:
        if name in REGISTRY and REGISTRY[name].cls is not cls:
            raise ValueError(f"behaviour type {name!r} is registered twice")
        REGISTRY[name] = BehaviourType(
            name,
            kind,
            summary,
            cls,
            tuple(params),
            frozenset(needs),
            thesis,
            frozenset(extra_needs),
        )
        cls.behaviour_type = name  # type: ignore[attr-defined]
        cls.needs = frozenset(needs)  # type: ignore[attr-defined]
        cls.extra_needs = frozenset(extra_needs)  # type: ignore[attr-defined]
        return cls

    return deco
