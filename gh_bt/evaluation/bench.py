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
  wall second; target: at least 50), against the same mission with the numpy renderer.
* **recording** (:func:`bench_recording`): the executive step and the real-time factor of that
  mission without recording, with ``--record`` and with ``--foxglove`` and no client, in the same
  run; the recorder's own time on the tick; the recording's size per minute of robot time.

Ratios are printed as "x baseline" (time of ours / time of the baseline). The machine (platform,
CPU model, cores, Python and numpy) is printed with the numbers.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gh_bt.errors import ConfigError, Location

__all__ = [
    "bench_perception",
    "bench_realtime",
    "bench_recording",
    "bench_render",
    "bench_render_load",
    "bench_sim_step",
    "bench_tree_tick",
    "benchmark_module",
    "machine",
    "median_s",
    "run_all",
]


# -- the machine -----------------------------------------------------------------------------
def machine() -> dict[str, Any]:
    """Platform, CPU model, core counts, Python and numpy versions."""

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 1
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "load_average": load,
        "platform": platform.platform(),
        "cpu": cpu or "unknown",
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


# -- timing helpers --------------------------------------------------------------------------
def median_s(fn: Callable[[], Any], repeat: int, warmup: int = 2) -> float:
    """Median wall time (s) of ``fn()`` over ``repeat`` calls after ``warmup`` calls."""

    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _entry(name: str, ours_s: float, base_name: str | None, base_s: float | None) -> dict[str, Any]:
    out: dict[str, Any] = {"name": name, "median_ms": round(ours_s * 1e3, 4)}
    if base_name is not None and base_s is not None:
        out["baseline"] = base_name
        out["baseline_median_ms"] = round(base_s * 1e3, 4)
        out["ratio"] = round(ours_s / base_s, 3) if base_s > 0 else None
    return out


# -- the benchmarks --------------------------------------------------------------------------
def bench_perception(repeat: int, frames: int = 24) -> list[dict[str, Any]]:
    """Perception per frame vs the Hough baseline: both methods interleaved on the same rendered
    frames, full measurement, each scored against truth
    (:func:`gh_bt.evaluation.perception_bench.bench_perception`)."""

    from gh_bt.evaluation.perception_bench import bench_perception as per_frame

    res = per_frame(frames, max(2, repeat // 3))
    ours, base = res["ours"], res["baseline"]
    e = _entry(
        "perception per frame (all corrections)",
        ours["median_ms"] / 1e3,
        "Hough baseline",
        base["median_ms"] / 1e3,
    )
    e["frames"] = res["frames"]
    e["target_ratio_max"] = 0.1
    e["ratio_cpu"] = round(ours["median_cpu_ms"] / base["median_cpu_ms"], 3)
    for key in ("rmse_lateral_mm", "rmse_yaw_deg", "rmse_boundary_mm", "found_rate"):
        if key in ours:
            e[key] = ours[key]
            e[f"baseline_{key}"] = base.get(key)
    fp = res["frame_pass"]
    p = _entry(
        "perception per frame / one full-frame pass",
        ours["median_ms"] / 1e3,
        "np.multiply(frame, 0.001, float32)",
        fp["median_ms"] / 1e3,
    )
    p["frames"] = res["frames"]
    p["target_ratio_max"] = 1.0
    p["ratio_cpu"] = round(res["pass_ratio_cpu"], 3)
    p["ratio_best"] = round(res["pass_ratio_best"], 3)
    return [e, p]


def _frame_pass(depth: np.ndarray) -> np.ndarray:
    return np.multiply(depth, 0.001, dtype=np.float32)


def bench_render(frames: int) -> list[dict[str, Any]]:
    """A full 848x480 render with noise and dropouts (the thesis camera, the default world,
    ``frames`` random poses, night and day in turn) by the compiled loops, against the numpy
    renderer and against one full-frame pass of the rendered frame, all interleaved frame by
    frame (wall time; on-CPU time alongside)."""

    from gh_bt.description import RobotDescription
    from gh_bt.sim import DepthRenderer, World
    from gh_bt.sim.render_kernel import AVAILABLE

    mod = benchmark_module("bench_render")
    world = World()
    camera = RobotDescription.load("thesis").camera
    fast = DepthRenderer(world, camera)
    ref = DepthRenderer(world, camera, kernel=False)
    if mod is not None and hasattr(mod, "poses"):
        items = mod.poses(world, frames, 1)
    else:
        from gh_bt.sim import Pose2D

        rng = np.random.default_rng(1)
        items = [Pose2D(float(rng.uniform(-2, 8)), float(rng.uniform(-0.3, 0.3))) for _ in range(frames)]  # fmt: skip
    conds = ("night", "day")
    rng = np.random.default_rng(1)
    for i, p in enumerate(items[:3]):  # warm: the first call loads the compiled loops
        fast.render(p, conds[i % 2], rng)
        ref.render(p, conds[i % 2], rng)
    wall: dict[str, list[float]] = {"fast": [], "ref": [], "pass": []}
    cpu: dict[str, list[float]] = {"fast": [], "ref": [], "pass": []}
    for i, p in enumerate(items):
        cond = conds[i % 2]
        depth = None
        for name in ("fast", "ref", "pass"):
            c0, t0 = time.thread_time(), time.perf_counter()
            if name == "pass":
                _frame_pass(depth)
            else:
                depth = (fast if name == "fast" else ref).render(p, cond, rng)
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.thread_time() - c0)
    med = {k: statistics.median(v) for k, v in wall.items()}
    cmed = {k: statistics.median(v) for k, v in cpu.items()}
    label = "compiled loops" if AVAILABLE else "numpy (numba not installed)"
    a = _entry(
        f"render 848x480, noise + dropouts ({label})", med["fast"], "numpy renderer", med["ref"]
    )
    b = _entry("render / one full-frame pass", med["fast"], "np.multiply(frame, 0.001, float32)", med["pass"])  # fmt: skip
    a["ratio_cpu"] = round(cmed["fast"] / cmed["ref"], 3)
    b["ratio_cpu"] = round(cmed["fast"] / cmed["pass"], 3)
    b["target_ratio_max"] = 10.0
    for e in (a, b):
        e["frames"] = len(items)
        e["kernel"] = AVAILABLE
    r = _entry("numpy renderer / one full-frame pass", med["ref"], "np.multiply(frame, 0.001, float32)", med["pass"])  # fmt: skip
    r["ratio_cpu"] = round(cmed["ref"] / cmed["pass"], 3)
    r["frames"] = len(items)
    return [a, b, r]


_LOAD_PROBE = """
import json, time
from gh_bt.sim import render_kernel
t0 = time.perf_counter()
if render_kernel.AVAILABLE:
    render_kernel.loops()  # imports numba
t1 = time.perf_counter()
from gh_bt.description import RobotDescription
from gh_bt.sim import DepthRenderer, Pose2D, World
r = DepthRenderer(World(), RobotDescription.load("thesis").camera)
p = Pose2D(-1.5, 0.02, 0.0)
times = []
for _ in range(3):
    t = time.perf_counter()
    r.render(p, "day")
    times.append(time.perf_counter() - t)
print(json.dumps({"available": render_kernel.AVAILABLE, "import_s": t1 - t0,
                  "first_s": times[0], "steady_s": min(times[1:])}))
"""


def bench_render_load() -> dict[str, Any]:
    """The compiled loops' load time in a fresh process on a warm cache: numba's import plus
    the first render's extra time over a later one (a probe process runs twice; the first
    fills numba's cache if it is cold, the second is timed)."""

    import json
    import subprocess
    import sys

    out: dict[str, Any] = {}
    for _ in range(2):
        proc = subprocess.run(
            [sys.executable, "-c", _LOAD_PROBE], capture_output=True, text=True, check=True
        )
        out = json.loads(proc.stdout.strip().splitlines()[-1])
    load = out["import_s"] + max(out["first_s"] - out["steady_s"], 0.0)
    e = _entry("render compiled loops: load time (warm cache)", load, None, None)
    e["kernel"] = out["available"]
    e["import_ms"] = round(out["import_s"] * 1e3, 1)  # numba's import
    e["load_average"] = (
        [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    )
    e["first_call_extra_ms"] = round(max(out["first_s"] - out["steady_s"], 0.0) * 1e3, 1)
    e["target_max_ms"] = 2000.0
    return e


def _load(path: str) -> Any:
    from gh_bt.trees import load_mission

    if not Path(path).is_file():
        raise ConfigError("mission file not found", Location(path), field="--mission")
    return load_mission(path)


def benchmark_module(name: str) -> Any | None:
    """A script of the project's ``benchmarks/`` directory loaded as a module, or None.

    Looked for next to the installed package (a source checkout) and in the working directory.
    """

    import importlib.util

    import gh_bt

    for root in (Path(gh_bt.__file__).resolve().parents[1], Path.cwd()):
        path = root / "benchmarks" / f"{name}.py"
        if path.is_file():
            spec = importlib.util.spec_from_file_location(f"_gh_bt_bench_{name}", path)
            if spec is None or spec.loader is None:
                continue
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
    return None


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


def _sim_robot(mission: Any, condition: str, seed: int) -> Any:
    from gh_bt.evaluation.runner import arrival_pose, make_robot

    standoff = mission.params.edge_distance_m
    return make_robot(mission, condition, seed, lambda w: arrival_pose(w, standoff, 0.05, 1.0))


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


def bench_realtime(mission_path: str, kernel: bool = True) -> dict[str, Any]:
    """Real-time factor of a full mission in the simulator with perception; ``kernel`` False:
    with the numpy renderer (the same frames, see :mod:`gh_bt.sim.render_kernel`)."""

    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import run_mission
    from gh_bt.sim import DepthRenderer

    mission = _load(mission_path)
    robot = _sim_robot(mission, "night", 2)
    if not kernel:  # the robot builds its renderer on the first frame: give it the numpy one
        robot._renderer = DepthRenderer(robot.world, robot.true_camera, kernel=False)
    try:
        s = run_mission(mission, robot, observers=RunTruth.of(robot))
    finally:
        robot.close()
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
        **({"target_min": 50.0} if kernel else {}),
    }


def _timed_run(mission: Any, recorder: Any) -> tuple[Any, list[float]]:
    """One simulated run of ``mission`` (the real-time factor's robot) with ``recorder`` (or
    none): the summary and every executive step's wall time (s)."""

    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import Executive
    from gh_bt.perception.rail_perception import RailPerception
    from gh_bt.recording.recorder import Recorder, TimedPerception

    robot = _sim_robot(mission, "night", 2)
    try:
        rec = None
        if recorder is not None:
            rec = Recorder(recorder(), true_pose=lambda: robot.truth.pose)
        ex = Executive(
            mission,
            robot,
            observers=[*RunTruth.of(robot), *([rec] if rec else [])],
            perception=(
                TimedPerception(RailPerception(robot.camera, geometry=mission.layout.rail_geometry))
                if rec
                else None
            ),
        )
        steps: list[float] = []
        step = ex.step

        def timed_step() -> Any:
            t = time.perf_counter()
            status = step()
            steps.append(time.perf_counter() - t)
            return status

        ex.step = timed_step  # type: ignore[method-assign]
        summary = ex.run()
        if rec is not None:
            rec.close()
            summary.recorder_tick_s = statistics.median(rec.tick_times)  # type: ignore[attr-defined]
            summary.writer_cpu_s = rec.writer_cpu_s  # type: ignore[attr-defined]
    finally:
        robot.close()
    return summary, steps


def bench_recording(mission_path: str) -> list[dict[str, Any]]:
    """The cost of ``--record`` and of ``--foxglove`` with no client, in the same run: the
    executive step and the real-time factor of the same simulated mission without either,
    with a recording (overlay on) and with the live server; the recorder's own time on the tick
    (median; its budget is 0.2 ms); and the recording's size per minute of robot time."""

    import tempfile

    from gh_bt.recording.live import FoxgloveServer
    from gh_bt.recording.mcap_file import McapFile

    mission = _load(mission_path)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        plain, plain_steps = _timed_run(mission, None)
        rec, rec_steps = _timed_run(mission, lambda: [McapFile(path)])
        size_mb = path.stat().st_size / 1e6
    fox, fox_steps = _timed_run(mission, lambda: [FoxgloveServer("127.0.0.1", 0)])
    base = statistics.median(plain_steps)
    out = [
        _entry("executive step, --record", statistics.median(rec_steps), "executive step, plain", base),
        _entry("executive step, --foxglove, no client", statistics.median(fox_steps), "executive step, plain", base),
        _entry("recorder on the tick (budget 0.2 ms)", rec.recorder_tick_s, None, None),
    ]  # fmt: skip
    for label, s in (("plain", plain), ("--record", rec), ("--foxglove, no client", fox)):
        out.append(
            {
                "name": f"real-time factor, {label}",
                "status": s.status,
                "sim_time_s": round(s.sim_time_s, 2),
                "wall_time_s": round(s.wall_time_s, 2),
                "realtime_factor": round(s.speedup, 2),
                "cpu_time_s": round(s.cpu_time_s, 2),
                "corrections": s.corrections,
                **(
                    {"writer_cpu_s": round(s.writer_cpu_s, 2)} if hasattr(s, "writer_cpu_s") else {}
                ),
            }
        )
    minutes = rec.sim_time_s / 60.0
    out.append(
        {
            "name": f"recording size, mission {mission.name}",
            "file_mb": round(size_mb, 2),
            "sim_time_s": round(rec.sim_time_s, 2),
            "depth_frames": rec.corrections,
            "mb_per_min": round(size_mb / minutes, 2) if minutes > 0 else None,
        }
    )
    return out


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
    results.append(bench_realtime(rtf))
    results.append(bench_realtime(rtf, kernel=False))
    results += bench_recording(rtf)
    return {"machine": info, "results": results}
