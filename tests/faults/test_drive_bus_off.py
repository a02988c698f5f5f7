"""A CAN bus-off or error-passive drive bus stops every drive and fails the next command, as a
drive fault does (the real driver, against emulated CiA 402 drives on a python-can virtual bus;
the error frames are what SocketCAN delivers, sent by another node of the same bus)."""

from __future__ import annotations

import can
import pytest

from gh_bt.drivers.motors import BUS_OFF, ERROR_PASSIVE, bus_error
from gh_bt.errors import DriverError
from gh_bt.messages import WheelSet
from tests.drivers.conftest import eventually
from tests.drivers.test_motors import Bench, make_config

FORWARD = {"fl": 2.0, "fr": 2.0, "rl": 2.0, "rr": 2.0}


@pytest.fixture
def bench():
    b = Bench(make_config())
    b.drives.start()
    yield b
    b.close()


def _send_error_frame(channel: str, can_id: int, data: bytes) -> None:
    with can.Bus(interface="virtual", channel=channel) as bus:
        bus.send(can.Message(arbitration_id=can_id, is_error_frame=True, data=data))


def _raises(drives) -> str:
    try:
        drives.command(WheelSet.OUTER, FORWARD)
    except DriverError as exc:
        return str(exc)
    return ""


@pytest.mark.parametrize(
    ("can_id", "data", "expected"),
    [
        (0x040, bytes(8), BUS_OFF),
        (0x004, bytes([0, 0x20, 0, 0, 0, 0, 0, 0]), ERROR_PASSIVE),
    ],
    ids=["bus_off", "error_passive"],
)
def test_a_bus_error_frame_stops_the_drives_and_fails_the_next_command(
    bench, can_id, data, expected
):
    bench.drives.command(WheelSet.OUTER, FORWARD)
    assert eventually(lambda: all(f.target != 0 for n, f in bench.fakes.items() if n < 10))
    _send_error_frame(bench.channel, can_id, data)
    # the monitor thread records the fault and zeroes every drive
    assert eventually(lambda: any(expected in f for f in bench.drives.faults), timeout=2.0)
    assert eventually(lambda: all(f.target == 0 for f in bench.fakes.values()), timeout=2.0)
    message = _raises(bench.drives)
    assert expected in message
    assert _raises(bench.drives)  # it stays a fault until the operator clears it


def test_other_error_frames_and_warnings_are_not_faults(bench):
    # a bus error (class 0x08, protocol violation) and an error-warning (data[1] 0x04 / 0x08)
    _send_error_frame(bench.channel, 0x008, bytes(8))
    _send_error_frame(bench.channel, 0x004, bytes([0, 0x0C, 0, 0, 0, 0, 0, 0]))
    sent = bench.drives.command(WheelSet.OUTER, FORWARD)
    assert all(v != 0 for v in sent.values())
    assert eventually(lambda: all(f.target != 0 for n, f in bench.fakes.items() if n < 10))
    assert not bench.drives.faults


def test_bus_error_reads_linux_error_classes():
    assert bus_error(can.Message(arbitration_id=0x40, is_error_frame=True)) == BUS_OFF
    passive = can.Message(arbitration_id=0x04, is_error_frame=True, data=[0, 0x10] + [0] * 6)
    assert "receive side" in (bus_error(passive) or "")
    # a data frame with the same identifier is not an error frame
    assert bus_error(can.Message(arbitration_id=0x40, data=[0] * 8)) is None
