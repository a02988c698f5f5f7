"""Benewake TF-03 1D LiDAR (user manual V1.2.2): UART and CAN readers (protocol re-exported).

UART (115200 8N1 by default) carries 9-byte data frames::

    59 59 DistL DistH StrL StrH res res CS      CS = (sum of bytes 0..7) & 0xFF

distance in cm and signal strength (0..3500), both little-endian. Commands and their replies are
``5A Len ID payload CS`` with CS the low byte of the sum of the preceding ``Len - 1`` bytes.
In CAN mode (1 Mbit/s) the sensor sends ``DistL DistH StrL StrH res res`` on standard id 0x003
and listens on 0x3003 (an extended id, it exceeds 11 bits); commands go as the same 5A frames.

A reading is *valid* only when the strength is at least ``min_strength`` (40, the manual's
reliability threshold) and the distance is above zero and below the over-range value (18000 cm
by default, which the sensor reports when nothing is in range). Otherwise ``distance_m`` is None:
"no valid range", never a distance.

The wire protocol lives in :mod:`gh_bt.drivers.tf03_protocol` and is re-exported here.
:class:`TF03Parser` is a pure streaming parser: it resynchronises after garbage, cut frames and
dropped bytes, never raises on any input, and counts checksum failures. :class:`TF03Serial` and
:class:`TF03Can` run it on a device in a background thread and keep the latest reading with its
timestamp, so a stale sensor is detectable (:meth:`TF03Reader.age`).
"""

from __future__ import annotations

import abc
import contextlib
import logging
import queue
import struct
import threading
import time
from collections.abc import Callable

import can
import serial

from gh_bt.drivers.reader import LatestReading, put_keeping_newest
from gh_bt.drivers.tf03_protocol import (
    CAN_BITRATE,
    CAN_SENSOR_RX_ID,
    CAN_SENSOR_TX_ID,
    COMMAND_HEADER,
    DATA_HEADER,
    DEFAULT_OVER_RANGE_CM,
    FRAME_LEN,
    MAX_REPLY_LEN,
    MIN_STRENGTH,
    UART_BAUD_RATES,
    Command,
    LidarReading,
    ParserStats,
    Reply,
    TF03Parser,
    build,
    check_reply,
    checksum,
    classify,
    cmd_can_bitrate,
    cmd_can_rx_id,
    cmd_can_tx_id,
    cmd_factory_reset,
    cmd_frame_rate,
    cmd_interface,
    cmd_output,
    cmd_over_range,
    cmd_save,
    cmd_system_reset,
    cmd_trigger,
    cmd_uart_baud,
    cmd_version,
    data_frame,
    reading_from_can,
    version_text,
)
from gh_bt.errors import DriverError

__all__ = [
    "DATA_HEADER",
    "COMMAND_HEADER",
    "FRAME_LEN",
    "DEFAULT_OVER_RANGE_CM",
    "MIN_STRENGTH",
    "MAX_REPLY_LEN",
    "CAN_SENSOR_TX_ID",
    "CAN_SENSOR_RX_ID",
    "CAN_BITRATE",
    "UART_BAUD_RATES",
    "checksum",
    "LidarReading",
    "classify",
    "data_frame",
    "ParserStats",
    "Reply",
    "TF03Parser",
    "Command",
    "build",
    "cmd_version",
    "cmd_system_reset",
    "cmd_frame_rate",
    "cmd_trigger",
    "cmd_output",
    "cmd_uart_baud",
    "cmd_factory_reset",
    "cmd_save",
    "cmd_over_range",
    "cmd_interface",
    "cmd_can_tx_id",
    "cmd_can_rx_id",
    "cmd_can_bitrate",
    "check_reply",
    "version_text",
    "reading_from_can",
    "TF03Reader",
    "TF03Serial",
    "TF03Can",
]

log = logging.getLogger(__name__)


# -- readers -----------------------------------------------------------------------------------


class TF03Reader(LatestReading[LidarReading], abc.ABC):
    """Latest reading with its age, a queue of recent readings, and command round trips.

    Subclasses feed :meth:`_publish` from their device thread.
    """

    def __init__(
        self,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
        min_strength: int = MIN_STRENGTH,
        clock: Callable[[], float] = time.monotonic,
        history: int = 1000,
    ) -> None:
        super().__init__(clock)
        self.over_range_cm = over_range_cm
        self.min_strength = min_strength
        # The device thread and the caller share no lock that a Ctrl-C can leave taken: a
        # KeyboardInterrupt can rise as Python code returns, and a queue.Queue's or an
        # Event's lock is taken in Python code (then the device thread waits forever). The
        # queues are SimpleQueues (C code; the readings' is kept at ``history`` by the device
        # thread, its only writer) and the flags plain attributes.
        if history < 1:
            raise ValueError(f"history must keep at least one reading, got {history}")
        self._history = history
        self._readings: queue.SimpleQueue[LidarReading] = queue.SimpleQueue()
        self._replies: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        self._pending = False  # a command waits for its reply
        self._stopping = False
        self._thread: threading.Thread | None = None
        self.error: str | None = None

    # -- what users read, besides latest() and age() ----------------------------------------
    def is_stale(self, max_age_s: float, now: float | None = None) -> bool:
        return self.age(now) > max_age_s

    def get(self, timeout: float) -> LidarReading | None:
        """The next reading in arrival order, or None after ``timeout`` seconds."""

        try:
            return self._readings.get(timeout=timeout)
        except queue.Empty:
            return None

    def send(self, command: Command, timeout: float = 1.0) -> bytes:
        """Send ``command``, wait for its reply and check it; returns the reply frame."""

        with contextlib.suppress(queue.Empty):
            while True:  # replies nobody waited for
                self._replies.get_nowait()
        self._pending = True
        try:
            self._write(command.frame)
            if command.reply == "data":
                if self.get(timeout) is None:
                    raise DriverError(f"TF-03 {command.name}: no data frame within {timeout} s")
                return b""
            deadline = time.monotonic() + timeout
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise DriverError(
                        f"TF-03 {command.name}: no reply within {timeout} s "
                        "(the manual: failure means no response)"
                    )
                try:
                    reply = self._replies.get(timeout=remaining)
                except queue.Empty:
                    continue
                if reply[2] == command.command_id:
                    check_reply(command, reply)
                    if command.command_id == 0x4F:  # the sensor now reports this when out of range
                        self.set_over_range(struct.unpack_from("<H", command.frame, 3)[0])
                    return reply
        finally:
            self._pending = False

    def set_over_range(self, cm: int) -> None:
        """Tell the reader the sensor's over-range value (cm), read as "no valid range"."""

        self.over_range_cm = cm

    # -- plumbing ----------------------------------------------------------------------------
    def _publish(self, reading: LidarReading) -> None:
        with self._lock:
            self._latest = reading
        put_keeping_newest(self._readings, reading, self._history)

    @abc.abstractmethod
    def _write(self, frame: bytes) -> None:
        """Put a command frame on the wire."""

    def close(self) -> None:
        self._stopping = True
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def __enter__(self) -> TF03Reader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TF03Serial(TF03Reader):
    """A TF-03 on a serial port (UART mode), read in a background thread.

    Args:
        port: a device path or pyserial URL, or an already open pyserial port.
        baudrate: bit/s (115200 factory default).
    """

    def __init__(
        self,
        port: str | serial.SerialBase,
        baudrate: int = 115200,
        *,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
        min_strength: int = MIN_STRENGTH,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(over_range_cm, min_strength, clock)
        if isinstance(port, str):
            from gh_bt.drivers.serialport import open_serial

            port = open_serial(port, baudrate)
        self.port = port
        self.parser = TF03Parser(over_range_cm, min_strength)
        self._stats_lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="tf03-serial", daemon=True)
        self._thread.start()

    def set_over_range(self, cm: int) -> None:
        super().set_over_range(cm)
        with self._stats_lock:
            self.parser.over_range_cm = cm

    @property
    def stats(self) -> ParserStats:
        with self._stats_lock:
            return ParserStats(**vars(self.parser.stats))

    def _run(self) -> None:
        while not self._stopping:
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except (serial.SerialException, OSError, TypeError) as exc:
                self.error = f"serial read failed: {exc}"
                log.error("TF-03 %s", self.error)
                return
            if not data:
                continue
            stamp = self.clock()
            with self._stats_lock:
                items = self.parser.feed(data, stamp)
            for item in items:
                if isinstance(item, Reply):
                    self._replies.put(item.frame)
                else:
                    self._publish(item)

    def _write(self, frame: bytes) -> None:
        try:
            self.port.write(frame)
            self.port.flush()
        except (serial.SerialException, OSError) as exc:
            raise DriverError(f"TF-03: cannot write to {self.port.name}: {exc}") from None

    def close(self) -> None:
        super().close()
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.close()


class TF03Can(TF03Reader):
    """A TF-03 in CAN mode.

    Attach it to a python-can bus (it runs its own :class:`can.Notifier`) or to a
    ``canopen.Network`` sharing the bus with the drives (it subscribes to the sensor's id).
    """

    def __init__(
        self,
        bus: can.BusABC | None = None,
        *,
        network: object | None = None,
        tx_id: int = CAN_SENSOR_TX_ID,
        rx_id: int = CAN_SENSOR_RX_ID,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
        min_strength: int = MIN_STRENGTH,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(over_range_cm, min_strength, clock)
        if (bus is None) == (network is None):
            raise ValueError("give exactly one of bus or network")
        self.tx_id = tx_id
        self.rx_id = rx_id
        self.frames = 0
        self._network = network
        self._notifier: can.Notifier | None = None
        if bus is not None:
            self.bus = bus
            self._notifier = can.Notifier(bus, [self._on_message], timeout=0.1)
        else:
            self.bus = network.bus  # type: ignore[attr-defined]
            network.subscribe(tx_id, self.on_frame)  # type: ignore[attr-defined]

    def _on_message(self, msg: can.Message) -> None:
        if msg.arbitration_id == self.tx_id and not msg.is_error_frame and not msg.is_remote_frame:
            self.on_frame(msg.arbitration_id, bytes(msg.data), msg.timestamp)

    def on_frame(self, can_id: int, data: bytes | bytearray, timestamp: float) -> None:
        data = bytes(data)
        if (
            self._pending
            and len(data) >= 4
            and data[0] == COMMAND_HEADER
            and data[1] == len(data)
            and checksum(data[:-1]) == data[-1]
        ):
            self._replies.put(data)
            return
        reading = reading_from_can(data, self.clock(), self.over_range_cm, self.min_strength)
        if reading is not None:
            self.frames += 1
            self._publish(reading)

    def _write(self, frame: bytes) -> None:
        msg = can.Message(arbitration_id=self.rx_id, is_extended_id=self.rx_id > 0x7FF, data=frame)
        try:
            self.bus.send(msg, timeout=0.2)
        except can.CanError as exc:
            raise DriverError(f"TF-03: CAN send failed: {exc}") from None

    def close(self) -> None:
        super().close()
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        if self._network is not None:
            with contextlib.suppress(KeyError, ValueError):
                self._network.unsubscribe(self.tx_id, self.on_frame)  # type: ignore[attr-defined]
