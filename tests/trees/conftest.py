"""Shared helpers of the mission-tree tests: a mission with per-controller parameter blocks."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from gh_bt.trees import Mission, loads_mission

OVERRIDES_MISSION = """\
layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}
params:
  controller: {controller}
  y_tolerance_px: 6
  x_speed_m_s: 0.15
  pid:
    y_tolerance_px: 2
    x_speed_m_s: 0.3
  bangbang:
    hold_s: 0.3
tree:
  sequence:
    - align_y
    - approach_edge
"""


@pytest.fixture
def load_overrides() -> Callable[[str], Mission]:
    """Loads :data:`OVERRIDES_MISSION` with ``controller`` (pid or bangbang) in effect."""

    def load(controller: str = "pid") -> Mission:
        return loads_mission(OVERRIDES_MISSION.replace("{controller}", controller), "m.yaml")

    return load
