"""TF-03: frame parser, commands and readers against byte-exact fake sensors (pty, loop://, CAN)."""

from __future__ import annotations

import os
import random
import time
import uuid

import can
import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.drivers import tf03
from gh_bt.drivers.fakes import FakeTF03, FakeTF03Can
from gh_bt.drivers.tf03 import LidarReading, Reply, TF03Parser, data_frame
from gh_bt.errors import DriverError


def readings(items: list) -> list[LidarReading]:
    return [i for i in items if isinstance(i, LidarReading)]


def safe_cm(rng: random.Random) -> int:
    """A distance whose bytes never look like a header (0x59/0x5A), so resync is exact."""

    while True:
        cm = rng.randrange(10, 17999)
        if 0x59 not in (cm & 0xFF, cm >> 8) and 0x5A not in (cm & 0xFF, cm >> 8):
            return cm


def test_manual_examples_byte_exact():
    assert tf03.cmd_save().frame == bytes.fromhex("5A 04 11 6F")
    assert tf03.cmd_output(True).frame == bytes.fromhex("5A 05 07 01 67")
    assert tf03.cmd_output(False).frame == bytes.fromhex("5A 05 07 00 66")
    assert tf03.cmd_factory_reset().frame == bytes.fromhex("5A 04 10 6E")
    assert tf03.cmd_version().frame == bytes.fromhex("5A 04 01 5F")
    # frame rate 100 Hz = 0x0064
    assert tf03.cmd_frame_rate(100).frame == bytes.fromhex("5A 06 03 64 00 C7")
    # 115200 = 00 C2 01 00
    assert tf03.cmd_uart_baud(115200).frame[3:7] == bytes.fromhex("00 C2 01 00")
    frame = data_frame(523, 900)
    assert frame[:2] == b"\x59\x59" and frame[2:4] == (523).to_bytes(2, "little")
    assert frame[8] == sum(frame[:8]) & 0xFF


def test_valid_invalid_classification():
    p = TF03Parser()
    out = readings(
        p.feed(
            data_frame(523, 900) + data_frame(523, 39) + data_frame(18000, 800) + data_frame(0, 500)
        )
    )
    assert [r.distance_m for r in out] == [5.23, None, None, None]
    assert [r.valid for r in out] == [True, False, False, False]
    assert out[1].raw_cm == 523 and out[1].strength == 39
    assert out[2].raw_cm == 18000


def test_over_range_setting_is_used():
    p = TF03Parser(over_range_cm=1000)
    out = readings(p.feed(data_frame(999, 100) + data_frame(1000, 100)))
    assert [r.distance_m for r in out] == [9.99, None]


def test_mixed_stream_garbage_cut_frames_dropped_bytes():
    rng = random.Random(6)
    stream = bytearray()
    expected: list[int] = []
    corrupted = 0
    for _ in range(400):
        kind = rng.random()
        cm = safe_cm(rng)
        frame = bytearray(data_frame(cm, rng.randrange(40, 3500)))
        if kind < 0.55:
            stream += frame
            expected.append(cm)
        elif kind < 0.7:
            frame[8] ^= 0x01 << rng.randrange(8)  # checksum failure
            stream += frame
            corrupted += 1
        elif kind < 0.8:
            stream += frame[: rng.randrange(1, 8)]  # cut frame
        elif kind < 0.9:
            del frame[rng.randrange(2, 8)]  # dropped byte inside a frame
            stream += frame
        else:
            stream += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 30)))
    p = TF03Parser()
    got: list[int] = []
    pos = 0
    while pos < len(stream):  # uneven chunks, as a serial port delivers them
        n = rng.randrange(1, 40)
        got += [r.raw_cm for r in readings(p.feed(bytes(stream[pos : pos + n])))]
        pos += n
    assert got == expected
    assert p.stats.checksum_errors >= corrupted
    assert p.stats.frames == len(expected)


def test_checksum_failures_counted_exactly():
    p = TF03Parser()
    good = data_frame(1234, 700)
    bad = bytearray(data_frame(1000, 700))
    bad[8] ^= 0xFF
    out = readings(p.feed(good + bytes(bad) + good + bytes(bad) + bytes(bad) + good))
    assert [r.raw_cm for r in out] == [1234, 1234, 1234]
    assert p.stats.checksum_errors == 3


@settings(max_examples=2000, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=12))
def test_parser_never_crashes_and_is_chunking_invariant(chunks):
    whole = TF03Parser()
    pieces = TF03Parser()
    a = whole.feed(b"".join(chunks))
    b = [item for c in chunks for item in pieces.feed(c)]
    assert a == b
    assert whole.stats == pieces.stats
    assert whole.stats.bytes_in == sum(len(c) for c in chunks)
    for item in a:
        if isinstance(item, LidarReading):
            assert item.distance_m is None or 0.0 < item.distance_m < 180.0
        else:
            assert isinstance(item, Reply) and item.frame[0] == 0x5A


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=80), st.integers(10, 17999), st.integers(40, 3500))
def test_frames_recovered_after_any_garbage(garbage, cm, strength):
    p = TF03Parser()
    out = readings(p.feed(garbage + data_frame(cm, strength) * 3))
    # Garbage can at worst swallow the first frame's start; the later frames always come out.
    assert [r.raw_cm for r in out[-2:]] == [cm, cm]
    assert out[-1].distance_m == pytest.approx(cm / 100.0)


@pytest.mark.parametrize(
    "command",
    [
        tf03.cmd_version(),
        tf03.cmd_frame_rate(250),
        tf03.cmd_output(True),
        tf03.cmd_save(),
        tf03.cmd_over_range(12000),
        tf03.cmd_interface(True),
        tf03.cmd_can_tx_id(0x3),
        tf03.cmd_can_rx_id(0x3003),
        tf03.cmd_uart_baud(115200),
    ],
    ids=lambda c: c.name,
)
def test_command_replies_round_trip_on_pty(command):
    with FakeTF03(700, rate_hz=50) as fake, tf03.TF03Serial(fake.path) as lidar:
        reply = lidar.send(command, timeout=1.0)
        assert fake.commands[-1] == command.frame
        tf03.check_reply(command, reply)


def test_settings_take_effect_on_fake():
    with FakeTF03(700, rate_hz=50) as fake, tf03.TF03Serial(fake.path) as lidar:
        assert tf03.version_text(lidar.send(tf03.cmd_version())) == "2.2.1"
        lidar.send(tf03.cmd_over_range(500))
        assert fake.over_range_cm == 500
        time.sleep(0.1)
        assert lidar.get(1.0) is not None
        # 700 cm now reads as the over-range value: no valid range
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            r = lidar.get(1.0)
            if r is not None and r.raw_cm == 500:
                break
        assert r is not None and r.raw_cm == 500 and r.distance_m is None
        lidar.send(tf03.cmd_save())
        assert fake.saved == 1


def test_bad_replies_are_refused():
    save = tf03.cmd_save()
    with pytest.raises(DriverError, match="refused"):
        tf03.check_reply(save, tf03.build(0x11, b"\x01"))
    with pytest.raises(DriverError, match="not an echo"):
        tf03.check_reply(tf03.cmd_frame_rate(100), tf03.cmd_frame_rate(50).frame)
    with pytest.raises(DriverError, match="checksum"):
        tf03.check_reply(save, bytes.fromhex("5A 05 11 00 71"))
    with pytest.raises(DriverError, match="command 0x4F"):
        tf03.check_reply(save, tf03.build(0x4F, b"\x00"))


def test_unknown_command_times_out_with_clear_error():
    with FakeTF03(700, rate_hz=20) as fake, tf03.TF03Serial(fake.path) as lidar:
        cmd = tf03.Command("reserved 0x60", tf03.build(0x60), "status")
        with pytest.raises(DriverError, match="no reply within 0.3 s"):
            lidar.send(cmd, timeout=0.3)


def test_pty_reader_stream_with_corruption_and_staleness():
    with (
        FakeTF03(1234, 800, rate_hz=200, corrupt_every=4) as fake,
        tf03.TF03Serial(fake.path) as lidar,
    ):
        got = [lidar.get(1.0) for _ in range(30)]
        assert all(r is not None and r.distance_m == 12.34 for r in got)
        assert lidar.stats.checksum_errors >= 8
        assert lidar.age() < 0.1
        lidar.send(tf03.cmd_output(False))
        time.sleep(0.3)
        assert lidar.is_stale(0.2)
        while lidar.get(0.0) is not None:  # what arrived before the output stopped
            pass
        lidar.send(tf03.cmd_output(True))
        assert lidar.get(1.0) is not None  # a reading that came after the output resumed
        assert not lidar.is_stale(0.2)


def _get_interrupted_at(lidar: tf03.TF03Reader, nth: int) -> tuple[object, int]:
    """``lidar.get`` with a Ctrl-C as the ``nth`` function in it returns: the reading, or
    "interrupted", and how many returns the call saw."""

    from tests.interrupts import CtrlCAtReturn

    with CtrlCAtReturn(nth) as ctrl_c:
        try:
            reading: object = lidar.get(1.0)
        except KeyboardInterrupt:
            reading = "interrupted"
    return reading, ctrl_c.returns


def test_a_ctrl_c_anywhere_in_get_leaves_the_readings_coming():
    """The device thread and get() share no lock a Ctrl-C can leave taken (a queue.Queue's
    did: the device thread, and the next get(), then waited forever): after a Ctrl-C at each
    return in get(), the next get() has a reading and close() ends the device thread."""

    import threading

    out: dict[str, object] = {}

    def read() -> None:
        with FakeTF03(700, rate_hz=200) as fake:
            lidar = tf03.TF03Serial(fake.path)
            interrupted, nth = 0, 1
            while True:
                reading, returns = _get_interrupted_at(lidar, nth)
                if reading == "interrupted":
                    interrupted += 1
                    nth += 1
                    assert lidar.get(1.0) is not None, (
                        f"no reading after a Ctrl-C at return {nth - 1}"
                    )
                elif returns < nth:  # get() ran through: every place in it was tried
                    break
            thread, t = lidar._thread, time.monotonic()
            lidar.close()
            out.update(interrupted=interrupted, close_s=time.monotonic() - t)
            out["alive"] = thread is not None and thread.is_alive()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(30.0)
    assert not reader.is_alive(), "get() hung after a Ctrl-C in get()"
    assert out["interrupted"] >= 1  # a Ctrl-C did land in get()
    assert out["close_s"] < 1.0 and not out["alive"]


def test_loop_url_reader():
    port = serial.serial_for_url("loop://", timeout=0.05)
    with tf03.TF03Serial(port) as lidar:
        assert lidar.age() == float("inf")
        port.write(b"\x00\x59" + data_frame(321, 45) + data_frame(321, 10))
        first, second = lidar.get(1.0), lidar.get(1.0)
        assert first.distance_m == 3.21 and second.distance_m is None


def test_missing_port_is_a_driver_error():
    with pytest.raises(DriverError, match="does not exist"):
        tf03.TF03Serial("/dev/does-not-exist-tf03")


def test_can_mode_readings_and_commands():
    channel = f"tf03-{uuid.uuid4().hex}"
    sensor_bus = can.Bus(interface="virtual", channel=channel)
    host_bus = can.Bus(interface="virtual", channel=channel)
    fake = FakeTF03Can(sensor_bus, 4321, 300, rate_hz=100)
    lidar = tf03.TF03Can(host_bus)
    try:
        r = lidar.get(1.0)
        assert r is not None and r.distance_m == 43.21 and r.strength == 300
        reply = lidar.send(tf03.cmd_frame_rate(20))
        assert reply == tf03.cmd_frame_rate(20).frame and fake.rate_hz == 20
        lidar.send(tf03.cmd_over_range(4000))
        time.sleep(0.15)
        while lidar.get(0.01) is not None:
            pass
        r = lidar.get(1.0)
        assert r is not None and r.raw_cm == 4000 and r.distance_m is None
    finally:
        lidar.close()
        fake.close()
        host_bus.shutdown()
        sensor_bus.shutdown()


def test_can_frame_decoding_and_extended_receive_id():
    assert tf03.reading_from_can(bytes([0x10, 0x27, 50, 0, 0, 0]), 1.0).distance_m == 100.0
    assert tf03.reading_from_can(bytes([0x10, 0x27]), 1.0).strength is None
    assert tf03.reading_from_can(b"\x01", 1.0) is None
    assert tf03.CAN_SENSOR_RX_ID > 0x7FF  # must go out as an extended frame


def test_fake_pty_is_raw_no_echo():
    with FakeTF03(500, rate_hz=0) as fake:
        fd = os.open(fake.path, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(fd, tf03.cmd_version().frame)
            time.sleep(0.2)
            os.set_blocking(fd, False)
            assert os.read(fd, 100) == tf03.build(0x01, bytes([1, 2, 2]))
        finally:
            os.close(fd)
