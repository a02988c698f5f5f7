"""Benchmark: the whole perception step vs the Canny + HoughLinesP baseline, same frames.

    python benchmarks/bench_perception.py [--frames 48] [--repeats 5] [--cpu 0] [--json]

Sets single-thread BLAS/OpenMP/OpenCV and pins the process to one CPU ("one core"), renders
848x480 simulator frames (random poses, day and night, four camera mounts), times the whole
perception step of both methods interleaved on the same frames and prints both medians (wall time
and on-CPU time, all runs and each frame's best run), their ratios, the load average and both
methods' accuracy against ground truth. On a shared machine judge by the on-CPU figures.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402

import cv2  # noqa: E402

from gh_bt.evaluation.perception_bench import bench_perception, format_report  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=48, help="rail frames (plus 8 without rails)")
    ap.add_argument("--repeats", type=int, default=15, help="timed runs per frame and method")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--cpu", type=int, default=0, help="CPU to pin to (-1: do not pin)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    if args.cpu >= 0 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.cpu})
    res = bench_perception(args.frames, args.repeats, args.seed)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(format_report(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
