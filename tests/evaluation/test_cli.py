"""``gh-bt eval`` and ``gh-bt bench`` refuse bad arguments with one line and exit status 2."""

from __future__ import annotations

import pytest

from gh_bt.cli import main


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["eval", "--conditions", "dusk"], "--conditions: unknown value 'dusk'"),
        (["eval", "--conditions", ","], "--conditions needs at least one"),
        (["eval", "--controllers", "pid,lqr"], "--controllers: unknown value 'lqr'"),
        (["eval", "--trials", "0"], "--trials must be at least 1"),
        (["eval", "--jobs", "0"], "--jobs must be at least 1"),
        (["eval", "--mission", "no/such/mission.yaml"], "no/such/mission.yaml"),
        (["eval", "--trials", "many"], "invalid int value"),
        (["eval", "--mount-error-deg", "-1"], "--mount-error-deg must be within 0..5"),
        (["eval", "--mount-error-deg", "nan"], "--mount-error-deg must be within 0..5"),
        (["eval", "--camera-calibration", "bangbang"], "invalid choice: 'bangbang'"),
        (["bench", "--mission", "no/such/mission.yaml"], "no/such/mission.yaml"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, needle, capsys):
    assert _exit_status(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert needle in err[-1]
    assert "Traceback" not in "\n".join(err)


def _exit_status(argv):
    """main()'s return value, or the status argparse exits with."""

    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_a_mission_that_does_not_load_is_refused_before_any_trial(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\ntree:\n  align_yy\n")
    assert main(["eval", "--mission", str(bad), "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0]


def test_an_output_directory_that_cannot_be_made_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    mission = tmp_path / "m.yaml"
    mission.write_text(
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\n"
        "params: {controller: bangbang}\ntree: align_y\n"
    )
    assert main(["eval", "--mission", str(mission), "--out", str(blocker / "sub")]) == 2
    assert "cannot create the output directory" in capsys.readouterr().err
