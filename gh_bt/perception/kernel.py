"""The switch and the lazy compiler of perception's compiled loops (numba).

Perception's numpy path makes some hundreds of small array operations per frame on a few
thousand pixels each: what costs is the call overhead, not the arithmetic. Its hot chains
(the ray-cylinder fit, the pixel windows, the floor points, the ground boundary, the open
search) have compiled counterparts, each one loop over its pixels that replaces a whole chain of
numpy calls. The numpy path stays as the reference; the tests check that both give the same
results (``tests/perception/test_kernel.py``).

The loops are compiled with ``cache=True``: the first call of a process loads the machine code
from numba's cache (``__pycache__`` beside the kernel modules, or ``NUMBA_CACHE_DIR``);
compiling, on a cold cache, takes some seconds once. Without numba, or with
``GH_BT_NO_KERNEL=1`` in the environment (the switch the simulator's loops read too),
:data:`AVAILABLE` is False and perception runs its numpy path. (numba's cache is keyed by each
loop's own source file: after a change to a helper another module defines, such as
:func:`solve3`, delete the cached ``*.nbi``/``*.nbc`` files of the loops that inline it.)
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from collections.abc import Iterator

from gh_bt.jit import Ahead, Loops

__all__ = ["AVAILABLE", "MODULES", "Loops", "ahead", "solve3", "use_kernel"]

#: the modules (of this package) that define compiled loops
MODULES = (
    "frame_kernel",
    "boundary_kernel",
    "windows_kernel",
    "pair_kernel",
    "fit_kernel",
    "geometry_kernel",
    "open_kernel",
)

#: numba is installed and not switched off (``GH_BT_NO_KERNEL=1``); numba itself is imported
#: only when the first compiled loop is asked for
AVAILABLE = (
    os.environ.get("GH_BT_NO_KERNEL", "") in ("", "0")
    and importlib.util.find_spec("numba") is not None
)


def use_kernel(kernel: bool | None) -> bool:
    """Whether a caller's ``kernel`` argument (None: whatever is available) runs the loops."""

    return AVAILABLE if kernel is None else bool(kernel) and AVAILABLE


def ahead() -> Iterator[Ahead]:
    """Every compiled loop of perception, for :func:`gh_bt.jit.compile_ahead`."""

    for name in MODULES:
        yield from importlib.import_module(f"{__package__}.{name}")._LOOPS.ahead()


def solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22, b0, b1, b2):  # type: ignore[no-untyped-def]
    """:func:`~.lsq.solve3` for the loops (each kernel module compiles it as a helper):
    (solved, x0, x1, x2)."""

    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    scale = abs(a00) + abs(a11) + abs(a22)
    if scale == 0.0 or abs(det) <= 1e-14 * scale**3:
        return False, 0.0, 0.0, 0.0
    x0 = (b0 * c00 + a01 * (a12 * b2 - b1 * a22) + a02 * (b1 * a21 - a11 * b2)) / det
    x1 = (a00 * (b1 * a22 - a12 * b2) + b0 * c01 + a02 * (a10 * b2 - b1 * a20)) / det
    x2 = (a00 * (a11 * b2 - b1 * a21) + a01 * (b1 * a20 - a10 * b2) + b0 * c02) / det
    return True, x0, x1, x2
