"""CANopen wheel drives against emulated CiA 402 drives on a python-can virtual bus."""

from __future__ import annotations

import math
import struct
import time
import uuid

import can
import canopen
import pytest
from canopen.profiles.p402 import BaseNode402

from gh_bt.control.kinematics import Mecanum, RailWheels
from gh_bt.drivers.cia402 import next_state
from gh_bt.drivers.motors import (
    WHEELS,
    DriveBusConfig,
    DriveUnits,
    WheelDrive,
    WheelDrives,
)
from gh_bt.errors import DriverError
from gh_bt.messages import WheelSet
from tests.drivers.conftest import eventually
from tests.drivers.drive_emulator import DriveEmulator, DriveTimings

UNITS = DriveUnits("counts_per_s", counts_per_rev=4096, gear_ratio=20.0)
INVERTED = ("fr", "rr")  # right-hand motors are mounted mirrored


def make_config(**kw) -> DriveBusConfig:
    outer = tuple(WheelDrive(w, i + 1, invert=w in INVERTED) for i, w in enumerate(WHEELS))
    inner = tuple(WheelDrive(w, i + 11, invert=w in INVERTED) for i, w in enumerate(WHEELS))
    kw.setdefault("units", UNITS)
    # eight emulators and the master share two cores with the rest of the suite: an answer
    # can be late on a loaded machine, and so can a drive's state change (one took over 2 s
    # there). Tests of unanswered SDO and of slow drives set their own timeouts.
    kw.setdefault("sdo_timeout_s", 2.0)
    kw.setdefault("enable_timeout_s", 5.0)
    return DriveBusConfig(outer=outer, inner=inner, **kw)


class Bench:
    """A bus with eight emulated drives (nodes 1-4 outer, 11-14 inner) and the master network."""

    def __init__(
        self,
        config: DriveBusConfig,
        missing: tuple[int, ...] = (),
        timings: DriveTimings | None = None,
        faulted: dict[int, int] | None = None,
    ) -> None:
        self.channel = f"drives-{uuid.uuid4().hex}"
        self.drive_net = canopen.Network()
        self.master = canopen.Network()
        for net in (self.drive_net, self.master):
            net.NOTIFIER_CYCLE = 0.05  # quick shutdown of the notifier threads
            net.connect(interface="virtual", channel=self.channel)
        ids = [w.node_id for w in config.outer + config.inner]
        faulted = faulted or {}
        self.fakes = {
            i: DriveEmulator(self.drive_net, i, timings, fault_at_boot=faulted.get(i))
            for i in ids
            if i not in missing
        }
        self.config = config
        self.drives = WheelDrives(self.master, config)

    def close(self) -> None:
        self.drives.close()
        for f in self.fakes.values():
            f.close()
        self.master.disconnect()
        self.drive_net.disconnect()


@pytest.fixture
def bench():
    # the drives watch the master's heartbeat for 1 s here, not the default 3 x 100 ms: on a
    # loaded machine the heartbeat thread of this process can stall for longer than 300 ms
    # (all eight drives then stopped on 0x8130 in a CI run); the tests of that watch set theirs
    b = Bench(make_config(consumer_heartbeat_ms=1000))
    b.drives.start()
    yield b
    b.close()


def expected_units(config: DriveBusConfig, wheel_set: WheelSet, speeds) -> dict[int, int]:
    out = {}
    for w in config.wheels(wheel_set):
        value = getattr(speeds, w.wheel)
        out[w.node_id] = UNITS.to_drive(-value if w.invert else value)
    return out


def test_drive_units_conversions():
    assert DriveUnits("rpm", gear_ratio=1.0).to_drive(2 * math.pi) == 60
    assert DriveUnits("0.1rpm", gear_ratio=10.0).to_drive(2 * math.pi) == 6000
    assert UNITS.to_drive(1.0) == round(20 * 4096 / (2 * math.pi))
    assert UNITS.from_drive(UNITS.to_drive(3.0)) == pytest.approx(3.0, abs=1e-3)


def test_cia402_state_machine_transitions():
    s = "SWITCH ON DISABLED"
    s = next_state(s, 0x06, 0)
    assert s == "READY TO SWITCH ON"
    s = next_state(s, 0x07, 0x06)
    assert s == "SWITCHED ON"
    s = next_state(s, 0x0F, 0x07)
    assert s == "OPERATION ENABLED"
    assert next_state(s, 0x02, 0x0F) == "QUICK STOP ACTIVE"
    assert next_state(s, 0x00, 0x0F) == "SWITCH ON DISABLED"
    assert next_state("SWITCH ON DISABLED", 0x0F, 0) == "SWITCH ON DISABLED"  # no shortcut
    assert next_state("FAULT", 0x80, 0x00) == "SWITCH ON DISABLED"
    assert next_state("FAULT", 0x80, 0x80) == "FAULT"  # needs a rising edge


def test_drives_enabled_in_profile_velocity_with_heartbeat_and_pdos(bench):
    for node_id, fake in bench.fakes.items():
        assert fake.state == "OPERATION ENABLED", node_id
        assert fake.statusword & 0x6F == 0x27
        assert fake.mode == 3
        assert fake.node.nmt.state == "OPERATIONAL"
        assert fake.node.sdo[0x1017].raw == 100  # heartbeat producer configured
        assert [v.index for v in fake.node.rpdo[1]] == [0x6040, 0x60FF]
        assert [v.index for v in fake.node.tpdo[1]] == [0x6041, 0x606C]
    for drive in bench.drives.all_drives():
        assert drive.node.state == "OPERATION ENABLED"
        assert drive.last_heartbeat is not None and drive.heartbeat_state == 5


def test_outer_targets_match_mecanum_kinematics(bench):
    mecanum = Mecanum(0.127, 0.600, 0.376)
    speeds = mecanum.wheel_speeds(0.30, -0.20, 0.10)
    sent = bench.drives.command(WheelSet.OUTER, speeds._asdict())
    want = expected_units(bench.config, WheelSet.OUTER, speeds)
    assert eventually(lambda: {i: bench.fakes[i].target for i in want} == want)
    assert sent == {w.wheel: want[w.node_id] for w in bench.config.outer}
    assert all(bench.fakes[i].target == 0 for i in (11, 12, 13, 14))
    assert bench.fakes[2].target < 0 < bench.fakes[1].target  # right side inverted
    # the drives report the speeds back through TPDO1, in wheel rad/s with the sign undone
    for drive in bench.drives.drives[WheelSet.OUTER].values():
        want_speed = getattr(speeds, drive.wheel.wheel)
        assert eventually(lambda d=drive, w=want_speed: abs(d.actual_wheel_speed() - w) < 1e-3)


def test_inner_set_drives_rail_wheels_and_zeroes_outer(bench):
    bench.drives.command(
        WheelSet.OUTER, Mecanum(0.127, 0.6, 0.376).wheel_speeds(0.2, 0, 0)._asdict()
    )
    rail = RailWheels(0.0705, 0.55).wheel_speeds(0.5)
    bench.drives.command(WheelSet.INNER, rail._asdict())
    want = expected_units(bench.config, WheelSet.INNER, rail)
    assert eventually(lambda: {i: bench.fakes[i].target for i in want} == want)
    assert eventually(lambda: all(bench.fakes[i].target == 0 for i in (1, 2, 3, 4)))


def test_watchdog_zeroes_drives_after_timeout(bench):
    speeds = {w: 2.0 for w in WHEELS}
    t_end = time.monotonic() + 0.5
    while True:  # the executive keeps sending at 20 Hz: no trip
        bench.drives.command(WheelSet.OUTER, speeds)
        t_last = time.monotonic()
        if t_last > t_end:
            break
        time.sleep(0.05)
    assert bench.drives.watchdog_trips == 0
    assert bench.fakes[1].target == UNITS.to_drive(2.0)
    deadline = t_last + 1.0
    while bench.fakes[1].target != 0 and time.monotonic() < deadline:
        time.sleep(0.005)
    stopped_after = time.monotonic() - t_last
    assert all(f.target == 0 for f in bench.fakes.values())
    assert 0.3 <= stopped_after < 0.45  # watchdog_s = 0.3
    assert bench.drives.watchdog_trips == 1


def test_lost_drive_heartbeat_is_reported_and_stops_everything(bench):
    bench.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})
    bench.fakes[3].lose_heartbeat()
    assert eventually(lambda: bench.drives.faults, timeout=1.5)
    assert bench.drives.faults and "node 3 (rl): heartbeat lost" in bench.drives.faults[0]
    assert eventually(lambda: all(f.target == 0 for f in bench.fakes.values()))
    with pytest.raises(DriverError, match="node 3 .*heartbeat lost"):
        bench.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})


def test_emergency_message_becomes_driver_error_and_fault_reset_recovers(bench):
    bench.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})
    bench.fakes[2].fault(0x2310)
    assert eventually(lambda: bench.drives.faults)
    with pytest.raises(DriverError, match=r"node 2 \(fr\) emergency 0x2310 \(continuous over"):
        bench.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})
    assert bench.fakes[2].state == "FAULT"
    assert eventually(lambda: all(f.target == 0 for i, f in bench.fakes.items() if i != 2))
    bench.drives.clear_faults()  # the operator's decision: canopen resets the fault (0x80)
    assert bench.fakes[2].state == "OPERATION ENABLED"
    bench.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})
    assert eventually(lambda: bench.fakes[2].target == -UNITS.to_drive(1.0))


def test_sdo_only_drives():
    b = Bench(make_config(use_rpdo=False))
    try:
        b.drives.start()
        b.drives.command(WheelSet.OUTER, {"fl": 1.0, "fr": 1.0, "rl": -1.0, "rr": 0.5})
        assert [b.fakes[i].target for i in (1, 2, 3, 4)] == [
            UNITS.to_drive(1.0),
            -UNITS.to_drive(1.0),
            UNITS.to_drive(-1.0),
            -UNITS.to_drive(0.5),
        ]
        for drive in b.drives.all_drives():  # commands went by SDO, not through an RPDO
            assert 0x60FF not in drive.node.rpdo_pointers
    finally:
        b.close()


def test_missing_node_is_a_clear_error():
    b = Bench(make_config(sdo_timeout_s=0.3), missing=(13,))
    try:
        with pytest.raises(DriverError, match=r"node 13 \(rl\) is not answering SDO"):
            b.drives.start()
    finally:
        b.close()


def test_duplicate_node_ids_refused():
    cfg = DriveBusConfig(outer=(WheelDrive("fl", 1),), inner=(WheelDrive("fl", 1),))
    net = canopen.Network()
    with pytest.raises(DriverError, match="used twice"):
        WheelDrives(net, cfg)


# -- slow drives: canopen's timeouts per node, and all drives brought up at once ---------------


def test_slow_drives_start_within_enable_timeout_in_parallel():
    """0.5 s per CiA 402 transition (1.5 s to OPERATION ENABLED, past canopen's 0.8 s)."""

    b = Bench(make_config(enable_timeout_s=2.0), timings=DriveTimings(transition_s=0.5))
    try:
        t0 = time.monotonic()
        b.drives.start()
        elapsed = time.monotonic() - t0
        assert all(f.state == "OPERATION ENABLED" for f in b.fakes.values())
        assert elapsed < 4.0, elapsed  # one after the other: at least 8 x 1.5 s = 12 s
        for drive in b.drives.all_drives():  # canopen's timeouts set on each node, not the class
            assert drive.node.TIMEOUT_SWITCH_STATE_FINAL == 2.0
            assert drive.node.TIMEOUT_SWITCH_STATE_SINGLE == 2.0
        assert BaseNode402.TIMEOUT_SWITCH_STATE_FINAL == 0.8
    finally:
        b.close()


def test_drive_slower_than_enable_timeout_is_named():
    b = Bench(make_config(enable_timeout_s=0.3), timings=DriveTimings(transition_s=0.5))
    try:
        with pytest.raises(DriverError) as err:
            b.drives.start()
        message = str(err.value)
        assert "did not reach OPERATION ENABLED within 0.3 s (drives.enable_timeout_s" in message
        assert all(f"node {i} " in message for i in (1, 2, 3, 4, 11, 12, 13, 14))
    finally:
        b.close()


def test_eight_drives_take_about_as_long_as_one():
    timings = DriveTimings(transition_s=0.2)  # 0.6 s from SWITCH ON DISABLED to enabled
    one = Bench(make_config(), missing=(2, 3, 4, 11, 12, 13, 14), timings=timings)
    one_cfg = DriveBusConfig(outer=(WheelDrive("fl", 1),), inner=(), units=UNITS)
    one.drives = WheelDrives(one.master, one_cfg)
    try:
        t0 = time.monotonic()
        one.drives.start()
        t_one = time.monotonic() - t0
    finally:
        one.close()
    eight = Bench(make_config(), timings=timings)
    try:
        t0 = time.monotonic()
        eight.drives.start()
        t_eight = time.monotonic() - t0
    finally:
        eight.close()
    print(f"enable: 1 drive {t_one:.2f} s, 8 drives {t_eight:.2f} s")
    assert t_eight < 0.5 * 8 * t_one, (t_one, t_eight)


# -- heartbeats both ways: the drives watch the master -------------------------------------------


def test_start_writes_consumer_heartbeat_and_abort_option_and_sends_master_heartbeat():
    b = Bench(make_config())
    spy = can.Bus(interface="virtual", channel=b.channel)
    try:
        b.drives.start()
        for fake in b.fakes.values():
            (entry,) = struct.unpack("<L", fake.node.get_data(0x1016, 1))
            assert entry >> 16 == 127 and entry & 0xFFFF == 300  # master 127, 3 x 100 ms
            assert struct.unpack("<h", fake.node.get_data(0x6007, 0))[0] == 3  # quick stop
        stamps = []
        t_end = time.monotonic() + 0.65
        while time.monotonic() < t_end:
            msg = spy.recv(timeout=0.05)
            if msg is not None and msg.arbitration_id == 0x77F:
                assert bytes(msg.data) == b"\x05"  # NMT state OPERATIONAL
                stamps.append(msg.timestamp)
        periods = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        assert len(stamps) >= 5 and all(0.05 < p < 0.2 for p in periods), periods
    finally:
        spy.shutdown()
        b.close()


def test_drive_quick_stops_when_master_heartbeat_stops_and_master_names_it():
    b = Bench(make_config(watchdog_s=5.0))
    try:
        b.drives.start()
        b.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})
        assert eventually(lambda: b.fakes[1].actual != 0)
        t_silent = time.monotonic()
        b.drives._heartbeat.stop()  # as if this process had died
        assert eventually(lambda: b.fakes[1].state == "SWITCH ON DISABLED", timeout=1.0)
        stopped = b.fakes[1].stopped_since(t_silent)
        assert stopped is not None and stopped - t_silent < 0.3 + 0.1
        assert any("heartbeat event" in e for _, e in b.fakes[1].events)
        assert eventually(lambda: b.drives.faults)
        with pytest.raises(DriverError, match=r"node \d+ \(\w+\) emergency 0x8130 \(heartbeat"):
            b.drives.command(WheelSet.OUTER, {w: 1.0 for w in WHEELS})
    finally:
        b.drives._heartbeat = None
        b.close()


@pytest.mark.parametrize(
    "option, code, reaction",
    [("disable_voltage", 2, "SWITCH ON DISABLED"), ("fault", 1, "FAULT")],
)
def test_abort_connection_option_as_configured(option, code, reaction):
    b = Bench(make_config(abort_connection=option, watchdog_s=5.0))
    try:
        b.drives.start()
        assert struct.unpack("<h", b.fakes[11].node.get_data(0x6007, 0))[0] == code
        b.drives._heartbeat.stop()
        assert eventually(lambda: b.fakes[11].state == reaction, timeout=1.0)
    finally:
        b.drives._heartbeat = None
        b.close()


def test_unchanged_abort_option_and_no_consumer_heartbeat_leave_the_drive_alone():
    b = Bench(make_config(abort_connection="unchanged", consumer_heartbeat_ms=0))
    try:
        b.drives.start()
        fake = b.fakes[1]
        assert struct.unpack("<h", fake.node.get_data(0x6007, 0))[0] == 1  # the EDS default
        assert struct.unpack("<L", fake.node.get_data(0x1016, 1))[0] == 0
    finally:
        b.close()


def test_close_turns_consumer_heartbeat_off_before_the_master_heartbeat_ends():
    b = Bench(make_config())
    b.drives.start()
    fakes = b.fakes
    b.drives.close()
    time.sleep(0.5)  # longer than the consumer time
    for fake in fakes.values():
        assert struct.unpack("<L", fake.node.get_data(0x1016, 1))[0] == 0
        assert not any("heartbeat event" in e for _, e in fake.events)
        assert fake.state == "READY TO SWITCH ON"
    for f in fakes.values():
        f.close()
    b.master.disconnect()
    b.drive_net.disconnect()


def test_master_node_id_must_not_be_a_drive():
    with pytest.raises(DriverError, match="master's node id 3"):
        WheelDrives(canopen.Network(), make_config(master_node_id=3))


# -- drives that power up in FAULT ---------------------------------------------------------------


def test_drive_in_fault_at_start_is_refused_with_its_code_and_meaning():
    b = Bench(make_config(), faulted={3: 0x2310})
    try:
        with pytest.raises(DriverError) as err:
            b.drives.start()
        message = str(err.value)
        assert "node 3 (rl) is in FAULT at start (statusword 0x0238)" in message
        assert "error code 0x2310 (continuous over current)" in message
        assert "gh-bt probe motors --clear-faults" in message
        assert b.fakes[3].state == "FAULT"  # no reset was tried
        assert all(f.actual == 0 for f in b.fakes.values())
    finally:
        b.close()


def test_clear_faults_on_start_resets_and_enables():
    b = Bench(make_config(clear_faults_on_start=True), faulted={3: 0x2310, 12: 0x4310})
    try:
        b.drives.start()
        assert all(f.state == "OPERATION ENABLED" for f in b.fakes.values())
        assert b.fakes[3].error_code == 0
    finally:
        b.close()
