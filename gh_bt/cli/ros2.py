"""``gh-bt ros2``: gh-bt's ROS 2 nodes (the ``gh-bt[ros2]`` extra; docs/ros2.md).

::

    gh-bt ros2 perceive --camera CAMERA.yaml [--rail-geometry G.yaml] [--ros-args ...]
    gh-bt ros2 sim [--mission M.yaml] [--world W.yaml] [--condition day|night] [--seed N]
                   [--real-time-factor R] [--camera-rate-hz F] [--ros-args ...]

``perceive`` is the node ``gh_bt_perception``: every frame on ``/depth_image`` answered on
``/diagnostics``, ``/rail_pose`` and ``/ground_boundary``. ``sim`` is the bundled simulator as
a ROS 2 robot (``gh_bt_sim``): ``/clock``, the sensors, the true pose; it obeys
``/velocity_command`` and ``/wheel_set``; stopped (Ctrl-C, SIGTERM), it prints its events and
their counts. The executive on such a robot is ``gh-bt run M.yaml --robot ros2``. What follows
``--ros-args`` goes to ROS 2 (``-r FROM:=TO`` renames a topic).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from gh_bt.errors import ConfigError, InputError, Location
from gh_bt.jit import compiled_calls_interruptible

__all__ = ["register"]

_CLI = Location("<command line>")


def _ros_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ros-args",
        nargs=argparse.REMAINDER,
        default=[],
        metavar="ARGS",
        help="ROS 2 arguments, last on the line (-r FROM:=TO, -p NAME:=VALUE)",
    )


def register(subparsers: Any) -> None:
    ros2 = subparsers.add_parser(
        "ros2",
        help="gh-bt's ROS 2 nodes: perception, the simulator as a robot",
        description="gh-bt's ROS 2 nodes (needs the gh-bt[ros2] extra; docs/ros2.md): "
        "'perceive' answers every depth frame on /diagnostics, /rail_pose and /ground_boundary; "
        "'sim' runs the bundled simulator as a ROS 2 robot for 'gh-bt run M.yaml --robot ros2'.",
    )
    sub = ros2.add_subparsers(dest="ros2_command", metavar="ROS2_COMMAND")
    ros2.set_defaults(func=lambda _args: ros2.print_help() or 2)

    p = sub.add_parser(
        "perceive",
        help="the perception node: every depth frame answered on /diagnostics",
        description="The node gh_bt_perception: rail perception on every frame of "
        "/depth_image (16UC1 mm or 32FC1 m), answered on /diagnostics (status gh_bt/perception), "
        "/rail_pose and /ground_boundary, stamped with the frame's stamp.",
    )
    p.add_argument("--camera", required=True, metavar="CAMERA.yaml", help="camera file (mount)")
    p.add_argument("--rail-geometry", metavar="G.yaml", help="the site's rail geometry file")
    _ros_args(p)
    p.set_defaults(func=cmd_perceive)

    s = sub.add_parser(
        "sim",
        help="the simulator as a ROS 2 robot (/clock, sensors, commands)",
        description="The bundled simulator as a ROS 2 robot (node gh_bt_sim), paced at R times "
        "real time. Stopped with Ctrl-C or SIGTERM, it prints its events on stdout.",
    )
    s.add_argument("--mission", metavar="M.yaml", help="take the world and robot from a mission")
    s.add_argument("--world", metavar="W.yaml", help="world file (instead of the mission's)")
    s.add_argument("--condition", choices=("day", "night"), default="night", help="lighting")
    s.add_argument("--seed", type=int, default=0, help="simulator random seed")
    s.add_argument(
        "--real-time-factor",
        type=float,
        default=1.0,
        metavar="R",
        help="simulated seconds per wall second (default 1)",
    )
    s.add_argument(
        "--camera-rate-hz",
        type=float,
        default=15.0,
        metavar="F",
        help="depth frames per simulated second while subscribed (default 15)",
    )
    _ros_args(s)
    s.set_defaults(func=cmd_sim)


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM (a supervisor stopping the node) ends it like Ctrl-C (and is counted as one:
    :func:`gh_bt.ros2.session.counted`)."""

    from gh_bt.ros2.session import counted

    previous = signal.signal(signal.SIGTERM, counted(signal.SIG_DFL))
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def cmd_perceive(args: argparse.Namespace) -> int:
    from gh_bt.ros2 import require_rclpy

    require_rclpy("gh-bt ros2 perceive")
    from gh_bt.camera import CameraModel
    from gh_bt.ros2.perception_node import PerceptionNode
    from gh_bt.ros2.session import Session

    camera = CameraModel.load(args.camera)
    geometry = None
    if args.rail_geometry is not None:
        from gh_bt.geometry import load_rail_geometry

        geometry = load_rail_geometry(args.rail_geometry)
    with Session(args.ros_args) as session:
        node = PerceptionNode(session, camera, geometry)
        print(
            f"{node.node.get_name()}: perceiving {node.depth_topic} "
            f"(intrinsics from {node.info_topic}); Ctrl-C to stop",
            file=sys.stderr,
            flush=True,
        )
        try:
            with _sigterm_interrupts(), compiled_calls_interruptible():
                session.spin()
        except KeyboardInterrupt:
            pass
        print(f"{node.node.get_name()}: {node.frames} frames answered", file=sys.stderr)
    return 0


def cmd_sim(args: argparse.Namespace) -> int:
    from gh_bt.ros2 import require_rclpy

    require_rclpy("gh-bt ros2 sim")
    import math

    if not (math.isfinite(args.real_time_factor) and args.real_time_factor > 0):
        raise InputError(f"--real-time-factor must be > 0, got {args.real_time_factor}", _CLI)
    if not (math.isfinite(args.camera_rate_hz) and 0 < args.camera_rate_hz <= 90):
        raise InputError(
            f"--camera-rate-hz must be within (0, 90], got {args.camera_rate_hz}", _CLI
        )
    for path in (args.mission, args.world):
        if path is not None and not Path(path).exists():
            raise ConfigError("file not found", Location(path))
    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.ros2.session import Session
    from gh_bt.ros2_sim import SimBridge
    from gh_bt.trees import load_mission

    mission = load_mission(args.mission) if args.mission is not None else None
    robot = build_robot(
        RobotOptions(
            "sim",
            mission=mission,
            world=args.world,
            condition=args.condition,
            seed=args.seed,
            camera_fps=args.camera_rate_hz,
        )
    )
    try:
        with Session(args.ros_args) as session:
            bridge = SimBridge(session, robot, args.real_time_factor, events=sys.stderr)
            print(
                f"gh_bt_sim: {args.real_time_factor:g}x real time, camera "
                f"{args.camera_rate_hz:g} Hz; Ctrl-C to stop",
                file=sys.stderr,
                flush=True,
            )
            try:
                with _sigterm_interrupts(), compiled_calls_interruptible():
                    bridge.run()
            except KeyboardInterrupt:
                pass
            finally:
                robot.stop()
            print("\n".join(bridge.summary_lines()), flush=True)
    finally:
        robot.close()
    return 0
