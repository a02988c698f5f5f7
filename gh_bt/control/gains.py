"""The tuned-gains file that missions load: PID gains per axis, their units and their plant.

Format (``gh_bt/data/gains/thesis.yaml`` is written by ``gh-bt tune``)::

    robot: thesis                 # the robot description the gains were tuned for
    y:                            # Y-correction: error CXerror (px) -> command vy (m/s)
      kp: 0.0031                  # m/s per px
      ki: 0.0004                  # m/s per px per s
      kd: 0.0001                  # m/s * s per px
      tf: 0.05                    # s, derivative filter time constant
      error_unit: px
      output_unit: m/s
      output_limit: 0.2           # |command| limit (output units)
      rate_limit: 0.6             # command change limit (output units per s)
      plant:                      # what they were tuned on: num/den (velocity -> error units)
        num: [426.87]             #   followed by a pure delay of delay_s
        den: [0.2, 1.0, 0.0]
        delay_s: 0.0883
    yaw: {...}                    # Yaw-correction: VXerror (px) -> wz (rad/s)
    x: {...}                      # X-correction: boundary error (m) -> vx (m/s)

Every field is checked on load; an error names the file, line and field
(:class:`~gh_bt.errors.ConfigError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from gh_bt.config import Section, did_you_mean
from gh_bt.control.pid import PID, PIDGains
from gh_bt.errors import ConfigError, Location

GAINS_DIR = Path(__file__).resolve().parent.parent / "data" / "gains"

#: The axes, in file order, with the error they act on.
AXES = ("y", "yaw", "x")

#: Default units per axis: (error unit, output unit).
AXIS_UNITS = {"y": ("px", "m/s"), "yaw": ("px", "rad/s"), "x": ("m", "m/s")}


@dataclass(frozen=True)
class PlantRecord:
    """The plant gains were tuned on: num/den in s (velocity -> error units) and a delay (s)."""

    num: tuple[float, ...]
    den: tuple[float, ...]
    delay_s: float


@dataclass(frozen=True)
class AxisGains:
    """PID gains of one axis with their units and actuator limits."""

    axis: str
    gains: PIDGains
    error_unit: str
    output_unit: str
    output_limit: float = math.inf
    rate_limit: float | None = None
    plant: PlantRecord | None = None

    def make_pid(self) -> PID:
        """A fresh :class:`~gh_bt.control.pid.PID` with these gains and limits."""

        return PID(self.gains, output_limit=self.output_limit, rate_limit=self.rate_limit)

    def to_dict(self) -> dict[str, object]:
        g = self.gains
        out: dict[str, object] = {
            "kp": _num(g.kp),
            "ki": _num(g.ki),
            "kd": _num(g.kd),
            "tf": _num(g.tf),
            "error_unit": self.error_unit,
            "output_unit": self.output_unit,
        }
        if math.isfinite(self.output_limit):
            out["output_limit"] = _num(self.output_limit)
        if self.rate_limit is not None:
            out["rate_limit"] = _num(self.rate_limit)
        if self.plant is not None:
            out["plant"] = {
                "num": [_num(v) for v in self.plant.num],
                "den": [_num(v) for v in self.plant.den],
                "delay_s": _num(self.plant.delay_s),
            }
        return out


def _num(value: float) -> float:
    return float(f"{float(value):.6g}")


@dataclass(frozen=True)
class GainSet:
    """The gains of every axis tuned for one robot."""

    robot: str
    axes: dict[str, AxisGains] = field(default_factory=dict)
    source: str = field(default="<memory>", compare=False)

    def axis(self, name: str) -> AxisGains:
        """The gains of ``name`` (``y``, ``yaw`` or ``x``); a clear error if the file lacks it."""

        if name not in self.axes:
            raise ConfigError(
                f"no gains for axis '{name}'",
                Location(self.source),
                hint=did_you_mean(name, self.axes) or f"axes in the file: {', '.join(self.axes)}",
            )
        return self.axes[name]

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"robot": self.robot}
        for name in AXES:
            if name in self.axes:
                out[name] = self.axes[name].to_dict()
        return out


def _axis_from_section(name: str, sec: Section) -> AxisGains:
    error_default, output_default = AXIS_UNITS[name]
    gains = PIDGains(
        kp=sec.number("kp", min=0.0),
        ki=sec.number("ki", 0.0, min=0.0),
        kd=sec.number("kd", 0.0, min=0.0),
        tf=sec.number("tf", 0.0, min=0.0, unit="s"),
    )
    error_unit = sec.string("error_unit", error_default)
    output_unit = sec.string("output_unit", output_default)
    output_limit = sec.positive("output_limit", math.inf, unit=output_unit)
    rate_limit = sec.positive("rate_limit", None, unit=f"{output_unit} per s")
    plant = None
    if sec.has("plant"):
        p = sec.section("plant")
        num = p.number_list("num")
        den = p.number_list("den")
        if not num:
            raise p.error("num", "expected at least one coefficient")
        if len(den) < len(num) or not den or den[0] == 0.0:
            raise p.error("den", "expected a proper denominator with a non-zero leading term")
        plant = PlantRecord(tuple(num), tuple(den), p.number("delay_s", 0.0, min=0.0, unit="s"))
        p.finish()
    sec.finish()
    return AxisGains(name, gains, error_unit, output_unit, output_limit, rate_limit, plant)


def resolve(name_or_path: str | Path) -> Path:
    """A packaged gains name (``thesis``) or a path to a gains file."""

    text = str(name_or_path)
    builtin = GAINS_DIR / f"{text}.yaml"
    if "/" not in text and not text.endswith((".yaml", ".yml")) and builtin.exists():
        return builtin
    return Path(text)


def load_gains(name_or_path: str | Path = "thesis") -> GainSet:
    """Read a gains file (a packaged name like ``thesis`` or a path).

    Raises :class:`~gh_bt.errors.ConfigError` with file, line and field on any bad entry.
    """

    path = resolve(name_or_path)
    sec = Section.from_file(path, ConfigError)
    robot = sec.string("robot")
    axes = {}
    for name in AXES:
        if sec.has(name):
            axes[name] = _axis_from_section(name, sec.section(name))
    if not axes:
        raise sec.error(None, f"no axis gains found, expected some of: {', '.join(AXES)}")
    sec.finish()
    return GainSet(robot, axes, source=str(path))


def save_gains(gain_set: GainSet, path: str | Path, header: str | None = None) -> Path:
    """Write ``gain_set`` as YAML to ``path`` (creating its directory) and return the path."""

    path = Path(path)
    text = yaml.safe_dump(gain_set.to_dict(), sort_keys=False, default_flow_style=None)
    if header:
        text = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines()) + text
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot write gains file: {exc.strerror}", Location(str(path))) from None
    return path
