"""A Ctrl-C at a chosen place: what the tests of Ctrl-C races use.

Python runs a signal handler between two bytecodes, so a Ctrl-C's ``KeyboardInterrupt`` can
rise as any Python function returns, e.g. just after it took a lock. :class:`CtrlCAtReturn`
raises it exactly there: as the ``nth`` function called in its block (in this thread) returns.
A test that tries every ``nth`` until the block runs through without one has tried every place.
"""

from __future__ import annotations

import sys
from types import FrameType, TracebackType
from typing import Any


class CtrlCAtReturn:
    """In the ``with`` block, ``KeyboardInterrupt`` as the ``nth`` function returns.

    ``returns`` counts the returns seen (fewer than ``nth``: no Ctrl-C came). The exception
    propagates out of the block as a Ctrl-C's would."""

    def __init__(self, nth: int) -> None:
        self.nth = nth
        self.returns = 0

    def _trace(self, frame: FrameType, event: str, arg: Any) -> Any:
        if frame.f_code is CtrlCAtReturn.__exit__.__code__:
            return None  # the block's end is not a place in it
        return self._local

    def _local(self, frame: FrameType, event: str, arg: Any) -> Any:
        if event == "return":
            self.returns += 1
            if self.returns == self.nth:
                sys.settrace(None)
                raise KeyboardInterrupt
        return self._local

    def __enter__(self) -> CtrlCAtReturn:
        sys.settrace(self._trace)
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        sys.settrace(None)
