"""Test-wide settings.

OpenBLAS's threads make the small matrix products of perception and the filters about ten times
slower on this project's 2-core machines (see gh_bt/cli.py); tests run single-threaded like the
CLI does. Set before any test module imports numpy.

The simulator's compiled loops (gh_bt/sim/render_kernel.py) are compiled once into numba's
cache, which a fresh clone does not have: about 13 s of CPU. Left alone, every process that
renders before the cache is written compiles them too (both test workers and the ``gh-bt``
subprocesses of the first tests). So, when the cache is cold, the first pytest process compiles
them in the background while the workers collect, and every test process waits for that before
its first test.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Tests send Ctrl-C (SIGINT) to the gh-bt processes they start. A suite started in the
# background of a non-interactive shell (`nohup pytest &`) inherits SIGINT ignored, and so would
# every process it starts: give this process Python's own handler back (its children then start
# with the default action).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

_WARM_ENV = "GH_BT_TEST_KERNEL_WARM"  # the warm-up's done-file, for the workers
_WARM_TIMEOUT_S = 120.0
_WARM_UP = """\
import pathlib, sys
try:
    from gh_bt.description import RobotDescription
    from gh_bt.sim import DepthRenderer, Pose2D, World
    renderer = DepthRenderer(World(), RobotDescription.load("thesis").camera)
    for condition in ("night", "day"):
        renderer.render(Pose2D(-1.5, 0.02, 0.01), condition)
    renderer.render_clean(Pose2D(-1.5, 0.02, 0.01))
finally:
    pathlib.Path(sys.argv[1]).touch()  # done, or failed: nobody waits any longer
"""
_warm_up: subprocess.Popen[bytes] | None = None


def pytest_configure(config: object) -> None:
    """In the first pytest process only: start compiling the loops (the workers inherit the
    environment variable that names the file written when it is done)."""

    global _warm_up
    if os.environ.get(_WARM_ENV) or _kernel_cache_is_warm():
        return
    done = Path(tempfile.mkdtemp(prefix="gh_bt_kernel_")) / "done"
    os.environ[_WARM_ENV] = str(done)
    root = str(Path(__file__).resolve().parents[1])
    path = os.pathsep.join(filter(None, (root, os.environ.get("PYTHONPATH"))))
    _warm_up = subprocess.Popen(
        [sys.executable, "-c", _WARM_UP, str(done)],
        cwd=root,
        env={**os.environ, "PYTHONPATH": path},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _kernel_cache_is_warm() -> bool:
    """No warm-up needed: the loops are not used (no numba, or ``GH_BT_NO_KERNEL``), or each
    loop has a cache index newer than the source (numba's own test; a changed source is
    compiled again)."""

    from gh_bt.sim import render_kernel  # light: numba itself is imported at the first render

    if not render_kernel.AVAILABLE:
        return True
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    source = Path(__file__).resolve().parents[1] / "gh_bt" / "sim" / "render_kernel.py"
    stamp = source.stat().st_mtime
    cache = source.parent / "__pycache__"
    return all(
        any(p.stat().st_mtime >= stamp for p in cache.glob(f"render_kernel.{name}-*.nbi"))
        for name in ("scene_depth", "sensor_image", "pipe_hits")
    )


def pytest_collection_finish(session: object) -> None:
    """Before the first test of this process: wait for the warm-up to end."""

    done = os.environ.get(_WARM_ENV)
    deadline = time.monotonic() + _WARM_TIMEOUT_S
    while done and not Path(done).exists() and time.monotonic() < deadline:
        time.sleep(0.1)


def pytest_unconfigure(config: object) -> None:
    if _warm_up is not None:
        if _warm_up.poll() is None:
            _warm_up.kill()
        _warm_up.wait()
        shutil.rmtree(Path(os.environ[_WARM_ENV]).parent, ignore_errors=True)
