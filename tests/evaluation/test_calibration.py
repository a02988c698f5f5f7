"""The what-if model changes of the calibration do what they say, without the simulator."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gh_bt.camera import CameraModel
from gh_bt.description import RobotDescription
from gh_bt.evaluation.calibration import CameraChange, ModelChange, with_layout
from gh_bt.messages import DepthFrame, SensorSnapshot, WheelSet
from gh_bt.sim.world import World
from gh_bt.trees import load_mission


class _Camera:
    """A robot stand-in that captures one new depth frame per read, 0.1 s apart."""

    def __init__(self, value_mm: int = 2000):
        self.t = 0.0
        self.seq = 0
        self.condition = "night"
        self.seed = 5
        self.description = RobotDescription.load("thesis")
        self.camera = CameraModel()
        self.value = value_mm

    def read(self, depth: bool = False) -> SensorSnapshot:
        self.t += 0.1
        frame = None
        if depth:
            self.seq += 1
            img = np.full((self.camera.height, self.camera.width), self.value, np.uint16)
            img[:10] = 0
            frame = DepthFrame(img, self.camera, round(self.t, 6), self.seq)
        return SensorSnapshot(self.t, frame, None, self.t, None, self.t, WheelSet.OUTER)


def test_latency_hands_on_the_newest_frame_at_least_that_old():
    robot = CameraChange(_Camera(), 0.25, depth_noise=1.0)
    stamps = []
    for _ in range(6):
        snap = robot.read(depth=True)
        stamps.append(None if snap.depth is None else snap.depth.stamp)
    # reads at 0.1 .. 0.6 s; each hands on the newest capture at or before now - 0.25 s
    assert stamps[:3] == [None, None, None]
    assert stamps[3:] == pytest.approx([0.1, 0.2, 0.3])


def test_extra_depth_noise_scales_the_d435_model_and_keeps_invalid_pixels():
    robot = CameraChange(_Camera(2000), 0.0, depth_noise=3.0)
    frame = robot.read(depth=True).depth
    assert frame is not None
    valid = frame.depth[10:].astype(float)
    assert (frame.depth[:10] == 0).all()
    # the simulator's night sigma at 2 m is z^2 * 0.08 / (fx * 0.05); added: sqrt(3^2 - 1) of it
    sigma0 = 1000 * 2.0**2 * 0.08 / (426.0 * 0.05)
    assert valid.std() == pytest.approx(math.sqrt(8.0) * sigma0, rel=0.05)
    again = CameraChange(_Camera(2000), 0.0, 3.0).read(depth=True).depth
    assert np.array_equal(again.depth, frame.depth)  # seeded per frame: repeatable


def test_mount_error_adds_to_the_trials_as_built_error_and_needs_no_wrapper():
    from gh_bt.sim.mount import MountError

    change = ModelChange("m", mount_yaw_deg=1.0, mount_pitch_deg=-0.5)
    err = change.mount_error(MountError(yaw_deg=0.3))
    assert err.yaw_deg == pytest.approx(1.3) and err.pitch_deg == pytest.approx(-0.5)
    assert ModelChange("as built").mount_error(MountError(yaw_deg=0.3)) == MountError(yaw_deg=0.3)
    plain = SimpleNamespace(description=RobotDescription.load("thesis"))
    assert change.wrap(plain) is plain  # the simulator itself renders through the true camera


def test_a_mount_error_change_reaches_the_simulated_robot():
    from gh_bt.evaluation.runner import make_robot
    from gh_bt.sim.mount import MountError

    mission = load_mission("missions/thesis.yaml")
    change = ModelChange("m", mount_yaw_deg=1.0)
    robot = make_robot(mission, "night", 1, None, change, mount_error=MountError(yaw_deg=0.5))
    assert robot.truth.mount_error.yaw_deg == pytest.approx(1.5)
    assert robot.camera == robot.description.camera  # what perception is given
    assert robot.truth.camera.mount.yaw == pytest.approx(math.radians(1.5))


def test_drive_world_and_slip_changes():
    d = RobotDescription.load("thesis")
    changed = ModelChange("x", drive_lag_s=0.4, decel_m_s2=0.3).description(d)
    assert changed.drive_lag_s == 0.4 and changed.limits.decel_m_s2 == 0.3
    assert changed.limits.accel_m_s2 == d.limits.accel_m_s2
    w = ModelChange("x", canopy_jitter_m=0.1).world(World())
    assert w.canopy_face_jitter_m == 0.1
    import gh_bt.sim.robot as simrobot

    before = simrobot.FLOOR_SLIP
    with ModelChange("x", slip=3.0).patch():
        assert simrobot.FLOOR_SLIP.longitudinal == pytest.approx(3 * before.longitudinal)
    assert before == simrobot.FLOOR_SLIP
    # no change: the robot is not wrapped at all
    plain = SimpleNamespace(description=d)
    assert ModelChange("as built").wrap(plain) is plain


def test_with_layout_cuts_a_mission_down(tmp_path):
    path = with_layout("missions/thesis.yaml", 1, 10.0, str(tmp_path))
    m = load_mission(path)
    full = load_mission("missions/thesis.yaml")
    assert (m.layout.rails, m.layout.rail_length_m) == (1, 10.0)
    assert m.params == full.params
    assert dataclasses.replace(m.layout, rails=4, rail_length_m=20.0) == full.layout


def test_commands_take_effect_after_the_latency_but_a_stop_acts_at_once():
    from gh_bt.clock import ManualClock
    from gh_bt.evaluation.calibration import DelayedCommands
    from gh_bt.messages import BodyVelocity

    applied: list[tuple[float, float]] = []
    clock = ManualClock()
    inner = SimpleNamespace(
        clock=clock,
        command=lambda v: applied.append((clock.now(), v.vx)),
        stop=lambda: applied.append((clock.now(), 0.0)),
    )
    robot = DelayedCommands(inner, 0.2)
    robot.command(BodyVelocity(vx=0.1))
    robot.clock.sleep_until(0.05)
    robot.command(BodyVelocity(vx=0.2))
    robot.clock.sleep_until(0.3)
    assert applied == [(pytest.approx(0.2), 0.1), (pytest.approx(0.25), 0.2)]
    robot.command(BodyVelocity(vx=0.3))
    robot.stop()
    robot.clock.sleep_until(1.0)
    assert applied[-1] == (pytest.approx(0.3), 0.0)  # the stop, and the 0.3 m/s never came
    assert clock.now() == 1.0
