"""One measurement as a flat record: what ``gh-bt perceive --json`` prints per frame, what the
ROS 2 perception node puts in ``/diagnostics``, and what recordings hold and replay compares.

Keys (:data:`MEASUREMENT_KEYS`), None where not found: ``rail_found``, ``cx_px``,
``cx_error_px``, ``vx_px``, ``vx_error_px`` (px), ``lateral_offset_m``, ``yaw_deg``,
``boundary_distance_m``, ``roi_depth_m`` and ``latency_ms`` (the perception step alone).
"""

from __future__ import annotations

import math
from typing import Any

from gh_bt.messages import RailMeasurement

__all__ = ["MEASUREMENT_KEYS", "measurement_record"]

MEASUREMENT_KEYS: tuple[str, ...] = (
    "rail_found",
    "cx_px",
    "cx_error_px",
    "vx_px",
    "vx_error_px",
    "lateral_offset_m",
    "yaw_deg",
    "boundary_distance_m",
    "roi_depth_m",
    "latency_ms",
)


def measurement_record(m: RailMeasurement, latency_s: float) -> dict[str, Any]:
    """The record of one measurement (keys :data:`MEASUREMENT_KEYS`, in that order)."""

    def r(v: float | None, nd: int) -> float | None:
        return None if v is None else round(float(v), nd)

    return {
        "rail_found": bool(m.rail_found),
        "cx_px": r(m.cx_px, 3),
        "cx_error_px": r(m.cx_error_px, 3),
        "vx_px": r(m.vx_px, 3),
        "vx_error_px": r(m.vx_error_px, 3),
        "lateral_offset_m": r(m.lateral_offset_m, 5),
        "yaw_deg": None if m.yaw_rad is None else round(math.degrees(m.yaw_rad), 4),
        "boundary_distance_m": r(m.boundary_distance_m, 4),
        "roi_depth_m": r(m.roi_depth_m, 4),
        "latency_ms": round(latency_s * 1e3, 3),
    }
