"""The safety governor as a unit: rail-end cap, staleness, e-stop, limits."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.control.braking import stopping_speed
from gh_bt.description import RobotDescription
from gh_bt.executive.governor import Governor, GovernorLimits, stale_inputs
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
DESC = RobotDescription.load("thesis")


def _snap(t=10.0, wheel=WheelSet.INNER, rng=5.0, age=0.0, on_rail=True):
    return SensorSnapshot(t, None, on_rail, t - age, rng, t - age, wheel)


# -- governor, as a unit ---------------------------------------------------------------------------
def test_governor_caps_forward_speed_so_the_robot_stops_before_the_rail_end():
    gov = Governor(DESC)
    d = gov.filter(BodyVelocity(1.2), _snap(rng=1.0), needs=frozenset({"front_range"}))
    # braking distance: command latency (GovernorLimits.latency_s) + drive lag, then decel
    cap = stopping_speed(1.0 - 0.25, DESC.limits.decel_m_s2, DESC.drive_lag_s + 0.1)
    assert d.command.vx == pytest.approx(cap) and cap < 1.2
    assert d.reasons and d.reasons[0].startswith("rail end")
    # far from the end nothing changes; backwards is never capped by the front range
    assert gov.filter(BodyVelocity(1.0), _snap(rng=15.0)).command.vx == 1.0
    assert gov.filter(BodyVelocity(-1.0), _snap(rng=0.3)).command.vx == -1.0


@settings(max_examples=200, deadline=None)
@given(rng=st.floats(0.0, 40.0), v=st.floats(0.0, 1.2))
def test_governed_speed_always_stops_within_the_front_range(rng, v):
    gov = Governor(DESC)
    out = gov.filter(BodyVelocity(v), _snap(rng=rng)).command.vx
    lag, a = DESC.drive_lag_s, DESC.limits.decel_m_s2
    assert 0.0 <= out <= v
    assert out * lag + out * out / (2 * a) <= max(0.0, rng - 0.25) + 1e-9


@pytest.mark.parametrize(
    "need,snap,reason",
    [
        ("on_rail", _snap(age=0.3), "stale on_rail"),
        ("on_rail", _snap(on_rail=None), "stale on_rail"),
        ("front_range", _snap(age=0.25), "stale front_range"),
        ("depth", _snap(), "stale depth"),
    ],
)
def test_governor_zeroes_on_a_stale_needed_sensor(need, snap, reason):
    gov = Governor(DESC)
    d = gov.filter(BodyVelocity(-0.5), snap, needs=frozenset({need}), depth_stamp=None)
    assert d.command.is_zero and d.reasons[0].startswith(reason)
    # a sensor nobody needs does not stop the robot
    assert not gov.filter(BodyVelocity(-0.5), snap, needs=frozenset()).command.is_zero


def test_governor_estop_tree_failure_invalid_commands_and_limits():
    gov = Governor(DESC)
    floor = _snap(wheel=WheelSet.OUTER)
    assert gov.filter(BodyVelocity(0.1), floor, tree_failed=True).command.is_zero
    assert gov.filter(BodyVelocity(math.nan), floor).command.is_zero
    d = gov.filter(BodyVelocity(3.0), floor)
    assert d.command.vx == pytest.approx(DESC.limits.floor_speed_m_s)
    d = gov.filter(BodyVelocity(0.0, 0.0, 5.0), floor)
    assert d.command.wz == pytest.approx(DESC.limits.yaw_rate_rad_s)
    d = gov.filter(BodyVelocity(0.2, 0.3, 0.1), _snap())  # rail wheels cannot go sideways
    assert (d.command.vy, d.command.wz) == (0.0, 0.0)
    gov.estop("button")
    d = gov.filter(BodyVelocity(0.1), floor)
    assert d.command.is_zero and d.reasons == ("e-stop: button",)
    gov.release()
    assert not gov.filter(BodyVelocity(0.1), floor).command.is_zero


def test_governor_has_no_fresh_range_no_forward_motion_on_the_rail():
    gov = Governor(DESC)
    assert gov.filter(BodyVelocity(0.5), _snap(rng=None)).command.vx == 0.0


# -- the one staleness rule ------------------------------------------------------------------------
def test_one_staleness_rule_for_the_governor_the_blackboard_and_the_audit():
    lim = GovernorLimits()
    assert lim.is_fresh("on_rail", lim.on_rail_max_age_s)  # at the limit: still fresh
    assert not lim.is_fresh("on_rail", lim.on_rail_max_age_s + 1e-12)
    snap = _snap(age=0.3)  # on-rail and range readings 0.3 s old
    stale = stale_inputs(snap, frozenset({"on_rail", "front_range", "depth"}), 9.9, 10.0, lim)
    assert [s[0] for s in stale] == ["on_rail", "front_range"]
    assert stale[0][1] == pytest.approx(0.3) and stale[0][2] == lim.on_rail_max_age_s
    # an unknown on-rail state is never usable, whatever its stamp; no depth result is infinitely old
    unknown = _snap(age=0.0, on_rail=None)
    stale = stale_inputs(unknown, frozenset({"on_rail", "depth"}), None, 10.0, lim)
    assert [s[0] for s in stale] == ["on_rail", "depth"] and math.isinf(stale[1][1])
    # the governor zeroes on the first stale sensor, with its age in the reason
    gov = Governor(DESC, lim)
    d = gov.filter(BodyVelocity(0.3, 0, 0), snap, needs=frozenset({"on_rail"}), now=10.0)
    assert d.command.is_zero and d.reasons == ("stale on_rail: 0.30 s old (limit 0.2 s)",)
