"""``gh-bt perceive``: run rail perception on 16-bit depth PNGs or on the depth frames of a bag.

    gh-bt perceive FRAME.png [FRAME.png ...] --camera camera.yaml [--rail-geometry G.yaml] [--json]
    gh-bt perceive --bag PATH --camera camera.yaml [--topic T] [--rail-geometry G.yaml] [--json]

``--rail-geometry`` names the site's rail (a file of ``gauge_m``, ``pipe_diameter_m`` and
``pipe_height_m``, as ``gh-bt survey --write`` writes); without it the thesis's rail.

One result per image. With ``--json`` one JSON object per line with exactly the keys of
:data:`gh_bt.perception.report.MEASUREMENT_KEYS` (after ``file``, or after ``topic`` and
``stamp`` for a bag) (null where not found); without it a table with the reason for anything not
found. ``latency_ms`` is the perception step alone (decoding excluded).

``--bag`` reads a rosbag2 directory, a ``.db3`` or ``.mcap`` file, or a ROS 1 ``.bag`` with
``rosbags`` (:mod:`gh_bt.ros2.bags`: the topic, the message types, the errors).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gh_bt.messages import RailMeasurement

#: --correction: which correction to measure for (all: every figure)
_CORRECTIONS = ("all", "x", "y", "yaw")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "perceive",
        help="measure rail position, vanishing point and ground boundary in depth PNGs",
        description="Rail perception on 16-bit depth PNGs (millimetres, 0 = invalid) or on "
        "every depth frame of a ROS bag (--bag).",
    )
    p.add_argument("frames", nargs="*", metavar="FRAME.png", help="16-bit depth PNG(s)")
    p.add_argument(
        "--bag",
        metavar="PATH",
        help="a rosbag2 directory, .db3 or .mcap file, or ROS 1 .bag (needs gh-bt[ros2])",
    )
    p.add_argument(
        "--topic",
        metavar="T",
        help="with --bag: the depth topic (default: the bag's only depth image topic, else "
        "/camera/camera/depth/image_rect_raw)",
    )
    p.add_argument("--camera", required=True, metavar="CAMERA.yaml", help="camera file")
    p.add_argument(
        "--rail-geometry",
        metavar="G.yaml",
        help="the site's rail: gauge_m, pipe_diameter_m, pipe_height_m (default: the thesis's "
        "0.55 m, 51 mm, 0.10 m)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument(
        "--correction",
        choices=_CORRECTIONS,
        default="all",
        help="compute only what one correction needs (default: all)",
    )
    p.set_defaults(func=run)


def result_record(file: str, m: RailMeasurement, latency_s: float) -> dict[str, Any]:
    """The JSON record of one measurement: ``file``, then the keys of
    :data:`gh_bt.perception.report.MEASUREMENT_KEYS` (None where not found)."""

    from gh_bt.perception.report import measurement_record

    return {"file": file, **measurement_record(m, latency_s)}


def _cell(v: Any, fmt: str) -> str:
    width = int(fmt.split(".")[0])
    return f"{'-':>{width}}" if v is None else format(v, fmt)


def _png_frames(args: argparse.Namespace, camera: Any) -> Iterator[tuple[str, float, Any]]:
    from gh_bt.perception.image_io import read_depth_png

    for path in args.frames:
        yield path, 0.0, read_depth_png(path, camera)


def _bag_frames(args: argparse.Namespace, camera: Any) -> Iterator[tuple[str, float, Any]]:
    from gh_bt.errors import ImageError, Location
    from gh_bt.ros2.bags import open_depth_bag

    with open_depth_bag(args.bag, args.topic) as bag:
        for f in bag:
            if f.depth.shape != (camera.height, camera.width):
                raise ImageError(
                    f"message {f.index} on {f.topic}: image is {f.depth.shape[1]}x"
                    f"{f.depth.shape[0]}, expected {camera.width}x{camera.height} for the "
                    "camera file",
                    Location(str(args.bag)),
                )
            yield f.topic, f.stamp, f.depth


def run(args: argparse.Namespace) -> int:
    from gh_bt.camera import CameraModel
    from gh_bt.errors import InputError, Location
    from gh_bt.geometry import THESIS_RAIL_GEOMETRY, load_rail_geometry
    from gh_bt.messages import Correction, DepthFrame
    from gh_bt.perception.rail_perception import RailPerception

    where = Location("<command line>")
    if args.bag is not None and args.frames:
        raise InputError("give depth PNGs or --bag, not both", where)
    if args.bag is None and not args.frames:
        raise InputError("nothing to perceive: give depth PNGs or --bag PATH", where)
    if args.topic is not None and args.bag is None:
        raise InputError("--topic is for --bag", where)
    if args.bag is not None:
        from gh_bt.ros2 import require_rosbags

        require_rosbags("gh-bt perceive --bag")  # before any work: one line, what to install
    camera = CameraModel.load(args.camera)
    if args.bag is not None:
        from dataclasses import replace

        camera = replace(camera, depth_scale=0.001)  # ROS depth images are millimetres
    geometry = THESIS_RAIL_GEOMETRY
    if args.rail_geometry is not None:
        geometry = load_rail_geometry(args.rail_geometry)
    perception = RailPerception(camera, geometry=geometry)
    want = None if args.correction == "all" else Correction(args.correction)
    frames = _bag_frames(args, camera) if args.bag is not None else _png_frames(args, camera)
    first = "stamp_s" if args.bag is not None else "file"
    out = sys.stdout
    for i, (name, stamp, depth) in enumerate(frames):
        if i == 0 and not args.json:  # the header only once the first image has been read
            out.write(
                f"{first:<28} {'rail':>4} {'CX':>7} {'CXerr':>7} {'VX':>7} {'VXerr':>7} "
                f"{'lat_m':>8} {'yaw_deg':>8} {'bound_m':>7} {'roi_m':>6} {'ms':>6}  reason\n"
            )
        frame = DepthFrame(depth, camera, stamp=stamp, seq=i)
        t0 = time.perf_counter()
        m = perception.measure(frame, want)
        latency = time.perf_counter() - t0
        if args.bag is not None:
            from gh_bt.perception.report import measurement_record

            rec = {"topic": name, "stamp": round(stamp, 9), **measurement_record(m, latency)}
            label = f"{stamp:.6f}"
        else:
            rec = result_record(name, m, latency)
            label = name[-28:]
        if args.json:
            out.write(json.dumps(rec) + "\n")
        else:
            out.write(
                f"{label:<28} {'yes' if rec['rail_found'] else 'no':>4} "
                f"{_cell(rec['cx_px'], '7.1f')} {_cell(rec['cx_error_px'], '7.1f')} "
                f"{_cell(rec['vx_px'], '7.1f')} {_cell(rec['vx_error_px'], '7.1f')} "
                f"{_cell(rec['lateral_offset_m'], '8.4f')} {_cell(rec['yaw_deg'], '8.3f')} "
                f"{_cell(rec['boundary_distance_m'], '7.3f')} {_cell(rec['roi_depth_m'], '6.3f')} "
                f"{rec['latency_ms']:6.2f}  {m.reason}\n"
            )
        out.flush()
    return 0
