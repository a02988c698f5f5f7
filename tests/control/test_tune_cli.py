"""``gh-bt tune``: the JSON contract, the bounds it must meet, the files it writes."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from gh_bt.cli import main
from gh_bt.control.gains import load_gains
from gh_bt.control.pid import PIDGains
from gh_bt.control.plants import axis_plant
from gh_bt.control.tuning import evaluate, pid_tf
from gh_bt.description import RobotDescription

KEYS = {"axis", "plant", "gains", "margins", "pid", "bangbang"}


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["tune", "--axis", "all", "--json", "--out", str(out)])
    lines = [json.loads(line) for line in buf.getvalue().splitlines()]
    return code, lines, out


def test_one_json_object_per_axis_with_the_documented_keys(tuned):
    code, lines, _ = tuned
    assert code == 0
    assert [d["axis"] for d in lines] == ["y", "yaw", "x"]
    for d in lines:
        assert set(d) == KEYS
        assert set(d["plant"]) == {"num", "den", "delay_s"}
        assert set(d["gains"]) == {"kp", "ki", "kd", "tf"}
        assert set(d["margins"]) == {"gm", "pm_deg", "wc_rad_s"}
        assert set(d["pid"]) == {"rise_s", "settling_s", "overshoot_pct"}
        assert set(d["bangbang"]) == {"settling_s", "overshoot_pct", "limit_cycle_amplitude"}


def test_bounds_are_met_and_pid_beats_bang_bang(tuned):
    _, lines, _ = tuned
    for d in lines:
        assert d["margins"]["pm_deg"] >= 50.0
        assert d["pid"]["overshoot_pct"] <= 2.0
        assert d["gains"]["ki"] > 0.0
        bb = d["bangbang"]["settling_s"]
        assert bb is None or d["pid"]["settling_s"] < bb
    # the thesis's yaw law (full speed, no slow zone) limit-cycles; the PID does not
    yaw = lines[1]
    assert yaw["bangbang"]["settling_s"] is None
    assert yaw["bangbang"]["limit_cycle_amplitude"] > 1.0


def test_json_reproduces_with_python_control(tuned):
    """A reader can rebuild the loop from the JSON and get the same phase margin and step."""

    _, lines, _ = tuned
    for d in lines:
        p, g = d["plant"], d["gains"]
        num, den = control.pade(p["delay_s"], 5)
        loop = (
            control.tf(p["num"], p["den"])
            * control.tf(num, den)
            * pid_tf(PIDGains(g["kp"], g["ki"], g["kd"], g["tf"]))
        )
        _, pm, _, _, wc, _ = control.stability_margins(loop)
        assert pm == pytest.approx(d["margins"]["pm_deg"], abs=0.1)
        assert wc == pytest.approx(d["margins"]["wc_rad_s"], rel=1e-3)
        t = np.linspace(0.0, 60.0, 3000)
        info = control.step_info(control.feedback(loop, 1), t)
        assert info["Overshoot"] <= 2.0


def test_out_writes_loadable_gains_and_plots(tuned):
    _, lines, out = tuned
    gains = load_gains(out / "gains.yaml")
    assert gains.robot == "thesis"
    for d in lines:
        a = gains.axis(d["axis"])
        assert a.gains.kp == pytest.approx(d["gains"]["kp"])
        assert a.plant is not None and a.plant.delay_s == pytest.approx(d["plant"]["delay_s"])
        png = out / f"control_step_{d['axis']}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_committed_thesis_gains_meet_the_bounds():
    desc = RobotDescription.load("thesis")
    for axis, a in load_gains("thesis").axes.items():
        ev = evaluate(axis_plant(axis, desc), a.gains)
        assert ev.margins is not None and ev.margins.pm_deg >= 50.0
        assert ev.one_dof is not None and ev.one_dof.overshoot_pct <= 2.0
        assert ev.peak_command <= a.output_limit * (1 + 1e-5)  # the file rounds to 6 digits


def test_bad_robot_file_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "robot.yaml"
    bad.write_text("name: r\nmass_kg: -1\n")
    assert main(["tune", "--axis", "x", "--robot", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "robot.yaml:2" in err and "mass_kg" in err
