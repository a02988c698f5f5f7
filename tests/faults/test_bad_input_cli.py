"""Bad input everywhere a user gives the program data: every case is one line on stderr that
names the file (and line) and what was expected, exit status 2, no traceback, no output file
half-written."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from gh_bt.cli import main

ROOT = Path(__file__).resolve().parents[2]
SINGLE = str(ROOT / "missions" / "single_rail.yaml")
LAYOUT = "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\n"

MISSIONS = {
    "nan_speed": (LAYOUT + "params: {speed_x_m_s: .nan}\ntree: align_y\n", 2, "finite"),
    "negative_speed": (LAYOUT + "params: {speed_y_m_s: -0.2}\ntree: align_y\n", 2, "> 0"),
    "negative_node_speed": (
        LAYOUT + "tree: {move: {distance_m: 1, speed_m_s: -1}}\n",
        2,
        "> 0",
    ),
    "wrong_type": (
        "layout: {rails: two, rail_pitch_m: 1.6, rail_length_m: 10}\ntree: align_y\n",
        1,
        "whole number",
    ),
    "unknown_key": (LAYOUT + "tree: align_y\nparmas: {}\n", 3, "did you mean params"),
    "missing_field": (
        "layout: {rails: 1, rail_pitch_m: 1.6}\ntree: align_y\n",
        1,
        "rail_length_m",
    ),
    "cycle": (
        LAYOUT + "subtrees:\n  a: {tree: {subtree: b}}\n"
        "  b: {tree: {sequence: {children: [{subtree: a}]}}}\ntree: {subtree: a}\n",
        4,
        "cycle",
    ),
    "empty_tree": (LAYOUT + "tree:\n", 2, "empty"),
    "empty_sequence": (LAYOUT + "tree: {sequence: {children: []}}\n", 2, "at least one"),
    "not_a_mapping": ("- align_y\n- enter_rail\n", 1, "mapping"),
    "empty_file": ("", None, "empty"),
    "unknown_behaviour": (LAYOUT + "tree: align_yw\n", 2, "did you mean align_y"),
}


def _one_line_error(capsys, fragment: str, file: str, line: int | None) -> None:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    text = lines[0]
    assert text.startswith("gh-bt: error: ")
    where = f"{file}:{line}:" if line is not None else f"{file}:"
    assert where in text, text
    assert fragment in text, text


@pytest.mark.parametrize("case", sorted(MISSIONS))
@pytest.mark.parametrize("command", ["validate", "run"])
def test_bad_mission_files_give_one_located_line_and_exit_2(case, command, tmp_path, capsys):
    text, line, fragment = MISSIONS[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    log = tmp_path / "run.jsonl"
    argv = [command, str(path)]
    if command == "run":
        argv += ["--json", "--log", str(log)]
    assert main(argv) == 2
    _one_line_error(capsys, fragment, str(path), line)
    assert not log.exists()  # nothing started, nothing half-written


def test_binary_mission_file(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    path.write_bytes(b"\x00\xff\xfe garbage")
    assert main(["validate", str(path)]) == 2
    _one_line_error(capsys, "UTF-8", str(path), None)


WORLDS = {
    "unknown_fault": ("faults:\n  - {kind: lidar_garbag}\n", 3, "did you mean lidar_garbage"),
    "field_of_another_kind": ("faults:\n  - {kind: lidar_garbage, delay_s: 1}\n", 3, "delay_s"),
    "probability_above_1": (
        "faults:\n  - {kind: command_loss, probability: 1.5}\n",
        3,
        "<= 1.0",
    ),
    "negative_start": ("faults:\n  - {kind: depth_dropout, start_s: -1}\n", 3, ">= 0.0"),
    "faults_not_a_list": ("faults: {kind: rail_missing}\n", 2, "list of faults"),
    "missing_rail_not_in_layout": ("faults:\n  - {kind: rail_missing, rail: 4}\n", 3, "rails 0..0"),
    "rail_end_closer_than_the_rail": (
        "faults:\n  - {kind: rail_end_closer, offset_m: 30}\n",
        3,
        "leaves no rail",
    ),
    "nan_length": ("", None, "finite"),
}


@pytest.mark.parametrize("case", sorted(WORLDS))
def test_bad_world_files_give_one_located_line_and_exit_2(case, tmp_path, capsys):
    extra, line, fragment = WORLDS[case]
    length = ".nan" if case == "nan_length" else "10"
    text = f"layout: {{rails: 1, rail_pitch_m: 1.6, rail_length_m: {length}}}\n" + extra
    path = tmp_path / "world.yaml"
    path.write_text(text)
    plot = tmp_path / "p.png"
    assert main(["run", SINGLE, "--world", str(path), "--json", "--plot", str(plot)]) == 2
    _one_line_error(capsys, fragment, str(path), line if line is not None else 1)
    assert not plot.exists()


def test_bad_robot_description_named_by_a_mission(tmp_path, capsys):
    (tmp_path / "robot.yaml").write_text("name: x\nmass_kg: -3\n")
    mission = tmp_path / "m.yaml"
    mission.write_text(LAYOUT + "robot: robot.yaml\ntree: align_y\n")
    assert main(["validate", str(mission)]) == 2
    _one_line_error(capsys, "mass_kg", str(tmp_path / "robot.yaml"), 2)


def test_bad_hardware_file(tmp_path, capsys):
    hw = tmp_path / "hw.yaml"
    hw.write_text("drivs: {}\n")  # a misspelt section: named, with the right name
    assert main(["run", SINGLE, "--robot", "hardware", "--hardware", str(hw)]) == 2
    _one_line_error(capsys, "drivs", str(hw), 1)


@pytest.fixture(scope="module")
def camera_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("cam")
    from gh_bt.description import RobotDescription

    path = d / "camera.yaml"
    RobotDescription.load("thesis").camera.save(path)
    return path


IMAGES = {
    "colour": (np.zeros((480, 848, 3), np.uint8), "channels"),
    "wrong_size": (np.zeros((100, 100), np.uint16), "expected 848x480"),
    "eight_bit": (np.zeros((480, 848), np.uint8), "16-bit"),
}


@pytest.mark.parametrize("case", sorted(IMAGES))
def test_bad_depth_images_are_refused(case, camera_file, tmp_path, capsys):
    image, fragment = IMAGES[case]
    path = tmp_path / f"{case}.png"
    cv2.imwrite(str(path), image)
    assert main(["perceive", "--camera", str(camera_file), "--json", str(path)]) == 2
    _one_line_error(capsys, fragment, str(path), None)


def test_a_file_that_is_not_an_image(camera_file, tmp_path, capsys):
    path = tmp_path / "x.png"
    path.write_bytes(b"hello")
    assert main(["perceive", "--camera", str(camera_file), "--json", str(path)]) == 2
    _one_line_error(capsys, "not a readable image", str(path), None)


def test_bad_camera_file(tmp_path, capsys):
    cam = tmp_path / "cam.yaml"
    cam.write_text("width: 848\nheight: -1\n")
    png = tmp_path / "d.png"
    cv2.imwrite(str(png), np.zeros((480, 848), np.uint16))
    assert main(["perceive", "--camera", str(cam), "--json", str(png)]) == 2
    _one_line_error(capsys, "height", str(cam), 2)
