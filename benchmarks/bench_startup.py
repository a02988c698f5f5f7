"""Start-up time of the quick commands, as ratios to importing gh-bt's two base libraries.

::

    python benchmarks/bench_startup.py [--runs N]

Runs ``python -c "import yaml, py_trees"``, ``gh-bt --help`` and ``gh-bt validate
missions/thesis.yaml`` N times each, interleaved (so a busy machine slows all three alike), and
prints the median wall time and the median CPU time (user + system, of the child process) of
each, and the ratios. On a busy machine the CPU times are the steadier figure. Run it from the
repository's root.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["COMMANDS", "main", "measure"]

ROOT = Path(__file__).resolve().parents[1]


def _gh_bt() -> list[str]:
    """The installed ``gh-bt`` script beside this Python (no shell shim), else ``python -m``."""

    script = Path(sys.executable).parent / "gh-bt"
    return [str(script)] if script.exists() else [sys.executable, "-m", "gh_bt"]


#: name -> command line; "reference" is what the ratios divide by.
COMMANDS: dict[str, list[str]] = {
    "reference": [sys.executable, "-c", "import yaml, py_trees"],
    "help": [*_gh_bt(), "--help"],
    "validate": [*_gh_bt(), "validate", "missions/thesis.yaml"],
}


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def measure(runs: int) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) time in s of each command over ``runs`` interleaved runs."""

    wall: dict[str, list[float]] = {name: [] for name in COMMANDS}
    cpu: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(runs):
        for name, argv in COMMANDS.items():
            start, cpu0 = time.perf_counter(), _child_cpu()
            subprocess.run(argv, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
            wall[name].append(time.perf_counter() - start)
            cpu[name].append(_child_cpu() - cpu0)
    return {n: (statistics.median(wall[n]), statistics.median(cpu[n])) for n in COMMANDS}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11, help="runs of each command (default 11)")
    args = parser.parse_args(argv)
    med = measure(args.runs)
    (ref_wall, ref_cpu) = med["reference"]
    labels = {
        "reference": "import yaml, py_trees",
        "help": "gh-bt --help",
        "validate": "gh-bt validate thesis.yaml",
    }
    print(f"{'':28} {'wall':>8} {'ratio':>6}  {'CPU':>8} {'ratio':>6}")
    for name, (w, c) in med.items():
        print(f"{labels[name]:<28} {w:7.3f}s {w / ref_wall:5.2f}x  {c:7.3f}s {c / ref_cpu:5.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
