"""A day of driving in the simulator: does anything grow over 200 rails?

    python benchmarks/day_of_driving.py [missions/big_greenhouse.yaml] [--rails 200]
        [--rail-length M] [--condition night] [--seed 0] [--log run.jsonl] [--json]

Runs the mission, its layout grown to ``--rails`` rails (the rest of the mission as it is), on
the simulated robot, and watches the run with a :class:`~gh_bt.executive.observer.TickObserver`
(nothing in the executive is changed or wrapped):

* per tick, the wall time from the previous tick's end to this one's (one loop period: the
  executive's step and the simulator's physics and rendering between two ticks; on a robot the
  period is fixed, in the simulator it is what a tick costs), and the CPU time the run's
  thread spent in it (``time.thread_time``: on a shared machine the wall time also measures
  the other jobs, the CPU time does not);
* at the end of every rail, the process's resident memory (RSS, from ``/proc/self/statm``) and
  the Python heap's allocated blocks.

It prints RSS after rail 20 and after the last rail and their change (the target: within
10 %), the tick time's median and 99th percentile over the ten rails ending at rail 20 and over
the last ten (the target: the same at both ends), and checks that the run summary lists every
rail and, with ``--log``, that the log has a start, an end and every rail's records. ``--json``
prints one JSON object with the per-rail rows. Exit status 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import array
import collections
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gh_bt.behaviours.events import RailDone, RailFailed  # noqa: E402
from gh_bt.errors import GhBtError  # noqa: E402
from gh_bt.executive.observer import TickObserver  # noqa: E402

#: the rails whose ends are compared (1-based, as a user counts them)
EARLY_RAIL = 20
#: how many rails ending at each mark the tick statistics pool
WINDOW_RAILS = 10
RSS_TOLERANCE = 0.10
#: the run's time limit per rail (s, robot clock): the mission's own limit is for one mission
DAY_S_PER_RAIL = 600.0


def rss_bytes() -> int:
    """This process's resident memory (bytes)."""

    with open("/proc/self/statm", encoding="ascii") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``values`` (nearest rank)."""

    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


class DayObserver(TickObserver):
    """Tick periods per rail and memory at every rail's end (see the module docstring). Keeps
    one short row per rail and the tick periods of the rails it is asked to keep."""

    def __init__(self, keep: set[int], progress: Any = None):
        self.keep = keep
        #: where to print each rail's row as it ends (a text stream), or None
        self.progress = progress
        self._t0 = time.perf_counter()
        self.rows: list[dict[str, Any]] = []
        # arrays, not lists of floats: the observer's own samples must not show as heap growth
        self.periods: dict[int, array.array[float]] = {}
        self.cpu: dict[int, array.array[float]] = {}
        self._current: array.array[float] = array.array("d")
        self._current_cpu: array.array[float] = array.array("d")
        self._last: float | None = None
        self._last_cpu = 0.0

    def on_start(self, ex: Any) -> None:
        self._last = self._t0 = time.perf_counter()
        self._last_cpu = time.thread_time()

    def on_tick(self, ex: Any, tick: Any) -> None:
        now, cpu = time.perf_counter(), time.thread_time()
        if self._last is not None:
            self._current.append(now - self._last)
            self._current_cpu.append(cpu - self._last_cpu)
        self._last, self._last_cpu = now, cpu

    def on_event(self, ex: Any, event: Any) -> None:
        if not isinstance(event, RailDone | RailFailed):
            return
        rail = event.rail
        periods, self._current = self._current, array.array("d")
        cpu, self._current_cpu = self._current_cpu, array.array("d")
        if rail in self.keep:
            self.periods[rail] = periods
            self.cpu[rail] = cpu
        self.rows.append(
            {
                "rail": rail + 1,
                "result": "done" if isinstance(event, RailDone) else "failed",
                "sim_t_s": round(event.t, 1),
                "ticks": len(periods),
                "tick_median_ms": round(1e3 * statistics.median(periods), 3) if periods else None,
                "tick_p99_ms": round(1e3 * percentile(periods, 0.99), 3) if periods else None,
                "cpu_median_ms": round(1e3 * statistics.median(cpu), 3) if cpu else None,
                "cpu_p99_ms": round(1e3 * percentile(cpu, 0.99), 3) if cpu else None,
                "rss_mb": round(rss_bytes() / 2**20, 2),
                "heap_blocks": sys.getallocatedblocks(),
                "wall_s": round(time.perf_counter() - self._t0, 1),
            }
        )
        if self.progress is not None:
            print(json.dumps(self.rows[-1]), file=self.progress, flush=True)


def window_stats(obs: DayObserver, last_rail: int, first_rail: int = 0) -> dict[str, Any]:
    """Tick median and 99th percentile (ms) over the ten rails ending at ``last_rail``
    (1-based; not before ``first_rail``, 0-based)."""

    rails = range(max(first_rail, last_rail - WINDOW_RAILS), last_rail)
    periods = [p for r in rails for p in obs.periods.get(r, [])]
    cpu = [p for r in rails for p in obs.cpu.get(r, [])]
    if not periods:
        return {"rails": None, "ticks": 0, "median_ms": None, "p99_ms": None}
    return {
        "rails": f"{rails.start + 1}-{rails.stop}",
        "ticks": len(periods),
        "median_ms": round(1e3 * statistics.median(periods), 3),
        "p99_ms": round(1e3 * percentile(periods, 0.99), 3),
        "cpu_median_ms": round(1e3 * statistics.median(cpu), 3),
        "cpu_p99_ms": round(1e3 * percentile(cpu, 0.99), 3),
    }


def check_log(path: Path, rails: int) -> dict[str, Any]:
    """What the JSON-lines log holds: records by kind, its first and last kind, which rails
    have a start and an end, and lines that are not JSON."""

    kinds: dict[str, int] = {}
    started: set[int] = set()
    ended: set[int] = set()
    first = last = None
    bad = end_rails = 0
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                bad += 1
                continue
            kind = str(rec.get("type", "?"))
            kinds[kind] = kinds.get(kind, 0) + 1
            first = first or kind
            last = kind
            event, rail = rec.get("event"), rec.get("rail")
            if kind == "event" and isinstance(rail, int):
                if event == "rail_started":
                    started.add(rail)
                elif event in ("rail_done", "rail_failed"):
                    ended.add(rail)
            if kind == "end":
                end_rails = len(rec.get("rails", []))
    return {
        "bytes": path.stat().st_size,
        "records": sum(kinds.values()),
        "by_kind": kinds,
        "first": first,
        "last": last,
        "not_json": bad,
        "rails_started": len(started),
        "rails_ended": len(ended),
        "end_record_rails": end_rails,
        "complete": bad == 0
        and first == "start"
        and last == "end"
        and len(started) == len(ended) == end_rails == rails,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mission", nargs="?", default=str(ROOT / "missions/big_greenhouse.yaml"))
    ap.add_argument("--rails", type=int, default=200, help="rails of the layout (default 200)")
    ap.add_argument("--rail-length", type=float, default=0.0, help="m (default: the mission's)")
    ap.add_argument(
        "--robot",
        default="sim",
        choices=("sim", "fake"),
        help="sim: the simulator (rendering and perception, default); fake: the kinematic "
        "robot of gh_bt.testing, perception answered from its pose (the executive, tree, "
        "records and log alone, some 20 times faster)",
    )
    ap.add_argument("--condition", default="night", choices=("day", "night"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--early-rail",
        type=int,
        default=EARLY_RAIL,
        help=f"the rail compared with the last (default {EARLY_RAIL})",
    )
    ap.add_argument("--log", help="write the run's JSON-lines log here and check it")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--progress", action="store_true", help="each rail's row on stderr")
    args = ap.parse_args(argv)
    if not 1 <= args.early_rail < args.rails:
        print("day_of_driving: error: --early-rail must be within 1..--rails - 1", file=sys.stderr)
        return 2
    if args.rail_length < 0:
        print("day_of_driving: error: --rail-length must not be negative", file=sys.stderr)
        return 2
    try:
        return run(args)
    except GhBtError as exc:
        print(f"day_of_driving: error: {exc}", file=sys.stderr)
        return 2


def run(args: argparse.Namespace) -> int:
    from gh_bt.evaluation.calibration import with_layout
    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import Executive
    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.trees import load_mission

    rails, early_rail = args.rails, args.early_rail
    keep = set(range(early_rail - WINDOW_RAILS, early_rail)) | set(
        range(rails - WINDOW_RAILS, rails)
    )
    with tempfile.TemporaryDirectory() as tmp:
        mission_file = with_layout(args.mission, rails, args.rail_length, tmp)
        mission = load_mission(mission_file)
        perception = None
        if args.robot == "sim":
            robot: Any = build_robot(
                RobotOptions("sim", mission=mission, condition=args.condition, seed=args.seed)
            )
        else:
            from gh_bt.testing import FakePerception, FakeRobot

            robot = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.06, yaw_deg=1.5)
            # the test kit's robot keeps every command it got, for the tests to look at: here
            # only the last ones, so that what grows is the executive's, not the test kit's
            robot.commands = collections.deque(robot.commands, maxlen=100)
            perception = FakePerception(robot, 1.0, 0.005, seed=args.seed)
        obs = DayObserver(keep, sys.stderr if args.progress else None)
        ex = Executive(
            mission,
            robot,
            perception=perception,
            log=args.log,
            observers=[*RunTruth.of(robot), obs],
            run_info={"condition": args.condition, "seed": args.seed, "world": "layout"},
        )
        wall0 = time.perf_counter()
        # a day is longer than a mission's time limit (the tree still limits each rail)
        summary = ex.run(max(mission.params.time_limit_s, DAY_S_PER_RAIL * rails))
        wall = time.perf_counter() - wall0
        robot.close()
    rows = {r["rail"]: r for r in obs.rows}
    early, late = rows.get(early_rail), rows.get(rails)
    doc: dict[str, Any] = {
        "mission": args.mission,
        "rails": rails,
        "rail_length_m": mission.layout.rail_length_m,
        "robot": args.robot,
        "condition": args.condition,
        "seed": args.seed,
        "status": summary.status,
        "reason": summary.reason,
        "rails_done": summary.rails_done,
        "summary_rails": len(summary.rails),
        "summary_complete": len(summary.rails) == rails
        and all(r.result in ("done", "failed") and r.time_s is not None for r in summary.rails),
        "sim_time_s": round(summary.sim_time_s, 1),
        "wall_time_s": round(wall, 1),
        "cpu_time_s": round(summary.cpu_time_s, 1),
        "ticks": summary.ticks,
        "unsafe_commands": summary.unsafe_commands,
    }
    ok = doc["summary_complete"] and early is not None and late is not None
    if early is not None and late is not None:
        change = (late["rss_mb"] - early["rss_mb"]) / early["rss_mb"]
        doc["rss_mb"] = {
            f"after rail {early_rail}": early["rss_mb"],
            f"after rail {rails}": late["rss_mb"],
        }
        doc["rss_change"] = round(change, 4)
        doc["heap_blocks"] = {
            f"after rail {early_rail}": early["heap_blocks"],
            f"after rail {rails}": late["heap_blocks"],
        }
        ok = ok and abs(change) <= RSS_TOLERANCE
    doc["tick_early"] = window_stats(obs, early_rail)
    doc["tick_late"] = window_stats(obs, rails, early_rail)
    if args.log:
        doc["log"] = check_log(Path(args.log), rails)
        ok = ok and doc["log"]["complete"]
    doc["rows"] = obs.rows
    if args.json:
        print(json.dumps(doc))
    else:
        print(
            f"{args.mission} on the {args.robot} robot: {rails} rails x "
            f"{doc['rail_length_m']:g} m, {summary.status} "
            f"({summary.rails_done}/{rails} rails done), {doc['sim_time_s']:g} s simulated in "
            f"{doc['wall_time_s']:g} s wall, {summary.ticks} ticks"
        )
        if "rss_mb" in doc:
            a, b = doc["rss_mb"].values()
            print(
                f"RSS after rail {early_rail}: {a:.1f} MB, after rail {rails}: {b:.1f} MB "
                f"({100 * doc['rss_change']:+.1f} %)"
            )
        for name in ("tick_early", "tick_late"):
            w = doc[name]
            print(
                f"tick time, rails {w['rails']}: median {w['median_ms']} ms, "
                f"99th percentile {w['p99_ms']} ms; CPU median {w.get('cpu_median_ms')} ms, "
                f"99th percentile {w.get('cpu_p99_ms')} ms ({w['ticks']} ticks)"
            )
        print(f"summary: {doc['summary_rails']} rail records, complete: {doc['summary_complete']}")
        if args.log:
            lg = doc["log"]
            print(
                f"log: {lg['records']} records ({lg['bytes'] / 2**20:.1f} MB), first "
                f"{lg['first']}, last {lg['last']}, {lg['rails_started']} rails started, "
                f"{lg['rails_ended']} ended, complete: {lg['complete']}"
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
