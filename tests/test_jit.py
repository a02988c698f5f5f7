"""Compiled loops on a cold cache: one process compiles a loop, the others wait and load it;
compiling ahead takes the loops nobody else is compiling first."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from gh_bt.jit import argument_types, compile_lock

pytest.importorskip("numba")

#: the loop of the test modules below
TOTAL = """
def total(x):
    s = 0.0
    for i in range(x.size):
        s += x[i] * x[i]
    return s
"""

LOOPS = (
    """
import json, sys
from types import SimpleNamespace
from numba import njit
from gh_bt.jit import locked_first_calls
"""
    + TOTAL
    + """
loops = locked_first_calls(SimpleNamespace(total=njit(cache=True)(total)), __file__)
"""
)

CALLER = """
import json, sys, time, numpy as np
sys.path.insert(0, sys.argv[1])
import loops_module as m
dispatcher = m.loops.total._dispatcher
print("calling", flush=True)
value = m.loops.total(np.arange(4.0))
done = time.time()
again = m.loops.total(np.arange(4.0))
print(json.dumps({"value": value, "again": again, "misses": sum(dispatcher.stats.cache_misses.values()),
                  "hits": sum(dispatcher.stats.cache_hits.values()),
                  "direct": m.loops.total is dispatcher, "done": done}))
"""


def _start(folder: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder / "cache")}
    return subprocess.Popen(
        [sys.executable, "-c", CALLER, str(folder)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _result(proc: subprocess.Popen[str]) -> dict[str, object]:
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_processes_starting_together_compile_a_loop_once(tmp_path: Path) -> None:
    (tmp_path / "loops_module.py").write_text(textwrap.dedent(LOOPS))
    a, b = _start(tmp_path), _start(tmp_path)
    ra, rb = _result(a), _result(b)
    assert ra["value"] == rb["value"] == ra["again"] == 14.0
    assert ra["misses"] + rb["misses"] == 1  # one compiled, the other loaded its cache
    assert ra["hits"] + rb["hits"] == 1
    assert ra["direct"] and rb["direct"]  # after the first call, numba's dispatcher itself


def test_a_first_call_waits_while_another_process_compiles(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    module = tmp_path / "loops_module.py"
    module.write_text(textwrap.dedent(LOOPS))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))  # where the lock file is
    with compile_lock(str(module), "total"):
        proc = _start(tmp_path)
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "calling"  # numba imported: the call is next
        time.sleep(3.0)  # it would compile the loop in about a second, were it not waiting
        released = time.time()
    result = _result(proc)
    assert result["done"] >= released  # its first call ended only after the lock was released
    assert result["value"] == 14.0 and result["misses"] == 1


AHEAD = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from numba import njit
from gh_bt.jit import Ahead, compile_ahead
import loops_module as m

class Reported:  # a dispatcher that says when each of its compiles ends
    def __init__(self, name, dispatcher):
        self.name, self.dispatcher = name, dispatcher
    def compile(self, types):
        self.dispatcher.compile(types)
        misses = sum(self.dispatcher.stats.cache_misses.values())
        print(json.dumps({"loop": self.name, "done": time.time(), "compiled": misses}), flush=True)

loops = [Ahead(m.__file__, name, Reported(name, njit(cache=True)(getattr(m, name))), types)
         for name, types in (("total", "float64[::1]"), ("count", "int64[:, ::1], int64"))]
compile_ahead(loops)
print(json.dumps({"signatures": [str(s) for s in loops[1].dispatcher.dispatcher.signatures]}))
"""

COUNT = """
def count(a, v):
    n = 0
    for x in a.flat:
        n += x == v
    return n
"""


def _line(proc: subprocess.Popen[str], timeout_s: float = 120.0) -> dict[str, object]:
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    assert ready, "no line from the compiling process"
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line, proc.stderr.read() if proc.stderr else ""
    return json.loads(line)


def test_compiling_ahead_takes_the_loops_nobody_is_compiling_first(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    module = tmp_path / "loops_module.py"
    module.write_text(textwrap.dedent(LOOPS) + COUNT)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    with compile_lock(str(module), "total"):  # another process is compiling "total"
        proc = subprocess.Popen(
            [sys.executable, "-c", AHEAD, str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            first = _line(proc)  # while "total" is still locked
            assert first["loop"] == "count" and first["compiled"] == 1
            released = time.time()
        except BaseException:
            proc.kill()
            raise
    second = _line(proc)
    assert second["loop"] == "total" and float(second["done"]) >= released  # type: ignore[arg-type]
    assert _line(proc)["signatures"] == ["(Array(int64, 2, 'C', False, aligned=True), int64)"]
    assert proc.wait(timeout=60) == 0


def test_argument_types_read_numba_s_notation_with_read_only_arrays() -> None:
    from numba import types

    assert argument_types("float32[:, ::1], int64, boolean, readonly(uint8[::1])") == (
        types.Array(types.float32, 2, "C"),
        types.int64,
        types.boolean,
        types.Array(types.uint8, 1, "C", readonly=True),
    )
    assert argument_types("float64[::1, :]") == (types.Array(types.float64, 2, "F"),)
    with pytest.raises(ValueError, match="not a list of numba types"):
        argument_types("int64, 3")
    with pytest.raises(NameError):
        argument_types("open('x')")


def test_ctrl_c_during_a_first_call_is_a_ctrl_c(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from gh_bt.jit import locked_first_calls

    def interrupted(*args: object) -> None:
        raise _numba_interrupt()  # Ctrl-C while numba compiles or loads the loop

    def broken(*args: object) -> None:
        raise SystemError("something else")

    loops = locked_first_calls(
        SimpleNamespace(a=interrupted, b=broken), str(tmp_path / "loops_module.py")
    )
    with pytest.raises(KeyboardInterrupt):
        loops.a()
    with pytest.raises(SystemError, match="something else"):
        loops.b()


def _numba_interrupt() -> SystemError:
    """What numba's C dispatcher raises when Ctrl-C lands during a compiled loop's call."""

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher returned a result with an exception set") from exc
    except SystemError as err:
        return err


def test_a_ctrl_c_during_any_compiled_call_ends_the_run_as_interrupted() -> None:
    # not only a loop's first call: every later call goes straight to numba's dispatcher
    from gh_bt.executive import Executive
    from gh_bt.jit import is_interrupt
    from gh_bt.testing import FakePerception, FakeRobot
    from gh_bt.trees import load_mission

    assert is_interrupt(KeyboardInterrupt()) and is_interrupt(_numba_interrupt())
    assert not is_interrupt(SystemError("something else")) and not is_interrupt(ValueError())
    mission = load_mission(Path(__file__).resolve().parents[1] / "missions" / "thesis.yaml")
    robot = FakeRobot(mission.layout)

    class Interrupted(FakePerception):
        def measure(self, frame: object, want: object = None) -> object:
            raise _numba_interrupt()

    summary = Executive(mission, robot, perception=Interrupted(robot)).run()
    assert (summary.status, summary.reason) == ("stopped", "interrupted")
    assert {r.result for r in summary.rails} <= {"interrupted", "not reached"}  # no "failed"
    assert robot.command_v.is_zero


def test_the_cli_reads_a_ctrl_c_during_a_compiled_call_as_one(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import gh_bt.cli as cli

    def interrupted(argv: list[str]) -> int:
        raise _numba_interrupt()

    monkeypatch.setattr(cli, "_main", interrupted)
    assert cli.main(["perceive", "x.png"]) == 130
    assert capsys.readouterr().err == "gh-bt: interrupted\n"
    monkeypatch.setattr(cli, "_main", lambda argv: (_ for _ in ()).throw(SystemError("other")))
    with pytest.raises(SystemError, match="other"):
        cli.main(["perceive", "x.png"])


PROBE_LOOPS = (
    "from gh_bt.jit import Loops\n"
    + TOTAL
    + 'LOOPS = Loops(globals(), (), {"total": "float64[::1]"})\n'
)

PROBE = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import probe_loops as m
x = np.arange(5.0)
total = m.LOOPS.get().total(x)
after_loops = "scipy.linalg" in sys.modules
from numba import njit
conv = njit(lambda a, b: np.convolve(a, b))(x, np.ones(3))
dot = njit(lambda a, b: np.dot(a, b))(x, x)
print(json.dumps({"total": total, "after_loops": after_loops, "conv": conv.tolist(), "dot": dot,
                  "after_dot": "scipy.linalg" in sys.modules}))
"""


def test_loading_loops_imports_no_scipy_and_numba_s_dot_and_convolve_still_work(
    tmp_path: Path,
) -> None:
    """numba's BLAS probe (all of scipy.linalg, 0.3-0.5 s) is skipped when gh-bt's loops load;
    np.convolve in numba code still gives numpy's values and np.dot still uses BLAS."""

    (tmp_path / "probe_loops.py").write_text(PROBE_LOOPS)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run(
        [sys.executable, "-c", PROBE, str(tmp_path)], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["total"] == 30.0
    assert out["after_loops"] is False  # loading the loops imported no scipy.linalg
    assert out["conv"] == [0.0, 1.0, 3.0, 6.0, 9.0, 7.0, 4.0]  # np.convolve(arange(5), ones(3))
    assert out["dot"] == 30.0 and out["after_dot"] is True  # np.dot imports scipy's BLAS
