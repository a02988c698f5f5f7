"""``layout.rail_geometry``: the site's rail in the mission, validated, and read by everything
that uses it (perception, the simulator's world, the robot check, ``gh-bt show``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gh_bt.cli import main
from gh_bt.description import RobotDescription
from gh_bt.errors import MissionError
from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry
from gh_bt.robots import sim_world
from gh_bt.trees import load_mission, loads_mission

MISSION = """\
name: site
layout:
  rails: 2
  rail_pitch_m: 1.2
  rail_length_m: 25.0
  next_rail: right
{geometry}tree: align_y
"""
GOOD = "  rail_geometry: {gauge_m: 0.55, pipe_diameter_m: 0.045, pipe_height_m: 0.11}\n"


def mission_text(geometry: str) -> str:
    return MISSION.format(geometry=geometry)


def test_absent_is_the_thesis_rail_and_show_says_so(tmp_path, capsys) -> None:
    m = loads_mission(mission_text(""), "m.yaml")
    assert m.layout.rail_geometry == THESIS_RAIL_GEOMETRY
    assert m.layout.rail_geometry_from is None
    path = tmp_path / "m.yaml"
    path.write_text(mission_text(""))
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert "gauge 0.55 m, pipes 51 mm across, centres 0.1 m above the floor" in out
    assert "the thesis's defaults: layout.rail_geometry is not set" in out


def test_a_mapping_is_read_and_show_names_it(tmp_path, capsys) -> None:
    m = loads_mission(mission_text(GOOD), "m.yaml")
    assert m.layout.rail_geometry == RailGeometry(0.55, 0.045, 0.11)
    assert m.layout.rail_geometry_from == "mission"
    path = tmp_path / "m.yaml"
    path.write_text(mission_text(GOOD))
    assert main(["show", str(path)]) == 0
    assert "pipes 45 mm across, centres 0.11 m above the floor (layout.rail_geometry)" in (
        capsys.readouterr().out
    )


@pytest.mark.parametrize(
    "mapping, field, message",
    [
        ("{gauge_m: 0.39, pipe_diameter_m: 0.05, pipe_height_m: 0.1}", "gauge_m", ">= 0.4"),
        ("{gauge_m: 0.71, pipe_diameter_m: 0.05, pipe_height_m: 0.1}", "gauge_m", "<= 0.7"),
        ("{gauge_m: 0.55, pipe_diameter_m: 0.029, pipe_height_m: 0.1}", "pipe_diameter_m", ">= 0.03"),
        ("{gauge_m: 0.55, pipe_diameter_m: 0.081, pipe_height_m: 0.1}", "pipe_diameter_m", "<= 0.08"),
        ("{gauge_m: 0.55, pipe_diameter_m: 0.05, pipe_height_m: 0.024}", "pipe_height_m", ">= 0.025"),
        ("{gauge_m: 0.55, pipe_diameter_m: 0.05, pipe_height_m: 0.31}", "pipe_height_m", "<= 0.3"),
        ("{gauge_m: wide, pipe_diameter_m: 0.05, pipe_height_m: 0.1}", "gauge_m", "expected a number"),
        ("{gauge_m: 0.55, pipe_height_m: 0.1}", "pipe_diameter_m", "missing required field"),
        ("{gauge_m: 0.55, pipe_diameter_m: 0.05, pipe_height_m: 0.1, tilt: 1}", "tilt", "unknown"),
    ],
)  # fmt: skip
def test_every_field_is_validated_with_its_location(mapping, field, message) -> None:
    with pytest.raises(MissionError) as info:
        loads_mission(mission_text(f"  rail_geometry: {mapping}\n"), "m.yaml")
    err = info.value
    assert err.field == f"layout.rail_geometry.{field}"
    assert message in err.message
    assert err.location is not None and (err.location.file, err.location.line) == ("m.yaml", 7)


def test_not_a_mapping_nor_a_path() -> None:
    with pytest.raises(MissionError, match="expected a mapping .* or the path") as info:
        loads_mission(mission_text("  rail_geometry: 0.55\n"), "m.yaml")
    assert info.value.field == "layout.rail_geometry"


def test_the_path_form_is_relative_to_the_mission_file(tmp_path) -> None:
    (tmp_path / "sites").mkdir()
    (tmp_path / "sites" / "house7.yaml").write_text(
        "# surveyed\ngauge_m: 0.548\npipe_diameter_m: 0.051\npipe_height_m: 0.12\n"
    )
    path = tmp_path / "m.yaml"
    path.write_text(mission_text("  rail_geometry: sites/house7.yaml\n"))
    m = loads_mission(path.read_text(), str(path))
    assert m.layout.rail_geometry == RailGeometry(0.548, 0.051, 0.12)
    assert m.layout.rail_geometry_from == str(tmp_path / "sites" / "house7.yaml")


def test_an_error_in_the_geometry_file_names_that_file(tmp_path) -> None:
    (tmp_path / "g.yaml").write_text("gauge_m: 0.55\npipe_diameter_m: 0.051\npipe_height_m: 0.5\n")
    path = tmp_path / "m.yaml"
    path.write_text(mission_text("  rail_geometry: g.yaml\n"))
    with pytest.raises(MissionError) as info:
        loads_mission(path.read_text(), str(path))
    err = info.value
    assert err.location is not None and err.location.file == str(tmp_path / "g.yaml")
    assert (err.location.line, err.field) == (3, "pipe_height_m")


def test_a_missing_geometry_file_is_located_in_the_mission(tmp_path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(mission_text("  rail_geometry: nowhere.yaml\n"))
    with pytest.raises(MissionError, match="rail geometry file 'nowhere.yaml' not found") as info:
        loads_mission(path.read_text(), str(path))
    assert info.value.field == "layout.rail_geometry"
    assert info.value.location.line == 7


def test_a_site_gauge_far_from_the_robots_is_refused_with_both_numbers(tmp_path, capsys) -> None:
    path = tmp_path / "m.yaml"
    geometry = "  rail_geometry: {gauge_m: 0.566, pipe_diameter_m: 0.051, pipe_height_m: 0.1}\n"
    path.write_text(mission_text(geometry))
    with pytest.raises(MissionError) as info:
        load_mission(path)
    err = info.value
    assert err.field == "layout.rail_geometry" and err.location.line == 7
    assert "the site's gauge 0.566 m" in err.message
    assert "inner_wheels.gauge_m 0.55 m" in err.message and "by 16 mm" in err.message
    assert main(["validate", str(path)]) == 2  # one line, no traceback
    assert "Traceback" not in capsys.readouterr().err
    # within 10 mm: accepted
    path.write_text(mission_text(geometry.replace("0.566", "0.559")))
    assert load_mission(path).layout.rail_geometry.gauge_m == 0.559


def test_a_proximity_sensor_that_cannot_see_the_pipes_is_refused(tmp_path) -> None:
    path = tmp_path / "m.yaml"  # pipe tops at 0.1725 m: above the thesis robot's sensor face
    path.write_text(mission_text(GOOD.replace("0.11}", "0.15}")))
    with pytest.raises(MissionError, match="proximity sensor's face .* 27.5 mm below the pipe"):
        load_mission(path)


def test_a_robot_built_for_the_site_fits_it() -> None:
    site = RailGeometry(0.62, 0.040, 0.20)
    thesis = RobotDescription.load("thesis")
    assert "gauge" in thesis.rail_misfit(site)
    built = thesis.built_for(site)
    assert built.rail_misfit(site) is None
    assert built.inner.track_m == 0.62
    assert built.proximity.mount.y == pytest.approx(0.31)  # still over the left pipe
    gap = thesis.proximity.mount.z - THESIS_RAIL_GEOMETRY.pipe_top_m
    assert built.proximity.mount.z - site.pipe_top_m == pytest.approx(gap)
    assert thesis.rail_misfit(THESIS_RAIL_GEOMETRY) is None


def test_the_simulated_world_and_the_executive_read_the_mission_geometry(tmp_path) -> None:
    from gh_bt.executive import Executive
    from gh_bt.robots import RobotOptions, build_robot

    m = loads_mission(mission_text(GOOD), "m.yaml")
    world = sim_world(m)
    assert world.geometry == RailGeometry(0.55, 0.045, 0.11)
    assert (world.rails, world.rail_pitch_m, world.next_rail) == (2, 1.2, "right")
    world_file = tmp_path / "w.yaml"  # a world file without rails: the mission's rail
    world_file.write_text(
        "layout: {rails: 2, rail_pitch_m: 1.2, rail_length_m: 25.0, next_rail: right}\n"
    )
    assert sim_world(m, world_file).geometry == m.layout.rail_geometry
    world_file.write_text(  # ... with rails: its own (the simulator's truth)
        "layout: {rails: 2, rail_pitch_m: 1.2, rail_length_m: 25.0, next_rail: right}\n"
        "rails: {gauge_m: 0.55, pipe_diameter_m: 0.051, pipe_height_m: 0.10}\n"
    )
    assert sim_world(m, world_file).geometry == THESIS_RAIL_GEOMETRY
    robot = build_robot(RobotOptions("sim", mission=m))
    try:
        ex = Executive(m, robot)
        assert ex.perception.params.geometry == m.layout.rail_geometry
        ex.close()
    finally:
        robot.close()


def test_the_shipped_missions_run_on_the_thesis_rail() -> None:
    root = Path(__file__).resolve().parents[2]
    for path in sorted((root / "missions").glob("*.yaml")):
        assert load_mission(path).layout.rail_geometry == THESIS_RAIL_GEOMETRY, path
