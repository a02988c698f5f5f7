"""Proximity sensor: debouncing, active level, and three real backends on fake wires."""

from __future__ import annotations

import os
import time
import uuid

import can
import pytest
import serial

from gh_bt.drivers.proximity import (
    CanInput,
    Debouncer,
    ModemLineInput,
    ProximitySensor,
    SerialLineInput,
)
from gh_bt.errors import DriverError
from tests.drivers.conftest import eventually


def test_debouncer_rejects_bounce_and_keeps_real_edges():
    d = Debouncer(0.03)
    t = 0.0
    states = []
    # 0.1 s steady off, then a bouncing edge (10 ms flickers), then steady on
    pattern = [False] * 10 + [True, False, True, False, True] + [True] * 10
    for v in pattern:
        states.append(d.update(v, t))
        t += 0.01
    assert states[:14] == [False] * 14
    assert d.state is True
    first_on = states.index(True)
    assert pattern[first_on - 3 : first_on + 1] == [True] * 4  # held 30 ms
    assert d.changed_at == pytest.approx((first_on) * 0.01)


def test_debouncer_first_state_needs_hold_too():
    d = Debouncer(0.05)
    d.update(True, 0.0)
    assert d.state is None
    d.update(True, 0.05)
    assert d.state is True


def test_modem_line_backend_with_both_active_levels():
    port = serial.serial_for_url("loop://", timeout=0.05)  # loop wiring: RTS drives CTS
    port.rts = True  # sensor output high: no metal (pull-up)
    backend = ModemLineInput(port, "cts")
    with ProximitySensor(backend, active_level=False, debounce_s=0.02, poll_hz=500) as sensor:
        assert eventually(lambda: sensor.latest() is not None and sensor.latest().on_rail is False)
        port.rts = False  # NPN pulls the line down: metal under the sensor
        assert eventually(lambda: sensor.latest().on_rail is True)
        r = sensor.latest()
        assert r.raw is False and r.changed_at is not None
        assert sensor.age() < 0.1
    port2 = serial.serial_for_url("loop://", timeout=0.05)
    port2.rts = True
    with ProximitySensor(ModemLineInput(port2, "cts"), active_level=True, debounce_s=0.02) as s2:
        assert eventually(lambda: s2.latest() is not None and s2.latest().on_rail is True)


def test_short_glitch_does_not_flip_state():
    port = serial.serial_for_url("loop://", timeout=0.05)
    port.rts = True
    with ProximitySensor(
        ModemLineInput(port, "cts"), active_level=False, debounce_s=0.2, poll_hz=500
    ) as sensor:
        assert eventually(lambda: sensor.latest() is not None and sensor.latest().on_rail is False)
        port.rts = False
        time.sleep(0.03)
        port.rts = True
        time.sleep(0.3)
        assert sensor.latest().on_rail is False


def test_bad_modem_line_name():
    with pytest.raises(DriverError, match="cts, dsr, cd, ri"):
        ModemLineInput(serial.serial_for_url("loop://"), "rts")


def test_can_io_module_backend_and_staleness():
    channel = f"prox-{uuid.uuid4().hex}"
    module = can.Bus(interface="virtual", channel=channel)
    host = can.Bus(interface="virtual", channel=channel)
    backend = CanInput(host, 0x185, byte=0, bit=2)
    sensor = ProximitySensor(backend, active_level=True, debounce_s=0.02, poll_hz=500)
    try:
        assert sensor.latest() is None and sensor.age() == float("inf")
        for _ in range(5):
            module.send(can.Message(arbitration_id=0x185, is_extended_id=False, data=[0b100, 0]))
            module.send(can.Message(arbitration_id=0x186, is_extended_id=False, data=[0, 0]))
            time.sleep(0.01)
        assert eventually(lambda: sensor.latest() is not None and sensor.latest().on_rail is True)
        module.send(can.Message(arbitration_id=0x185, is_extended_id=False, data=[0b011, 0]))
        assert eventually(lambda: sensor.latest().on_rail is False)
        time.sleep(0.15)  # module goes quiet: the reading ages
        assert sensor.age() > 0.1
        assert backend.frames == 6
    finally:
        sensor.close()
        module.shutdown()
        host.shutdown()


def test_microcontroller_line_protocol_on_pty():
    master, slave = os.openpty()
    import tty

    tty.setraw(slave)
    backend = SerialLineInput(os.ttyname(slave))
    sensor = ProximitySensor(backend, active_level=False, debounce_s=0.02, poll_hz=500)
    try:
        os.write(master, b"# greenhouse io v1\r\nP1\nP1\n\xff\xfegarbage\n")
        assert eventually(lambda: sensor.latest() is not None and sensor.latest().on_rail is False)
        for _ in range(5):
            os.write(master, b"P0\n")
            time.sleep(0.01)
        assert eventually(lambda: sensor.latest().on_rail is True)
        assert backend.bad_lines == 1 and backend.lines >= 7
    finally:
        sensor.close()
        os.close(master)
        os.close(slave)


def test_line_parser_drops_overlong_noise():
    port = serial.serial_for_url("loop://", timeout=0.05)
    backend = SerialLineInput(port)
    try:
        backend.feed(b"x" * 100)
        backend.feed(b"P1\n")
        assert backend.sample()[0] is True
        assert backend.bad_lines == 1
    finally:
        backend.close()
