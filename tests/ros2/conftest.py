"""The ROS 2 tests: a private DDS domain on the loopback interface, test frames, helpers.

Every test process claims a ROS domain id of its own (:func:`gh_bt.ros2.domain.private_domain`:
pytest-xdist workers and other checkouts never share one) and keeps discovery on 127.0.0.1
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``); the gh-bt processes the tests start inherit both.
Tests that start ROS 2 skip, with the reason, only when rclpy cannot be imported.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gh_bt.ros2.domain import private_domain

DOMAIN = private_domain()

try:
    import rclpy  # noqa: F401

    RCLPY_MISSING = ""
except ImportError as exc:  # the ros2 extra is not installed
    RCLPY_MISSING = f"rclpy cannot be imported ({exc}): pip install 'gh-bt[ros2]'"

#: mark for tests that start ROS 2
needs_rclpy = pytest.mark.skipif(bool(RCLPY_MISSING), reason=RCLPY_MISSING or "rclpy present")

REPO = Path(__file__).resolve().parents[2]
SINGLE = str(REPO / "missions" / "single_rail.yaml")

#: poses (m, m, deg from the start of rail 0) of the test frames: three lined up more or less
#: well, one turned away so far that no rail is found
POSES = ((-1.5, 0.02, 1.0), (-2.0, -0.03, -2.0), (-1.2, 0.0, 0.0), (-1.5, 0.4, 35.0))


@pytest.fixture(scope="session")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Rendered depth frames (uint16 mm), their PNGs, the camera file, and what
    ``gh-bt perceive --json`` says about each PNG."""

    from gh_bt.cli import main
    from gh_bt.description import RobotDescription
    from gh_bt.perception.image_io import write_depth_png
    from gh_bt.sim import DepthRenderer, Pose2D, World

    root = tmp_path_factory.mktemp("ros2_scene")
    camera = RobotDescription.load("thesis").camera
    camera_file = root / "camera.yaml"
    camera.save(camera_file)
    renderer = DepthRenderer(World(), camera)
    frames, pngs = [], []
    for i, (x, y, yaw) in enumerate(POSES):
        depth = renderer.render(Pose2D.from_degrees(x, y, yaw), "night", np.random.default_rng(i))
        path = root / f"frame{i}.png"
        write_depth_png(path, depth)
        frames.append(depth)
        pngs.append(str(path))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["perceive", *pngs, "--camera", str(camera_file), "--json"]) == 0
    expected = [json.loads(line) for line in out.getvalue().splitlines()]
    return {
        "camera": camera,
        "camera_file": str(camera_file),
        "frames": frames,
        "pngs": pngs,
        "expected": expected,
    }


def same_measurement(got: dict[str, Any], want: dict[str, Any]) -> None:
    """Every perceive key but the timing is the same."""

    keys = [k for k in want if k not in ("file", "latency_ms", "topic", "stamp")]
    assert {k: got[k] for k in keys} == {k: want[k] for k in keys}


def eventually(check: Callable[[], Any], timeout_s: float, what: str) -> Any:
    """``check()``'s first truthy value within ``timeout_s`` (wall), else a failure."""

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.02)
    pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}")


class GhBt:
    """A ``gh-bt`` subprocess with its output in files (shown when a test fails)."""

    def __init__(self, tmp: Path, name: str, *args: str) -> None:
        self.name = name
        self.out_path = tmp / f"{name}.out"
        self.err_path = tmp / f"{name}.err"
        self._out = self.out_path.open("w")
        self._err = self.err_path.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gh_bt", *args],
            stdout=self._out,
            stderr=self._err,
            stdin=subprocess.DEVNULL,
            cwd=REPO,
            env=os.environ.copy(),
        )

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{self.name} still running after {timeout_s:g} s:\n{self.output()}")

    def interrupt(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def stop(self) -> None:
        """End it (SIGINT, then SIGKILL) and close its files."""

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._out.close()
        self._err.close()

    def stdout(self) -> str:
        self._out.flush()
        return self.out_path.read_text()

    def output(self) -> str:
        self._out.flush()
        self._err.flush()
        return (
            f"--- {self.name} stdout\n{self.out_path.read_text()}"
            f"--- {self.name} stderr\n{self.err_path.read_text()[-4000:]}"
        )


@pytest.fixture
def gh_bt(tmp_path: Path) -> Iterator[Callable[..., GhBt]]:
    """Start ``gh-bt`` subprocesses; every one is stopped at the end of the test."""

    started: list[GhBt] = []

    def start(name: str, *args: str) -> GhBt:
        p = GhBt(tmp_path, name, *args)
        started.append(p)
        return p

    yield start
    for p in reversed(started):
        p.stop()


@pytest.fixture
def session() -> Iterator[Any]:
    """A ROS 2 context in the test process, spinning in a background thread."""

    from gh_bt.ros2.session import Session

    s = Session()
    yield s
    s.close()


class Inbox:
    """Messages of one topic, as they arrive (thread-safe)."""

    def __init__(self) -> None:
        self.messages: list[Any] = []
        self._lock = threading.Lock()

    def __call__(self, msg: Any) -> None:
        with self._lock:
            self.messages.append(msg)

    def snapshot(self) -> list[Any]:
        with self._lock:
            return list(self.messages)
