"""``gh-bt perceive``: run rail perception on 16-bit depth PNGs.

    gh-bt perceive FRAME.png [FRAME.png ...] --camera camera.yaml [--json]

One result per image. With ``--json`` one JSON object per line with exactly the keys of
:data:`gh_bt.perception.report.MEASUREMENT_KEYS` (after ``file``) (null where not found); without it a table with the reason for anything not
found. ``latency_ms`` is the perception step alone (decoding excluded).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gh_bt.messages import RailMeasurement

#: --correction: which correction to measure for (all: every figure)
_CORRECTIONS = ("all", "x", "y", "yaw")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "perceive",
        help="measure rail position, vanishing point and ground boundary in depth PNGs",
        description="Rail perception on 16-bit depth PNGs (millimetres, 0 = invalid).",
    )
    p.add_argument("frames", nargs="+", metavar="FRAME.png", help="16-bit depth PNG(s)")
    p.add_argument("--camera", required=True, metavar="CAMERA.yaml", help="camera file")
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


def run(args: argparse.Namespace) -> int:
    from gh_bt.camera import CameraModel
    from gh_bt.messages import Correction, DepthFrame
    from gh_bt.perception.image_io import read_depth_png
    from gh_bt.perception.rail_perception import RailPerception

    camera = CameraModel.load(args.camera)
    perception = RailPerception(camera)
    want = None if args.correction == "all" else Correction(args.correction)
    out = sys.stdout
    for i, path in enumerate(args.frames):
        depth = read_depth_png(path, camera)
        if i == 0 and not args.json:  # the header only once the first image has been read
            out.write(
                f"{'file':<28} {'rail':>4} {'CX':>7} {'CXerr':>7} {'VX':>7} {'VXerr':>7} "
                f"{'lat_m':>8} {'yaw_deg':>8} {'bound_m':>7} {'roi_m':>6} {'ms':>6}  reason\n"
            )
        frame = DepthFrame(depth, camera, stamp=0.0, seq=i)
        t0 = time.perf_counter()
        m = perception.measure(frame, want)
        rec = result_record(path, m, time.perf_counter() - t0)
        if args.json:
            out.write(json.dumps(rec) + "\n")
        else:
            out.write(
                f"{path[-28:]:<28} {'yes' if rec['rail_found'] else 'no':>4} "
                f"{_cell(rec['cx_px'], '7.1f')} {_cell(rec['cx_error_px'], '7.1f')} "
                f"{_cell(rec['vx_px'], '7.1f')} {_cell(rec['vx_error_px'], '7.1f')} "
                f"{_cell(rec['lateral_offset_m'], '8.4f')} {_cell(rec['yaw_deg'], '8.3f')} "
                f"{_cell(rec['boundary_distance_m'], '7.3f')} {_cell(rec['roi_depth_m'], '6.3f')} "
                f"{rec['latency_ms']:6.2f}  {m.reason}\n"
            )
        out.flush()
    return 0
