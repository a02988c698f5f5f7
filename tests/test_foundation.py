"""Located YAML, config sections, the camera model and the robot description."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.config import Section
from gh_bt.description import RobotDescription
from gh_bt.errors import ConfigError
from gh_bt.yamlio import loads_yaml


def test_yaml_syntax_error_names_line_and_column() -> None:
    with pytest.raises(ConfigError) as err:
        loads_yaml("a: 1\nb: [1, 2\n", "m.yaml")
    assert err.value.location is not None
    assert err.value.location.file == "m.yaml"
    assert err.value.location.line in (2, 3)


def test_duplicate_key_is_refused_with_both_lines() -> None:
    with pytest.raises(ConfigError, match="duplicate key 'a'") as err:
        loads_yaml("a: 1\nb: 2\na: 3\n", "m.yaml")
    assert err.value.location.line == 3
    assert "line 1" in str(err.value)


def test_section_unknown_key_suggests_the_closest() -> None:
    sec = Section(loads_yaml("speed_x: 1.0\nsped_y: 2\n", "p.yaml"), "params", "p.yaml")
    assert sec.number("speed_x") == 1.0
    sec.number("speed_y", 0.5)
    with pytest.raises(ConfigError) as err:
        sec.finish()
    text = str(err.value)
    assert "p.yaml:2:1" in text and "params.sped_y" in text and "did you mean speed_y?" in text


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("v: .nan\n", "finite"),
        ("v: -1\n", ">"),
        ("v: fast\n", "expected a number"),
        ("v: true\n", "got a boolean"),
    ],
)
def test_section_number_refuses_bad_values(text: str, message: str) -> None:
    sec = Section(loads_yaml(text, "p.yaml"), "", "p.yaml")
    with pytest.raises(ConfigError, match=message) as err:
        sec.positive("v", unit="m/s")
    assert err.value.location.line == 1


def test_missing_required_field_is_named() -> None:
    sec = Section(loads_yaml("a: 1\n", "p.yaml"), "robot", "p.yaml")
    with pytest.raises(ConfigError, match="missing required field 'mass_kg'") as err:
        sec.number("mass_kg")
    assert err.value.field == "robot.mass_kg"


def test_thesis_robot_has_table_2_5_values() -> None:
    d = RobotDescription.load("thesis")
    assert d.mass_kg == 312
    assert d.outer.radius_m == pytest.approx(0.127)
    assert d.outer.track_m == pytest.approx(0.752)
    assert d.inner.radius_m == pytest.approx(0.0705)
    assert d.inner.track_m == pytest.approx(0.550)
    assert d.limits.floor_speed_m_s == pytest.approx(1.45)
    assert d.limits.rail_speed_m_s == pytest.approx(1.20)
    assert d.camera.width == 848 and d.camera.height == 480


def test_robot_file_error_points_at_the_field(tmp_path) -> None:
    src = (RobotDescription.resolve("thesis")).read_text()
    bad = tmp_path / "robot.yaml"
    bad.write_text(
        src.replace("mass_kg: 312", "mass_kg: -3").replace(
            "../cameras/", str(RobotDescription.resolve("thesis").parent.parent / "cameras") + "/"
        )
    )
    with pytest.raises(ConfigError, match="mass_kg") as err:
        RobotDescription.load(bad)
    assert err.value.location.line == 4


def test_camera_round_trip(tmp_path) -> None:
    cam = CameraModel(Intrinsics.d435(), Mount(0.9, 0.01, 0.45, math.radians(25), 0.0, 0.0))
    cam.save(tmp_path / "c.yaml")
    back = CameraModel.load(tmp_path / "c.yaml")
    assert back.intrinsics == cam.intrinsics
    assert back.mount.pitch == pytest.approx(cam.mount.pitch)
    assert back.mount.y == pytest.approx(0.01)


def test_centre_pixel_ray_hits_the_floor_at_height_over_sin_pitch() -> None:
    h, pitch = 0.5, math.radians(30.0)
    k = Intrinsics(848, 480, 426.0, 426.0, 424.0, 240.0)
    cam = CameraModel(k, Mount(0.9, 0.0, h, pitch))
    ray = cam.robot_rays[240, 424]
    # optical depth along the axis to the floor is h / sin(pitch)
    z = h / math.sin(pitch)
    point = cam.mount.translation + z * ray
    assert point[2] == pytest.approx(0.0, abs=1e-6)
    assert point[0] == pytest.approx(0.9 + h / math.tan(pitch), abs=1e-6)


def test_project_inverts_points_robot() -> None:
    cam = CameraModel()
    depth = np.full((cam.height, cam.width), 1500, dtype=np.uint16)
    pts = cam.points_robot(depth)
    u, v, z = cam.project(pts[100:102, 300:302].reshape(-1, 3))
    assert np.allclose(u, [300, 301, 300, 301], atol=1e-3)
    assert np.allclose(v, [100, 100, 101, 101], atol=1e-3)
    assert np.allclose(z, 1.5, atol=1e-5)
