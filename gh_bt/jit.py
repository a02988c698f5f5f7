"""numba's compiled loops, compiled by one process at a time.

The simulator's and perception's compiled loops are compiled with ``cache=True``: the first
call of a loop in a process either loads its machine code from numba's cache or, on a cold
cache (a fresh install, a changed source), compiles it, seconds of CPU a loop, and writes the
cache. Processes that start together on a cold cache (the workers of ``gh-bt eval --jobs N``,
a test suite's workers) would each compile the same loops at once. :func:`locked_first_calls`
wraps the loops so that each one's first call in a process holds an exclusive lock on a file of
its own in the cache's directory: the first process to call a loop compiles it and writes the
cache, the others wait for it and then load what it wrote, while different loops compile in
different processes at once. Later calls go straight to numba.

Where the directory cannot be written (numba then caches elsewhere) or there is no ``fcntl``
(Windows), the first calls take no lock and each process compiles for itself, as numba does.

A Ctrl-C that arrives while numba's C dispatcher runs a call (compiling, loading or calling a
loop) reaches the caller as a ``SystemError`` whose cause is the ``KeyboardInterrupt``:
:func:`is_interrupt` says it is still a Ctrl-C, and :func:`compiled_calls_interruptible` raises
it as the ``KeyboardInterrupt`` it is.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "LOCK_NAME",
    "cache_directory",
    "compile_lock",
    "compiled_calls_interruptible",
    "is_interrupt",
    "locked_first_calls",
]

#: the lock files' names, in the cache's directory: ``LOCK_NAME.format(module=..., loop=...)``
LOCK_NAME = "gh_bt_compile-{module}.{loop}.lock"


def is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is a Ctrl-C: a ``KeyboardInterrupt``, or the ``SystemError`` numba's
    dispatcher raises for one that arrived during a compiled loop's call (its cause)."""

    while isinstance(exc, SystemError) and exc.__cause__ is not None:
        exc = exc.__cause__
    return isinstance(exc, KeyboardInterrupt)


@contextlib.contextmanager
def compiled_calls_interruptible() -> Iterator[None]:
    """In the block, a Ctrl-C during a compiled loop's call is raised as ``KeyboardInterrupt``
    (:func:`is_interrupt`); any other ``SystemError`` propagates as it is."""

    try:
        yield
    except SystemError as exc:
        if is_interrupt(exc):
            raise KeyboardInterrupt from None
        raise


def cache_directory(source: str) -> str:
    """Where numba caches the loops of the module file ``source``: ``NUMBA_CACHE_DIR`` if set,
    else ``__pycache__`` beside the file."""

    return os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.path.dirname(os.path.abspath(source)), "__pycache__"
    )


@contextlib.contextmanager
def compile_lock(source: str, loop: str) -> Iterator[None]:
    """Hold the compile lock of loop ``loop`` of module file ``source`` (blocks while another
    process holds it; released when the block ends, or by the system if the process dies)."""

    fd = None
    if fcntl is not None:
        directory = cache_directory(source)
        try:
            os.makedirs(directory, exist_ok=True)
            module = os.path.splitext(os.path.basename(source))[0]
            name = LOCK_NAME.format(module=module, loop=loop)
            fd = os.open(os.path.join(directory, name), os.O_CREAT | os.O_RDWR, 0o666)
        except OSError:
            fd = None
    try:
        if fd is not None:
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        if fd is not None:
            os.close(fd)  # releases the lock


class _FirstCall:
    """A loop's first call in this process, under the compile lock; it then hands the loop's
    name over to numba's dispatcher."""

    __slots__ = ("_dispatcher", "_name", "_namespace", "_source")

    def __init__(self, namespace: SimpleNamespace, name: str, dispatcher: Any, source: str):
        self._namespace = namespace
        self._name = name
        self._dispatcher = dispatcher
        self._source = source

    def __call__(self, *args: Any) -> Any:
        with compile_lock(self._source, self._name), compiled_calls_interruptible():
            result = self._dispatcher(*args)
        setattr(self._namespace, self._name, self._dispatcher)
        return result


def locked_first_calls(loops: SimpleNamespace, source: str) -> SimpleNamespace:
    """``loops`` (a namespace of numba dispatchers defined in module file ``source``) with each
    loop's first call made under :func:`compile_lock`."""

    for name, dispatcher in list(vars(loops).items()):
        setattr(loops, name, _FirstCall(loops, name, dispatcher, source))
    return loops
