"""Start-up time of the quick commands, as ratios to importing gh-bt's two base libraries.

::

    python benchmarks/bench_startup.py [--runs N]

Runs ``python -c "import yaml, py_trees"``, ``gh-bt --help`` and ``gh-bt validate
missions/thesis.yaml`` N times each, interleaved (so a busy machine slows all three alike), and
prints the median wall time of each and the two ratios. Run it from the repository's root.
"""

from __future__ import annotations

import argparse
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


def measure(runs: int) -> dict[str, float]:
    """Median wall time (s) of each command over ``runs`` interleaved runs."""

    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(runs):
        for name, argv in COMMANDS.items():
            start = time.perf_counter()
            subprocess.run(argv, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11, help="runs of each command (default 11)")
    args = parser.parse_args(argv)
    med = measure(args.runs)
    ref = med["reference"]
    print(f"import yaml, py_trees        {ref:.3f} s")
    print(f"gh-bt --help                 {med['help']:.3f} s  ({med['help'] / ref:.2f}x)")
    print(f"gh-bt validate thesis.yaml   {med['validate']:.3f} s  ({med['validate'] / ref:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
