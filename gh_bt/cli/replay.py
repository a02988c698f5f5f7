"""``gh-bt replay``: perception run again on a recording's depth frames, compared with the record.

::

    gh-bt replay RUN.mcap [--json] [--rail-geometry G.yaml] [--camera CAMERA.yaml]

Per frame the recorded and the new values, then a summary: how many frames' rail-found
changed, the largest differences of lateral offset, yaw and boundary. Exit 0 when nothing
differs beyond 0.1 mm / 0.01 deg, 1 otherwise, 2 for a file that cannot be read. What is
compared: :mod:`gh_bt.recording.replay`.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["format_frame", "format_summary", "register"]


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "replay",
        help="run perception again on a recording's depth frames and compare with the record",
        description="Run perception again on every depth frame of an MCAP recording "
        "(gh-bt run --record) and compare with what was measured then. Exit 0 when nothing "
        "differs beyond 0.1 mm / 0.01 deg, else 1.",
    )
    p.add_argument("recording", metavar="RUN.mcap", help="MCAP recording")
    p.add_argument("--json", action="store_true", help="one JSON object per frame, then a summary")
    p.add_argument(
        "--rail-geometry", metavar="G.yaml", help="the site's rail geometry for perception"
    )
    p.add_argument(
        "--camera",
        metavar="CAMERA.yaml",
        help="camera file instead of the recorded /camera_info and mount",
    )
    p.set_defaults(func=cmd_replay)


def _v(value: Any, scale: float, fmt: str) -> str:
    width = int(fmt.split(".")[0])
    return f"{'-':>{width}}" if value is None else format(value * scale, fmt)


def format_frame(r: Any) -> str:
    """One table row: recorded / new rail found, lateral (mm), yaw (deg), boundary (mm)."""

    a, b = r.recorded, r.replayed

    def rail(x: dict[str, Any]) -> str:
        return "yes" if x.get("rail_found") else "no"

    return (
        f"{r.stamp:9.3f}  {r.correction or '-':>4}  {rail(a):>3}/{rail(b):<3}  "
        f"{_v(a.get('lateral_offset_m'), 1e3, '8.2f')} {_v(b.get('lateral_offset_m'), 1e3, '8.2f')}  "
        f"{_v(a.get('yaw_deg'), 1.0, '7.3f')} {_v(b.get('yaw_deg'), 1.0, '7.3f')}  "
        f"{_v(a.get('boundary_distance_m'), 1e3, '7.1f')} {_v(b.get('boundary_distance_m'), 1e3, '7.1f')}"
        f"{'  DIFFERS' if r.differs else ''}"
    )


def format_summary(s: Any) -> str:
    d = s.to_dict()
    verdict = "identical within 0.1 mm / 0.01 deg" if s.ok else "DIFFERENT"
    return (
        f"{d['frames']} frames replayed, {d['differing_frames']} differ: rail found changed in "
        f"{d['rail_found_changes']}, boundary found changed in {d['boundary_found_changes']}; "
        f"max |difference| lateral {d['max_diff_lateral_mm']:.3f} mm, yaw "
        f"{d['max_diff_yaw_deg']:.4f} deg, boundary {d['max_diff_boundary_mm']:.3f} mm: {verdict}"
        + (f" ({d['unmatched_frames']} frames without a record)" if d["unmatched_frames"] else "")
    )


def cmd_replay(args: argparse.Namespace) -> int:
    from gh_bt.camera import CameraModel
    from gh_bt.recording.replay import FrameResult, replay

    camera = None if args.camera is None else CameraModel.load(args.camera)
    geometry = None
    if args.rail_geometry is not None:
        from gh_bt.geometry import load_rail_geometry

        geometry = load_rail_geometry(args.rail_geometry)
    out = sys.stdout
    header = False
    summary = None
    for item in replay(args.recording, camera=camera, geometry=geometry):
        if not isinstance(item, FrameResult):
            summary = item
            break
        if args.json:
            out.write(json.dumps(item.to_dict()) + "\n")
            continue
        if not header:
            header = True
            out.write(
                f"{'stamp_s':>9}  {'corr':>4}  rail rec/new  {'lat_mm':>8} {'new':>8}  "
                f"{'yaw_deg':>7} {'new':>7}  {'bnd_mm':>7} {'new':>7}\n"
            )
        out.write(format_frame(item) + "\n")
    assert summary is not None
    if args.json:
        out.write(json.dumps({"summary": summary.to_dict()}) + "\n")
    else:
        out.write(format_summary(summary) + "\n")
    return 0 if summary.ok else 1
