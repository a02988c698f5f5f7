"""Test-wide settings.

OpenBLAS's threads make the small matrix products of perception and the filters about ten times
slower on this project's 2-core machines (see gh_bt/cli.py); tests run single-threaded like the
CLI does. Set before any test module imports numpy.

The compiled loops of the simulator (gh_bt/sim/render_kernel.py) and of perception
(gh_bt/perception/*_kernel.py) are compiled once into numba's cache, which a fresh clone does
not have: some 90 s of CPU. A process's first call of a loop waits while another process
compiles that loop (gh_bt/jit.py), then loads it from the cache. So, when the cache is cold,
the first pytest process starts two processes that compile them all in the background
(``gh_bt.jit.compile_ahead``, one from each end of the list, so that they share the work) while
the workers collect. The workers do not wait for them: the tests that need no loop run
meanwhile, and a test that needs a loop nobody has compiled yet compiles it itself.
"""

from __future__ import annotations

import importlib
import os
import signal
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Tests send Ctrl-C (SIGINT) to the gh-bt processes they start. A suite started in the
# background of a non-interactive shell (`nohup pytest &`) inherits SIGINT ignored, and so would
# every process it starts: give this process Python's own handler back (its children then start
# with the default action).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

_WARM_ENV = "GH_BT_TEST_KERNEL_WARM"  # set by the first process: the workers start no warm-up
_WARM_UP = """\
import sys
from gh_bt.jit import compile_ahead
from gh_bt.perception import kernel
from gh_bt.sim import render_kernel
loops = [*render_kernel.ahead(), *kernel.ahead()]
compile_ahead(loops[::-1] if sys.argv[1] == "from-the-end" else loops)
"""
_warm_ups: list[subprocess.Popen[bytes]] = []


def pytest_configure(config: object) -> None:
    """In the first pytest process only: start compiling the loops (the workers inherit the
    environment variable that says it is started)."""

    if os.environ.get(_WARM_ENV) or _kernel_cache_is_warm():
        return
    os.environ[_WARM_ENV] = "1"
    root = str(Path(__file__).resolve().parents[1])
    path = os.pathsep.join(filter(None, (root, os.environ.get("PYTHONPATH"))))
    for end in ("from-the-start", "from-the-end"):
        _warm_ups.append(
            subprocess.Popen(
                [sys.executable, "-c", _WARM_UP, end],
                cwd=root,
                env={**os.environ, "PYTHONPATH": path},
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )


def kernel_loops() -> list[tuple[Path, list[str]]]:
    """Each module of compiled loops (its source) and the names of its loops."""

    # light: numba itself is imported when a loop is first asked for
    from gh_bt.perception import kernel
    from gh_bt.sim import render_kernel

    out = [(Path(render_kernel.__file__), render_kernel._LOOPS.names)]
    for name in kernel.MODULES:
        module = importlib.import_module(f"gh_bt.perception.{name}")
        out.append((Path(module.__file__), module._LOOPS.names))
    return out


def uncached_loops() -> list[str]:
    """The loops with no cache index newer than their source (numba's own test; a changed
    source is compiled again)."""

    missing = []
    for source, names in kernel_loops():
        stamp = source.stat().st_mtime
        cache = source.parent / "__pycache__"
        for name in names:
            if not any(p.stat().st_mtime >= stamp for p in cache.glob(f"{source.stem}.{name}-*.nbi")):  # fmt: skip
                missing.append(f"{source.stem}.{name}")
    return missing


def _kernel_cache_is_warm() -> bool:
    """No warm-up needed: the loops are not used (no numba, or ``GH_BT_NO_KERNEL``), or each
    has a cache index newer than its source."""

    from gh_bt.sim import render_kernel

    if not render_kernel.AVAILABLE:
        return True
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    return not uncached_loops()


def pytest_unconfigure(config: object) -> None:
    for warm_up in _warm_ups:
        if warm_up.poll() is None:
            warm_up.kill()
        warm_up.wait()
