"""Wheel kinematics: hand-computed vectors, round trips, saturation, rail-wheel refusals."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.control.kinematics import (
    KinematicsError,
    Mecanum,
    RailWheels,
    WheelSpeeds,
    rad_s_to_rpm,
    rpm_to_rad_s,
    saturate,
)
from gh_bt.description import RobotDescription
from gh_bt.errors import GhBtError

# r = 0.1 m, lx = 0.6 m, ly = 0.4 m -> k = lx + ly = 1.0 m: easy hand arithmetic.
M = Mecanum(0.1, 0.6, 0.4)


def assert_close(values, expected):
    assert tuple(values) == pytest.approx(tuple(expected), abs=1e-12)


def test_pure_forward_turns_all_wheels_forward():
    assert_close(M.wheel_speeds(1.0, 0.0, 0.0), (10.0, 10.0, 10.0, 10.0))


def test_pure_left_strafe_follows_mecanum_pattern():
    # FL and RR run backwards, FR and RL forwards (ros2_controllers convention).
    assert_close(M.wheel_speeds(0.0, 0.5, 0.0), (-5.0, 5.0, 5.0, -5.0))


def test_pure_ccw_turn_runs_left_side_backwards():
    assert_close(M.wheel_speeds(0.0, 0.0, 0.2), (-2.0, 2.0, -2.0, 2.0))


def test_mixed_command_is_the_sum_of_its_parts():
    # vx=0.3, vy=-0.2, wz=0.1 (k=1): FL=(0.3+0.2-0.1)/0.1, FR=(0.3-0.2+0.1)/0.1, ...
    assert_close(M.wheel_speeds(0.3, -0.2, 0.1), (4.0, 2.0, 0.0, 6.0))


def test_forward_kinematics_of_hand_vector():
    assert_close(M.body_velocity(4.0, 2.0, 0.0, 6.0), (0.3, -0.2, 0.1))


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-1.5, 1.5),
    st.floats(-1.5, 1.5),
    st.floats(-1.0, 1.0),
)
def test_round_trip_body_wheels_body(vx, vy, wz):
    thesis = Mecanum.from_description(RobotDescription.load("thesis"))
    back = thesis.body_velocity(*thesis.wheel_speeds(vx, vy, wz))
    assert back == pytest.approx((vx, vy, wz), abs=1e-9)


def test_from_description_uses_outer_wheel_geometry():
    m = Mecanum.from_description(RobotDescription.load("thesis"))
    assert m.wheel_radius == pytest.approx(0.127)
    assert m.half_wheelbase == pytest.approx(0.600)
    assert m.half_track == pytest.approx(0.376)
    assert m.max_wheel_speed == pytest.approx(110 * 2 * math.pi / 60)
    # 1.45 m/s forward is 1.45 / 0.127 rad/s = 109 rpm per wheel.
    assert m.wheel_rpm(1.45, 0.0, 0.0).fl == pytest.approx(1.45 / 0.127 * 60 / (2 * math.pi))


def test_rpm_conversion_round_trip():
    assert rad_s_to_rpm(2 * math.pi) == pytest.approx(60.0)
    assert rpm_to_rad_s(rad_s_to_rpm(3.7)) == pytest.approx(3.7)
    assert M.wheel_rpm(1.0, 0.0, 0.0) == pytest.approx(tuple([10 * 60 / (2 * math.pi)] * 4))


def test_saturation_keeps_direction_and_limit():
    wheels = M.wheel_speeds(0.3, -0.2, 0.1)  # (4, 2, 0, 6)
    limited = saturate(wheels, 3.0)
    assert_close(limited, (2.0, 1.0, 0.0, 3.0))
    assert limited.peak == pytest.approx(3.0)
    vx, vy, wz = M.body_velocity(*limited)
    assert (vx, vy, wz) == pytest.approx((0.15, -0.1, 0.05))


def test_saturation_leaves_feasible_speeds_alone():
    wheels = WheelSpeeds(1.0, -2.0, 0.5, 0.0)
    assert saturate(wheels, 2.0) == wheels


def test_limited_uses_description_limit():
    m = Mecanum.from_description(RobotDescription.load("thesis"))
    wheels = m.limited(2.0, 1.0, 0.0)
    assert wheels.peak == pytest.approx(m.max_wheel_speed)
    vx, vy, _ = m.body_velocity(*wheels)
    assert vy / vx == pytest.approx(0.5)


def test_rail_wheels_drive_only_along_the_rail():
    rail = RailWheels.from_description(RobotDescription.load("thesis"))
    assert rail.wheel_radius == pytest.approx(0.0705)
    assert rail.gauge == pytest.approx(0.550)
    assert_close(rail.wheel_speeds(0.705), (10.0, 10.0, 10.0, 10.0))
    assert rail.body_velocity(10.0, 10.0, 10.0, 10.0) == pytest.approx((0.705, 0.0, 0.0))
    with pytest.raises(KinematicsError, match="only drive along the rail"):
        rail.wheel_speeds(0.2, 0.1, 0.0)
    with pytest.raises(KinematicsError, match="wz=0.3"):
        rail.wheel_speeds(0.2, 0.0, 0.3)


def test_kinematics_errors_are_clean_user_errors():
    assert issubclass(KinematicsError, GhBtError)
    with pytest.raises(KinematicsError, match="wheel_radius"):
        Mecanum(0.0, 0.5, 0.5)
    with pytest.raises(KinematicsError):
        saturate(WheelSpeeds(1, 1, 1, 1), 0.0)
