"""The simulated robot: dynamics, rail entry/exit, derailment, rail-end contact, sensors."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.description import RobotDescription
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet
from gh_bt.robot import Robot
from gh_bt.sim import CommandRefused, Pose2D, SimRobot, World
from gh_bt.sim.robot import ENTRY_TOLERANCE_M

DESC = RobotDescription.load("thesis")
WORLD = World.from_layout(2, 1.6, 6.0, "left")


def robot(y: float = 0.0, yaw_deg: float = 0.0, seed: int = 0, **kw: object) -> SimRobot:
    return SimRobot(WORLD, DESC, seed=seed, start=Pose2D(-1.0, y, math.radians(yaw_deg)), **kw)


def drive_until(
    r: SimRobot, v: BodyVelocity, cond: Callable[[SensorSnapshot], bool], limit_s: float = 30.0
) -> SensorSnapshot:
    t0 = r.clock.now()
    while r.clock.now() - t0 < limit_s:
        r.command(v)
        r.clock.sleep_until(r.clock.now() + 0.02)
        snap = r.read()
        if cond(snap):
            return snap
    raise AssertionError("condition not reached")


def hold(r: SimRobot, v: BodyVelocity, seconds: float) -> None:
    """Command ``v`` every 20 ms for ``seconds`` (as an executive loop would)."""

    end = r.clock.now() + seconds
    while r.clock.now() < end - 1e-9:
        r.command(v)
        r.clock.sleep_until(min(r.clock.now() + 0.02, end))


def settle(r: SimRobot, s: float = 1.5) -> None:
    r.stop()
    r.clock.advance(s)


def enter(r: SimRobot) -> None:
    drive_until(r, BodyVelocity(0.15), lambda s: bool(s.on_rail))
    settle(r)
    r.set_wheel_set(WheelSet.INNER)


def test_implements_the_robot_interface_on_simulated_time() -> None:
    r = robot()
    assert isinstance(r, Robot)
    assert r.clock.now() == 0.0
    hold(r, BodyVelocity(0.5), 4.0)
    assert r.clock.now() == pytest.approx(4.0)
    x = r.truth.pose.x
    # lag 0.2 s and 0.6 m/s^2: about 0.6 s to reach 0.5 m/s, then 0.5 m/s (slip a few per cent)
    assert -1.0 + 0.5 * 3.2 < x < -1.0 + 0.5 * 3.8


def test_acceleration_is_limited_and_the_drive_lags() -> None:
    r = robot()
    r.command(BodyVelocity(1.4))
    r.clock.advance(0.5)
    v = r.truth.velocity.vx
    assert 0.05 < v <= DESC.limits.accel_m_s2 * 0.5 + 1e-9
    hold(r, BodyVelocity(0.0, 0.5, 0.0), 3.0)  # sideways on the mecanum wheels
    assert r.truth.velocity.vy == pytest.approx(0.5, abs=1e-9)


def test_watchdog_stops_the_robot_when_commands_stop() -> None:
    r = robot()
    r.command(BodyVelocity(0.4))
    r.clock.advance(3.0)
    assert r.truth.velocity.is_zero


def test_good_entry_puts_the_robot_on_the_rail() -> None:
    r = robot(y=0.02, yaw_deg=1.0)
    enter(r)
    (event,) = r.truth.events
    assert event.kind == "rail_entry" and event.rail_index == 0
    assert abs(event.lateral_error_m) <= ENTRY_TOLERANCE_M
    assert r.truth.on_rail and r.read().on_rail is True
    assert r.truth.pose.y == 0.0 and r.truth.pose.yaw == 0.0
    assert r.truth.summary()["derailments"] == 0


@pytest.mark.parametrize(("y", "yaw_deg"), [(0.07, 0.0), (0.0, 5.0)])
def test_bad_entry_derails_and_is_recorded(y: float, yaw_deg: float) -> None:
    r = robot(y=y, yaw_deg=yaw_deg)
    hold(r, BodyVelocity(0.15), 10.0)
    events = r.truth.events
    assert [e.kind for e in events] == ["derailment"]
    # the lateral offset at the pipe ends: the start offset plus 0.4 m of travel at that yaw
    expected = y + 0.4 * math.tan(math.radians(yaw_deg))
    assert events[0].lateral_error_m == pytest.approx(expected, abs=0.01)
    assert math.degrees(events[0].yaw_error_rad) == pytest.approx(yaw_deg, abs=0.5)
    assert r.truth.derailed and r.truth.summary()["derailments"] == 1
    stuck = r.truth.pose
    hold(r, BodyVelocity(-0.3), 2.0)
    assert r.truth.pose == stuck


def test_rail_end_contact_is_recorded_and_stops_the_robot() -> None:
    r = robot()
    enter(r)
    hold(r, BodyVelocity(1.2), 10.0)
    kinds = [e.kind for e in r.truth.events]
    assert kinds == ["rail_entry", "rail_end_contact"]
    front = r.truth.pose.x + DESC.length_m / 2
    assert front == pytest.approx(WORLD.wall_x_m)
    assert r.truth.velocity.is_zero
    # the LiDAR sits at the very front: against the wall it is below its minimum range
    assert r.read().front_range_m is None


def test_leaving_the_rail_adds_a_small_random_yaw_and_lateral_error() -> None:
    yaws, lats = [], []
    for seed in range(12):
        r = robot(seed=seed)
        enter(r)
        drive_until(r, BodyVelocity(-0.5), lambda s: s.on_rail is False)
        (exit_event,) = [e for e in r.truth.events if e.kind == "rail_exit"]
        assert r.truth.velocity.is_zero  # the inner wheels no longer drive anything
        assert not r.truth.on_rail
        yaws.append(exit_event.yaw_error_rad)
        lats.append(exit_event.lateral_error_m)
    rms_yaw = math.degrees(math.sqrt(np.mean(np.square(yaws))))
    assert 1.0 < rms_yaw < 4.5
    assert 0.0 < math.sqrt(np.mean(np.square(lats))) < 0.04


def test_wrong_wheel_set_commands_are_refused_and_stop_the_robot() -> None:
    r = robot()
    hold(r, BodyVelocity(0.3), 1.0)
    with pytest.raises(CommandRefused, match="while moving"):
        r.set_wheel_set(WheelSet.INNER)
    assert r.wheel_set is WheelSet.OUTER
    r.clock.advance(2.0)  # the refusal stopped it
    assert r.truth.velocity.is_zero
    r.set_wheel_set(WheelSet.INNER)
    with pytest.raises(CommandRefused, match="only vx"):
        r.command(BodyVelocity(0.0, 0.2, 0.0))
    with pytest.raises(CommandRefused):
        r.command(BodyVelocity(0.1, 0.0, 0.1))
    before = r.truth.pose
    hold(r, BodyVelocity(0.5), 1.0)  # inner wheels on the floor: nothing moves
    assert r.truth.pose == before


def test_sideways_on_the_rail_is_refused_even_on_the_outer_wheels() -> None:
    r = robot()
    drive_until(r, BodyVelocity(0.15), lambda s: bool(s.on_rail))
    with pytest.raises(CommandRefused, match="on the rail"):
        r.command(BodyVelocity(0.0, 0.1, 0.0))


def test_sensors_have_their_own_sample_times() -> None:
    r = robot()
    r.clock.advance(0.137)
    snap = r.read()
    assert snap.on_rail is False
    assert snap.on_rail_stamp == pytest.approx(0.12)  # 50 Hz
    assert snap.front_range_stamp == pytest.approx(0.13)  # 100 Hz
    assert snap.depth is None and snap.wheel_set is WheelSet.OUTER


def test_depth_frames_are_late_by_at_least_one_frame_and_stamped_at_capture() -> None:
    r = robot(camera_fps=30.0)
    assert r.read(depth=True).depth is None  # nothing captured a frame period ago yet
    hold(r, BodyVelocity(0.5), 1.01)
    now = r.clock.now()
    frame = r.read(depth=True).depth
    assert frame is not None
    assert now - frame.stamp >= 1 / 30.0 - 1e-9
    assert frame.stamp == pytest.approx(frame.seq / 30.0)
    assert frame.depth.dtype == np.uint16 and frame.depth.shape == (480, 848)
    assert r.read(depth=True).depth is frame  # same capture, not rendered twice
    r.clock.advance(1 / 30.0)
    assert r.read(depth=True).depth.seq == frame.seq + 1


def script(r: SimRobot) -> tuple[object, ...]:
    hold(r, BodyVelocity(0.15, 0.01, 0.0), 2.0)
    frame = r.read(depth=True).depth
    enter(r)
    drive_until(r, BodyVelocity(0.8), lambda s: (s.front_range_m or 99.0) < 1.5)
    settle(r)
    drive_until(r, BodyVelocity(-0.8), lambda s: s.on_rail is False)
    return r.truth.pose, r.truth.events, frame.depth.tobytes(), r.read().front_range_m


def test_reading_the_sensors_or_not_leaves_the_run_as_it_is() -> None:
    """The LiDAR's beam is cast only for a sample that is read: a robot read every tick and
    one read once, with the same seed and commands, end at the same pose with the same
    readings; the reading is the TF-03 model's for the newest sample's pose."""

    from gh_bt.sim.sensors import LidarModel

    def run(read_every_tick: bool) -> tuple[object, ...]:
        r = robot(seed=3)
        for _ in range(150):  # 3 s: to the rail and on
            r.command(BodyVelocity(0.3))
            r.clock.sleep_until(r.clock.now() + 0.02)
            if read_every_tick:
                r.read()
        snap = r.read()
        return r.truth.pose, snap.front_range_m, snap.front_range_stamp, snap.on_rail

    assert run(True) == run(False)
    r = robot(seed=3)
    r.clock.advance(0.5)
    # the newest sample (t = 0.50 s) is the one read: the model at the pose of then, with
    # the noise the robot drew for it
    pose, stamp, noise = r._lidar_sample
    m = DESC.lidar.mount
    raw = LidarModel().reading(WORLD, pose, (m.x, m.y, m.z, m.yaw), noise)
    snap = r.read()
    assert snap.front_range_stamp == pytest.approx(0.5) and stamp == pytest.approx(0.5)
    assert snap.front_range_m == (None if raw >= 18000 else raw / 100.0)


def test_same_seed_same_run_bit_for_bit() -> None:
    a, b, c = script(robot(seed=5)), script(robot(seed=5)), script(robot(seed=6))
    assert a == b
    assert a[0] != c[0] and a[2] != c[2]


@settings(max_examples=20, deadline=None)
@given(
    commands=st.lists(
        st.tuples(st.floats(-1.5, 1.5), st.floats(-0.5, 0.5), st.floats(-0.6, 0.6)),
        min_size=1,
        max_size=12,
    ),
    y=st.floats(-0.05, 0.05),
)
def test_random_commands_keep_the_state_consistent(
    commands: list[tuple[float, float, float]], y: float
) -> None:
    r = robot(y=y)
    for vx, vy, wz in commands:
        try:
            hold(r, BodyVelocity(vx, vy, wz), 0.5)
        except CommandRefused:
            assert r.truth.on_rail or r.wheel_set is WheelSet.INNER
            hold(r, BodyVelocity(vx), 0.5)
        p = r.truth.pose
        assert all(math.isfinite(c) for c in (p.x, p.y, p.yaw))
        if r.truth.on_rail:
            assert p.y == WORLD.rail_centre_y(r.truth.rail_index) and p.yaw == 0.0
        front = p.x + DESC.length_m / 2
        assert front <= WORLD.wall_x_m + 1e-9
    kinds = [e.kind for e in r.truth.events]
    assert kinds.count("derailment") <= 1
