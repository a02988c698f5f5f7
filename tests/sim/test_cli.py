"""``gh-bt sim render``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from gh_bt.camera import CameraModel
from gh_bt.cli import main
from gh_bt.description import RobotDescription


@pytest.mark.parametrize("style", ["equals", "separate"])
def test_render_writes_depth_camera_preview_and_prints_truth(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], style: str
) -> None:
    out, cam, preview = tmp_path / "d.png", tmp_path / "cam.yaml", tmp_path / "p.png"
    pose = ["--pose=-1.5,0.05,2"] if style == "equals" else ["--pose", "-1.5,0.05,2"]
    argv = ["sim", "render", *pose, "--out", str(out), "--camera-out", str(cam)]
    assert main([*argv, "--preview", str(preview), "--seed", "3"]) == 0
    truth = json.loads(capsys.readouterr().out)
    yaw = math.radians(2.0)
    assert truth["lateral_offset_m"] == pytest.approx(-0.05 / math.cos(yaw), abs=1e-6)
    assert truth["yaw_deg"] == pytest.approx(-2.0)
    assert truth["boundary_distance_m"] == pytest.approx(1.5 / math.cos(yaw), abs=1e-6)
    depth = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and depth.shape == (480, 848)
    assert 500 < np.median(depth[depth > 0]) < 5000  # millimetres
    assert CameraModel.load(cam) == RobotDescription.load("thesis").camera
    picture = cv2.imread(str(preview))
    assert picture.shape == (480, 848, 3) and picture.dtype == np.uint8


def test_render_is_repeatable_for_a_seed(tmp_path: Path) -> None:
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    for path in (a, b):
        argv = ["sim", "render", "--pose=0.5,0,0", "--condition", "day", "--out", str(path)]
        assert main(argv) == 0
    assert a.read_bytes() == b.read_bytes()


def test_world_file_changes_the_truth(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = tmp_path / "w.yaml"
    world.write_text(
        "layout:\n  rails: 3\n  rail_pitch_m: 1.7\n  rail_length_m: 12\n  next_rail: right\n"
        "aisle:\n  edge_x_m: 0.3\n",
        encoding="utf-8",
    )
    argv = ["sim", "render", "--pose=-1,-1.6,0", "--world", str(world), "--clean"]
    assert main([*argv, "--out", str(tmp_path / "d.png")]) == 0
    truth = json.loads(capsys.readouterr().out)
    assert truth["rail_index"] == 1
    assert truth["lateral_offset_m"] == pytest.approx(-0.1)
    assert truth["boundary_distance_m"] == pytest.approx(1.3)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--pose", "1,2"], "X,Y,YAW_DEG"),
        (["--pose=a,b,c"], "X,Y,YAW_DEG"),
        (["--pose=0,0,0", "--world", "/no/such/world.yaml"], "file not found"),
        (["--pose=0,0,0", "--rail", "9"], "--rail"),
        (["--pose=0,0,0", "--seed", "-1"], "--seed"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    assert main(["sim", "render", *args, "--out", str(tmp_path / "d.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert "Traceback" not in err
