"""Per-controller parameter blocks (``params: {pid: {...}, bangbang: {...}}``)."""

from __future__ import annotations

import pytest

from gh_bt.errors import MissionError
from gh_bt.testing import FakeRobot, context
from gh_bt.trees import loads_mission
from gh_bt.trees.build import build_tree

MISSION = """\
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


def load(controller: str = "pid"):
    return loads_mission(MISSION.replace("{controller}", controller), "m.yaml")


def test_the_active_controllers_block_replaces_the_shared_values():
    pid = load("pid").params
    assert (pid.y_tolerance_px, pid.x_speed, pid.hold_s) == (2.0, 0.3, 0.4)
    bb = load("bangbang").params
    assert (bb.y_tolerance_px, bb.x_speed, bb.hold_s) == (6.0, 0.15, 0.3)


def test_switching_controller_switches_the_overrides_both_ways():
    m = load("pid")
    bb = m.with_controller("bangbang").params
    assert (bb.controller, bb.y_tolerance_px, bb.x_speed, bb.hold_s) == ("bangbang", 6, 0.15, 0.3)
    back = m.with_controller("bangbang").with_controller("pid").params
    assert back == m.params
    assert (back.y_tolerance_px, back.x_speed, back.hold_s) == (2.0, 0.3, 0.4)


def test_behaviours_inherit_the_values_in_effect():
    for controller, tol, speed in (("pid", 2.0, 0.3), ("bangbang", 6.0, 0.15)):
        mission = load("pid").with_controller(controller)
        ctx = context(FakeRobot(), params=mission.params, layout=mission.layout)
        root = build_tree(mission.tree, ctx)
        align_y, approach = root.children
        assert align_y.law.threshold == tol
        assert approach.spec.speed == speed


@pytest.mark.parametrize(
    "block, message",
    [
        ("  pid: {y_tolerance_px: -1}\n", r"m.yaml:\d+.*params.pid.y_tolerance_px.*> 0"),
        ("  pid: {y_tolerence_px: 2}\n", r"params.pid.*y_tolerence_px.*y_tolerance_px"),
        ("  pid: 3\n", r"params.pid"),
    ],
)
def test_a_bad_override_block_is_refused_with_its_location(block, message):
    text = "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\nparams:\n" + block
    text += "tree: align_y\n"
    with pytest.raises(MissionError, match=message):
        loads_mission(text, "m.yaml")
