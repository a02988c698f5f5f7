""":class:`gh_bt.ros2.robot.Ros2Robot` in the test process: sensor ages from header stamps, a
silent topic that the governor then finds stale, the wheel set after a zero Twist, and a zero
Twist delivered when it closes."""

from __future__ import annotations

import math
import threading
import time

from tests.ros2.conftest import Inbox, eventually, needs_rclpy

pytestmark = needs_rclpy


def test_ages_come_from_stamps_and_a_silent_topic_is_stale(session):
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import CameraInfo, Range
    from std_msgs.msg import Bool, String

    from gh_bt.description import RobotDescription
    from gh_bt.executive import Governor
    from gh_bt.messages import BodyVelocity, WheelSet
    from gh_bt.ros2.robot import Ros2Robot
    from gh_bt.ros2.session import COMMAND_QOS, SENSOR_QOS, Session, stamp_msg
    from gh_bt.ros2.wire import camera_info_msg, range_msg

    description = RobotDescription.load("thesis")
    drivers = session.node("test_drivers")
    on_rail = drivers.create_publisher(Bool, "/on_rail", SENSOR_QOS)
    front = drivers.create_publisher(Range, "/front_range", SENSOR_QOS)
    info = drivers.create_publisher(CameraInfo, "/camera_info", SENSOR_QOS)
    twists, wheels = Inbox(), Inbox()
    drivers.create_subscription(Twist, "/velocity_command", twists, COMMAND_QOS)
    drivers.create_subscription(String, "/wheel_set", wheels, COMMAND_QOS)
    session.spin_in_background()
    feeding = {"range": True, "run": True}

    def feed() -> None:
        clock = drivers.get_clock()
        while feeding["run"]:
            now = clock.now().nanoseconds * 1e-9
            on_rail.publish(Bool(data=True))
            if feeding["range"]:  # a reading taken 50 ms before it is sent
                front.publish(range_msg(3.0, stamp_msg(now - 0.05), "base_link", 0.1, 180.0, 0.01))
            info.publish(camera_info_msg(description.camera, stamp_msg(now), "camera"))
            time.sleep(0.02)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    robot = Ros2Robot(Session(), description, startup_timeout_s=30)
    try:
        assert not robot.clock.sim_time
        snap = robot.read()
        assert snap.on_rail is True and snap.front_range_m == 3.0
        assert 0.045 <= robot.clock.now() - snap.front_range_stamp < 0.2
        assert robot.camera.intrinsics == description.camera.intrinsics
        governor = Governor(description)
        needs = frozenset({"front_range"})
        go = governor.filter(BodyVelocity(0.2), snap, needs=needs, now=robot.clock.now())
        assert not go.command.is_zero
        feeding["range"] = False  # the LiDAR goes silent
        time.sleep(0.4)
        snap = robot.read()
        stop = governor.filter(BodyVelocity(0.2), snap, needs=needs, now=robot.clock.now())
        assert stop.command.is_zero and stop.reasons[0].startswith("stale front_range")
        robot.command(BodyVelocity(0.1))
        robot.set_wheel_set(WheelSet.INNER)
        assert robot.read().wheel_set is WheelSet.INNER
        eventually(lambda: [m.data for m in wheels.snapshot()] == ["inner"], 10, "the wheel set")
        assert math.isclose(twists.snapshot()[0].linear.x, 0.1)
        assert twists.snapshot()[-1].linear.x == 0.0  # stopped before the change
    finally:
        robot.close()
        feeding["run"] = False
        feeder.join(timeout=5)
    assert twists.snapshot()[-1].linear.x == 0.0
