"""``gh-bt sim``: the simulator's command line.

``gh-bt sim render --pose X,Y,YAW_DEG --out depth.png`` renders one depth frame of the simulated
greenhouse as a 16-bit PNG (millimetres, 0 = invalid), optionally writes the camera file and a
colour preview, and prints the ground truth as one JSON object.

The pose is the robot origin relative to the start of rail 0: X along the rail (m, negative is
out in the aisle), Y sideways from its centreline (m, +left), YAW relative to the rail (deg,
+CCW). A pose starting with a minus sign may be written ``--pose=-1.5,0.05,2`` or
``--pose -1.5,0.05,2``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

from gh_bt.errors import InputError
from gh_bt.sim.conditions import CONDITIONS

if TYPE_CHECKING:
    import numpy as np

    from gh_bt.sim.pose import Pose2D

__all__ = ["parse_pose", "register"]

#: argparse takes "-1.5,0.05,2" for an option; this lets comma-separated numbers be values.
_NEGATIVE_VALUES = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[\d.]+(,[-+\d.eE]+)+$")


def parse_pose(text: str) -> Pose2D:
    """``"X,Y,YAW_DEG"`` (m, m, deg) as a :class:`Pose2D`; a clear error otherwise."""

    from gh_bt.sim.pose import Pose2D

    parts = [p.strip() for p in str(text).split(",")]
    try:
        if len(parts) != 3:
            raise ValueError
        x, y, yaw_deg = (float(p) for p in parts)
    except ValueError:
        raise InputError(
            f"--pose: expected X,Y,YAW_DEG (three numbers: m, m, deg), got {text!r}",
            hint="write a negative X as --pose=-1.5,0.05,2",
        ) from None
    if not all(math.isfinite(v) for v in (x, y, yaw_deg)):
        raise InputError(f"--pose: expected finite numbers, got {text!r}")
    return Pose2D.from_degrees(x, y, yaw_deg)


def _write_png(path: Path, image: np.ndarray, what: str) -> None:
    import cv2

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        ok = cv2.imwrite(str(path), image)
    except (OSError, cv2.error) as exc:
        raise InputError(f"cannot write the {what} {path}: {exc}") from None
    if not ok:
        raise InputError(f"cannot write the {what} {path} (is it a .png path in a writable place?)")


def render_command(args: argparse.Namespace) -> int:
    import numpy as np

    from gh_bt.description import RobotDescription
    from gh_bt.sim.preview import colour_preview
    from gh_bt.sim.render import DepthRenderer
    from gh_bt.sim.truth import ground_truth
    from gh_bt.sim.world import World

    pose = parse_pose(args.pose)
    if args.seed < 0:
        raise InputError(f"--seed: expected a whole number >= 0, got {args.seed}")
    world = World.load(args.world) if args.world else World()
    description = RobotDescription.load(args.robot)
    camera = description.camera
    renderer = DepthRenderer(world, camera)
    if args.clean:
        depth = renderer.render_clean(pose)
    else:
        depth = renderer.render(pose, args.condition, np.random.default_rng(args.seed))
    if args.rail is not None and not 0 <= args.rail < world.rails:
        raise InputError(f"--rail: expected 0..{world.rails - 1}, got {args.rail}")
    try:
        truth = ground_truth(world, pose, args.rail)
    except ValueError as exc:
        raise InputError(f"--pose: {exc}") from None
    _write_png(Path(args.out), depth, "depth image")
    if args.preview:
        _write_png(Path(args.preview), colour_preview(depth), "preview")
    if args.camera_out:
        camera.save(args.camera_out)
    out = truth.to_dict()
    out["valid_fraction"] = round(float(np.count_nonzero(depth)) / depth.size, 4)
    print(json.dumps(out))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    sim = subparsers.add_parser("sim", help="the greenhouse simulator", description=__doc__)
    sim_sub = sim.add_subparsers(dest="sim_command", metavar="SIM_COMMAND")
    sim.set_defaults(func=lambda _args: sim.print_help() or 2)
    r = sim_sub.add_parser(
        "render",
        help="render one depth frame and print its ground truth",
        description=(
            "Render one depth frame of the simulated greenhouse (16-bit PNG, mm, 0 = invalid) "
            "and print the ground truth as one JSON object (lateral_offset_m, yaw_deg, "
            "boundary_distance_m, rail_index, valid_fraction)."
        ),
    )
    r._negative_number_matcher = _NEGATIVE_VALUES  # accept --pose -1.5,0.05,2
    r.add_argument(
        "--pose",
        required=True,
        metavar="X,Y,YAW_DEG",
        help="robot pose from the start of rail 0: m along the rail, m to the left, deg CCW "
        "(negative X: --pose=-1.5,0.05,2)",
    )
    r.add_argument("--world", metavar="W.yaml", help="world file (default: the built-in world)")
    r.add_argument("--condition", choices=sorted(CONDITIONS), default="night")
    r.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    r.add_argument("--out", required=True, metavar="depth.png", help="16-bit depth PNG (mm)")
    r.add_argument("--camera-out", metavar="camera.yaml", help="also write the camera file")
    r.add_argument("--preview", metavar="P.png", help="also write a colour-mapped picture")
    r.add_argument("--robot", default="thesis", help="robot description name or file")
    r.add_argument("--rail", type=int, help="ground truth relative to this rail (default: nearest)")
    r.add_argument("--clean", action="store_true", help="no noise or dropout (exact geometry)")
    r.set_defaults(func=render_command)
