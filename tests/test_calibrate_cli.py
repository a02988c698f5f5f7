"""``gh-bt calibrate camera``: its output in the simulator (in this process, through the CLI's
``main``) and its refusals of bad input as a user meets them (a subprocess: one line, no
traceback)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from gh_bt.camera import CameraModel
from gh_bt.cli import main


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gh_bt", "calibrate", "camera", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def _main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["calibrate", "camera", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_sim_calibration_prints_json_and_writes_the_corrected_camera(tmp_path, capsys):
    out = tmp_path / "camera.yaml"
    code, stdout, err = _main(
        capsys, "--frames", "10", "--mount-yaw-error-deg", "1.2", "--write", str(out), "--json"
    )
    assert code == 0, err
    doc = json.loads(stdout)
    assert stdout.count("\n") == 1
    assert set(doc) >= {
        "robot",
        "yaw_error_deg",
        "y_error_m",
        "frames",
        "found",
        "true_mount_error",
        "residual_yaw_deg",
        "written",
    }
    assert doc["true_mount_error"]["yaw_deg"] == 1.2
    assert abs(doc["residual_yaw_deg"]) < 0.1 and doc["found"] == 10
    cam = CameraModel.load(out)
    assert math.degrees(cam.mount.yaw) == pytest.approx(1.2, abs=0.1)
    assert cam.intrinsics == CameraModel().intrinsics


def test_text_output_names_the_true_error_beside_the_estimate(capsys):
    code, out, err = _main(capsys, "--frames", "6", "--seed", "3", "--condition", "day")
    assert code == 0, err
    assert "mount error estimate: yaw" in out and "true (simulator)" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--frames", "2"], "--frames must be at least 5"),
        (["--robot", "hardware"], "needs --hardware"),
        (["--robot", "hardware", "--hardware", "x.yaml", "--seed", "1"], "for --robot sim"),
        (["--mount-yaw-error-deg", "30"], "within +/-10"),
        (["--frames", "x"], "invalid int value"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message):
    p = _run(*args)
    assert p.returncode == 2
    assert message in p.stderr and "Traceback" not in p.stderr
    assert p.stdout == ""
    err_lines = [ln for ln in p.stderr.splitlines() if ln.startswith("gh-bt")]
    assert len(err_lines) == 1
