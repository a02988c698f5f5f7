"""The hardware file and HardwareRobot on fake devices: virtual CAN drives, pty TF-03, loop:// line."""

from __future__ import annotations

import math
import textwrap
import time
import uuid

import canopen
import numpy as np
import pytest

from gh_bt.control.kinematics import KinematicsError, Mecanum, RailWheels
from gh_bt.description import RobotDescription
from gh_bt.drivers import realsense
from gh_bt.drivers.cia402 import FakeCiA402Drive
from gh_bt.drivers.fakes import FakeTF03
from gh_bt.drivers.hardware import HardwareRobot
from gh_bt.drivers.hwconfig import HardwareConfig
from gh_bt.drivers.motors import DriveUnits
from gh_bt.errors import ConfigError, DriverError
from gh_bt.messages import BodyVelocity, WheelSet
from gh_bt.robot import Robot
from tests.drivers.conftest import eventually

HW = """\
robot: thesis
can: {{interface: virtual, channel: {channel}}}
drives:
  units: 0.1rpm
  gear_ratio: 15
  outer:
    fl: {{node: 1}}
    fr: {{node: 2, invert: true}}
    rl: {{node: 3}}
    rr: {{node: 4, invert: true}}
  inner:
    fl: {{node: 5}}
    fr: {{node: 6, invert: true}}
lidar:
  port: {lidar_port}
  max_age_s: 0.1
proximity:
  backend: modem_line
  port: "loop://"
  line: cts
  active_level: high
  debounce_s: 0.01
{camera}"""


def write_hw(tmp_path, text: str):
    path = tmp_path / "hw.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def minimal(**over) -> str:
    values = {"channel": "x", "lidar_port": "/dev/null", "camera": ""}
    values.update(over)
    return HW.format(**values)


def test_example_hardware_file_loads():
    cfg = HardwareConfig.load("thesis")
    assert [w.node_id for w in cfg.drives.outer] == [1, 2, 3, 4]
    assert cfg.lidar.baud == 115200 and cfg.can.bitrate == 1_000_000
    assert cfg.proximity.backend == "modem_line" and cfg.proximity.active_high


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            ("fr: {node: 2, invert: true}", "frr: {node: 2, invert: true}"),
            r"hw.yaml:8:5: drives.outer.frr: unknown wheel 'frr' \(did you mean [fr]r\?\)",
        ),
        (
            ("fr: {node: 6, invert: true}", "fr: {node: 3}"),
            r"hw.yaml:13:\d+: drives.inner.fr.node: node id 3 is already used by outer.rl",
        ),
        (
            ("units: 0.1rpm", "units: rmp"),
            r"drives.units: expected one of .* \(did you mean rpm\?\)",
        ),
        (
            ("  max_age_s: 0.1", "  baud: 115201"),
            r"lidar.baud: the TF-03 does not support 115201 baud",
        ),
        (("  line: cts", "  line: rts"), r"proximity.line: expected one of cts, dsr, cd, ri"),
        (
            ("robot: thesis", "robot: thesis\ncamra: {}"),
            r"unknown field 'camra' \(did you mean camera\?\)",
        ),
        (
            ("fl: {node: 1}", "fl: {node: 200}"),
            r"drives.outer.fl.node: expected a whole number <= 127",
        ),
        (
            ("    rr: {node: 4, invert: true}\n", ""),
            r"drives.outer: the outer mecanum set needs all four",
        ),
    ],
)
def test_hardware_file_errors_are_located(tmp_path, edit, message):
    text = minimal().replace(*edit)
    assert text != minimal()
    with pytest.raises(ConfigError, match=message):
        HardwareConfig.load(write_hw(tmp_path, text))


def test_uart_lidar_needs_a_port(tmp_path):
    text = minimal().replace("  port: /dev/null\n", "")
    with pytest.raises(ConfigError, match="lidar.port: a UART LiDAR needs 'port'"):
        HardwareConfig.load(write_hw(tmp_path, text))


class Rig:
    """Fake drives on a virtual bus, a fake TF-03 on a pty, a robot built from a hardware file."""

    def __init__(self, tmp_path, camera: str = "") -> None:
        self.channel = f"hw-{uuid.uuid4().hex}"
        self.drive_net = canopen.Network()
        self.drive_net.NOTIFIER_CYCLE = 0.05
        self.drive_net.connect(interface="virtual", channel=self.channel)
        self.fakes = {i: FakeCiA402Drive(self.drive_net, i) for i in range(1, 7)}
        self.lidar = FakeTF03(735, 900, rate_hz=100)
        text = minimal(channel=self.channel, lidar_port=self.lidar.path, camera=camera)
        self.robot = HardwareRobot.load(write_hw(tmp_path, text))

    def close(self) -> None:
        self.robot.close()
        self.lidar.close()
        for f in self.fakes.values():
            f.close()
        self.drive_net.disconnect()


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    yield r
    r.close()


UNITS = DriveUnits("0.1rpm", gear_ratio=15)


def test_robot_reads_sensors(rig):
    robot = rig.robot
    assert isinstance(robot, Robot)
    assert eventually(lambda: robot.read().front_range_m == 7.35)
    line = robot.proximity.backend.port  # loop:// wiring: RTS drives CTS
    line.rts = False
    assert eventually(lambda: robot.read().on_rail is False)
    line.rts = True
    assert eventually(lambda: robot.read().on_rail is True)
    snap = robot.read(depth=True)
    assert snap.depth is None  # no camera in this file
    assert snap.wheel_set is WheelSet.OUTER
    assert snap.stamp - snap.front_range_stamp < 0.1
    assert snap.stamp - snap.on_rail_stamp < 0.1


def test_stale_lidar_reads_as_no_range(rig):
    robot = rig.robot
    assert eventually(lambda: robot.read().front_range_m is not None)
    rig.lidar.output_on = False
    time.sleep(0.2)
    snap = robot.read()
    assert snap.front_range_m is None
    assert snap.stamp - snap.front_range_stamp > 0.1  # the governor sees a stale sensor


def test_body_velocity_reaches_each_wheel_through_kinematics(rig):
    robot = rig.robot
    desc = RobotDescription.load("thesis")
    v = BodyVelocity(0.4, -0.15, math.radians(8.0))
    robot.command(v)
    wheels = Mecanum.from_description(desc).wheel_speeds(v.vx, v.vy, v.wz)
    want = {
        1: UNITS.to_drive(wheels.fl),
        2: UNITS.to_drive(-wheels.fr),
        3: UNITS.to_drive(wheels.rl),
        4: UNITS.to_drive(-wheels.rr),
    }
    assert eventually(lambda: {i: rig.fakes[i].target for i in want} == want)
    assert rig.fakes[5].target == 0 and rig.fakes[6].target == 0

    robot.set_wheel_set(WheelSet.INNER)
    assert robot.read().wheel_set is WheelSet.INNER
    assert eventually(lambda: all(rig.fakes[i].target == 0 for i in want))
    robot.command(BodyVelocity(0.8))
    w = RailWheels.from_description(desc).wheel_speeds(0.8).fl
    assert eventually(
        lambda: (
            (rig.fakes[5].target, rig.fakes[6].target) == (UNITS.to_drive(w), UNITS.to_drive(-w))
        )
    )

    with pytest.raises(KinematicsError):
        robot.command(BodyVelocity(0.2, 0.1, 0.0))  # no sideways motion on the rail
    assert eventually(lambda: all(f.target == 0 for f in rig.fakes.values()))


def test_fast_command_is_scaled_to_the_wheel_limit(rig):
    robot = rig.robot
    robot.command(BodyVelocity(5.0, 0.0, 0.0))  # far above 110 rpm
    limit = UNITS.to_drive(RobotDescription.load("thesis").outer.max_wheel_speed_rad_s)
    assert eventually(lambda: rig.fakes[1].target == limit)


def test_watchdog_stops_robot_when_executive_goes_silent(rig):
    rig.robot.command(BodyVelocity(0.3))
    assert eventually(lambda: rig.fakes[1].target != 0)
    time.sleep(0.45)
    assert all(f.target == 0 for f in rig.fakes.values())


def test_drive_fault_raises_on_next_command(rig):
    rig.robot.command(BodyVelocity(0.3))
    rig.fakes[4].fault(0x7500)
    assert eventually(lambda: rig.robot.drives.faults)
    with pytest.raises(DriverError, match=r"node 4 \(rr\) emergency 0x7500"):
        rig.robot.command(BodyVelocity(0.3))
    assert eventually(lambda: all(f.target == 0 for f in rig.fakes.values()))
    rig.robot.stop()  # never raises, even with a fault


def test_missing_drive_fails_cleanly_and_releases_devices(tmp_path):
    channel = f"hw-{uuid.uuid4().hex}"
    lidar = FakeTF03(500)
    try:
        text = minimal(channel=channel, lidar_port=lidar.path)
        with pytest.raises(DriverError, match="not answering SDO"):
            HardwareRobot.load(write_hw(tmp_path, text))
    finally:
        lidar.close()


@pytest.mark.skipif(not realsense.available()[0], reason="pyrealsense2 cannot be imported")
def test_camera_recording_gives_depth_frames(tmp_path):
    desc = RobotDescription.load("thesis")
    images = [np.full((480, 848), 1500 + i, np.uint16) for i in range(3)]
    bag = tmp_path / "rec.db3"
    realsense.record_synthetic(bag, images, desc.camera)
    # played as fast as it is read: no frame dropped, so the first read is the first frame
    r = Rig(tmp_path, camera=f"camera: {{recording: {bag}, real_time: false}}\n")
    try:
        frame = r.robot.read(depth=True).depth
        assert frame is not None and int(frame.depth[0, 0]) == 1500
        assert frame.camera is r.robot.camera
        assert r.robot.camera.intrinsics == desc.camera.intrinsics
        assert r.robot.camera.mount == desc.camera.mount
        assert r.robot.read(depth=False).depth is None
    finally:
        r.close()


def test_lidar_and_io_module_sharing_the_drive_bus(tmp_path):
    import can

    from gh_bt.drivers.fakes import FakeTF03Can

    channel = f"hw-{uuid.uuid4().hex}"
    drive_net = canopen.Network()
    drive_net.NOTIFIER_CYCLE = 0.05
    drive_net.connect(interface="virtual", channel=channel)
    fakes = [FakeCiA402Drive(drive_net, i) for i in range(1, 6)]
    sensor_bus = can.Bus(interface="virtual", channel=channel)
    lidar = FakeTF03Can(sensor_bus, 1234, 800, rate_hz=100)
    text = f"""\
robot: thesis
can: {{interface: virtual, channel: {channel}}}
drives:
  outer: {{fl: {{node: 1}}, fr: {{node: 2}}, rl: {{node: 3}}, rr: {{node: 4}}}}
  inner: {{fl: {{node: 5}}}}
lidar: {{interface: can}}
proximity: {{backend: can_io, can_id: 0x18A, bit: 3, active_level: low, debounce_s: 0.01}}
"""
    robot = HardwareRobot.load(write_hw(tmp_path, text))
    try:
        assert eventually(lambda: robot.read().front_range_m == 12.34)
        for _ in range(5):
            sensor_bus.send(can.Message(arbitration_id=0x18A, is_extended_id=False, data=[0xF7]))
            time.sleep(0.01)
        assert eventually(lambda: robot.read().on_rail is True)  # bit 3 low: steel
        sensor_bus.send(can.Message(arbitration_id=0x18A, is_extended_id=False, data=[0x08]))
        assert eventually(lambda: robot.read().on_rail is False)
        robot.command(BodyVelocity(0.2))
        assert eventually(lambda: fakes[0].target != 0)
    finally:
        robot.close()
        lidar.close()
        sensor_bus.shutdown()
        for f in fakes:
            f.close()
        drive_net.disconnect()
