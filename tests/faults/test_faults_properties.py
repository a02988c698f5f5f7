"""Property tests (hypothesis): whatever a user or a wire hands in, the answer is a result or a
located GhBtError, never an uncaught exception; whatever the sensors say, the governor's
command is finite and zero on stale data."""

from __future__ import annotations

import math

import pytest
import serial
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gh_bt.behaviours import registry
from gh_bt.config import Section
from gh_bt.drivers import tf03_protocol as tf03
from gh_bt.drivers.proximity import SerialLineInput
from gh_bt.errors import ConfigError, DriverError, MissionError
from gh_bt.executive import stale_inputs
from gh_bt.executive.governor import Governor, GovernorLimits
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet
from gh_bt.sim.faults import KINDS, FaultPlan
from gh_bt.sim.world import World
from gh_bt.trees.loader import loads_mission
from gh_bt.yamlio import loads_yaml
from tests.faults.helpers import DESC

NAMES = sorted(registry())
PARAMS = sorted({p.name for t in registry().values() for p in t.params})
SUBTREES = ["a", "b", "c"]

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.integers(-10, 1000),
    st.booleans(),
    st.none(),
    st.sampled_from(["", "x", "left", "inner", "pid", "y", "$speed", "1.0"]),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=2),
    st.dictionaries(st.text(max_size=3), scalars, max_size=2),
)


def nodes(depth: int):
    leaf = st.one_of(
        st.sampled_from(NAMES + ["align_yw", "sequenc"]),
        st.builds(
            lambda n, ps: {n: ps},
            st.sampled_from(NAMES),
            st.one_of(
                st.none(), st.dictionaries(st.sampled_from(PARAMS + ["speed"]), values, max_size=3)
            ),
        ),
        st.builds(lambda s: {"subtree": s}, st.sampled_from(SUBTREES + ["zz"])),
        values,
    )
    if depth == 0:
        return leaf
    kids = st.lists(nodes(depth - 1), max_size=3)
    return st.one_of(
        leaf,
        st.builds(
            lambda k, n: {n: {"children": k}},
            kids,
            st.sampled_from(["sequence", "selector", "parallel"]),
        ),
        st.builds(
            lambda c, r, n: {"recovery": {"retries": n, "child": c, "recover": r}},
            nodes(depth - 1),
            nodes(depth - 1),
            st.one_of(st.integers(-1, 3), st.floats(allow_nan=True)),
        ),
        st.builds(lambda c: {"for_each_rail": {"child": c}}, nodes(depth - 1)),
        st.builds(lambda c, t: {"timeout": {"seconds": t, "child": c}}, nodes(depth - 1), scalars),
    )


GOOD_LAYOUT = {"rails": 2, "rail_pitch_m": 1.6, "rail_length_m": 10.0}
_bad_layouts = st.one_of(
    st.fixed_dictionaries(
        {
            "rails": st.one_of(st.integers(-1, 5), scalars),
            "rail_pitch_m": st.one_of(st.floats(-1, 5), scalars),
            "rail_length_m": st.one_of(st.floats(-1, 50), scalars),
        }
    ),
    values,
)
# mostly a good layout, so that the trees get checked too
layouts = st.integers(0, 9).flatmap(lambda i: st.just(GOOD_LAYOUT) if i < 8 else _bad_layouts)
missions = st.fixed_dictionaries(
    {"layout": layouts, "tree": nodes(3)},
    optional={
        "params": st.dictionaries(
            st.sampled_from(
                [
                    "speed_x_m_s",
                    "speed_y_m_s",
                    "controller",
                    "hold_s",
                    "tick_rate_hz",
                    "spead_x_m_s",
                ]
            ),
            values,
            max_size=2,
        ),
        "subtrees": st.dictionaries(
            st.sampled_from(SUBTREES),
            st.fixed_dictionaries({"tree": nodes(2)}, optional={"params": values}),
            max_size=3,
        ),
        "description": st.text(max_size=10),
    },
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(missions)
def test_any_mission_structure_loads_or_is_refused_with_a_location(doc):
    text = yaml.safe_dump(doc, allow_unicode=True)
    try:
        mission = loads_mission(text, "m.yaml")
    except MissionError as exc:
        assert exc.location is not None and exc.location.file == "m.yaml"
        assert str(exc).startswith("m.yaml")
        return
    # a mission that loads is one the executive can build: every speed is finite and > 0
    p = mission.params
    assert all(math.isfinite(v) and v > 0 for v in (p.speed_x_m_s, p.speed_y_m_s))


fault_entries = st.dictionaries(
    st.sampled_from(
        [
            "kind",
            "start_s",
            "duration_s",
            "where",
            "probability",
            "burst_s",
            "period_s",
            "restamp",
            "value",
            "offset_m",
            "delay_s",
            "wheel",
            "slip",
            "rail",
            "typo",
        ]
    ),
    st.one_of(st.sampled_from(list(KINDS) + ["anywhere", "rail", "fl", "lidar_garbag"]), scalars),
    max_size=5,
)


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.lists(st.one_of(fault_entries, values), max_size=3), values))
def test_any_faults_section_loads_or_is_refused_with_a_location(faults):
    text = yaml.safe_dump(
        {"layout": {"rails": 2, "rail_pitch_m": 1.6, "rail_length_m": 10.0}, "faults": faults}
    )
    try:
        world = World.from_section(Section(loads_yaml(text, "w.yaml"), "", "w.yaml"))
    except ConfigError as exc:
        assert exc.location is not None and exc.location.file == "w.yaml"
        assert exc.location.line is not None
        return
    plan = world.faults or FaultPlan()
    real = plan.apply_to_world(world)  # a plan that loads applies to its world
    assert real.rail_length_m > 0


@pytest.fixture(scope="module")
def line_input():
    port = serial.serial_for_url("loop://", timeout=0.01)
    t = [0.0]
    reader = SerialLineInput(port, clock=lambda: t[0])
    yield reader, t
    reader.close()


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.binary(max_size=40), max_size=6), st.booleans())
def test_proximity_line_stream_resynchronises_after_any_garbage(line_input, chunks, state):
    reader, t = line_input
    for c in chunks:
        reader.feed(c)
    t[0] += 1.0
    reader.feed(b"\n" + (b"P1" if state else b"P0") + b"\n")  # the next good line is read
    assert reader.sample() == (state, t[0])


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=12), st.floats(allow_nan=True), st.integers(0, 70000))
def test_tf03_can_frames_decode_or_are_dropped(data, stamp, over_range):
    r = tf03.reading_from_can(data, stamp, over_range_cm=max(over_range, 1))
    if len(data) < 2:
        assert r is None
    else:
        assert r.distance_m is None or 0.0 < r.distance_m < 700.0


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=12), st.sampled_from(["version", "save", "frame_rate", "output"]))
def test_tf03_replies_are_checked_or_refused_with_a_driver_error(reply, which):
    command = {
        "version": tf03.cmd_version(),
        "save": tf03.cmd_save(),
        "frame_rate": tf03.cmd_frame_rate(100),
        "output": tf03.cmd_output(True),
    }[which]
    try:
        tf03.check_reply(command, reply)
    except DriverError as exc:
        assert "TF-03" in str(exc)


odd = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1.0, 20.0),
)


@settings(max_examples=500, deadline=None)
@given(
    cmd=st.builds(BodyVelocity, odd, odd, odd),
    rng=st.one_of(st.none(), odd),
    on_rail=st.one_of(st.none(), st.booleans()),
    ages=st.tuples(
        st.floats(-1.0, 2.0), st.floats(-1.0, 2.0), st.one_of(st.none(), st.floats(-1.0, 2.0))
    ),
    wheels=st.sampled_from(WheelSet),
    needs=st.frozensets(st.sampled_from(["on_rail", "front_range", "depth"])),
)
def test_governor_output_is_finite_and_zero_on_stale_data(cmd, rng, on_rail, ages, wheels, needs):
    t = 100.0
    snap = SensorSnapshot(t, None, on_rail, t - ages[0], rng, t - ages[1], wheels)
    depth = None if ages[2] is None else t - ages[2]
    gov = Governor(DESC, rail_length_m=8.0)
    out = gov.filter(cmd, snap, needs=needs, depth_stamp=depth, now=t).command
    assert all(math.isfinite(c) for c in (out.vx, out.vy, out.wz))
    lim = DESC.limits
    assert math.hypot(out.vx, out.vy) <= max(lim.floor_speed_m_s, lim.rail_speed_m_s) + 1e-9
    if stale_inputs(snap, needs, depth, t, GovernorLimits()):
        assert out.is_zero
    if wheels is WheelSet.INNER:
        assert out.vy == 0.0 and out.wz == 0.0
        if out.vx > 0.0:  # forward on the rail only on a fresh, finite range it can stop within
            assert rng is not None and math.isfinite(rng)
            lag = DESC.drive_lag_s + GovernorLimits().latency_s
            margin = GovernorLimits().stop_margin_m
            assert out.vx * lag + out.vx**2 / (2 * lim.decel_m_s2) <= rng - margin + 1e-9
