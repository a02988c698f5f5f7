"""``gh-bt perceive``: JSON lines with fixed keys, a table, and clean errors naming the file."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from gh_bt.cli import main
from gh_bt.perception.image_io import write_depth_png
from gh_bt.perception.report import MEASUREMENT_KEYS
from tests.perception import scenes

JSON_KEYS = ("file", *MEASUREMENT_KEYS)
CAMERA_FILE = "gh_bt/data/cameras/d435i.yaml"


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    cam = scenes.CAMERA
    rail, _ = scenes.frame(scenes.pose_for(0.08, 2.0, 1.0), "night", seed=21)
    write_depth_png(d / "rail.png", rail.depth)
    write_depth_png(d / "empty.png", np.zeros((cam.height, cam.width), np.uint16))
    cv2.imwrite(str(d / "eight_bit.png"), np.full((cam.height, cam.width), 9, np.uint8))
    cv2.imwrite(str(d / "colour.png"), np.zeros((cam.height, cam.width, 3), np.uint16))
    write_depth_png(d / "small.png", np.ones((120, 212), np.uint16))
    (d / "text.png").write_text("not an image")
    (d / "bad_camera.yaml").write_text("width: 848\nheight: 480\nfx: 426\nfy: 426\n")
    scenes.CAMERA.save(d / "camera.yaml")
    return d


def test_json_lines_have_exactly_the_documented_keys(frames, capsys) -> None:
    rc = main(["perceive", str(frames / "rail.png"), str(frames / "empty.png"),
               "--camera", CAMERA_FILE, "--json"])  # fmt: skip
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    found, empty = (json.loads(x) for x in lines)
    assert tuple(found) == JSON_KEYS == (
        "file", "rail_found", "cx_px", "cx_error_px", "vx_px", "vx_error_px",
        "lateral_offset_m", "yaw_deg", "boundary_distance_m", "roi_depth_m", "latency_ms",
    )  # fmt: skip
    assert found["rail_found"] is True
    assert found["file"].endswith("rail.png")
    assert found["lateral_offset_m"] == pytest.approx(0.08, abs=0.005)
    assert found["yaw_deg"] == pytest.approx(2.0, abs=0.15)
    assert found["cx_error_px"] > 0 and found["vx_error_px"] > 0
    assert found["latency_ms"] > 0
    assert empty["rail_found"] is False
    for key in JSON_KEYS[2:-1]:
        assert empty[key] is None, key


def test_table_without_json(frames, capsys) -> None:
    rc = main(["perceive", str(frames / "rail.png"), str(frames / "empty.png"),
               "--camera", str(frames / "camera.yaml")])  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:3] == ["file", "rail", "CX"]
    assert "yes" in out[1].split()
    assert "no" in out[2].split() and "too few valid depth pixels" in out[2]


@pytest.mark.parametrize(
    ("name", "message"),
    [("eight_bit.png", "8-bit"), ("colour.png", "3 channels"), ("small.png", "expected 848x480"),
     ("text.png", "not a readable image"), ("missing.png", "no such file")],
)  # fmt: skip
def test_bad_images_exit_2_naming_the_file(frames, capsys, name, message) -> None:
    rc = main(["perceive", str(frames / name), "--camera", CAMERA_FILE, "--json"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert name in err and message in err


def test_bad_camera_file_exits_2_naming_file_and_field(frames, capsys) -> None:
    rc = main(["perceive", str(frames / "rail.png"), "--camera", str(frames / "bad_camera.yaml")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "bad_camera.yaml" in err and "ppx" in err and "Traceback" not in err


def test_subprocess_has_no_traceback(frames) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "gh_bt", "perceive", str(frames / "eight_bit.png"),
         "--camera", CAMERA_FILE],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "eight_bit.png" in proc.stderr
