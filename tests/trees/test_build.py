"""The builder: behaviour parameters resolved (node value, else the inherited mission parameter,
else the default) and converted to SI; control nodes are built from their kind (test_kinds.py)."""

from __future__ import annotations

import math

import pytest

from gh_bt.behaviours import registry
from gh_bt.testing import FakeRobot, context
from gh_bt.trees.build import build_tree, resolve_params
from gh_bt.trees.model import MissionParams


def test_degrees_are_converted_to_radians_when_built():
    bt = registry()["align_yaw"]
    p = resolve_params(bt, {"speed_deg_s": 6.0}, MissionParams())
    assert p["speed_deg_s"] == pytest.approx(math.radians(6.0))
    p = resolve_params(bt, {}, MissionParams(speed_yaw_deg_s=10.0))
    assert p["speed_deg_s"] == pytest.approx(math.radians(10.0))
    assert p["controller"] == "pid"


def test_behaviours_inherit_the_values_in_effect(load_overrides):
    for controller, tol, speed in (("pid", 2.0, 0.3), ("bangbang", 6.0, 0.15)):
        mission = load_overrides("pid").with_controller(controller)
        ctx = context(FakeRobot(), params=mission.params, layout=mission.layout)
        root = build_tree(mission.tree, ctx)
        align_y, approach = root.children
        assert align_y.law.threshold == tol
        assert approach.spec.speed == speed


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_inherited_parameter_takes_the_mission_value(name):
    bt = registry()[name]
    params = MissionParams(
        tick_rate_hz=25.0, speed_x_m_s=0.7, speed_y_m_s=0.25, speed_yaw_deg_s=9.0,
        slow_factor=0.2, y_tolerance_px=5.0, yaw_tolerance_px=4.0, x_tolerance_m=0.03,
        edge_distance_m=1.7, rail_end_distance_m=0.7, hold_s=0.5, lost_timeout_s=1.2,
        perception_rate_hz=12.0, controller="bangbang",
    )  # fmt: skip
    resolved = resolve_params(bt, {}, params)
    for p in bt.params:
        if p.inherit is None:
            continue
        value = getattr(params, p.inherit)
        if p.type == "number":
            assert resolved[p.name] == pytest.approx(value * p.si_scale), p.name
        else:
            assert resolved[p.name] == value, p.name
