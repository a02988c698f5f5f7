"""Bad input to the ROS 2 commands: one located line, exit status 2."""

from __future__ import annotations

import pytest

from gh_bt.cli import main
from tests.ros2.conftest import SINGLE, needs_rclpy

pytestmark = needs_rclpy


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--ros-args", "-r", "badrule"], "--ros-args -r badrule: Couldn't parse remap rule"),
        (["--ros-args", "-p", "use_sim_time:=maybe"], "node gh_bt_perception: Trying to set"),
    ],
)
def test_bad_ros_args_are_one_line(capsys, scene, args, needle):
    assert main(["ros2", "perceive", "--camera", scene["camera_file"], *args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["ros2", "perceive", "--camera", "nothing.yaml"], "nothing.yaml"),
        (["ros2", "sim", "--camera-rate-hz", "0"], "--camera-rate-hz must be within (0, 90]"),
        (["ros2", "sim", "--real-time-factor", "-1"], "--real-time-factor must be > 0"),
        (["ros2", "sim", "--mission", "nothing.yaml"], "nothing.yaml: file not found"),
        (["run", SINGLE, "--ros-args", "-r", "a:=b"], "--ros-args is for --robot ros2"),
    ],
)
def test_bad_options_are_one_line(capsys, args, needle):
    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines
