"""Perception and the survey on sites spread over the accepted rail geometries (simulator).

    python benchmarks/eval_sites.py [--frames 40] [--no-rail 8] [--survey-frames 8] [--seed 7]
                                    [--json]
    python benchmarks/eval_sites.py --wrong [--frames 40]

Ten sites (every corner of gauge 0.40-0.70 m, pipes 30-80 mm, centres 0.05-0.30 m, the thesis's
rail and one in between), four camera mounts, night and day: per mount a survey from frames of
the robot standing in front of a rail, then perception told the surveyed geometry on frames
drawn as the perception benchmark draws them. Prints one row per site and the pooled row
(gh_bt/evaluation/sites.py says what is measured). ``--wrong``: perception told a wrong
geometry (gauge, diameter or height off) on the rail frames of three sites instead.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402

from gh_bt.evaluation.sites import (  # noqa: E402
    DEFAULT_SITES,
    SiteResult,
    evaluate_sites,
    evaluate_wrong_geometry,
    format_table,
    format_wrong_geometry,
    site_samples,
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40, help="perception frames per site")
    ap.add_argument("--no-rail", type=int, default=8, help="frames without rails per site")
    ap.add_argument("--survey-frames", type=int, default=8, help="survey frames per mount")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", action="store_true", help="print the per-site figures as JSON")
    ap.add_argument("--wrong", action="store_true", help="perception told a wrong geometry")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    t0 = time.time()
    if args.wrong:
        for i, site in enumerate((DEFAULT_SITES[0], DEFAULT_SITES[1], DEFAULT_SITES[-1])):
            samples = site_samples(site, args.frames, 0, args.seed + 1000 * i)
            print(format_wrong_geometry(site, evaluate_wrong_geometry(site, samples)) + "\n")
            print(f"({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
        return 0

    def progress(r: SiteResult) -> None:
        g = r.site
        print(
            f"site {g.gauge_m:.2f} m / {1e3 * g.pipe_diameter_m:.0f} mm / {g.pipe_height_m:.2f} m"
            f" done ({time.time() - t0:.0f} s)",
            file=sys.stderr,
            flush=True,
        )

    report = evaluate_sites(
        n_frames=args.frames,
        n_no_rail=args.no_rail,
        n_survey=args.survey_frames,
        seed=args.seed,
        progress=progress,
    )
    if args.json:
        doc = [
            {
                "site": r.site.as_dict(),
                "surveys": [s.to_dict() for s in r.surveys],
                "survey_error_mm": r.survey_error_mm,
                "surveyed": r.surveyed.summary(),
                "true_geometry": r.told_truth.summary(),
            }
            for r in report.sites
        ]
        print(json.dumps(doc, indent=2))
    else:
        print(format_table(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
