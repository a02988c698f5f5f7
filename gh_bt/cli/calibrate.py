"""``gh-bt calibrate camera``: the camera's extrinsic yaw and lateral position from a rail.

::

    gh-bt calibrate camera [--robot sim|hardware] [--hardware HW.yaml] [--frames N]
                           [--seed S] [--condition day|night] [--mount-yaw-error-deg D]
                           [--write CAMERA.yaml] [--json]

The robot stands on a rail on its inner wheels (the pipes hold it square and centred); N depth
frames are measured with the camera the robot believes in, and the median rail yaw and offset
give the mount error (:mod:`gh_bt.perception.extrinsics`). ``--write`` writes the camera file
with the corrected mount. With ``--robot sim`` (the default) a simulated robot with the given
mount yaw error (default: one drawn "as built" from ``--seed``) is put on rail 0, 3 m in, and
the true error is printed beside the estimate. Exit 0 on success; 2 on bad input or when the
calibration refuses (one line on stderr). See docs/commissioning.md.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from gh_bt.errors import ConfigError, Location

_CLI = Location("<command line>")
#: where the simulated robot stands for the calibration: rail 0, this far in (m)
SIM_RAIL_X_M = 3.0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="commissioning calibrations (camera extrinsics from a rail)",
        description="Commissioning calibrations. See docs/commissioning.md.",
    )
    sub = p.add_subparsers(dest="what", metavar="WHAT", required=True)
    cam = sub.add_parser(
        "camera",
        help="the camera's mount yaw and lateral position, measured on a rail",
        description="Stand the robot on a rail (inner wheels on the pipes); measures the rail in "
        "N depth frames and prints the camera's mount error; --write saves the corrected "
        "camera file.",
    )
    cam.add_argument("--robot", choices=("sim", "hardware"), default="sim", help="what to use")
    cam.add_argument("--hardware", help="hardware YAML (with --robot hardware)")
    cam.add_argument("--frames", type=int, default=30, help="depth frames to measure (default 30)")
    cam.add_argument("--seed", type=int, default=None, help="simulator seed (default 0)")
    cam.add_argument("--condition", choices=("day", "night"), default=None, help="sim lighting")
    cam.add_argument(
        "--mount-yaw-error-deg",
        type=float,
        default=None,
        metavar="D",
        help="sim: the camera's true mount yaw error (deg, +CCW); default: drawn as built "
        "(N(0, 1 deg)) from --seed",
    )
    cam.add_argument(
        "--rail-geometry",
        metavar="G.yaml",
        help="the site's rail (gauge_m, pipe_diameter_m, pipe_height_m; gh-bt survey --write); "
        "default the thesis's. sim: the simulated rail too",
    )
    cam.add_argument("--write", metavar="CAMERA.yaml", help="write the corrected camera file")
    cam.add_argument("--json", action="store_true", help="print one JSON object")
    cam.set_defaults(func=cmd_calibrate_camera)


def cmd_calibrate_camera(args: argparse.Namespace) -> int:
    from gh_bt.geometry import THESIS_RAIL_GEOMETRY, load_rail_geometry
    from gh_bt.perception.extrinsics import calibrate_on_rail
    from gh_bt.perception.rail_perception import RailPerception
    from gh_bt.robots import RobotOptions, build_robot

    if args.frames < 5:
        raise ConfigError(f"--frames must be at least 5, got {args.frames}", _CLI)
    site = THESIS_RAIL_GEOMETRY
    if args.rail_geometry:
        site = load_rail_geometry(args.rail_geometry)
    if args.robot == "hardware":
        for opt, v in (
            ("--seed", args.seed),
            ("--condition", args.condition),
            ("--mount-yaw-error-deg", args.mount_yaw_error_deg),
        ):
            if v is not None:
                raise ConfigError(f"{opt} is for --robot sim only", _CLI)
        options = RobotOptions("hardware", hardware=args.hardware)
    else:
        if args.hardware:
            raise ConfigError("--hardware is for --robot hardware only", _CLI)
        d = args.mount_yaw_error_deg
        if d is not None and not (math.isfinite(d) and abs(d) <= 10.0):
            raise ConfigError(f"--mount-yaw-error-deg must be within +/-10, got {d}", _CLI)
        if args.seed is not None and args.seed < 0:
            raise ConfigError(f"--seed must be >= 0, got {args.seed}", _CLI)
        from gh_bt.sim import MountError, as_built_mount_error

        seed = args.seed or 0
        from gh_bt.description import RobotDescription
        from gh_bt.sim import World

        options = RobotOptions(
            "sim",
            world=World().with_geometry(site),
            description=RobotDescription.load("thesis").built_for(site),
            condition=args.condition or "night",
            seed=seed,
            mount_error=as_built_mount_error(seed) if d is None else MountError(yaw_deg=d),
            on_rail=(0, SIM_RAIL_X_M),
        )
    robot = build_robot(options)
    try:
        perception = RailPerception(robot.camera, geometry=site)
        result = calibrate_on_rail(robot, args.frames, perception=perception)
    finally:
        robot.close()
    doc: dict[str, Any] = {"robot": args.robot, **result.to_dict()}
    truth = getattr(robot, "truth", None)
    if truth is not None:  # the simulator: the true error beside the estimate
        err = truth.mount_error
        doc["seed"] = args.seed or 0
        doc["condition"] = robot.condition
        doc["true_mount_error"] = {"yaw_deg": round(err.yaw_deg, 4), "y_m": round(err.y_m, 5)}
        doc["residual_yaw_deg"] = round(err.yaw_deg - result.yaw_error_deg, 4)
        doc["residual_y_m"] = round(err.y_m - result.y_error_m, 5)
    if args.write:
        result.calibrated.save(args.write)
        doc["written"] = str(args.write)
    if args.json:
        print(json.dumps(doc))
        return 0
    print(
        f"camera calibration on a rail ({args.robot}): rail found in {result.found} of "
        f"{result.frames} frames"
    )
    print(
        f"  measured rail yaw {result.rail_yaw_deg:+.3f} deg (spread {result.yaw_spread_deg:.3f}),"
        f" offset {1000 * result.rail_offset_m:+.1f} mm (spread "
        f"{1000 * result.offset_spread_m:.1f})"
    )
    print(
        f"  mount error estimate: yaw {result.yaw_error_deg:+.3f} deg, "
        f"y {1000 * result.y_error_m:+.1f} mm"
    )
    if "true_mount_error" in doc:
        t = doc["true_mount_error"]
        print(
            f"  true (simulator):     yaw {t['yaw_deg']:+.3f} deg, y {1000 * t['y_m']:+.1f} mm"
            f"   residual {doc['residual_yaw_deg']:+.3f} deg"
        )
    m = result.calibrated.mount
    print(f"  corrected mount: y {m.y:+.4f} m, yaw {math.degrees(m.yaw):+.3f} deg")
    if args.write:
        print(f"wrote {args.write}")
    return 0
