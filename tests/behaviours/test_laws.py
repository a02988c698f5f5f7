"""PidLaw's Kalman filter is fed the law's own commands between frames; align_yaw squares the
robot (not the camera) with a calibrated camera mount."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from py_trees.common import Status

from gh_bt.behaviours.base import CAMERA_INFO
from gh_bt.behaviours.corrections.align_yaw import square_vx_offset_px
from gh_bt.control.gains import load_gains
from gh_bt.control.laws import LawSpec, make_law
from gh_bt.description import RobotDescription
from gh_bt.estimation.sensitivity import vx_gain_px_per_rad
from gh_bt.messages import Correction
from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.model import MissionParams

DESC = RobotDescription.load("thesis")


def closed_loop_estimate_rms(use_command: bool, seed: int) -> float:
    """Y-correction from 0.1 m off: error px, 30 fps frames 0.1 s old, noise 2 px, 20 Hz ticks,
    first-order drive lag; RMS of (filter estimate at its stamp - true error at that stamp)."""

    gain = 426.87  # px per m at the reference row
    spec = LawSpec(Correction.Y, "pid", 0.2, 2.0, 0.1, DESC.limits.accel_m_s2, 4.0)
    law = make_law(spec, DESC, load_gains("thesis"))
    law.use_command = use_command and law.kf.command_gain is not None
    rng = np.random.default_rng(seed)
    dt_phys, tick, frame, latency = 0.005, 0.05, 1.0 / 30.0, 0.1
    t, y, v, u = 0.0, 0.1, 0.0, 0.0
    history: list[tuple[float, float]] = []
    next_tick, next_frame, errors = 0.0, 0.0, []
    law.reset(0.0)
    while t < 6.0:
        if t >= next_frame - 1e-9:
            history.append((t, gain * y))
            next_frame += frame
        if t >= next_tick - 1e-9:
            seen = [(ts, e) for ts, e in history if ts <= t - latency]
            if seen:
                ts, e = seen[-1]
                u = law.update(e + rng.normal(0.0, 2.0), ts, t)
                if law.value is not None and t > 0.5:
                    truth = next(e for s, e in history if s == law.kf.stamp)
                    errors.append(law.value - truth)
            else:
                u = law.update(None, t, t)
            next_tick += tick
        v += (u - v) * dt_phys / DESC.drive_lag_s
        y -= v * dt_phys  # moving left (+vy) brings a rail on the left (+error) nearer
        t += dt_phys
    return math.sqrt(float(np.mean(np.square(errors))))


def test_the_filter_knows_the_commands_and_tracks_the_motion_better():
    with_cmd = [closed_loop_estimate_rms(True, s) for s in range(3)]
    without = [closed_loop_estimate_rms(False, s) for s in range(3)]
    assert np.mean(with_cmd) < 0.8 * np.mean(without), (with_cmd, without)


def test_square_offset_is_zero_for_a_straight_camera_and_fx_tan_yaw_for_a_turned_one():
    cam = DESC.camera
    assert square_vx_offset_px(cam) == cam.width / 2.0 - cam.intrinsics.ppx
    turned = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, yaw=math.radians(1.0)))
    shift = square_vx_offset_px(cam) - square_vx_offset_px(turned)
    expected = cam.intrinsics.fx * math.tan(math.radians(1.0)) / math.cos(cam.mount.pitch)
    assert abs(shift - expected) < 0.05 * expected


def test_align_yaw_squares_the_robot_with_the_camera_it_believes_in(gains_file):
    params = MissionParams(controller="pid", gains=str(gains_file), yaw_tolerance_px=1.0)
    cam = DESC.camera
    turned = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, yaw=math.radians(1.0)))
    robot = FakeRobot(yaw_deg=0.0)
    h = Harness("align_yaw", robot=robot, params=params)
    # the fake perception reports VXerror of a straight camera; the robot believes in a
    # camera turned 1 deg: square means VXerror = that camera's offset, so it must turn
    h.executive.bb.set(CAMERA_INFO, turned)
    assert h.tick(600, until="done")[-1] is Status.SUCCESS
    # the fake's VXerror is -vx_gain * yaw; square for the turned camera: VXerror = its offset
    target = square_vx_offset_px(turned) - square_vx_offset_px(cam)
    expected_yaw = -target / vx_gain_px_per_rad(cam)
    assert math.degrees(expected_yaw) > 0.8
    assert abs(robot.yaw - expected_yaw) < math.radians(0.15)


def test_bang_bang_align_y_centres_the_robot_with_the_camera_it_believes_in(gains_file):
    from gh_bt.behaviours.corrections.align_y import square_cx_offset_px
    from gh_bt.estimation.sensitivity import cx_gain_px_per_m

    params = MissionParams(controller="bangbang", gains=str(gains_file), y_tolerance_px=1.0)
    cam = DESC.camera
    shifted = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, y=0.02))
    robot = FakeRobot(lateral_offset_m=0.0)
    h = Harness("align_y", robot=robot, params=params)
    h.executive.bb.set(CAMERA_INFO, shifted)
    assert h.tick(900, until="done")[-1] is Status.SUCCESS
    # the fake's CXerror (cx_gain * lateral) knows no mount, so aiming at the shifted camera's
    # centred CXerror instead of the straight one's moves the robot by the difference / gain
    target = square_cx_offset_px(shifted) - square_cx_offset_px(cam)
    expected = target / cx_gain_px_per_m(cam)
    assert expected < -0.005
    assert abs(robot.lateral_offset_m - expected) < 0.004


def test_with_a_perfectly_calibrated_turned_camera_the_corrections_see_what_an_exact_one_sees():
    # a robot on the rail (centred, square): perception through a camera truly turned 1 deg
    # and known to be (calibrated) gives other image errors, but the same errors once they
    # are referenced to the robot as align_y and align_yaw do
    from gh_bt.behaviours.corrections.align_y import square_cx_offset_px
    from gh_bt.perception import RailPerception
    from gh_bt.sim import MountError, SimRobot, World

    world = World.from_layout(1, 1.6, 12.0, "left")
    calibrated = MountError(yaw_deg=1.0).true_camera(DESC.camera)

    def referenced(camera):
        robot = SimRobot(world, DESC, seed=1, camera=camera)
        robot.place_on_rail(0, 3.0)
        robot.clock.advance(0.1)
        m = RailPerception(robot.camera).measure(robot.read(depth=True).depth)
        return (
            m.cx_error_px - square_cx_offset_px(camera),
            m.vx_error_px - square_vx_offset_px(camera),
            m.cx_error_px,
        )

    exact, turned = referenced(DESC.camera), referenced(calibrated)
    assert abs(turned[2] - exact[2]) > 4.0  # the image errors differ
    assert turned[0] == pytest.approx(exact[0], abs=0.3)
    assert turned[1] == pytest.approx(exact[1], abs=0.3)
