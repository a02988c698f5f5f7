"""The thesis's reported figures (its chapter 3; docs/thesis.md) and this project's targets.

Four test runs: tests 1 and 2 by day, tests 3 and 4 by night. Each figure is an RMSE over the
corrections of one run. Table 3-1 (position error to the rail after Y-correction) exists in the
thesis but its numbers are not legible in our copy, so the Y measure has no thesis figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: measure -> condition -> the RMSE of each test run under that condition (mm or deg).
THESIS_RMSE: dict[str, dict[str, tuple[float, ...]]] = {
    "x": {"day": (20.24, 21.21), "night": (17.13, 20.48)},  # Table 3-2, mm
    "yaw_before": {"day": (2.35, 2.67), "night": (2.46, 2.54)},  # Table 3-3, deg
    "yaw_after": {"day": (1.28, 1.39), "night": (1.10, 1.27)},  # Table 3-3, deg
}


@dataclass(frozen=True)
class Measure:
    """One evaluated quantity.

    Attributes:
        key: short name used in CSV/JSON keys (``y``, ``x``, ``yaw_before``, ``yaw_after``).
        title: what it is, as the thesis's table names it.
        unit: "mm" or "deg".
        target: this project's goal for PID + Kalman (RMSE at most this), or None.
    """

    key: str
    title: str
    unit: str
    target: float | None


MEASURES: tuple[Measure, ...] = (
    Measure("y", "position error to the rail at rail entry (Table 3-1)", "mm", 5.0),
    Measure("x", "stop-position error at the ground boundary (Table 3-2)", "mm", 8.0),
    Measure("yaw_before", "rotation error before Yaw-correction (Table 3-3)", "deg", None),
    Measure("yaw_after", "rotation error after Yaw-correction (Table 3-3)", "deg", 0.4),
)

MEASURE_BY_KEY = {m.key: m for m in MEASURES}

#: PID + Kalman must change rails in at most this fraction of bang-bang's mean time (same run).
RAIL_CHANGE_TIME_RATIO_TARGET = 0.8

#: Calibration: bang-bang results must lie within this factor of the thesis.
CALIBRATION_FACTOR = 2.0


def thesis_runs(measure: str, condition: str) -> tuple[float, ...]:
    """The thesis's per-run RMSEs for ``measure`` under ``condition`` (empty if none)."""

    return THESIS_RMSE.get(measure, {}).get(condition, ())


def thesis_pooled(measure: str, condition: str) -> float | None:
    """The thesis's runs under ``condition`` pooled into one RMSE (equal weights), or None.

    The RMSE of the union of equally long runs is the root of the mean of the squared RMSEs.
    """

    runs = thesis_runs(measure, condition)
    if not runs:
        return None
    return math.sqrt(sum(r * r for r in runs) / len(runs))


def thesis_band(measure: str) -> tuple[float, float] | None:
    """Lowest and highest thesis RMSE of ``measure`` over all four runs, or None."""

    runs = [r for per in THESIS_RMSE.get(measure, {}).values() for r in per]
    return (min(runs), max(runs)) if runs else None


def within_factor(value: float, band: tuple[float, float], factor: float) -> bool:
    """True when ``value`` lies within ``factor`` of the band: ``lo / factor <= value <= hi * factor``."""

    lo, hi = band
    return lo / factor <= value <= hi * factor
