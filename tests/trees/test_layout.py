"""The mission's ``layout:``: next_rail is required when there is more than one rail."""

from __future__ import annotations

from pathlib import Path

import pytest

from gh_bt.errors import MissionError
from gh_bt.trees import load_mission, loads_mission

ROOT = Path(__file__).resolve().parents[2]

MISSION = """\
name: t
layout:
  rails: {rails}
  rail_pitch_m: 1.2
  rail_length_m: 25.0
{extra}tree: align_y
"""


def test_next_rail_is_required_with_several_rails() -> None:
    with pytest.raises(MissionError) as info:
        loads_mission(MISSION.format(rails=6, extra=""), "six.yaml")
    err = info.value
    assert err.field == "layout.next_rail"
    assert err.location is not None and err.location.file == "six.yaml"
    assert err.location.line == 3  # the layout's first field
    assert "left" in err.message and "right" in err.message


def test_a_misspelt_next_rail_is_named() -> None:
    with pytest.raises(MissionError) as info:
        loads_mission(MISSION.format(rails=6, extra="  next_rial: right\n"), "six.yaml")
    assert info.value.field == "layout.next_rial"
    assert info.value.hint == "did you mean next_rail?"


@pytest.mark.parametrize("side", ["left", "right"])
def test_next_rail_given(side: str) -> None:
    text = MISSION.format(rails=6, extra=f"  next_rail: {side}\n")
    assert loads_mission(text, "six.yaml").layout.next_rail == side


def test_one_rail_needs_no_next_rail() -> None:
    assert loads_mission(MISSION.format(rails=1, extra=""), "one.yaml").layout.rails == 1


@pytest.mark.parametrize("path", sorted((ROOT / "missions").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_mission_loads(path: Path) -> None:
    mission = load_mission(path)
    assert mission.layout.rails >= 1 and mission.tree.count() > 0


@pytest.mark.parametrize("path", sorted((ROOT / "worlds").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_world_loads(path: Path) -> None:
    from gh_bt.sim.world import World

    world = World.load(path)
    assert world.rails >= 1 and world.next_rail in ("left", "right")
