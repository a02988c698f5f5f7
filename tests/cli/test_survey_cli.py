"""``gh-bt survey``: the site's rail measured from PNGs or the robot's camera; the JSON keys,
the file ``--write`` writes (which a mission can name), the refusals (exit 1), bad options
(exit 2); and ``gh-bt perceive --rail-geometry``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gh_bt.cli import main
from gh_bt.geometry import RailGeometry, load_rail_geometry
from gh_bt.perception.image_io import write_depth_png
from gh_bt.trees import loads_mission
from tests.perception import scenes

SITE = RailGeometry(0.60, 0.045, 0.15)
OTHER = RailGeometry(0.53, 0.045, 0.15)
KEYS = ("gauge_m", "pipe_diameter_m", "pipe_height_m", "frames_used", "frames_total", "spread_mm")
POSES = [(0.02, 1.0, 0.55, "night"), (-0.025, -1.5, 0.65, "day"), (0.0, 0.5, 0.6, "night")]


@pytest.fixture(scope="module")
def pngs(tmp_path_factory):
    d = tmp_path_factory.mktemp("survey")
    cam = scenes.CAMERA
    cam.save(d / "camera.yaml")
    for name, site in (("site", SITE), ("other", OTHER)):
        for i, (lat, yaw, ahead, cond) in enumerate(POSES):
            frame = scenes.site_frame(site, lat, yaw, ahead, cond, seed=i)[0]
            write_depth_png(d / f"{name}{i}.png", frame.depth)
    write_depth_png(d / "empty.png", np.zeros((cam.height, cam.width), np.uint16))
    return d


def run_json(capsys, *args: str) -> tuple[int, dict, str]:
    rc = main(["survey", *args, "--json"])
    out = capsys.readouterr()
    return rc, json.loads(out.out), out.err


def test_pngs_are_surveyed_and_the_written_file_is_a_rail_geometry(pngs, tmp_path, capsys):
    frames = [str(pngs / f"site{i}.png") for i in range(3)]
    target = tmp_path / "house.yaml"
    rc, doc, _ = run_json(
        capsys, *frames, "--camera", str(pngs / "camera.yaml"), "--write", str(target)
    )
    assert rc == 0 and doc["ok"] is True
    assert tuple(doc)[: len(KEYS)] == KEYS
    assert set(doc["spread_mm"]) == {"gauge_m", "pipe_diameter_m", "pipe_height_m"}
    assert (doc["frames_used"], doc["frames_total"]) == (3, 3)
    for key in ("gauge_m", "pipe_diameter_m", "pipe_height_m"):
        assert abs(doc[key] - getattr(SITE, key)) <= 0.003, key
    written = load_rail_geometry(target)
    assert written.gauge_m == pytest.approx(doc["gauge_m"], abs=1e-4)
    text = target.read_text()
    assert text.startswith("# rail geometry surveyed by gh-bt survey on ")
    assert "from 3 of 3 frames" in text
    mission = loads_mission(  # a mission can name it
        "layout: {rails: 1, rail_pitch_m: 1.2, rail_length_m: 20.0, rail_geometry: house.yaml}\n"
        "tree: align_y\n",
        str(tmp_path / "m.yaml"),
    )
    assert mission.layout.rail_geometry == written


def test_too_few_frames_with_a_rail_is_refused_and_nothing_written(pngs, tmp_path, capsys):
    target = tmp_path / "g.yaml"
    args = [str(pngs / "site0.png"), str(pngs / "empty.png"), str(pngs / "empty.png")]
    rc, doc, err = run_json(capsys, *args, "--camera", str(pngs / "camera.yaml"),
                            "--write", str(target))  # fmt: skip
    assert rc == 1 and doc["ok"] is False
    assert (doc["frames_used"], doc["frames_total"]) == (1, 3)
    assert "only 1 of 3 frames show a rail pair" in err
    assert not target.exists()


def test_frames_that_disagree_are_refused(pngs, capsys):
    args = [str(pngs / "site0.png"), str(pngs / "other1.png"), str(pngs / "site2.png"),
            str(pngs / "other0.png")]  # fmt: skip
    rc = main(["survey", *args, "--camera", str(pngs / "camera.yaml")])
    out = capsys.readouterr()
    assert rc == 1
    assert "gh-bt: survey refused: the frames disagree: gauge spread" in out.err
    assert "rail survey: a rail pair in 4 of 4 frames" in out.out


def test_the_simulated_robot_is_surveyed_against_truth(tmp_path, capsys):
    mission = tmp_path / "m.yaml"
    mission.write_text(
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20.0,\n"
        "         rail_geometry: {gauge_m: 0.55, pipe_diameter_m: 0.040, pipe_height_m: 0.12}}\n"
        "tree: align_y\n"
    )
    rc, doc, _ = run_json(capsys, "--robot", "sim", "--mission", str(mission), "--frames", "4")
    assert rc == 0 and doc["ok"] is True
    assert doc["true_geometry"] == {"gauge_m": 0.55, "pipe_diameter_m": 0.04, "pipe_height_m": 0.12}
    for key, true in doc["true_geometry"].items():
        assert abs(doc[key] - true) <= 0.003, key
    assert doc["frames_total"] == 4


@pytest.mark.parametrize(
    "args, message",
    [
        ([], "nothing to survey"),
        (["x.png"], "depth PNGs need --camera"),
        (["x.png", "--camera", "c.yaml", "--robot", "sim"], "give depth PNGs or --robot"),
        (["--robot", "sim", "--hardware", "hw.yaml"], "--hardware is for --robot hardware"),
        (["--robot", "hardware"], "--robot hardware needs --hardware"),
        (["--robot", "sim", "--frames", "1"], "--frames must be within 2"),
        (["x.png", "--camera", "c.yaml", "--seed", "3"], "--seed is for --robot"),
    ],
)
def test_bad_options_are_one_line(args, message, capsys):
    assert main(["survey", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_perceive_reads_the_site_geometry(pngs, tmp_path, capsys):
    site_file = tmp_path / "site.yaml"
    site_file.write_text("gauge_m: 0.60\npipe_diameter_m: 0.045\npipe_height_m: 0.15\n")
    frame = str(pngs / "site0.png")
    cam = str(pngs / "camera.yaml")
    assert main(["perceive", frame, "--camera", cam, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rail_found"] is False  # told the thesis's rail
    assert main(["perceive", frame, "--camera", cam, "--rail-geometry", str(site_file),
                 "--json"]) == 0  # fmt: skip
    rec = json.loads(capsys.readouterr().out)
    assert rec["rail_found"] is True
    assert abs(rec["lateral_offset_m"] - 0.02) < 0.005
    bad = tmp_path / "bad.yaml"
    bad.write_text("gauge_m: 0.9\npipe_diameter_m: 0.045\npipe_height_m: 0.15\n")
    assert main(["perceive", frame, "--camera", cam, "--rail-geometry", str(bad)]) == 2
    assert "bad.yaml:1:10: gauge_m: expected a number <= 0.7" in capsys.readouterr().err
