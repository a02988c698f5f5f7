"""The behaviour registry: Param reads and checks a value, register refuses what it cannot
hold, and every built-in behaviour is registered with a well-formed schema."""

from __future__ import annotations

import pytest

from gh_bt.behaviours import registry
from gh_bt.behaviours.base import Action
from gh_bt.behaviours.schema import PARAM_TYPES, SENSORS, Param, register
from gh_bt.config import Section
from gh_bt.errors import MissionError
from gh_bt.yamlio import loads_yaml


def _section(text: str) -> Section:
    return Section(loads_yaml(text, "m.yaml", MissionError), "node", "m.yaml", MissionError)


def test_a_param_reads_its_value_or_its_default_and_checks_its_bounds():
    speed = Param("speed_m_s", "number", 0.2, unit="m/s", min=0.0, exclusive_min=True, max=1.0)
    assert speed.read(_section("speed_m_s: 0.5\n")) == 0.5
    assert speed.read(_section("other: 1\n")) == 0.2
    with pytest.raises(MissionError, match=r"node.speed_m_s.*> 0.0 in m/s"):
        speed.read(_section("speed_m_s: 0\n"))
    with pytest.raises(MissionError, match=r"<= 1.0 in m/s"):
        speed.read(_section("speed_m_s: 2\n"))
    times = Param("times", "integer", min=1, max=10)
    assert times.required
    with pytest.raises(MissionError, match=r"missing required field 'times'"):
        times.read(_section("other: 1\n"))
    with pytest.raises(MissionError, match=r"whole number"):
        times.read(_section("times: 1.5\n"))
    side = Param("side", "choice", "left", choices=("left", "right"))
    with pytest.raises(MissionError, match=r"expected one of left, right.*did you mean left"):
        side.read(_section("side: lefft\n"))
    assert Param("flag", "boolean", False).read(_section("{}\n")) is False
    optional = Param("speed", "number", unit="m/s", optional=True)
    assert not optional.required and optional.read(_section("{}\n")) is None


def test_a_param_type_must_be_known():
    assert "number" in PARAM_TYPES
    with pytest.raises(ValueError, match="unknown parameter type"):
        Param("x", "float")


def test_register_refuses_unknown_kinds_sensors_and_a_second_class_of_the_same_name():
    with pytest.raises(ValueError, match="kind must be action or condition"):
        register("x", "decorator", "no")
    with pytest.raises(ValueError, match="unknown sensors"):
        register("x", "action", "no", needs=("camera",))
    with pytest.raises(ValueError, match="unknown sensors"):
        register("x", "action", "no", extra_needs=("lidar",))

    class Other(Action):
        def step(self, now):  # pragma: no cover - never built
            raise AssertionError

    with pytest.raises(ValueError, match="registered twice"):
        register("align_y", "action", "again")(Other)


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_builtin_behaviour_has_a_well_formed_schema(name):
    bt = registry()[name]
    assert bt.cls.behaviour_type == name
    assert bt.cls.needs == bt.needs and bt.cls.extra_needs == bt.extra_needs
    assert bt.needs | bt.extra_needs <= set(SENSORS)
    names = [p.name for p in bt.params]
    assert len(names) == len(set(names)), "a parameter is declared twice"
    assert bt.summary and all(p.description for p in bt.params)
    assert bt.to_dict()["params"] == [p.to_dict() for p in bt.params]
