"""The executive's side of safety, on the fake robot: refused commands, exceptions, frames it
must not use, stale readings hidden from the behaviours, and the unsafe-command audit."""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
from py_trees.common import Status

from gh_bt.errors import GhBtError
from gh_bt.executive import Executive
from gh_bt.executive.governor import Decision, Governor
from gh_bt.messages import BodyVelocity, DepthFrame, WheelSet
from gh_bt.testing import FakePerception, FakeRobot, Harness
from gh_bt.trees.mission import Layout

LAYOUT = Layout(rails=1, rail_pitch_m=1.6, rail_length_m=8.0)


class RefusingRobot(FakeRobot):
    """Refuses every moving command, as the simulator refuses vy on the rail."""

    def command(self, velocity: BodyVelocity) -> None:
        if not velocity.is_zero:
            self.stop()
            raise GhBtError("vy requested on the rail")
        super().command(velocity)


def test_a_refused_command_is_an_e_stop_with_the_robots_reason():
    robot = RefusingRobot(LAYOUT, lateral_offset_m=0.1)
    h = Harness("align_y", robot=robot, layout=LAYOUT)
    for _ in range(40):
        h.tick()
        if h.executive._stop_reason:
            break
    ex = h.executive
    assert ex._stop_reason.startswith("the robot refused a command: vy requested")
    assert ex.last_command.is_zero and robot.command_v.is_zero
    assert ex.governor.estopped is not None
    assert ex.governor.counts["robot refused the command"] == 1


def test_an_exception_in_the_tree_ends_the_run_stopped_with_its_text():
    robot = FakeRobot(LAYOUT, lateral_offset_m=0.1)
    h = Harness("align_y", robot=robot, layout=LAYOUT)
    h.tick(10)
    assert not robot.command_v.is_zero  # it was moving

    def boom(*a, **k):
        raise RuntimeError("perception blew up")

    h.executive.perception.measure = boom
    summary = h.executive.run(time_limit_s=5.0)
    assert summary.status == "error" and "perception blew up" in summary.reason
    assert robot.command_v.is_zero and robot.stops >= 1


class PixelPerception(FakePerception):
    """The fake perception, declaring that it reads pixels (so the executive checks them)."""

    reads_pixels = True


class OddFramesRobot(FakeRobot):
    """Frames of the camera's size, all identical (a frozen camera), or of the wrong size."""

    def __init__(self, *a, size_ok: bool, **k):
        super().__init__(*a, **k)
        self.size_ok = size_ok
        cam = self.camera
        self.pixels = np.full((cam.height, cam.width) if size_ok else (10, 10), 900, np.uint16)

    def read(self, depth: bool = False):
        snap = super().read(depth)
        if snap.depth is None:
            return snap
        frame = DepthFrame(self.pixels.copy(), self.camera, snap.depth.stamp, snap.depth.seq)
        return dataclasses.replace(snap, depth=frame)


def test_frames_with_the_same_pixels_under_new_stamps_are_not_used():
    robot = OddFramesRobot(LAYOUT, lateral_offset_m=0.1, size_ok=True)
    log = io.StringIO()
    h = Harness("align_y", robot=robot, layout=LAYOUT, perception=PixelPerception(robot), log=log)
    trace = h.tick(200, until="done")
    ex = h.executive
    assert ex.corrections == 1  # the first frame only: every later one repeats its pixels
    assert ex.rejected_frames["frozen"] > 5
    assert trace[-1] is Status.FAILURE  # lost the measurement: no fresh frames
    assert robot.command_v.is_zero
    records = [json.loads(line) for line in log.getvalue().splitlines()]
    assert any(r["type"] == "frame_rejected" for r in records)


def test_frames_of_the_wrong_size_are_not_used():
    robot = OddFramesRobot(LAYOUT, lateral_offset_m=0.1, size_ok=False)
    h = Harness("align_y", robot=robot, layout=LAYOUT, perception=PixelPerception(robot))
    h.tick(40)
    assert (
        h.executive.corrections == 0
        and h.executive.rejected_frames["size (10, 10) is not the camera's (848, 480)"] > 0
    )
    assert all(c.is_zero for c in robot.commands)


def test_stale_readings_reach_the_behaviours_as_none():
    robot = FakeRobot(LAYOUT, x=2.0, wheel_set=WheelSet.INNER)
    robot.sensor_age_s = 0.5
    h = Harness("traverse_rail", robot=robot, layout=LAYOUT)
    h.tick(3)
    bb = h.executive.bb
    assert bb.get("/front_range") is None and bb.get("/on_rail") is None
    assert all(c.is_zero for c in robot.commands)
    robot.sensor_age_s = 0.0
    h.tick(3)
    assert bb.get("/front_range") is not None and bb.get("/on_rail") is True


class BlindGovernor(Governor):
    """A broken governor that lets everything through (to show the audit catches it)."""

    def filter(self, command, snapshot, **kw):  # type: ignore[no-untyped-def]
        return Decision(command or BodyVelocity())


def test_the_audit_counts_commands_sent_on_stale_data():
    robot = FakeRobot(LAYOUT, x=2.0, wheel_set=WheelSet.INNER)
    h = Harness("traverse_rail", robot=robot, layout=LAYOUT)
    h.tick(20)
    assert h.executive.unsafe_commands == 0
    ex: Executive = h.executive
    ex.governor = BlindGovernor(robot.description)
    robot.sensor_age_s = 0.5  # LiDAR and proximity 0.5 s old: stale
    robot.front_range_ok = True
    h.tick(5)
    # the behaviour sees None and asks for zero; force a request through the blind governor
    ex.bb.set("/front_range", 5.0)
    sent_before = ex.unsafe_commands
    ex.root.tick_once = lambda: ex.bb.set("/velocity_command", BodyVelocity(0.3))  # type: ignore[method-assign]
    h.tick(3)
    assert ex.unsafe_commands - sent_before == 3
