"""The world file and the shared scene conventions."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.errors import ConfigError
from gh_bt.sim import Pose2D, World, ground_truth

ROOT = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "w.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_rail_centrelines_follow_next_rail_side() -> None:
    left = World.from_layout(3, 1.6, 20.0, "left")
    right = World.from_layout(3, 1.6, 20.0, "right")
    assert [left.rail_centre_y(k) for k in range(3)] == pytest.approx([0.0, 1.6, 3.2])
    assert [right.rail_centre_y(k) for k in range(3)] == pytest.approx([0.0, -1.6, -3.2])
    assert left.pipe_centres_y(1) == pytest.approx((1.6 - 0.275, 1.6 + 0.275))
    assert right.rail_index_near(-1.5) == 1
    assert right.rail_index_near(+3.0) == 0  # clipped to the existing rails
    assert left.rail_index_near(10.0) == 2
    assert left.wall_x_m == pytest.approx(20.3)
    assert left.pipe_top_m == pytest.approx(0.10 + 0.0255)


def test_from_layout_overrides_and_refuses_unknown_fields() -> None:
    w = World.from_layout(2, 1.8, 10.0, "right", edge_x_m=0.5, seed=4)
    assert (w.edge_x_m, w.seed, w.rail_pitch_m) == (0.5, 4, 1.8)
    with pytest.raises(ConfigError, match="unknown world field"):
        World.from_layout(2, 1.8, 10.0, "right", edge_x=0.5)


def test_default_world_file_is_the_default_world() -> None:
    assert World.load(ROOT / "worlds" / "default.yaml") == World()


def test_to_dict_round_trips(tmp_path: Path) -> None:
    import yaml

    w = World.from_layout(5, 1.7, 12.0, "right", canopy_offset_m=0.44, seed=9)
    path = write(tmp_path, yaml.safe_dump(w.to_dict()))
    assert World.load(path) == w


def test_unknown_key_is_located_with_a_hint(tmp_path: Path) -> None:
    path = write(tmp_path, "layout:\n  rails: 2\n  rail_pich_m: 1.6\n  rail_length_m: 10\n")
    with pytest.raises(ConfigError) as err:
        World.load(path)
    text = str(err.value)
    assert f"{path}:3:3" in text
    assert "layout.rail_pich_m" in text and "did you mean rail_pitch_m?" in text


def test_misspelt_optional_key_names_the_closest(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "layout:\n  rails: 2\n  rail_pitch_m: 1.6\n  rail_length_m: 10\ncanopy:\n  ofset_m: 0.4\n",
    )
    with pytest.raises(ConfigError) as err:
        World.load(path)
    assert "canopy.ofset_m" in str(err.value)
    assert "did you mean offset_m?" in str(err.value)
    assert err.value.location.line == 6


@pytest.mark.parametrize(
    ("text", "line", "expected"),
    [
        ("layout:\n  rails: four\n  rail_pitch_m: 1.6\n  rail_length_m: 10\n", 2, "whole number"),
        ("layout:\n  rails: 2\n  rail_pitch_m: -1\n  rail_length_m: 10\n", 3, "> 0.0"),
        (
            "layout:\n  rails: 2\n  rail_pitch_m: 1.6\n  rail_length_m: 10\n  next_rail: up\n",
            5,
            "left, right",
        ),
        ("layout:\n  rails: 2\n  rail_pitch_m: 1.6\n", 2, "missing required field"),
    ],
)
def test_bad_values_are_located(tmp_path: Path, text: str, line: int, expected: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=expected) as err:
        World.load(path)
    assert err.value.location.file == str(path)
    assert err.value.location.line == line


def test_inconsistent_geometry_is_refused_with_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, "layout:\n  rails: 3\n  rail_pitch_m: 0.8\n  rail_length_m: 10\n")
    with pytest.raises(ConfigError, match="rail_pitch_m must exceed") as err:
        World.load(path)
    assert str(path) in str(err.value)


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        World.load(tmp_path / "nope.yaml")


def test_ground_truth_matches_the_definitions() -> None:
    w = World.from_layout(3, 1.6, 20.0, "left", edge_x_m=0.2)
    yaw = math.radians(2.0)
    gt = ground_truth(w, Pose2D(-1.5, 0.05, yaw))
    assert gt.rail_index == 0
    assert gt.lateral_offset_m == pytest.approx(-0.05 / math.cos(yaw))
    assert gt.yaw_deg == pytest.approx(-2.0)
    assert gt.boundary_distance_m == pytest.approx(1.7 / math.cos(yaw))
    # the robot between rails 0 and 1, nearer rail 1, asked about rail 1 and rail 0
    gt1 = ground_truth(w, Pose2D(0.0, 1.0, 0.0))
    assert gt1.rail_index == 1 and gt1.lateral_offset_m == pytest.approx(0.6)
    gt0 = ground_truth(w, Pose2D(0.0, 1.0, 0.0), rail_index=0)
    assert gt0.lateral_offset_m == pytest.approx(-1.0)
    with pytest.raises(ValueError):
        ground_truth(w, Pose2D(0.0, 0.0, 0.0), rail_index=3)


_FIELDS = {
    "layout": ["rails", "rail_pitch_m", "rail_length_m", "next_rail"],
    "rails": ["gauge_m", "pipe_diameter_m", "pipe_height_m"],
    "canopy": ["offset_m", "leaf_reach_m", "leaf_density", "hole_fraction"],
    "end_wall": ["gap_m"],
}
_VALUES = st.one_of(
    st.integers(-5, 50),
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from(["left", "right", "up", "", "1.6"]),
    st.booleans(),
    st.none(),
    st.lists(st.integers(0, 3), max_size=2),
)


@settings(max_examples=60, deadline=None)
@given(
    section=st.sampled_from(sorted(_FIELDS)),
    data=st.data(),
    value=_VALUES,
)
def test_any_single_bad_field_is_a_located_config_error(
    tmp_path_factory: pytest.TempPathFactory, section: str, data: st.DataObject, value: object
) -> None:
    import yaml

    doc = World().to_dict()
    key = data.draw(st.sampled_from(_FIELDS[section]))
    doc[section][key] = value
    path = tmp_path_factory.mktemp("w") / "w.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    try:
        w = World.load(path)
    except ConfigError as exc:
        assert exc.location is not None and exc.location.file == str(path)
        return
    assert isinstance(w, World)  # a value that is acceptable gives a valid world
    assert w.rail_pitch_m > 0 and w.rails >= 1
