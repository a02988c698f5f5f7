"""``gh_bt.robots``: a robot built from options, and bad options refused with located errors."""

from __future__ import annotations

import numpy as np
import pytest

from gh_bt.description import RobotDescription
from gh_bt.errors import ConfigError
from gh_bt.robots import ROBOT_KINDS, RobotOptions, build_robot, sim_world
from gh_bt.sim import MountError, Pose2D, SimRobot, World
from gh_bt.trees import load_mission

SINGLE = "missions/single_rail.yaml"


def test_the_kinds_are_sim_hardware_and_ros2():
    assert set(ROBOT_KINDS) == {"sim", "hardware", "ros2"}


def test_a_sim_robot_from_options_is_the_one_built_by_hand():
    mission = load_mission(SINGLE)
    robot = build_robot(RobotOptions("sim", mission=mission, condition="day", seed=3))
    lay = mission.layout
    world = World.from_layout(lay.rails, lay.rail_pitch_m, lay.rail_length_m, lay.next_rail)
    by_hand = SimRobot(world, RobotDescription.load(mission.robot), condition="day", seed=3)
    try:
        assert isinstance(robot, SimRobot)
        assert (robot.condition, robot.seed) == ("day", 3)
        assert robot.world == by_hand.world
        assert robot.description == by_hand.description
        for r in (robot, by_hand):
            r.clock.sleep_until(0.5)
        a, b = robot.read(depth=True).depth, by_hand.read(depth=True).depth
        assert a is not None and b is not None
        assert np.array_equal(a.depth, b.depth)  # the same seed draws the same noise
    finally:
        robot.close()
        by_hand.close()


def test_sim_options_place_the_robot_and_set_its_camera_mount():
    error = MountError(yaw_deg=0.7)
    robot = build_robot(RobotOptions(mount_error=error, on_rail=(0, 3.0)))
    try:
        assert robot.description.name == "thesis"
        assert robot.world == World()
        assert robot.truth.mount_error == error
        assert robot.truth.pose.x == pytest.approx(3.0)
    finally:
        robot.close()
    start = Pose2D(-1.0, 0.05, 0.0)
    robot = build_robot(RobotOptions(start=start))
    try:
        assert robot.truth.pose == start
    finally:
        robot.close()


def test_sim_world_prefers_the_world_option_then_the_mission(tmp_path):
    mission = load_mission(SINGLE)
    assert sim_world(mission).rails == mission.layout.rails
    world = World.from_layout(3, 1.6, 12.0, "left")
    assert sim_world(mission, world) is world
    assert sim_world() == World()


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        (RobotOptions("ros1"), "unknown robot kind 'ros1'"),
        (RobotOptions("sim", condition="dusk"), "unknown condition 'dusk'"),
        (RobotOptions("sim", seed=-1), "--seed must be >= 0"),
        (RobotOptions("hardware"), "--robot hardware needs --hardware HW.yaml"),
    ],
)
def test_bad_options_are_refused_with_a_config_error(options, needle):
    with pytest.raises(ConfigError, match=needle) as info:
        build_robot(options)
    assert info.value.location is not None


def test_a_missing_world_file_is_a_located_error(tmp_path):
    missing = tmp_path / "no_world.yaml"
    with pytest.raises(ConfigError) as info:
        build_robot(RobotOptions("sim", world=str(missing)))
    assert info.value.location is not None and info.value.location.file == str(missing)


def test_the_hardware_kind_refuses_a_missing_hardware_file_with_its_location(tmp_path):
    missing = tmp_path / "no_such_hw.yaml"
    with pytest.raises(ConfigError, match="file not found") as info:
        build_robot(RobotOptions("hardware", hardware=str(missing)))
    assert info.value.location is not None and info.value.location.file == str(missing)


def test_the_hardware_kind_refuses_a_missing_camera_recording(tmp_path):
    hw = tmp_path / "hw.yaml"
    hw.write_text("name: x\n")
    bag = tmp_path / "no_such.bag"
    with pytest.raises(ConfigError, match="camera recording not found") as info:
        build_robot(RobotOptions("hardware", hardware=str(hw), camera_bag=str(bag)))
    assert info.value.location is not None and info.value.location.file == str(bag)
