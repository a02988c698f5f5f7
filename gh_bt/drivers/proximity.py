"""The inductive proximity sensor (NPN normally-open) that says whether the robot is on the rail.

An NPN-NO sensor switches its output to 0 V when steel is within its sensing distance (30 mm on
the thesis robot) and leaves it floating otherwise, so a pull-up resistor to the input's supply
gives a clean "high = no metal, low = metal" signal (wiring in docs/hardware.md). A PC reads it
through one of the backends here:

* :class:`ModemLineInput` - a USB-serial adapter's modem-status input (CTS, DSR, CD or RI),
  read with pyserial. ``raw`` is pyserial's value (True = line asserted).
* :class:`CanInput` - a CAN I/O module that reports its digital inputs in a frame (for a
  CiA 401 module, TPDO1 on 0x180 + node id, inputs 1..8 in byte 0). ``raw`` is the bit.
* :class:`SerialLineInput` - a microcontroller sending text lines ``P0``/``P1`` (pin level) at
  50 Hz or more over a serial port (protocol in docs/hardware.md). ``raw`` is the pin level.

``active_level`` says which raw value means "metal present"; which one it is depends on the
wiring and the input's own inversion, so the commissioning step (``gh-bt probe proximity``)
shows the raw value with and without a pipe under the sensor.

:class:`ProximitySensor` polls a backend, debounces (the state changes only after the new level
held for ``debounce_s``) and gives the latest :class:`ProximityReading` with its age.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import can
import serial

from gh_bt.drivers.reader import LatestReading
from gh_bt.errors import DriverError

log = logging.getLogger(__name__)

MODEM_LINES = ("cts", "dsr", "cd", "ri")


class InputBackend(Protocol):
    """One digital input. ``sample()`` -> (raw level, time it was observed) or None if unknown."""

    name: str

    def sample(self) -> tuple[bool, float] | None: ...

    def close(self) -> None: ...


class ModemLineInput:
    """A modem-status input of a serial port (pyserial ``cts``/``dsr``/``cd``/``ri``)."""

    def __init__(
        self,
        port: str | serial.SerialBase,
        line: str = "cts",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if line not in MODEM_LINES:
            raise DriverError(f"modem line must be one of {', '.join(MODEM_LINES)}, got {line!r}")
        if isinstance(port, str):
            from gh_bt.drivers.serialport import open_serial

            port = open_serial(port, 9600)
        self.port = port
        self.line = line
        self.clock = clock
        self.name = f"{port.name or port.portstr} {line.upper()}"

    def sample(self) -> tuple[bool, float] | None:
        try:
            value = bool(getattr(self.port, self.line))
        except (serial.SerialException, OSError) as exc:
            raise DriverError(f"cannot read {self.name}: {exc}") from None
        return value, self.clock()

    def close(self) -> None:
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.close()


class CanInput:
    """One bit of a CAN I/O module's input frame.

    Args:
        bus: a python-can bus (the input runs its own notifier), or None with ``network``.
        can_id: id of the module's input frame (CiA 401 TPDO1: 0x180 + node id).
        byte, bit: where the input is in the data (bit 0 = least significant).
        network: a ``canopen.Network`` sharing the bus with the drives (it subscribes there).
    """

    def __init__(
        self,
        bus: can.BusABC | None,
        can_id: int,
        byte: int = 0,
        bit: int = 0,
        *,
        network: object | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not 0 <= byte <= 7 or not 0 <= bit <= 7:
            raise DriverError(f"CAN input byte and bit must be 0..7, got byte {byte} bit {bit}")
        self.can_id = can_id
        self.byte = byte
        self.bit = bit
        self.clock = clock
        self.name = f"CAN 0x{can_id:X} byte {byte} bit {bit}"
        self.frames = 0
        self._last: tuple[bool, float] | None = None
        self._network = network
        self._notifier: can.Notifier | None = None
        if network is not None:
            network.subscribe(can_id, self.on_frame)  # type: ignore[attr-defined]
        elif bus is not None:
            self._notifier = can.Notifier(bus, [self._on_message], timeout=0.1)
        else:
            raise ValueError("give a bus or a network")

    def _on_message(self, msg: can.Message) -> None:
        if msg.arbitration_id == self.can_id and not msg.is_remote_frame:
            self.on_frame(msg.arbitration_id, bytes(msg.data), msg.timestamp)

    def on_frame(self, can_id: int, data: bytes | bytearray, timestamp: float) -> None:
        if len(data) <= self.byte:
            return
        self.frames += 1
        self._last = (bool(data[self.byte] >> self.bit & 1), self.clock())

    def sample(self) -> tuple[bool, float] | None:
        return self._last

    def close(self) -> None:
        if self._notifier is not None:
            self._notifier.stop()
        if self._network is not None:
            with contextlib.suppress(KeyError, ValueError):
                self._network.unsubscribe(self.can_id, self.on_frame)  # type: ignore[attr-defined]


class SerialLineInput:
    """A microcontroller reporting the pin as text lines ``P0`` / ``P1`` (``\\n`` terminated).

    Other lines (a boot banner, comments starting with ``#``) are ignored; a line longer than
    64 bytes is dropped, so noise never blocks the reader.
    """

    def __init__(
        self,
        port: str | serial.SerialBase,
        baudrate: int = 115200,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if isinstance(port, str):
            from gh_bt.drivers.serialport import open_serial

            port = open_serial(port, baudrate)
        self.port = port
        self.clock = clock
        self.name = f"{port.name or port.portstr} (P0/P1 lines)"
        self.lines = 0
        self.bad_lines = 0
        self._last: tuple[bool, float] | None = None
        self._buf = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="proximity-serial", daemon=True)
        self._thread.start()

    def feed(self, data: bytes) -> None:
        """Parse received bytes (public so the line protocol is testable on its own)."""

        self._buf += data
        while True:
            end = self._buf.find(b"\n")
            if end < 0:
                if len(self._buf) > 64:
                    self._buf.clear()
                    self.bad_lines += 1
                return
            line = bytes(self._buf[:end]).strip()
            del self._buf[: end + 1]
            if line in (b"P0", b"P1"):
                self.lines += 1
                self._last = (line == b"P1", self.clock())
            elif line and not line.startswith(b"#"):
                self.bad_lines += 1

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except (serial.SerialException, OSError, TypeError) as exc:
                log.error("proximity serial read failed: %s", exc)
                return
            if data:
                self.feed(data)

    def sample(self) -> tuple[bool, float] | None:
        return self._last

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.close()


class Debouncer:
    """A boolean that changes only after the input held its new value for ``hold_s`` seconds."""

    def __init__(self, hold_s: float) -> None:
        self.hold_s = hold_s
        self.state: bool | None = None
        self.changed_at: float | None = None
        self._candidate: bool | None = None
        self._since = 0.0

    def update(self, value: bool, t: float) -> bool:
        """Feed one sample at time ``t`` (s); returns the debounced state."""

        if self.state is None and self._candidate is None:
            self._candidate, self._since = value, t
        if value == self.state:
            self._candidate = None
        elif value != self._candidate:
            self._candidate, self._since = value, t
        if self._candidate is not None and t - self._since >= self.hold_s:
            self.state = self._candidate
            self.changed_at = t
            self._candidate = None
        return bool(self.state)


@dataclass(frozen=True)
class ProximityReading:
    """Debounced on-rail state.

    Attributes:
        on_rail: True when steel is under the sensor (debounced); None until the first
            stable level.
        raw: the backend's last raw level.
        stamp: time the raw level was last observed (s).
        changed_at: time the debounced state last changed (s), None before the first.
    """

    on_rail: bool | None
    raw: bool
    stamp: float
    changed_at: float | None

    def to_dict(self) -> dict[str, object]:
        return {
            "on_rail": self.on_rail,
            "raw": self.raw,
            "stamp": round(self.stamp, 6),
            "changed_at": None if self.changed_at is None else round(self.changed_at, 6),
        }


class ProximitySensor(LatestReading[ProximityReading]):
    """Polls an :class:`InputBackend` at ``poll_hz`` in a thread and debounces it.

    Args:
        backend: the input.
        active_level: the raw value that means "metal present" (True/False).
        debounce_s: how long a new level must hold (s); the thesis sensor responds at 50 Hz,
            so 0.02-0.05 s rejects contact bounce and edge flicker without losing a pipe edge.
        poll_hz: polling rate (Hz).
    """

    def __init__(
        self,
        backend: InputBackend,
        active_level: bool = False,
        debounce_s: float = 0.03,
        poll_hz: float = 200.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(clock)
        self.backend = backend
        self.active_level = active_level
        self.poll_s = 1.0 / poll_hz
        self.debouncer = Debouncer(debounce_s)
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="proximity", daemon=True)
        self._thread.start()

    def poll_once(self) -> ProximityReading | None:
        sample = self.backend.sample()
        if sample is None:
            return None
        raw, stamp = sample
        with self._lock:
            on_rail = self.debouncer.update(raw == self.active_level, self.clock())
            stable = self.debouncer.state is not None
            self._latest = ProximityReading(
                on_rail if stable else None, raw, stamp, self.debouncer.changed_at
            )
            return self._latest

    def _run(self) -> None:
        while not self._stop.wait(self.poll_s):
            try:
                self.poll_once()
            except DriverError as exc:
                self.error = str(exc)
                log.error("proximity: %s", exc)
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.backend.close()

    def __enter__(self) -> ProximitySensor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
