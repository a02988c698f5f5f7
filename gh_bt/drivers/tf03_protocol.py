"""Benewake TF-03 wire protocol (user manual V1.2.2): data frames, the parser, commands.

UART data frame (9 bytes)::

    59 59 DistL DistH StrL StrH res res CS      CS = (sum of bytes 0..7) & 0xFF

distance in cm and signal strength (0..3500), little-endian. Commands and replies are
``5A Len ID payload CS``, CS the low byte of the sum of the preceding ``Len - 1`` bytes. The CAN
data field is ``DistL DistH StrL StrH res res``. Pure functions and a pure streaming parser: no
I/O here (that is :mod:`gh_bt.drivers.tf03`).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from gh_bt.errors import DriverError

DATA_HEADER = 0x59
COMMAND_HEADER = 0x5A
FRAME_LEN = 9
DEFAULT_OVER_RANGE_CM = 18000
MIN_STRENGTH = 40
MAX_REPLY_LEN = 8
#: CAN ids of the factory setting: the sensor transmits on 0x003 and receives on 0x3003.
CAN_SENSOR_TX_ID = 0x003
CAN_SENSOR_RX_ID = 0x3003
CAN_BITRATE = 1_000_000
UART_BAUD_RATES = (
    9600, 14400, 19200, 38400, 56000, 57600, 115200, 128000, 230400, 256000, 460800,
    500000, 512000, 600000, 750000, 921600, 1000000,
)  # fmt: skip


def checksum(data: bytes | bytearray) -> int:
    """Low byte of the sum of ``data`` (both frame types use it)."""

    return sum(data) & 0xFF


@dataclass(frozen=True)
class LidarReading:
    """One TF-03 measurement.

    Attributes:
        distance_m: distance (m), or None when there is no valid range (weak return,
            over-range or zero).
        strength: signal strength (0..3500; None in CAN frames that carry only the distance).
        raw_cm: the distance field as sent (cm), including the over-range value.
        stamp: time the bytes were received (s, the reader's clock).
    """

    distance_m: float | None
    strength: int | None
    raw_cm: int
    stamp: float

    @property
    def valid(self) -> bool:
        return self.distance_m is not None

    def to_dict(self) -> dict[str, object]:
        return {
            "distance_m": self.distance_m,
            "strength": self.strength,
            "valid": self.valid,
            "raw_cm": self.raw_cm,
            "stamp": round(self.stamp, 6),
        }


def classify(
    raw_cm: int,
    strength: int | None,
    over_range_cm: int = DEFAULT_OVER_RANGE_CM,
    min_strength: int = MIN_STRENGTH,
) -> float | None:
    """Distance (m) for a raw reading, or None when it is not a valid range."""

    if strength is not None and strength < min_strength:
        return None
    if raw_cm <= 0 or (over_range_cm > 0 and raw_cm >= over_range_cm):
        return None
    return raw_cm / 100.0


def data_frame(raw_cm: int, strength: int, reserved: bytes = b"\x00\x00") -> bytes:
    """The 9-byte UART data frame for a distance (cm) and strength (what the sensor sends)."""

    body = bytes([DATA_HEADER, DATA_HEADER]) + struct.pack("<HH", raw_cm, strength) + reserved
    return body + bytes([checksum(body)])


@dataclass
class ParserStats:
    """Counters of one parser: frames decoded, checksum failures, bytes skipped to resync."""

    frames: int = 0
    checksum_errors: int = 0
    discarded_bytes: int = 0
    replies: int = 0
    bytes_in: int = 0


@dataclass(frozen=True)
class Reply:
    """A 5A command reply frame (checksum already verified)."""

    frame: bytes
    stamp: float

    @property
    def command_id(self) -> int:
        return self.frame[2]


class TF03Parser:
    """Streaming parser of TF-03 UART bytes into :class:`LidarReading` and :class:`Reply`.

    Feed it any chunks; a frame split across chunks is completed by the next one. A candidate
    frame whose checksum fails costs one byte and the scan restarts right after its first byte,
    so one corrupt or cut frame never hides the valid frame behind it.
    """

    def __init__(
        self,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
        min_strength: int = MIN_STRENGTH,
    ) -> None:
        self.over_range_cm = over_range_cm
        self.min_strength = min_strength
        self.stats = ParserStats()
        self._buf = bytearray()

    def feed(self, data: bytes, stamp: float = 0.0) -> list[LidarReading | Reply]:
        """Parse ``data``; returns the readings and replies completed by it, in order."""

        buf = self._buf
        buf += data
        self.stats.bytes_in += len(data)
        out: list[LidarReading | Reply] = []
        while buf:
            start = 0 if buf[0] == DATA_HEADER else _find_header(buf)
            if start < 0:
                self.stats.discarded_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.stats.discarded_bytes += start
                del buf[:start]
            if len(buf) < 2:
                break
            if buf[0] == DATA_HEADER:
                if buf[1] != DATA_HEADER:
                    self._skip(1)
                    continue
                if len(buf) < FRAME_LEN:
                    break
                if checksum(buf[:8]) != buf[8]:
                    self.stats.checksum_errors += 1
                    self._skip(1)
                    continue
                raw_cm, strength = struct.unpack_from("<HH", buf, 2)
                del buf[:FRAME_LEN]
                self.stats.frames += 1
                distance = classify(raw_cm, strength, self.over_range_cm, self.min_strength)
                out.append(LidarReading(distance, strength, raw_cm, stamp))
            else:
                length = buf[1]
                if not 4 <= length <= MAX_REPLY_LEN:
                    self._skip(1)
                    continue
                if len(buf) < length:
                    break
                if checksum(buf[: length - 1]) != buf[length - 1]:
                    self._skip(1)
                    continue
                out.append(Reply(bytes(buf[:length]), stamp))
                del buf[:length]
                self.stats.replies += 1
        return out

    def _skip(self, n: int) -> None:
        self.stats.discarded_bytes += n
        del self._buf[:n]


def _find_header(buf: bytearray) -> int:
    a = buf.find(DATA_HEADER)
    b = buf.find(COMMAND_HEADER)
    if a < 0:
        return b
    if b < 0:
        return a
    return min(a, b)


# -- commands ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """A command frame and the kind of reply that confirms it.

    ``reply`` is "echo" (the sensor repeats the command), "status" (``5A 05 ID 00 CS`` on
    success), "echo_or_status" (firmware versions differ), "version" or "data" (a data frame).
    """

    name: str
    frame: bytes
    reply: str

    @property
    def command_id(self) -> int:
        return self.frame[2]


def build(command_id: int, payload: bytes = b"") -> bytes:
    """``5A Len ID payload CS``."""

    body = bytes([COMMAND_HEADER, 4 + len(payload), command_id]) + payload
    return body + bytes([checksum(body)])


def cmd_version() -> Command:
    return Command("version", build(0x01), "version")


def cmd_system_reset() -> Command:
    return Command("system reset", build(0x02), "status")


def cmd_frame_rate(hz: int) -> Command:
    """Output frame rate (Hz, 0 = only on trigger; the sensor accepts 1..1000)."""

    if not 0 <= hz <= 1000:
        raise DriverError(f"TF-03 frame rate must be 0..1000 Hz, got {hz}")
    return Command(f"frame rate {hz} Hz", build(0x03, struct.pack("<H", hz)), "echo")


def cmd_trigger() -> Command:
    return Command("trigger", build(0x04), "data")


def cmd_output(enabled: bool) -> Command:
    return Command(
        f"output {'on' if enabled else 'off'}", build(0x07, bytes([int(enabled)])), "echo"
    )


def cmd_uart_baud(baud: int) -> Command:
    if baud not in UART_BAUD_RATES:
        raise DriverError(f"TF-03 UART baud rate {baud} not supported (one of {UART_BAUD_RATES})")
    return Command(f"UART baud {baud}", build(0x06, struct.pack("<I", baud)), "echo")


def cmd_factory_reset() -> Command:
    return Command("restore factory settings", build(0x10), "status")


def cmd_save() -> Command:
    """Save the settings to flash (``5A 04 11 6F``); most settings are lost on power-off without it."""

    return Command("save settings", build(0x11), "status")


def cmd_over_range(cm: int) -> Command:
    """The value (cm) reported when nothing is in range (0 = no limit; 0xFFFF not allowed)."""

    if not 0 <= cm < 0xFFFF:
        raise DriverError(f"TF-03 over-range value must be 0..65534 cm, got {cm}")
    return Command(f"over-range value {cm} cm", build(0x4F, struct.pack("<H", cm)), "status")


def cmd_interface(use_can: bool) -> Command:
    """Switch the output interface to CAN (True) or UART (False); takes effect after save+reboot."""

    name = "interface CAN" if use_can else "interface UART"
    return Command(name, build(0x45, bytes([int(use_can)])), "echo_or_status")


def cmd_can_tx_id(can_id: int) -> Command:
    return Command(
        f"CAN transmit id 0x{can_id:X}", build(0x50, struct.pack("<I", can_id)), "status"
    )


def cmd_can_rx_id(can_id: int) -> Command:
    return Command(f"CAN receive id 0x{can_id:X}", build(0x51, struct.pack("<I", can_id)), "status")


def cmd_can_bitrate(bitrate: int) -> Command:
    return Command(f"CAN bitrate {bitrate}", build(0x52, struct.pack("<I", bitrate)), "status")


def check_reply(command: Command, reply: bytes) -> None:
    """Raise :class:`DriverError` unless ``reply`` confirms ``command``."""

    if len(reply) < 4 or reply[0] != COMMAND_HEADER or reply[1] != len(reply):
        raise DriverError(f"TF-03 {command.name}: malformed reply {reply.hex(' ')}")
    if checksum(reply[:-1]) != reply[-1]:
        raise DriverError(f"TF-03 {command.name}: reply checksum wrong ({reply.hex(' ')})")
    if reply[2] != command.command_id:
        raise DriverError(
            f"TF-03 {command.name}: reply is for command 0x{reply[2]:02X} ({reply.hex(' ')})"
        )
    is_status_ok = len(reply) == 5 and reply[3] == 0
    kind = command.reply
    if kind == "echo" and reply != command.frame:
        raise DriverError(f"TF-03 {command.name}: sensor answered {reply.hex(' ')}, not an echo")
    if kind == "status" and not is_status_ok:
        code = reply[3] if len(reply) > 4 else None
        raise DriverError(f"TF-03 {command.name}: sensor refused (status {code})")
    if kind == "echo_or_status" and reply != command.frame and not is_status_ok:
        raise DriverError(f"TF-03 {command.name}: sensor refused ({reply.hex(' ')})")
    if kind == "version" and len(reply) != 7:
        raise DriverError(f"TF-03 {command.name}: unexpected reply {reply.hex(' ')}")


def version_text(reply: bytes) -> str:
    """``V3.V2.V1`` from a version reply ``5A 07 01 V1 V2 V3 CS``."""

    return f"{reply[5]}.{reply[4]}.{reply[3]}"


def reading_from_can(
    data: bytes,
    stamp: float,
    over_range_cm: int = DEFAULT_OVER_RANGE_CM,
    min_strength: int = MIN_STRENGTH,
) -> LidarReading | None:
    """A reading from a TF-03 CAN data field (``DistL DistH [StrL StrH res res]``), or None."""

    if len(data) < 2:
        return None
    raw_cm = data[0] | data[1] << 8
    strength = data[2] | data[3] << 8 if len(data) >= 4 else None
    return LidarReading(
        classify(raw_cm, strength, over_range_cm, min_strength), strength, raw_cm, stamp
    )
