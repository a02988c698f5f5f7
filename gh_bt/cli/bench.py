"""``gh-bt bench``: how fast the parts of one tick are, on this machine, against baselines.

::

    gh-bt bench [--json] [--quick] [--mission M] [--rtf-mission M]

What is measured and against which baseline: :mod:`gh_bt.evaluation.bench`.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["format_report", "register"]

#: packaged missions (gh-bt missions), so that the benchmark runs from any directory
DEFAULT_MISSION = "thesis"
QUICK_RTF_MISSION = "single_rail"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "bench",
        help="benchmark perception, the tree tick, the simulator step, the real-time factor and "
        "recording",
        description="How fast the parts of one tick are, on this machine, against baselines "
        "measured in the same run.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (a rough figure)")
    p.add_argument(
        "--mission", default=DEFAULT_MISSION, help=f"mission for the tree tick ({DEFAULT_MISSION})"
    )
    p.add_argument(
        "--rtf-mission",
        help=f"mission for the real-time factor (default --mission; {QUICK_RTF_MISSION} with --quick)",
    )
    p.set_defaults(func=cmd_bench)


def format_report(doc: dict[str, Any]) -> str:
    m = doc["machine"]
    name_w = max([44, *(len(r["name"]) for r in doc["results"])])  # the names' column
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores ({m['usable_cores']} usable), {m['platform']}, "
        f"Python {m['python']}, numpy {m['numpy']}, load average {m['load_average']} "
        "(other jobs slow every figure down)",
        f"  {'benchmark':<{name_w}} {'median':>11}  {'baseline':<36} {'median':>11}  {'ratio':>7}",
    ]
    for r in doc["results"]:
        if "realtime_factor" in r:
            lines.append(
                f"  {r['name']:<{name_w}} {r['realtime_factor']:>9.1f} x real time "
                f"({r['sim_time_s']:.1f} s simulated in {r['wall_time_s']:.1f} s, {r['status']}"
                + (f"; CPU {r['cpu_time_s']:.1f} s" if "cpu_time_s" in r else "")
                + (
                    f", {r['realtime_factor_cpu']:.1f} x per CPU second"
                    if r.get("realtime_factor_cpu")
                    else ""
                )
                + (
                    f", of it the recorder's writer {r['writer_cpu_s']:.1f} s"
                    if "writer_cpu_s" in r
                    else ""
                )
                + ")"
                + (
                    f"; median of {r['runs']} runs of "
                    + ", ".join(f"{wall:.1f}" for wall in r["runs_wall_s"])
                    + f" s, the fastest {r['realtime_factor_best']:.1f} x"
                    if r.get("runs", 1) > 1
                    else ""
                )
                + (f"  target >= {r['target_min']:.0f}x" if "target_min" in r else "")
            )
            continue
        if "mb_per_min" in r:
            lines.append(
                f"  {r['name']:<{name_w}} {r['mb_per_min']:>8.1f} MB per minute of robot time "
                f"({r['file_mb']:.1f} MB for {r['sim_time_s']:.1f} s, {r['depth_frames']} depth frames)"
            )
            continue
        line = f"  {r['name']:<{name_w}} {r['median_ms']:>8.3f} ms"
        if "baseline" in r:
            ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}x"
            line += f"  {r['baseline']:<36} {r['baseline_median_ms']:>8.3f} ms  {ratio:>7}"
        if "target_ratio_max" in r:
            line += f"  target <= {r['target_ratio_max']:g}x"
        if "target_max_ms" in r:
            line += f"  (numba import {r['import_ms']:.0f} ms + first call {r['first_call_extra_ms']:.0f} ms; target <= {r['target_max_ms']:.0f} ms)"
        lines.append(line)
    return "\n".join(lines)


def cmd_bench(args: argparse.Namespace) -> int:
    from gh_bt.evaluation.bench import run_all
    from gh_bt.trees import load_mission
    from gh_bt.trees.packaged import resolve_mission

    mission = str(resolve_mission(args.mission))
    rtf = str(resolve_mission(args.rtf_mission or (QUICK_RTF_MISSION if args.quick else mission)))
    for path in dict.fromkeys((mission, rtf)):
        load_mission(path)  # refuse a bad mission before any benchmark runs
    doc = run_all(mission, quick=args.quick, rtf_mission=rtf)
    if args.json:
        print(json.dumps(doc))
    else:
        print(format_report(doc))
    return 0
