"""``gh-bt replay`` on a recording the simulator made in this test session."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from gh_bt.cli import main
from gh_bt.description import RobotDescription

from .conftest import Recorded


def _replay(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["replay", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_replay_of_a_simulated_recording_finds_no_difference(
    recorded: Recorded, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = _replay(capsys, str(recorded.mcap), "--json")
    lines = [json.loads(line) for line in out.splitlines()]
    frames, summary = lines[:-1], lines[-1]["summary"]
    assert code == 0
    assert summary["frames"] == len(frames) == recorded.summary["corrections"]
    assert summary["differing_frames"] == summary["rail_found_changes"] == 0
    assert summary["max_diff_lateral_mm"] == summary["max_diff_yaw_deg"] == 0.0
    assert {f["correction"] for f in frames} == {"x", "y", "yaw"}
    for f in frames:
        rec, new = f["recorded"], f["replayed"]
        assert {k: v for k, v in rec.items() if k != "latency_ms"} == {
            k: v for k, v in new.items() if k != "latency_ms"
        }
    code, out, _ = _replay(capsys, str(recorded.mcap))
    assert code == 0 and "identical within 0.1 mm / 0.01 deg" in out.splitlines()[-1]


def test_the_recorded_camera_file_gives_the_same_answers(
    recorded: Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    camera = tmp_path / "camera.yaml"
    RobotDescription.load().camera.save(camera)
    code, out, _ = _replay(capsys, str(recorded.mcap), "--camera", str(camera))
    assert code == 0, out


def test_a_perturbed_camera_differs(
    recorded: Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cam = RobotDescription.load().camera
    tipped = dataclasses.replace(cam.mount, pitch=cam.mount.pitch + math.radians(1.0))
    path = tmp_path / "tipped.yaml"
    cam.with_mount(tipped).save(path)
    code, out, _ = _replay(capsys, str(recorded.mcap), "--camera", str(path))
    assert code == 1
    assert out.splitlines()[-1].endswith("DIFFERENT")
    assert "DIFFERS" in out


def test_a_wrong_rail_geometry_differs(
    recorded: Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    geometry = tmp_path / "rail.yaml"
    geometry.write_text("gauge_m: 0.50\npipe_diameter_m: 0.045\npipe_height_m: 0.12\n")
    code, out, _ = _replay(capsys, str(recorded.mcap), "--rail-geometry", str(geometry), "--json")
    summary = json.loads(out.splitlines()[-1])["summary"]
    assert code == 1 and summary["rail_found_changes"] > 0


def test_bad_recordings_are_one_located_line_and_exit_2(
    recorded: Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "missing.mcap"
    code, _, err = _replay(capsys, str(missing))
    assert code == 2 and err.strip() == f"gh-bt: error: {missing}: recording not found"
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    code, _, err = _replay(capsys, str(text))
    assert code == 2 and err.startswith(f"gh-bt: error: {text}: not a readable MCAP recording")
    assert len(err.strip().splitlines()) == 1
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recorded.mcap.read_bytes()[:50_000])
    code, _, err = _replay(capsys, str(cut))
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_perceive_reads_a_recording_as_a_bag(
    recorded: Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rosbags")
    camera = tmp_path / "camera.yaml"
    RobotDescription.load().camera.save(camera)
    code = main(["perceive", "--bag", str(recorded.mcap), "--camera", str(camera), "--json"])
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert code == 0
    assert len(lines) == recorded.summary["corrections"]
    assert {line["topic"] for line in lines} == {"/depth_image"}
