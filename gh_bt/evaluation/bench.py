"""How fast the parts of one tick are, on this machine, against baselines (``gh-bt bench``).

Measured, each as the median of many repetitions (wall time, ``time.perf_counter``):

* **perception per frame**: :class:`~gh_bt.perception.RailPerception` ``measure`` on simulator
  frames; baseline: the Canny + Hough detector :class:`~gh_bt.perception.baseline.HoughBaseline`
  on the same frames (through the perception benchmark,
  :func:`gh_bt.evaluation.perception_bench.bench_perception`, which also scores both against
  truth).
* **tree tick**: one :meth:`~gh_bt.executive.Executive.step` of the full mission on the fake
  robot and fake perception (no simulator, no image processing) over a whole mission; baseline:
  one tick of a bare py_trees tree of the same size (a sequence of that many trivial leaves,
  every one ticked every time).
* **simulator step with rendering**: ``robot.read(depth=True)`` plus one tick period of
  physics; baseline: the same step without rendering (``read(depth=False)``).
* **perception per frame against one full-frame pass**: the same step against converting the
  frame to float32 metres once (``np.multiply(depth, 0.001, dtype=np.float32)``), timed
  interleaved on the same frames (target: at most 1).
* **render**: a full 848x480 frame with noise and dropouts (night and day in turn, random poses)
  by the compiled loops of :mod:`gh_bt.sim.render_kernel`; baselines: the numpy renderer
  (``DepthRenderer(kernel=False)``) and one full-frame pass of each rendered frame, interleaved
  (target: at most 10 passes); and the compiled loops' load time on a warm cache in a fresh
  process (numba's import and the first call's extra time; target: at most 2 s).
* **real-time factor** of a full mission in the simulator with perception (simulated seconds per
  wall second; target: at least 50), the median of three runs (one with ``--quick``), against the
  same mission with the numpy renderer (one run).
* **recording** (:func:`~gh_bt.evaluation.recording_bench.bench_recording`): the executive
  step and the real-time factor of that mission without recording, with ``--record`` and with
  ``--foxglove`` and no client, in the same run; the recorder's own time on the tick; the
  recording's size per minute of robot time.

Ratios are printed as "x baseline" (time of ours / time of the baseline). The machine (platform,
CPU model, cores, Python and numpy) is printed with the numbers.

This module runs the tree, simulator and mission benchmarks and :func:`run_all`; the per-frame
ones (perception, render, the compiled loops' load time) are in
:mod:`gh_bt.evaluation.frame_bench`, the recording one in :mod:`gh_bt.evaluation.recording_bench`
and the helpers they share in :mod:`gh_bt.evaluation.bench_tools`.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from gh_bt.evaluation.bench_tools import (
    _entry,
    _load,
    _sim_robot,
    benchmark_module,
    machine,
    median_s,
)
from gh_bt.evaluation.frame_bench import bench_perception, bench_render, bench_render_load
from gh_bt.evaluation.recording_bench import bench_recording

__all__ = ["bench_realtime", "bench_sim_step", "bench_tree_tick", "run_all"]


# -- the mission benchmarks ------------------------------------------------------------------
def bench_tree_tick(mission_path: str, max_ticks: int) -> list[dict[str, Any]]:
    """One tree tick and one executive step of the full mission on the fake robot (no simulator,
    no image processing), against bare py_trees of the same size.

    Uses ``benchmarks/bench_tick.py`` (the executive's benchmark: a bare py_trees clone of the
    same shape) when it is there; otherwise a bare sequence of as many trivial leaves.
    """

    _load(mission_path)  # a clean error for a missing or bad file
    mod = benchmark_module("bench_tick")
    if mod is not None and hasattr(mod, "time_mission") and hasattr(mod, "time_bare"):
        tree_t, step_t, mission, label = mod.time_mission(Path(mission_path), None)
        base_t, nodes = mod.time_bare(mission, len(tree_t))
        base = statistics.median(base_t)
        what = f"bare py_trees clone, {nodes} nodes"
        out = [
            _entry(f"tree tick ({nodes} nodes)", statistics.median(tree_t), what, base),
            _entry("executive step (fake robot)", statistics.median(step_t), what, base),
        ]
        for e in out:
            e["ticks"] = len(tree_t)
            e["mission"] = label
        return out
    return [_own_tree_tick(mission_path, max_ticks)]


def _own_tree_tick(mission_path: str, max_ticks: int) -> dict[str, Any]:
    import py_trees

    from gh_bt.executive import Executive
    from gh_bt.testing import FakePerception, FakeRobot

    mission = _load(mission_path)
    robot = FakeRobot(mission.layout, x=-mission.params.edge_distance_m, lateral_offset_m=0.08)
    ex = Executive(mission, robot, perception=FakePerception(robot))
    period = mission.tick_period_s
    times = []
    for _ in range(max_ticks):
        t = time.perf_counter()
        status = ex.step()
        times.append(time.perf_counter() - t)
        robot.clock.sleep_until(robot.clock.now() + period)
        if status != py_trees.common.Status.RUNNING:
            break
    n = len(ex.nodes)
    root = py_trees.composites.Sequence(
        "bare", memory=False, children=[py_trees.behaviours.Success(f"s{i}") for i in range(n - 1)]
    )
    base = median_s(root.tick_once, 2000)
    e = _entry(
        f"executive step ({n} nodes)", statistics.median(times), f"bare py_trees, {n} nodes", base
    )
    e["ticks"] = len(times)
    return e


def bench_sim_step(mission_path: str, repeat: int) -> dict[str, Any]:
    """A simulator step with a rendered depth frame vs one without rendering."""

    mission = _load(mission_path)
    robot = _sim_robot(mission, "day", 1)
    period = mission.tick_period_s

    def step(depth: bool) -> None:
        robot.read(depth=depth)
        robot.clock.sleep_until(robot.clock.now() + period)

    try:
        ours = median_s(lambda: step(True), repeat)
        base = median_s(lambda: step(False), repeat * 5)
    finally:
        robot.close()
    return _entry("simulator step with rendering", ours, "simulator step without rendering", base)


def bench_realtime(mission_path: str, kernel: bool = True, runs: int = 1) -> dict[str, Any]:
    """Real-time factor of a full mission in the simulator with perception; ``kernel`` False:
    with the numpy renderer (the same frames, see :mod:`gh_bt.sim.render_kernel`).

    The mission runs ``runs`` times (the same seed: the same work each time); the figures are
    those of the run with the median wall time (of an even number of runs, the slower of the
    middle two), ``runs_wall_s`` every run's wall time (in the order run) and
    ``realtime_factor_best`` the fastest run's factor. On a shared machine one run's wall time
    can vary by a third from the next one's with nothing changed.
    """

    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import run_mission
    from gh_bt.sim import DepthRenderer

    mission = _load(mission_path)
    summaries = []
    for _ in range(max(1, runs)):
        robot = _sim_robot(mission, "night", 2)
        if not kernel:  # the robot builds its renderer on the first frame: give it the numpy one
            robot._renderer = DepthRenderer(robot.world, robot.true_camera, kernel=False)
        try:
            summaries.append(run_mission(mission, robot, observers=RunTruth.of(robot)))
        finally:
            robot.close()
    by_wall = sorted(summaries, key=lambda x: x.wall_time_s)
    s = by_wall[len(by_wall) // 2]
    return {
        "name": f"real-time factor, mission {mission.name}"
        + ("" if kernel else ", numpy renderer"),
        "status": s.status,
        "sim_time_s": round(s.sim_time_s, 2),
        "wall_time_s": round(s.wall_time_s, 2),
        "realtime_factor": round(s.speedup, 2),
        "cpu_time_s": round(s.cpu_time_s, 2),
        # simulated seconds per second on the CPU: what one core gives while other jobs share it
        "realtime_factor_cpu": round(s.sim_time_s / s.cpu_time_s, 2) if s.cpu_time_s > 0 else None,
        "corrections": s.corrections,
        "runs": len(summaries),
        "runs_wall_s": [round(x.wall_time_s, 2) for x in summaries],
        "realtime_factor_best": round(by_wall[0].speedup, 2),
        **({"target_min": 50.0} if kernel else {}),
    }


def run_all(mission: str, *, quick: bool = False, rtf_mission: str | None = None) -> dict[str, Any]:
    """Every benchmark: ``{"machine": ..., "results": [...]}`` (what ``gh-bt bench --json``
    prints). The tree tick and the simulator step run ``mission``, the real-time factor
    ``rtf_mission`` (default ``mission``); ``quick`` takes fewer repetitions."""

    repeat = 3 if quick else 15
    info = machine()  # the load average before the benchmarks add their own
    results: list[dict[str, Any]] = []
    results += bench_perception(repeat)
    results += bench_render(8 if quick else 40)
    results.append(bench_render_load())
    results += bench_tree_tick(mission, 400 if quick else 20000)
    results.append(bench_sim_step(mission, 5 if quick else 30))
    rtf = rtf_mission or mission
    results.append(bench_realtime(rtf, runs=1 if quick else 3))
    results.append(bench_realtime(rtf, kernel=False))
    results += bench_recording(rtf)
    return {"machine": info, "results": results}
