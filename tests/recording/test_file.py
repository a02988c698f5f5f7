"""A recording read back with mcap's reader and with rosbags: every channel decodes, and the
counts match the run's JSON log."""

from __future__ import annotations

import collections
import json
from pathlib import Path

import pytest

from gh_bt import topics
from gh_bt.recording.channels import CHANNELS

from .conftest import Recorded


def _read_mcap(path: Path) -> tuple[object, list[tuple[str, int, object]]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        msgs = [
            (ch.topic, m.log_time, dec)
            for _, ch, m, dec in reader.iter_decoded_messages(log_time_order=False)
        ]
        header = reader.get_header()
    return (header, summary), msgs


@pytest.fixture(scope="module")
def read(recorded: Recorded) -> tuple[object, list[tuple[str, int, object]]]:
    return _read_mcap(recorded.mcap)


def _count(log: list[dict], kind: str) -> int:
    return sum(1 for r in log if r["type"] == kind)


def test_the_file_has_the_ros2_profile_zstd_chunks_and_a_summary(read: tuple) -> None:
    (header, summary), _ = read
    assert header.profile == "ros2"
    assert summary is not None and summary.statistics.message_count > 0
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    expected = {c.topic: c.type for c in CHANNELS}
    assert all(types[t] == expected[t] for t in types)


def test_every_channel_is_there_but_what_the_run_never_did(read: tuple, recorded: Recorded) -> None:
    _, msgs = read
    present = {t for t, _, _ in msgs}
    never = {topics.TREE_GOVERNOR: "governor", topics.WHEEL_SET: "wheels"}
    absent = {topic for topic, kind in never.items() if _count(recorded.log, kind) == 0}
    assert present == {c.topic for c in CHANNELS} - absent


def test_counts_match_the_log(read: tuple, recorded: Recorded) -> None:
    _, msgs = read
    n = collections.Counter(t for t, _, _ in msgs)
    log, s = recorded.log, recorded.summary
    corrections = _count(log, "correction")
    assert corrections == s["corrections"] > 10
    for topic in (
        topics.DEPTH_IMAGE,
        topics.CAMERA_INFO,
        topics.DIAGNOSTICS,
        topics.PERCEPTION_OVERLAY,
    ):
        assert n[topic] == corrections, topic  # one depth frame per measured correction
    assert n[topics.GOVERNED_COMMAND] == s["ticks"] == _count(log, "command")  # one per tick
    requested = sum(1 for r in log if r["type"] == "command" and r["requested"] is not None)
    assert n[topics.VELOCITY_COMMAND] == requested
    assert n[topics.TF] == s["ticks"]
    assert n[topics.WHEEL_SET] == _count(log, "wheels")
    assert n[topics.TREE_EVENTS] == _count(log, "event")
    status_ticks = len({r["t"] for r in log if r["type"] == "status"})
    assert n[topics.TREE] == 1 + status_ticks  # the start, then each tick with a change
    assert n[topics.TF_STATIC] == 1
    found = [r for r in log if r["type"] == "correction"]
    assert n[topics.RAIL_POSE] == sum(1 for r in found if "lateral_offset_m" in r)
    assert n[topics.GROUND_BOUNDARY] == sum(1 for r in found if "boundary_distance_m" in r)


def test_log_times_never_go_backwards_and_follow_the_robot_clock(
    read: tuple, recorded: Recorded
) -> None:
    _, msgs = read
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    end = next(r for r in recorded.log if r["type"] == "end")
    assert times[-1] <= round((end["sim_time_s"] + 0.1) * 1e9)
    commands = [t / 1e9 for topic, t, _ in msgs if topic == topics.GOVERNED_COMMAND]
    ticks = [r["t"] for r in recorded.log if r["type"] == "command"]
    assert commands == pytest.approx(ticks, abs=1e-4)


def test_messages_carry_what_the_log_says(read: tuple, recorded: Recorded) -> None:
    _, msgs = read
    found = [r for r in recorded.log if r["type"] == "correction"]
    diags = [m for t, _, m in msgs if t == topics.DIAGNOSTICS]
    for rec, diag in zip(found, diags, strict=True):
        perception, tree = diag.status
        values = {kv.key: json.loads(kv.value) for kv in perception.values}
        assert perception.name == topics.PERCEPTION_STATUS and tree.name == topics.TREE_STATUS
        assert values["rail_found"] == rec["rail_found"]
        for key in ("lateral_offset_m", "boundary_distance_m"):
            if key in rec:
                assert values[key] == pytest.approx(rec[key], abs=1e-4)
        assert {kv.key: kv.value for kv in tree.values}["correction"] == rec["want"]
        assert diag.header.stamp.sec + diag.header.stamp.nanosec * 1e-9 == pytest.approx(
            rec["stamp"]
        )
    depth = next(m for t, _, m in msgs if t == topics.DEPTH_IMAGE)
    assert (depth.encoding, depth.header.frame_id) == ("16UC1", topics.CAMERA_OPTICAL_FRAME)
    assert len(depth.data) == depth.step * depth.height == 2 * depth.width * depth.height
    overlay = next(m for t, _, m in msgs if t == topics.PERCEPTION_OVERLAY)
    assert overlay.encoding == "rgb8" and len(overlay.data) == 3 * overlay.width * overlay.height
    frames = {
        (tr.header.frame_id, tr.child_frame_id)
        for t, _, m in msgs
        if t in (topics.TF, topics.TF_STATIC)
        for tr in m.transforms
    }
    assert frames == {
        (topics.ODOM, topics.BASE_LINK),
        (topics.WORLD, topics.BASE_LINK_TRUE),
        (topics.BASE_LINK, topics.CAMERA_OPTICAL_FRAME),
        (topics.WORLD, topics.ODOM),
    }
    tree_text = [m.data for t, _, m in msgs if t == topics.TREE][-1]
    assert tree_text.splitlines()[0] == "{-} look [✓]"


def test_rosbags_reads_and_decodes_every_message(read: tuple, recorded: Recorded) -> None:
    pytest.importorskip("rosbags")
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    _, msgs = read
    counts: collections.Counter[str] = collections.Counter()
    store = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([recorded.mcap], default_typestore=store) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            assert msg is not None
            counts[conn.topic] += 1
    assert counts == collections.Counter(t for t, _, _ in msgs)
