"""The gains YAML: round trip, located errors, PID construction."""

from __future__ import annotations

import pytest

from gh_bt.control.gains import AxisGains, GainSet, PlantRecord, load_gains, save_gains
from gh_bt.control.pid import PIDGains
from gh_bt.errors import ConfigError


def sample() -> GainSet:
    return GainSet(
        "thesis",
        {
            "y": AxisGains(
                "y",
                PIDGains(0.003, 0.0004, 0.0001, 0.05),
                "px",
                "m/s",
                0.2,
                0.6,
                PlantRecord((426.87,), (0.2, 1.0, 0.0), 0.0883),
            ),
            "x": AxisGains("x", PIDGains(1.2, 0.1), "m", "m/s", 0.25),
        },
    )


def test_round_trip(tmp_path):
    path = save_gains(sample(), tmp_path / "sub" / "gains.yaml", header="tuned for a test")
    text = path.read_text()
    assert text.startswith("# tuned for a test\n")
    loaded = load_gains(path)
    assert loaded == sample()
    y = loaded.axis("y")
    assert y.plant == PlantRecord((426.87,), (0.2, 1.0, 0.0), 0.0883)
    pid = y.make_pid()
    assert pid.output_limit == 0.2 and pid.rate_limit == 0.6
    assert loaded.axis("x").rate_limit is None
    assert load_gains(path).axis("x").make_pid().output_limit == 0.25


def test_missing_axis_names_the_file(tmp_path):
    path = save_gains(sample(), tmp_path / "g.yaml")
    with pytest.raises(ConfigError, match="no gains for axis 'yaw'"):
        load_gains(path).axis("yaw")


def test_typo_is_located_with_a_hint(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("robot: thesis\ny:\n  kp: 0.1\n  kii: 0.2\n")
    with pytest.raises(ConfigError) as info:
        load_gains(path)
    message = str(info.value)
    assert f"{path}:4:3" in message and "y.kii" in message and "did you mean ki?" in message


def test_negative_gain_is_refused_with_line(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("robot: thesis\nyaw:\n  kp: -1\n")
    with pytest.raises(ConfigError, match=r":3:7: yaw.kp: expected a number >= 0.0"):
        load_gains(path)


def test_file_without_axes_is_refused(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("robot: thesis\n")
    with pytest.raises(ConfigError, match="no axis gains"):
        load_gains(path)


def test_bad_plant_is_refused(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("robot: r\nx:\n  kp: 1\n  plant: {num: [1, 2, 3], den: [1, 0]}\n")
    with pytest.raises(ConfigError, match="x.plant.den"):
        load_gains(path)
