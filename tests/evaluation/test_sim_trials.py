"""Trials in the real simulator: numbers independent of --jobs, and the --json document."""

from __future__ import annotations

import dataclasses
import json

import pytest

from gh_bt.cli import main
from gh_bt.evaluation.parallel import run_trials
from gh_bt.evaluation.trials import plan

SHORT_MISSION = """\
name: short_rail
layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 3.0, next_rail: left}
params: {controller: bangbang, speed_x_m_s: 1.0, edge_distance_m: 1.5}
tree:
  sequence:
    children:
      - align_yaw
      - align_y
      - enter_rail: {max_distance_m: 2.5}
      - set_wheels: {wheels: inner}
      - traverse_rail
      - escape_rail
      - set_wheels: {wheels: outer}
      - approach_edge
      - align_yaw
"""

REQUIRED = {
    "condition",
    "controller",
    "y_rmse_mm",
    "x_rmse_mm",
    "yaw_before_rmse_deg",
    "yaw_after_rmse_deg",
    "entry_success_rate",
    "derailments",
    "rail_end_contacts",
    "rail_change_time_s",
}


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    path = tmp_path_factory.mktemp("eval") / "short.yaml"
    path.write_text(SHORT_MISSION)
    return str(path)


def _rows(trials):
    rows = [row for t in trials for row in t.to_rows()]
    for row in rows:
        row.pop("wall_time_s")
    return rows


def test_two_trials_give_identical_numbers_with_one_and_two_jobs(mission):
    specs = plan(mission, 2, ["day"], ["bangbang"], seed=3)
    one = run_trials(specs, 1)
    two = run_trials(specs, 2)
    assert _rows(one) == _rows(two)
    for t in one:
        assert t.status == "success", t.reason
        (rail,) = t.rails
        # every measure was taken, from ground truth
        assert None not in (
            rail.y_entry_mm,
            rail.x_error_mm,
            rail.yaw_before_deg,
            rail.yaw_after_deg,
        )
        assert rail.entered and rail.entry_attempts == 1
    # different trials start from different arrivals and see different noise
    assert one[0].rails[0].y_start_mm != one[1].rails[0].y_start_mm


def test_json_output_is_one_object_with_the_required_keys(capsys):
    """The thesis mission on one short rail (--rails, --rail-length), as a user runs it."""

    argv = ["eval", "--trials", "1", "--conditions", "night", "--controllers", "bangbang"]
    small = ["--rails", "1", "--rail-length", "3"]
    assert main([*argv, *small, "--mission", "missions/thesis.yaml", "--jobs", "1", "--json"]) == 0
    out = capsys.readouterr().out
    doc = json.loads(out)
    assert out.count("\n") == 1
    assert doc["trials"] == 1
    (result,) = doc["results"]
    assert set(result) >= REQUIRED
    assert (result["condition"], result["controller"]) == ("night", "bangbang")
    assert result["entry_success_rate"] == 1.0
    assert result["derailments"] == 0 and result["rail_end_contacts"] == 0
    assert result["x_rmse_mm"] is not None and result["rail_change_time_s"] > 0
    assert doc["layout"] == {"rails": 1, "rail_length_m": 3.0} and doc["mission"] == "thesis"
    assert doc["camera_calibration"] == "pid" and doc["mount_error_deg"] == 1.0
    assert result["calibrated_trials"] == 0  # the thesis's bang-bang runs uncalibrated
    assert result["mount_yaw_residual_rmse_deg"] == result["mount_yaw_error_rmse_deg"] > 0


def test_a_commissioned_trial_believes_the_calibrated_camera(mission):
    from gh_bt.evaluation.runner import commission_camera, run_trial
    from gh_bt.trees import load_mission

    (spec,) = plan(mission, 1, ["night"], ["pid"], seed=3)
    spec = dataclasses.replace(spec, mount_yaw_error_deg=1.7)
    assert spec.calibrate_camera
    cal = commission_camera(load_mission(mission), spec)
    assert cal.yaw_error_deg == pytest.approx(1.7, abs=0.1)
    result = run_trial(spec)
    assert result.status == "success", result.reason
    assert result.camera_calibrated and result.mount_yaw_error_deg == 1.7
    assert result.mount_yaw_residual_deg == pytest.approx(1.7 - cal.yaw_error_deg, abs=1e-9)
    assert abs(result.mount_y_residual_mm) < 2.0
    uncalibrated = run_trial(dataclasses.replace(spec, calibrate_camera=False))
    assert not uncalibrated.camera_calibrated and uncalibrated.mount_yaw_residual_deg == 1.7
