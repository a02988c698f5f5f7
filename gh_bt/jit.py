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

Each loop declares the types of its arguments (:func:`argument_types`), so that
:func:`compile_ahead` can compile or load a set of loops before any call: processes that run it
at once share the work, each taking the loops nobody is compiling yet and then loading the
rest, instead of all waiting in turn for the one that got to the first loop first.

Where the directory cannot be written (numba then caches elsewhere) or there is no ``fcntl``
(Windows), the first calls take no lock and each process compiles for itself, as numba does.

numba's CPU target, set up on a process's first compile or cache load, imports
``numba.np.arraymath``, which probes for BLAS by importing ``scipy.linalg.cython_blas``, and
with it all of scipy.linalg (0.3-0.5 s of CPU, a fifth of loading gh-bt's loops), only to
decide whether np.correlate and np.convolve in compiled code call BLAS's dot. gh-bt's loops call
neither, so :func:`import_numba` imports numba's array implementations without the probe where
scipy.linalg is not imported yet: np.correlate and np.convolve in numba code then take numba's
own loop (the same sums), and np.dot and np.linalg in numba code work as ever (they import
scipy.linalg when they are first compiled). A process that imports scipy.linalg anyway (filterpy
does, for the Kalman filters of a mission) gains nothing; one that only renders or measures
frames (``gh-bt ros2 sim``, ``gh-bt perceive``) starts that much sooner.

A Ctrl-C that arrives while numba's C dispatcher runs a call (compiling, loading or calling a
loop) reaches the caller as a ``SystemError`` whose cause is the ``KeyboardInterrupt``:
:func:`is_interrupt` says it is still a Ctrl-C, and :func:`compiled_calls_interruptible` raises
it as the ``KeyboardInterrupt`` it is.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from types import SimpleNamespace
from typing import Any, NamedTuple

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "LOCK_NAME",
    "Ahead",
    "Loops",
    "argument_types",
    "cache_directory",
    "compile_ahead",
    "compile_lock",
    "compiled_calls_interruptible",
    "import_numba",
    "is_interrupt",
    "locked_first_calls",
]

#: the lock files' names, in the cache's directory: ``LOCK_NAME.format(module=..., loop=...)``
LOCK_NAME = "gh_bt_compile-{module}.{loop}.lock"


_numba_lock = threading.Lock()


def import_numba() -> None:
    """Import numba and its array implementations, the latter without their BLAS probe where
    scipy.linalg is not imported yet (see the module docstring)."""

    with _numba_lock:
        import numba  # noqa: F401

        if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
            return
        try:
            import numba.np.linalg as linalg
        except ImportError:  # another numba: its own import, probe or not
            return
        probe = getattr(linalg, "ensure_blas", None)
        if probe is None:
            return

        def no_probe() -> None:
            raise ImportError("BLAS probe skipped by gh-bt")

        # numba.np.arraymath calls the ensure_blas it imports once, at its own import
        linalg.ensure_blas = no_probe
        try:
            import numba.np.arraymath as arraymath
        finally:
            linalg.ensure_blas = probe
        if getattr(arraymath, "ensure_blas", None) is no_probe:
            arraymath.ensure_blas = probe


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
def compile_lock(source: str, loop: str, wait: bool = True) -> Iterator[bool]:
    """Hold the compile lock of loop ``loop`` of module file ``source`` (blocks while another
    process holds it; released when the block ends, or by the system if the process dies).

    With ``wait=False`` a lock that another process holds is not waited for: the block gets
    False and runs without it. Otherwise (and where there is no lock to take) it gets True."""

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
        held = True
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                held = False
        yield held
    finally:
        if fd is not None:
            os.close(fd)  # releases the lock


def argument_types(text: str) -> tuple[Any, ...]:
    """The numba types of a loop's arguments from their declaration ``text``, written as in
    numba's signatures: ``"float32[:, ::1], int64, boolean"`` (a 2-D C-contiguous float32
    array, an integer, a flag), with ``readonly(uint8[::1])`` for an array that is not
    writeable (numba compiles a separate loop for those)."""

    from numba.core import types

    names = dict(vars(types))
    names["readonly"] = lambda array: array.copy(readonly=True)
    value = eval(f"({text},)", {"__builtins__": {}}, names)  # noqa: S307 - our own declarations
    if not all(isinstance(v, types.Type) for v in value):
        raise ValueError(f"not a list of numba types: {text!r}")
    return tuple(value)


class Ahead(NamedTuple):
    """One loop for :func:`compile_ahead`: its module file, its name, its numba dispatcher and
    the declaration of its argument types (:func:`argument_types`)."""

    source: str
    name: str
    dispatcher: Any
    arguments: str


def compile_ahead(loops: Iterable[Ahead]) -> None:
    """Compile, or load from numba's cache, each loop of ``loops`` for its declared argument
    types, each under its compile lock. The loops another process is compiling are left for a
    second pass, by when that process has cached them; so processes that start together on a
    cold cache compile different loops at once. A later call with the declared types runs at
    once; a call with other types compiles those, as it would without this."""

    later = []
    for loop in loops:
        with compile_lock(loop.source, loop.name, wait=False) as held:
            if held:
                loop.dispatcher.compile(argument_types(loop.arguments))
            else:
                later.append(loop)
    for loop in later:
        with compile_lock(loop.source, loop.name):
            loop.dispatcher.compile(argument_types(loop.arguments))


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


class Loops:
    """The compiled loops of one module, compiled or loaded on first use (numba is imported
    then), each loop's first call in a process under its compile lock
    (:func:`locked_first_calls`).

    Args:
        namespace: the module's globals (the loops find their compiled helpers there).
        helpers: names of functions inlined into the loops.
        loops: the loops' names, each with the declaration of its argument types (as
            :func:`argument_types` reads it): what the callers pass.
        sums: names of functions the loops call (not inlined) that only sum: compiled with
            floating-point reassociation allowed (LLVM's ``reassoc``, nothing else of
            ``fastmath``), so that their sums vectorise. Their order of summation then differs
            from a plain loop's, by rounding (as numpy's own differs, by BLAS and pairwise
            summation).
    """

    def __init__(
        self,
        namespace: dict[str, Any],
        helpers: tuple[str, ...],
        loops: dict[str, str],
        sums: tuple[str, ...] = (),
    ):
        self._ns = namespace
        self._helpers = helpers
        self._loops = loops
        self._sums = sums
        self._compiled: SimpleNamespace | None = None
        self._dispatchers: dict[str, Any] = {}

    @property
    def names(self) -> list[str]:
        """The loops' names."""

        return list(self._loops)

    def get(self) -> SimpleNamespace:
        """The compiled loops as a namespace of the loops' names."""

        if self._compiled is None:
            import_numba()
            from numba import njit

            g = self._ns
            for name in self._sums:
                g[name] = njit(cache=True, fastmath={"reassoc"}, error_model="numpy")(g[name])
            for name in self._helpers:
                g[name] = njit(cache=True, inline="always", error_model="numpy")(g[name])
            jit: Callable[[Any], Any] = njit(cache=True, nogil=True, error_model="numpy")
            self._dispatchers = {name: jit(g[name]) for name in self._loops}
            self._compiled = locked_first_calls(SimpleNamespace(**self._dispatchers), g["__file__"])
        return self._compiled

    def ahead(self) -> Iterator[Ahead]:
        """The loops for :func:`compile_ahead`."""

        self.get()
        for name, arguments in self._loops.items():
            yield Ahead(self._ns["__file__"], name, self._dispatchers[name], arguments)
