"""The filters' accuracy on simulated sequences (the numbers of ``gh_bt.evaluation.filters``)."""

from __future__ import annotations

import pytest

from gh_bt.description import RobotDescription
from gh_bt.evaluation.filters import main, score

DESC = RobotDescription.load("thesis")


@pytest.mark.parametrize("name", ["cx", "vx", "boundary"])
def test_three_times_lower_rms_and_at_most_two_frames_lag(name):
    scores = {(s.scenario, s.with_command): s for s in score(name, DESC, seeds=3)}
    for scenario in ("ramp", "correction"):
        assert scores[(scenario, True)].ratio >= 3.0
        # without the command the constant-velocity model still helps
        assert scores[(scenario, False)].ratio >= 1.5
    for with_command in (True, False):
        lag = scores[("ramp", with_command)].lag_frames
        assert lag is not None and abs(lag) <= 2.0


def test_evaluate_prints_json_lines(capsys):
    assert main(["--seeds", "1", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 12 and all(line.startswith('{"filter"') for line in lines)
