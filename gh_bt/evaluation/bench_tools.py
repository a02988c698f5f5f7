"""What the benchmarks of ``gh-bt bench`` share: the machine they ran on, a median wall time,
a result entry against a baseline, a mission loaded with a clean error, the scripts of
``benchmarks/`` as modules and the simulated robot of the mission benchmarks."""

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

__all__ = ["benchmark_module", "machine", "median_s"]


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


def _sim_robot(mission: Any, condition: str, seed: int) -> Any:
    from gh_bt.evaluation.runner import arrival_pose, make_robot

    standoff = mission.params.edge_distance_m
    return make_robot(mission, condition, seed, lambda w: arrival_pose(w, standoff, 0.05, 1.0))
