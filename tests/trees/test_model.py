"""The mission parameters: the one table (PARAMS), MissionParams, validation with each
parameter's bounds, and the per-controller blocks (``params: {pid: {...}, bangbang: {...}}``)."""

from __future__ import annotations

import dataclasses

import pytest

from gh_bt.behaviours import registry
from gh_bt.errors import MissionError
from gh_bt.trees import loads_mission
from gh_bt.trees.model import NUMERIC_PARAMS, PARAMS, MissionParams


def test_the_active_controllers_block_replaces_the_shared_values(load_overrides):
    pid = load_overrides("pid").params
    assert (pid.y_tolerance_px, pid.x_speed, pid.hold_s) == (2.0, 0.3, 0.4)
    bb = load_overrides("bangbang").params
    assert (bb.y_tolerance_px, bb.x_speed, bb.hold_s) == (6.0, 0.15, 0.3)


def test_switching_controller_switches_the_overrides_both_ways(load_overrides):
    m = load_overrides("pid")
    bb = m.with_controller("bangbang").params
    assert (bb.controller, bb.y_tolerance_px, bb.x_speed, bb.hold_s) == ("bangbang", 6, 0.15, 0.3)
    back = m.with_controller("bangbang").with_controller("pid").params
    assert back == m.params
    assert (back.y_tolerance_px, back.x_speed, back.hold_s) == (2.0, 0.3, 0.4)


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


def _params_text(body: str) -> str:
    return (
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\nparams:\n"
        + body
        + "tree: wait\n"
    )


def test_mission_params_has_one_field_per_table_entry_with_its_default():
    fields = [f for f in dataclasses.fields(MissionParams) if f.name not in ("overrides", "shared")]
    assert [f.name for f in fields] == [p.name for p in PARAMS]
    defaults = MissionParams()
    for p in PARAMS:
        assert getattr(defaults, p.name) == p.default, p.name
    assert loads_mission(_params_text("  {}\n"), "m.yaml").params == defaults


@pytest.mark.parametrize("p", NUMERIC_PARAMS, ids=lambda p: p.name)
def test_every_numeric_parameter_is_validated_with_its_bounds(p):
    inside = p.max if p.max is not None else 2.5
    m = loads_mission(_params_text(f"  {p.name}: {inside}\n"), "m.yaml")
    assert getattr(m.params, p.name) == inside
    for bad, expected in ((0, "> 0.0"), (-1, "> 0.0"), (".nan", "finite"), ("fast", "a number")):
        with pytest.raises(MissionError, match=rf"m.yaml:3:.*params.{p.name}.*{expected}"):
            loads_mission(_params_text(f"  {p.name}: {bad}\n"), "m.yaml")
    if p.max is not None:
        with pytest.raises(MissionError, match=rf"params.{p.name}.*<= {p.max}"):
            loads_mission(_params_text(f"  {p.name}: {p.max * 1.01}\n"), "m.yaml")
    # and in a per-controller block, with the same bounds
    m = loads_mission(_params_text(f"  pid: {{{p.name}: {inside}}}\n"), "m.yaml")
    assert getattr(m.params, p.name) == inside
    with pytest.raises(MissionError, match=rf"params.pid.{p.name}.*> 0.0"):
        loads_mission(_params_text(f"  pid: {{{p.name}: 0}}\n"), "m.yaml")


@pytest.mark.parametrize("p", [p for p in PARAMS if p.type != "number"], ids=lambda p: p.name)
def test_every_other_parameter_is_validated(p):
    good = p.choices[-1] if p.choices else "my_gains.yaml"
    assert (
        getattr(loads_mission(_params_text(f"  {p.name}: {good}\n"), "m.yaml").params, p.name)
        == good
    )
    with pytest.raises(MissionError, match=rf"params.{p.name}.*expected"):
        loads_mission(_params_text(f"  {p.name}: [1]\n"), "m.yaml")


def test_an_unknown_parameter_is_refused_with_the_closest_known_one():
    with pytest.raises(MissionError, match=r"params.hold_time_s.*did you mean hold_s"):
        loads_mission(_params_text("  hold_time_s: 1\n"), "m.yaml")


def test_every_inherited_behaviour_default_names_a_mission_parameter():
    keys = {p.name for p in PARAMS}
    for bt in registry().values():
        for p in bt.params:
            assert p.inherit is None or p.inherit in keys, f"{bt.name}.{p.name}: {p.inherit}"
