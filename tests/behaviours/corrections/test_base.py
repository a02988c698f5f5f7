"""What the three corrections share: fresh results counted under camera latency, and the image
errors referenced to the robot through the camera it believes in."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from gh_bt.behaviours.corrections.align_yaw import square_vx_offset_px
from gh_bt.description import RobotDescription
from gh_bt.testing import FakeRobot, Harness

DESC = RobotDescription.load("thesis")


def test_corrections_converge_with_camera_latency_longer_than_a_tick(params):
    # frames stamped 70 ms before they are read (more than the 50 ms tick): each must still count
    robot = FakeRobot(x=-0.9)
    robot.depth_latency_s = 0.07
    h = Harness("approach_edge: {target_m: 1.5, speed_m_s: 0.15}", robot=robot, params=params)
    trace = h.tick(1200, until="done")
    assert trace[-1] is Status.SUCCESS
    assert abs(robot.boundary_distance_m - 1.5) < 0.03
    assert len(trace) < 400  # well under 20 s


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
