"""Cost of one tick of the full mission tree, against bare py_trees of the same size.

    python benchmarks/bench_tick.py [missions/thesis.yaml] [--controller pid|bangbang]

Runs the whole mission on the fake robot (gh_bt.testing: trivial kinematics, perception answered
from the pose) and times, per tick:

* ``tree``: ``root.tick_once()`` alone -- the behaviours, blackboard and control laws;
* ``step``: the executive's whole step minus the robot's physics (sensor publishing, the
  requested fake perception, the tree, the governor, status-change tracking);
* ``baseline``: bare py_trees -- the same tree shape (composites, memory flags) with every leaf a
  py_trees ``TickCounter`` (RUNNING 20 ticks, then SUCCESS), ticked the same number of times.

Prints the medians in microseconds and the ratios to the baseline; the target is a tree tick of
at most 200 us (0.2 ms) median.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import py_trees

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gh_bt.errors import MissionError  # noqa: E402
from gh_bt.executive import Executive  # noqa: E402
from gh_bt.testing import FakePerception, FakeRobot  # noqa: E402
from gh_bt.trees import parse_mission  # noqa: E402
from gh_bt.yamlio import load_yaml  # noqa: E402


def bare_clone(spec, rails: int, leaf_ticks: int = 20) -> py_trees.behaviour.Behaviour:
    """The mission tree's shape in bare py_trees: same composites and memory flags, every leaf a
    ``TickCounter`` (RUNNING for ``leaf_ticks`` ticks, then SUCCESS), for_each_rail a Repeat."""

    kids = [bare_clone(c, rails, leaf_ticks) for c in spec.children]
    o = spec.options
    if spec.kind == "behaviour":
        return py_trees.behaviours.TickCounter(
            spec.name, leaf_ticks, py_trees.common.Status.SUCCESS
        )
    if spec.kind in ("sequence", "guard"):
        return py_trees.composites.Sequence(spec.name, memory=o.get("memory", False), children=kids)
    if spec.kind in ("selector", "recovery"):
        return py_trees.composites.Selector(spec.name, memory=o.get("memory", True), children=kids)
    if spec.kind == "parallel":
        return py_trees.composites.Parallel(
            spec.name, py_trees.common.ParallelPolicy.SuccessOnAll(), kids
        )
    if spec.kind == "for_each_rail":
        return py_trees.decorators.Repeat(spec.name, kids[0], num_success=rails)
    if spec.kind == "repeat":
        return py_trees.decorators.Repeat(spec.name, kids[0], num_success=o["times"])
    if spec.kind == "retry":
        return py_trees.decorators.Retry(spec.name, kids[0], num_failures=o["attempts"])
    return py_trees.decorators.PassThrough(spec.name, kids[0])  # timeout, inverter


def time_bare(mission, ticks: int) -> tuple[list[float], int]:
    root = bare_clone(mission.tree, mission.layout.rails)
    out = []
    for _ in range(ticks):
        t0 = time.perf_counter()
        root.tick_once()
        out.append(time.perf_counter() - t0)
        if root.status != py_trees.common.Status.RUNNING:
            root = bare_clone(mission.tree, mission.layout.rails)
    return out, sum(1 for _ in root.iterate())


def time_mission(path: Path, controller: str | None):  # type: ignore[no-untyped-def]
    mission = parse_mission(load_yaml(path, MissionError), str(path))
    if controller is None and mission.params.controller == "pid":
        from gh_bt.control.gains import resolve

        if not resolve(mission.params.gains).exists():
            controller = "bangbang"  # no tuned gains installed: time the bang-bang law
    mission = mission.with_controller(controller)
    robot = FakeRobot(mission.layout, x=-1.5, lateral_offset_m=0.06, yaw_deg=1.5)
    ex = Executive(mission, robot, perception=FakePerception(robot, 1.0, 0.005))
    tree_times: list[float] = []
    tick_once = ex.root.tick_once

    def timed_tick() -> None:
        t0 = time.perf_counter()
        tick_once()
        tree_times.append(time.perf_counter() - t0)

    ex.root.tick_once = timed_tick  # type: ignore[method-assign]
    step_times: list[float] = []
    period = mission.tick_period_s
    status = py_trees.common.Status.RUNNING
    while status == py_trees.common.Status.RUNNING and robot.clock.now() < 3600:
        t0 = time.perf_counter()
        status = ex.step()
        step_times.append(time.perf_counter() - t0)
        robot.clock.sleep_until(robot.clock.now() + period)
    label = f"{mission.name} ({mission.params.controller}): {status.value}"
    return tree_times, step_times, mission, label


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission", nargs="?", default=str(ROOT / "missions" / "thesis.yaml"))
    ap.add_argument("--controller", choices=("pid", "bangbang"))
    args = ap.parse_args()
    tree_t, step_t, mission, label = time_mission(Path(args.mission), args.controller)
    base_t, nodes = time_bare(mission, len(tree_t))
    us = 1e6
    tree_med = statistics.median(tree_t) * us
    step_med = statistics.median(step_t) * us
    base_med = statistics.median(base_t) * us
    print(f"mission: {label}, {nodes} nodes, {len(tree_t)} ticks")
    print(f"baseline  bare py_trees clone, {nodes} nodes: median {base_med:7.1f} us")
    print(
        f"tree      mission tree tick:           median {tree_med:7.1f} us  p95 {sorted(tree_t)[int(0.95 * len(tree_t))] * us:7.1f} us  ratio {tree_med / base_med:5.2f}x baseline"
    )
    print(
        f"step      executive step (no physics): median {step_med:7.1f} us  p95 {sorted(step_t)[int(0.95 * len(step_t))] * us:7.1f} us  ratio {step_med / base_med:5.2f}x baseline"
    )
    target = 200.0
    print(f"target    tree tick <= {target:.0f} us: {'PASS' if tree_med <= target else 'FAIL'}")
    return 0 if tree_med <= target else 1


if __name__ == "__main__":
    raise SystemExit(main())
