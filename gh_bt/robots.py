"""Robots built from options: the one place that knows the robot kinds.

A robot is what the executive drives (:class:`gh_bt.robot.Robot`). :func:`build_robot` builds one
from :class:`RobotOptions`, whose ``kind`` picks the builder in :data:`ROBOT_KINDS`:

* ``sim``: the simulated robot in a simulated greenhouse (:class:`gh_bt.sim.SimRobot`). Its
  world is :func:`sim_world`'s (``world``, else the mission's ``world:`` file, else one built from
  the mission's layout, else the default greenhouse); its description is ``description``, else
  the mission's ``robot:``, else the thesis robot.
* ``hardware``: the real robot of a hardware file (:class:`gh_bt.drivers.hardware.HardwareRobot`);
  ``camera_bag`` plays a RealSense recording instead of the live camera.
* ``ros2``: any robot whose ROS 2 drivers speak the thesis's topics
  (:class:`gh_bt.ros2.robot.Ros2Robot`, the node ``gh_bt_executive``); ``ros_args`` are what
  followed ``--ros-args`` (remapping, ``-p use_sim_time:=true``); its description is chosen as
  for ``sim``. It needs the ``gh-bt[ros2]`` extra.

The options are named after ``gh-bt run``'s, and a bad one is refused with a
:class:`~gh_bt.errors.ConfigError` that names it. For example::

    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.trees import load_mission

    mission = load_mission("missions/thesis.yaml")
    robot = build_robot(RobotOptions("sim", mission=mission, condition="day", seed=7))
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gh_bt.errors import ConfigError, Location

if TYPE_CHECKING:
    from gh_bt.camera import CameraModel
    from gh_bt.description import RobotDescription
    from gh_bt.robot import Robot
    from gh_bt.sim import MountError, Pose2D, World

__all__ = ["ROBOT_KINDS", "RobotOptions", "build_robot", "sim_world"]

_OPTIONS = Location("<command line>")


@dataclass(frozen=True)
class RobotOptions:
    """What robot to build.

    Attributes:
        kind: a key of :data:`ROBOT_KINDS` ("sim", "hardware" or "ros2").
        mission: the mission (:class:`gh_bt.trees.Mission`) the robot is for: with ``sim``, its
            robot description and its world file or layout.
        world: ``sim``: a world file or a :class:`~gh_bt.sim.World` (instead of the mission's).
        description: ``sim``, ``ros2``: a robot name, a robot file or a
            :class:`~gh_bt.description.RobotDescription` (instead of the mission's).
        condition: ``sim``: the lighting, "day" or "night".
        seed: ``sim``: all of the simulator's randomness (>= 0).
        start: ``sim``: the initial pose (default: the simulator's, before rail 0).
        camera: ``sim``: the depth camera the robot believes in (default: the description's).
        mount_error: ``sim``: how the camera truly sits relative to ``camera`` (default: as
            believed).
        on_rail: ``sim``: stand the robot on rail ``on_rail[0]``, ``on_rail[1]`` m in, on its
            inner wheels (a commissioning stand).
        hardware: ``hardware``: the hardware file.
        camera_bag: ``hardware``: a RealSense recording played instead of the live camera.
        camera_fps: ``sim``: the depth camera's frame rate (Hz; default the simulator's).
        ros_args: ``ros2``: the ROS 2 arguments (what follows ``--ros-args``).
    """

    kind: str = "sim"
    mission: Any = None
    world: str | Path | World | None = None
    description: str | Path | RobotDescription | None = None
    condition: str = "night"
    seed: int = 0
    start: Pose2D | None = None
    camera: CameraModel | None = None
    mount_error: MountError | None = None
    on_rail: tuple[int, float] | None = None
    hardware: str | Path | None = None
    camera_bag: str | Path | None = None
    camera_fps: float | None = None
    ros_args: tuple[str, ...] = ()


def build_robot(options: RobotOptions) -> Robot:
    """The robot ``options`` describe (close it when done)."""

    builder = ROBOT_KINDS.get(options.kind)
    if builder is None:
        raise ConfigError(
            f"unknown robot kind {options.kind!r}, expected one of {', '.join(ROBOT_KINDS)}",
            _OPTIONS,
        )
    return builder(options)


def sim_world(mission: Any = None, world: str | Path | World | None = None) -> World:
    """The simulated greenhouse: ``world`` (a file or a World), else the mission's ``world:``
    file, else one built from the mission's layout, else the default greenhouse. The mission's
    ``layout.rail_geometry`` is the rail of a world built from the layout and of a world file
    without a ``rails:`` section."""

    from gh_bt.sim import World

    if isinstance(world, World):
        return world
    path = world or (mission.world if mission is not None else None)
    geometry = mission.layout.rail_geometry if mission is not None else None
    if path is not None:
        return World.load(path, geometry)
    if mission is None:
        return World()
    lay = mission.layout
    return World.from_layout(
        lay.rails, lay.rail_pitch_m, lay.rail_length_m, lay.next_rail, geometry=geometry
    )


def _description(options: RobotOptions) -> RobotDescription:
    from gh_bt.description import RobotDescription

    desc = options.description
    if isinstance(desc, RobotDescription):
        return desc
    if desc is None:
        desc = options.mission.robot if options.mission is not None else "thesis"
    return RobotDescription.load(desc)


def _build_sim(options: RobotOptions) -> Robot:
    from gh_bt.sim import CONDITIONS, SimRobot

    if options.condition not in CONDITIONS:
        raise ConfigError(
            f"unknown condition {options.condition!r}, expected one of {', '.join(CONDITIONS)}",
            _OPTIONS,
        )
    if options.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {options.seed}", _OPTIONS)
    description = _description(options)
    fps = options.camera_fps
    if fps is not None and not (0.0 < fps <= 90.0):
        raise ConfigError(f"camera rate must be within (0, 90] Hz, got {fps:g}", _OPTIONS)
    robot = SimRobot(
        sim_world(options.mission, options.world),
        description,
        condition=options.condition,
        seed=options.seed,
        camera=options.camera,
        start=options.start,
        mount_error=options.mount_error,
        **({} if fps is None else {"camera_fps": float(fps)}),
    )
    if options.on_rail is not None:
        robot.place_on_rail(*options.on_rail)
    return robot


def _build_hardware(options: RobotOptions) -> Robot:
    if not options.hardware:
        raise ConfigError("--robot hardware needs --hardware HW.yaml", _OPTIONS)
    bag = options.camera_bag
    if bag is not None and not Path(bag).is_file():
        raise ConfigError("camera recording not found", Location(str(bag)))
    from gh_bt.drivers.hardware import HardwareRobot

    return HardwareRobot.load(options.hardware, camera_recording=bag)


def _build_ros2(options: RobotOptions) -> Robot:
    from gh_bt.ros2 import require_rclpy

    require_rclpy("--robot ros2")
    description = _description(options)
    from gh_bt.ros2.robot import Ros2Robot
    from gh_bt.ros2.session import Session

    session = Session(options.ros_args)
    try:
        return Ros2Robot(session, description)
    except BaseException:
        session.close()
        raise


#: The robot kinds: ``kind`` -> the function that builds that robot from the options.
ROBOT_KINDS: dict[str, Callable[[RobotOptions], Robot]] = {
    "sim": _build_sim,
    "hardware": _build_hardware,
    "ros2": _build_ros2,
}
