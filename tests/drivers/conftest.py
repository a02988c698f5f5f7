"""Helpers shared by the driver tests (imported as ``from tests.drivers.conftest import ...``).

Devices, virtual buses and background threads answer asynchronously, so a test waits for a
condition instead of sleeping a fixed time.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["eventually"]


def eventually(predicate: Callable[[], object], timeout: float = 1.0) -> bool:
    """True once ``predicate()`` holds, False when it still does not after ``timeout`` s."""

    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True
