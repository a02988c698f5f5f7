"""Shared fixtures: mission parameters for the PID law with a small gains file of their own."""

from __future__ import annotations

import pytest

from gh_bt.trees.model import MissionParams

GAINS = """\
robot: thesis
y:   {kp: 0.0025, ki: 0.0002, kd: 0.0, tf: 0.05}
yaw: {kp: 0.0022, ki: 0.0002, kd: 0.0, tf: 0.05}
x:   {kp: 1.0, ki: 0.05, kd: 0.0, tf: 0.05}
"""


@pytest.fixture
def gains_file(tmp_path):
    path = tmp_path / "gains.yaml"
    path.write_text(GAINS)
    return path


@pytest.fixture(params=["pid", "bangbang"])
def params(request, gains_file):
    """Mission parameters for each control law."""

    return MissionParams(controller=request.param, gains=str(gains_file))


@pytest.fixture
def pid(gains_file):
    """The PID law with a 2 px Y tolerance (what it settles in; the guided entry's T)."""

    return MissionParams(controller="pid", gains=str(gains_file), y_tolerance_px=2.0)
