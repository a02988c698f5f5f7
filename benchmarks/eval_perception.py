"""Accuracy evaluation of rail perception and the Hough baseline on simulator frames.

    python benchmarks/eval_perception.py [--frames 240] [--no-rail 40] [--seed 7]
                                          [--figure docs/img/perception_overlay.png]

Renders >= 200 frames with random poses (lateral offset within +/-0.15 m, yaw within +/-5 deg,
aisle edge between the nearest floor in view and 2 m ahead of the camera), day and night, four
camera mounts (height 0.40-0.55 m, pitch 20-40 deg), plus frames without rails; prints both
methods' found rate, RMSE of lateral offset, yaw and boundary distance, false rail reports, and
the figures per condition and per mount.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402

import cv2  # noqa: E402

from gh_bt.evaluation.perception import DEFAULT_MOUNTS, make_samples, score  # noqa: E402
from gh_bt.evaluation.perception_bench import measure_with  # noqa: E402
from gh_bt.perception.baseline import HoughBaseline  # noqa: E402
from gh_bt.perception.overlay import draw_measurement  # noqa: E402
from gh_bt.perception.rail_perception import RailPerception  # noqa: E402


def _fmt(v: float, f: str) -> str:
    return "n/a" if isinstance(v, float) and math.isnan(v) else format(v, f)


def table(title: str, groups: dict[str, list]) -> None:
    print(f"\n{title}")
    print(f"{'group':<26} {'method':<9} {'in view':>7} {'found':>6} {'lat mm':>7} "
          f"{'yaw deg':>8} {'bnd mm':>7} {'bnd rate':>8} {'no-rail':>7} {'false':>5}")  # fmt: skip
    for name, samples in groups.items():
        for label, cls in (("ours", RailPerception), ("hough", HoughBaseline)):
            s = score(label, measure_with(cls), samples).summary()
            print(
                f"{name:<26} {label:<9} {s['frames_in_view']:>7} "
                f"{_fmt(s['found_rate'], '.3f'):>6} {_fmt(s['rmse_lateral_mm'], '.2f'):>7} "
                f"{_fmt(s['rmse_yaw_deg'], '.3f'):>8} {_fmt(s['rmse_boundary_mm'], '.1f'):>7} "
                f"{_fmt(s['boundary_rate'], '.3f'):>8} {s['no_rail_frames']:>7} "
                f"{s['false_rail_reports']:>5}"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240, help="frames with a rail ahead")
    ap.add_argument("--no-rail", type=int, default=40, help="frames without rails")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--figure", help="write an annotated frame (PNG) here")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    samples = make_samples(args.frames, args.no_rail, seed=args.seed)
    rail = [s for s in samples if s.truth is not None]
    print(f"{len(samples)} frames: {len(rail)} with a rail ahead "
          f"({sum(s.rails_in_view for s in rail)} with both rails in view), "
          f"{sum(1 for s in samples if s.truth is None and not s.has_rails)} without rails")  # fmt: skip
    table("all frames", {"all": samples})
    table("by condition", {c: [s for s in samples if s.condition == c] for c in ("night", "day")})
    table(
        "by camera mount (height m, pitch deg)",
        {f"{h:.2f} m, {p:.0f} deg": [s for s in samples if s.mount == i]
         for i, (h, p) in enumerate(DEFAULT_MOUNTS)},
    )  # fmt: skip
    if args.figure:
        s = next(x for x in rail if x.rails_in_view and x.mount == 0 and x.edge_ahead_m > 1.0)
        rp = RailPerception(s.frame.camera)
        img = draw_measurement(s.frame.depth, s.frame.camera, rp.measure(s.frame),
                               rp.params, rp.tables.roi_flat)  # fmt: skip
        cv2.imwrite(args.figure, img)
        print(f"\nfigure: {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
