"""End to end on fake hardware: a recorded depth stream -> perception -> tree -> CANopen drives.

The simulator renders what the camera sees 0.15 m right of rail 0; the frames are recorded
through rs.software_device and played back by HardwareRobot's camera; the thesis mission's first
correction must then drive the fake CiA 402 drives sideways to the left (+vy), and everything
must be at zero when the run ends.
"""

from __future__ import annotations

import uuid

import canopen
import pytest

from gh_bt.drivers import realsense

pytestmark = pytest.mark.skipif(
    not realsense.available()[0],
    reason=f"pyrealsense2 cannot be imported: {realsense.available()[1]}",
)


def test_thesis_mission_drives_fake_hardware_from_a_recording(tmp_path):
    from gh_bt.description import RobotDescription
    from gh_bt.drivers.cia402 import FakeCiA402Drive
    from gh_bt.drivers.fakes import FakeTF03
    from gh_bt.drivers.hardware import HardwareRobot
    from gh_bt.executive import Executive
    from gh_bt.sim.pose import Pose2D
    from gh_bt.sim.robot import SimRobot
    from gh_bt.sim.world import World
    from gh_bt.trees import load_mission

    mission = load_mission("missions/thesis.yaml")
    desc = RobotDescription.load(mission.robot)
    lay = mission.layout
    world = World.from_layout(lay.rails, lay.rail_pitch_m, lay.rail_length_m, lay.next_rail)
    start = Pose2D(world.edge_x_m - 1.5, world.rail_centre_y(0) - 0.15, 0.0)
    sim = SimRobot(world, desc, start=start)
    frames = []
    for _ in range(24):
        sim.clock.sleep_until(sim.clock.now() + 1 / 30)
        frames.append(sim.read(depth=True).depth.depth)
    recording = tmp_path / "sim.db3"
    realsense.record_synthetic(recording, frames, desc.camera)

    channel = f"e2e-{uuid.uuid4().hex}"
    net = canopen.Network()
    net.NOTIFIER_CYCLE = 0.05
    net.connect(interface="virtual", channel=channel)
    fakes = {i: FakeCiA402Drive(net, i) for i in range(1, 9)}
    lidar = FakeTF03(1800, 1000)
    hw = tmp_path / "hw.yaml"
    hw.write_text(
        f"""robot: thesis
can: {{interface: virtual, channel: {channel}}}
drives:
  heartbeat_timeout_s: 1.5  # the fakes share this process with perception's start-up
  outer: {{fl: {{node: 1}}, fr: {{node: 2, invert: true}}, rl: {{node: 3}}, rr: {{node: 4, invert: true}}}}
  inner: {{fl: {{node: 5}}, fr: {{node: 6, invert: true}}, rl: {{node: 7}}, rr: {{node: 8, invert: true}}}}
lidar: {{port: {lidar.path}}}
proximity: {{port: "loop://", line: cd, active_level: low}}
camera: {{recording: {recording}, device_intrinsics: false, real_time: false}}
"""
    )
    robot = HardwareRobot.load(hw)
    try:
        summary = Executive(mission, robot).run(0.8)
    finally:
        robot.close()
        lidar.close()
        for f in fakes.values():
            f.close()
        net.disconnect()
    assert summary.status != "error"
    sent = {i: [v for _, v in f.targets if v] for i, f in fakes.items()}
    assert sent[1], "the mission never moved the outer wheels"
    # +vy on mecanum: fl and rr roll backwards, fr and rl forwards (fr, rr inverted on the wire)
    assert all(v < 0 for v in sent[1]) and all(v > 0 for v in sent[3])
    assert all(v < 0 for v in sent[2]) and all(v > 0 for v in sent[4])
    assert not any(sent[i] for i in (5, 6, 7, 8))  # rail wheels idle on the floor
    assert all(f.target == 0 for f in fakes.values())
