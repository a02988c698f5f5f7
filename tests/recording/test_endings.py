"""Every way a run ends leaves a valid recording; a disk that fails costs one warning only."""

from __future__ import annotations

import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gh_bt import topics
from gh_bt.cli import main
from tests.interrupts import CtrlCAtReturn

from .conftest import REPO, Recorded, gh_bt

MAGIC = b"\x89MCAP0\r\n"


def _valid(path: Path) -> dict[str, int]:
    """Message counts per topic of a complete MCAP file (summary, index, closing magic)."""

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    data = path.read_bytes()
    assert data.startswith(MAGIC) and data.endswith(MAGIC)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        counts: dict[str, int] = {}
        for _, channel, _, decoded in reader.iter_decoded_messages():
            assert decoded is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    stats = {
        summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()
    }
    assert stats == counts
    return counts


def test_ctrl_c_leaves_a_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "interrupted.mcap"
    cmd = [
        sys.executable,
        "-m",
        "gh_bt",
        "run",
        "missions/thesis.yaml",
        "--record",
        str(path),
        "--json",
    ]
    proc = subprocess.Popen(
        cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while (not path.exists() or path.stat().st_size < 1_000_000) and proc.poll() is None:
            assert time.monotonic() < deadline, "the recording did not grow"
            time.sleep(0.1)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, err
    assert '"reason": "interrupted"' in out
    counts = _valid(path)
    assert counts[topics.DEPTH_IMAGE] >= 1 and counts[topics.GOVERNED_COMMAND] >= 1


class _BreaksAfter:
    """Perception that raises on its fifth frame."""

    def __init__(self, camera: object) -> None:
        from gh_bt.perception.rail_perception import RailPerception

        self.inner = RailPerception(camera)  # type: ignore[arg-type]
        self.frames = 0

    def measure(self, frame: object, want: object = None) -> object:
        self.frames += 1
        if self.frames == 5:
            raise RuntimeError("perception broke")
        return self.inner.measure(frame, want)  # type: ignore[arg-type]


def test_an_exception_in_the_run_leaves_a_valid_file_and_the_tick_pays_little(
    tmp_path: Path, look_mission: Path
) -> None:
    from gh_bt.executive import run_mission
    from gh_bt.recording.mcap_file import McapFile
    from gh_bt.recording.recorder import Recorder
    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.trees import load_mission

    mission = load_mission(look_mission)
    robot = build_robot(RobotOptions("sim", mission=mission))
    path = tmp_path / "broken.mcap"
    rec = Recorder([McapFile(path)], true_pose=lambda: robot.truth.pose)
    summary = run_mission(mission, robot, perception=_BreaksAfter(robot.camera), observers=[rec])
    assert summary.status == "error" and "perception broke" in summary.reason
    counts = _valid(path)
    assert counts[topics.DEPTH_IMAGE] == counts[topics.DIAGNOSTICS] == 4
    assert counts[topics.GOVERNED_COMMAND] == summary.ticks
    assert statistics.median(rec.tick_times) < 0.2e-3  # the recorder's budget on the tick
    assert rec.warnings == []


def test_an_exception_out_of_the_command_leaves_a_valid_file(
    tmp_path: Path, look_mission: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gh_bt.executive.loop as loop

    def broken_summary(*args: object, **kw: object) -> None:
        raise RuntimeError("summary broke")

    monkeypatch.setattr(loop, "summarize", broken_summary)
    path = tmp_path / "escaped.mcap"
    with pytest.raises(RuntimeError, match="summary broke"):
        main(["run", str(look_mission), "--record", str(path), "--json", "--time-limit", "1"])
    assert _valid(path)[topics.GOVERNED_COMMAND] >= 1


@pytest.mark.parametrize("target", ["/dev/full", "no/such/folder/run.mcap"])
def test_a_disk_that_fails_is_one_warning_and_the_mission_goes_on(
    target: str, look_mission: Path
) -> None:
    if target == "/dev/full" and not Path(target).exists():
        pytest.skip("no /dev/full here")
    done = gh_bt("run", str(look_mission), "--record", target, "--json", "--time-limit", "6")
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1, done.stderr
    assert warnings[0].startswith("WARNING") and "the mission goes on" in warnings[0]
    assert '"status": "success"' in done.stdout


def test_recording_without_the_overlay(
    tmp_path: Path, recorded: Recorded, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "plain.mcap"
    code = main(
        ["run", str(recorded.mission), "--record", str(path), "--record-overlay", "off",
         "--json", "--time-limit", "6"]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    counts = _valid(path)
    assert topics.PERCEPTION_OVERLAY not in counts
    assert counts[topics.DEPTH_IMAGE] == recorded.summary["corrections"]
    assert path.stat().st_size < recorded.mcap.stat().st_size


class _Gate:
    """A sink that holds the writer thread at its first message until ``open`` is set, so
    that depth frames are still waiting for the writer when the Ctrl-C comes."""

    describe = "gate"

    def __init__(self) -> None:
        import threading

        self.open = threading.Event()

    def wants(self, topic: str) -> bool:
        return True

    def write(self, topic: str, log_ns: int, msg: object) -> None:
        self.open.wait(10.0)

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


class _CtrlCInsideTheHandOff:
    """A Ctrl-C inside the recorder's hand-off of the third depth frame, as the ``nth``
    function called there returns (:class:`~tests.interrupts.CtrlCAtReturn`). The gate opens
    then, and the writer goes on with the two frames before it."""

    def __init__(self, rec: object, gate: _Gate, nth: int) -> None:
        self.gate, self.nth, self.returns = gate, nth, 0
        self.inner = rec.on_tick  # type: ignore[attr-defined]
        self.frames = 0

    def __call__(self, ex: object, tick: object) -> None:
        if tick.correction is None:  # type: ignore[attr-defined]
            self.inner(ex, tick)
            return
        self.frames += 1
        if self.frames != 3:
            self.inner(ex, tick)
            return

        ctrl_c = CtrlCAtReturn(self.nth)
        try:
            with ctrl_c:
                self.inner(ex, tick)
        finally:
            self.returns = ctrl_c.returns
            self.gate.open.set()


def _interrupted_run(mission: object, path: Path, nth: int) -> tuple[object, int]:
    """A recorded run with a Ctrl-C at return ``nth`` of the third frame's hand-off: its
    summary and how many returns that hand-off had (fewer than ``nth``: no Ctrl-C came)."""

    import threading

    from gh_bt.executive import run_mission
    from gh_bt.recording.mcap_file import McapFile
    from gh_bt.recording.recorder import Recorder
    from gh_bt.robots import RobotOptions, build_robot

    robot = build_robot(RobotOptions("sim", mission=mission))  # type: ignore[arg-type]
    gate = _Gate()
    rec = Recorder([gate, McapFile(path)], true_pose=lambda: robot.truth.pose)
    rec.on_tick = hand_off = _CtrlCInsideTheHandOff(rec, gate, nth)  # type: ignore[method-assign]
    out: list[object] = []
    run = threading.Thread(
        target=lambda: out.append(run_mission(mission, robot, observers=[rec])),  # type: ignore[arg-type]
        daemon=True,
    )
    run.start()
    run.join(30.0)
    assert not run.is_alive(), f"the run hung after a Ctrl-C at return {nth} of the tick"
    (summary,) = out
    return summary, hand_off.returns


def test_ctrl_c_anywhere_in_the_recorders_tick_ends_the_run_with_a_valid_file(
    tmp_path: Path, look_mission: Path
) -> None:
    """However the Ctrl-C falls in the hand-off between the tick and the writer thread, with
    frames still waiting for the writer, the run ends "interrupted" and closing the recording
    returns (it once waited forever: the interrupted tick had taken the lock of the writer's
    backlog count and never gave it back)."""

    from gh_bt.trees import load_mission

    mission = load_mission(look_mission)
    nth = 1
    while True:
        path = tmp_path / f"ctrl_c_{nth}.mcap"
        summary, returns = _interrupted_run(mission, path, nth)
        if returns < nth:  # the hand-off returned before its nth return: all were tried
            break
        assert summary.status == "stopped" and summary.reason == "interrupted", nth  # type: ignore[attr-defined]
        _valid(path)
        nth += 1
    assert nth > 3  # the hand-off has that many places a signal can land
