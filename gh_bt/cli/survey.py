"""``gh-bt survey``: measure a site's rail geometry (gauge, pipe diameter, pipe-centre height).

    gh-bt survey FRAME.png ... --camera CAMERA.yaml [--json] [--write GEOMETRY.yaml]
    gh-bt survey --robot sim|hardware [--hardware HW.yaml] [--mission M.yaml] [--frames N]
                 [--json] [--write GEOMETRY.yaml]

The robot stands in front of a rail, square to it (as after an X-correction), and looks at it;
the pipes are found with no prior on their geometry (:mod:`gh_bt.perception.survey`). Prints
the median gauge, diameter and height over the frames and their spread; ``--json`` prints one
object with ``gauge_m``, ``pipe_diameter_m``, ``pipe_height_m`` (m), ``frames_used``,
``frames_total`` and ``spread_mm`` (mm, the same three names), plus ``ok`` and ``reason``.
``--write`` writes the file that a mission's ``layout.rail_geometry`` (or ``--rail-geometry``)
names. A survey that fewer than half of the frames support, or whose frames disagree by more
than 5 mm, is refused: the reason on stderr, exit 1, nothing written.

With ``--robot sim`` the simulated robot stands 1.5 m before rail 0 of the mission's greenhouse
(its layout and ``layout.rail_geometry``, or ``--world``); the true geometry is printed beside
the measurement.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path
from typing import Any

from gh_bt.errors import ConfigError, InputError, Location

_CLI = Location("<command line>")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "survey",
        help="measure the site's rail geometry (gauge, pipe diameter, height) from depth frames",
        description="Measure a site's rail: stand the robot in front of a rail, square to it, "
        "and survey depth PNGs of it or the robot's own camera. See docs/commissioning.md.",
    )
    p.add_argument("frames", nargs="*", metavar="FRAME.png", help="16-bit depth PNG(s)")
    p.add_argument("--camera", metavar="CAMERA.yaml", help="camera file (with depth PNGs)")
    p.add_argument(
        "--robot",
        choices=("sim", "hardware"),
        default=None,
        help="read the frames from this robot's camera instead of PNGs",
    )
    p.add_argument("--hardware", metavar="HW.yaml", help="hardware file (with --robot hardware)")
    p.add_argument(
        "--mission",
        metavar="M.yaml",
        help="--robot sim: the greenhouse (layout, rail_geometry) and robot of this mission "
        "(default: the thesis mission)",
    )
    p.add_argument("--world", metavar="W.yaml", help="--robot sim: a world file instead")
    p.add_argument("--frames", dest="n_frames", type=int, default=10, metavar="N",
                   help="--robot: depth frames to survey (default 10)")  # fmt: skip
    p.add_argument("--seed", type=int, default=None, help="--robot sim: simulator seed (0)")
    p.add_argument("--condition", choices=("day", "night"), default=None, help="sim lighting")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--write", metavar="GEOMETRY.yaml", help="write the rail-geometry file")
    p.set_defaults(func=run)


def _check_options(args: argparse.Namespace) -> None:
    if args.robot is None:
        if not args.frames:
            raise InputError("nothing to survey: give depth PNGs or --robot sim|hardware", _CLI)
        if args.camera is None:
            raise InputError("depth PNGs need --camera CAMERA.yaml", _CLI)
        for opt, v in (
            ("--hardware", args.hardware),
            ("--mission", args.mission),
            ("--world", args.world),
            ("--seed", args.seed),
            ("--condition", args.condition),
        ):
            if v is not None:
                raise InputError(f"{opt} is for --robot", _CLI)
        return
    if args.frames:
        raise InputError("give depth PNGs or --robot, not both", _CLI)
    if args.camera is not None:
        raise InputError("--camera is for depth PNGs (a robot has its own camera)", _CLI)
    if not 2 <= args.n_frames <= 1000:
        raise InputError(f"--frames must be within 2 ... 1000, got {args.n_frames}", _CLI)
    if args.robot == "hardware":
        for opt, v in (
            ("--mission", args.mission),
            ("--world", args.world),
            ("--seed", args.seed),
            ("--condition", args.condition),
        ):
            if v is not None:
                raise InputError(f"{opt} is for --robot sim only", _CLI)
        if not args.hardware:
            raise InputError("--robot hardware needs --hardware HW.yaml", _CLI)
    elif args.hardware:
        raise InputError("--hardware is for --robot hardware only", _CLI)
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}", _CLI)


def _png_frames(args: argparse.Namespace) -> list[Any]:
    from gh_bt.camera import CameraModel
    from gh_bt.messages import DepthFrame
    from gh_bt.perception.image_io import read_depth_png

    camera = CameraModel.load(args.camera)
    return [
        DepthFrame(read_depth_png(path, camera), camera, stamp=float(i), seq=i)
        for i, path in enumerate(args.frames)
    ]


def _robot_frames(args: argparse.Namespace) -> tuple[list[Any], Any]:
    """The frames from the robot's camera, and the true geometry (simulator) or None."""

    from gh_bt.errors import DriverError
    from gh_bt.perception.capture import capture_frames
    from gh_bt.robots import RobotOptions, build_robot, sim_world

    truth = None
    if args.robot == "hardware":
        options = RobotOptions("hardware", hardware=args.hardware)
    else:
        from gh_bt.trees import load_mission

        mission = load_mission(args.mission or "thesis")
        world = sim_world(mission, args.world)
        truth = world.geometry
        options = RobotOptions(
            "sim",
            mission=mission,
            world=world,
            condition=args.condition or "night",
            seed=args.seed or 0,
        )
    robot = build_robot(options)
    try:
        frames = capture_frames(robot, args.n_frames, DriverError)
    finally:
        robot.close()
    return frames, truth


def _write(path: str, result: Any) -> None:
    g = result.geometry
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    spread = ", ".join(f"{k} {v:.1f} mm" for k, v in result.spread_mm.items())
    text = (
        f"# rail geometry surveyed by gh-bt survey on {stamp} from {result.frames_used} of "
        f"{result.frames_total} frames\n# spread: {spread}\n"
        f"gauge_m: {g.gauge_m:.4f}\npipe_diameter_m: {g.pipe_diameter_m:.4f}\n"
        f"pipe_height_m: {g.pipe_height_m:.4f}\n"
    )
    target = Path(path)
    try:
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(target)  # whole or not at all
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}", _CLI) from None


def run(args: argparse.Namespace) -> int:
    from gh_bt.perception.survey import survey

    _check_options(args)
    if args.robot is None:
        frames, truth = _png_frames(args), None
    else:
        frames, truth = _robot_frames(args)
    result = survey(frames)
    doc = result.to_dict()
    if truth is not None:
        doc["true_geometry"] = truth.as_dict()
    if result.ok and args.write:
        _write(args.write, result)
        doc["written"] = str(args.write)
    if args.json:
        print(json.dumps(doc))
    else:
        _print(result, truth, args)
    if not result.ok:
        print(f"gh-bt: survey refused: {result.reason}", file=sys.stderr)
        return 1
    return 0


def _print(result: Any, truth: Any, args: argparse.Namespace) -> None:
    g, s = result.geometry, result.spread_mm
    print(f"rail survey: a rail pair in {result.frames_used} of {result.frames_total} frames")
    if g is None:
        return
    rows = (
        ("gauge", 1e3 * g.gauge_m, s["gauge_m"], None if truth is None else truth.gauge_m),
        (
            "pipe diameter",
            1e3 * g.pipe_diameter_m,
            s["pipe_diameter_m"],
            None if truth is None else truth.pipe_diameter_m,
        ),
        (
            "pipe-centre height",
            1e3 * g.pipe_height_m,
            s["pipe_height_m"],
            None if truth is None else truth.pipe_height_m,
        ),
    )
    for name, mm, spread, true_m in rows:
        line = f"  {name:<19}{mm:7.1f} mm  (spread {spread:.1f} mm)"
        if true_m is not None:
            line += f"   true (simulator) {1e3 * true_m:.1f} mm, error {mm - 1e3 * true_m:+.1f} mm"
        print(line)
    if result.ok and args.write:
        print(f"wrote {args.write}")
