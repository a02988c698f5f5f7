"""Byte-exact fake devices for tests and for trying ``gh-bt probe`` without a robot.

* :class:`FakeTF03` serves a TF-03 on a pseudo-terminal: it streams 9-byte data frames at the
  configured rate and answers the 5A commands as the V1.2.2 manual says (echo or status reply;
  no reply for an unknown command).
* :class:`FakeTF03Can` does the same on a python-can bus (data on 0x003, commands on 0x3003).

Run a fake sensor for a technician (prints the pty path, serves until Ctrl-C)::

    python -m gh_bt.drivers.fakes tf03 --distance 4.2
    gh-bt probe lidar --port /dev/pts/7 --count 10
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import select
import signal
import struct
import sys
import threading
import time
import tty
from collections.abc import Callable
from typing import TYPE_CHECKING

from gh_bt.drivers.fake_args import add_tf03_arguments
from gh_bt.drivers.tf03_protocol import (
    CAN_SENSOR_RX_ID,
    CAN_SENSOR_TX_ID,
    DEFAULT_OVER_RANGE_CM,
    Reply,
    TF03Parser,
    build,
    data_frame,
)

if TYPE_CHECKING:  # python-can is imported only by the CAN fake (keeps the CLI start fast)
    import can

#: Replies the fake gives: "echo" repeats the command, "status" is 5A 05 ID 00 CS.
_ECHO = {0x03, 0x05, 0x06, 0x07, 0x08}
_STATUS = {0x02, 0x10, 0x11, 0x45, 0x4F, 0x50, 0x51, 0x52, 0x5D}
VERSION = (1, 2, 2)  # V1 V2 V3 bytes as sent (the manual prints them as V3.V2.V1)

Profile = Callable[[float], tuple[int, int]]


class _TF03Model:
    """The sensor's behaviour shared by the UART and CAN fakes: settings and command replies."""

    def __init__(
        self,
        distance_cm: int | Profile = 500,
        strength: int = 1200,
        rate_hz: float = 100.0,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
    ) -> None:
        self.profile: Profile = (
            distance_cm if callable(distance_cm) else (lambda _t, d=distance_cm: (d, strength))
        )
        self.rate_hz = rate_hz
        self.over_range_cm = over_range_cm
        self.output_on = True
        self.interface_can = False
        self.saved = 0
        self.commands: list[bytes] = []
        self.t0 = time.monotonic()

    def measurement(self) -> tuple[int, int]:
        cm, strength = self.profile(time.monotonic() - self.t0)
        if self.over_range_cm and cm >= self.over_range_cm:
            cm = self.over_range_cm
        return max(0, min(0xFFFF, int(cm))), max(0, min(0xFFFF, int(strength)))

    def answer(self, frame: bytes) -> bytes | None:
        """Apply one command frame; the reply bytes, or None (no reply, as on failure)."""

        self.commands.append(frame)
        cid = frame[2]
        payload = frame[3:-1]
        if cid == 0x01:
            return build(0x01, bytes(VERSION))
        if cid == 0x03 and len(payload) == 2:
            (hz,) = struct.unpack("<H", payload)
            self.rate_hz = float(hz)
        elif cid == 0x07 and len(payload) == 1:
            self.output_on = bool(payload[0])
        elif cid == 0x4F and len(payload) == 2:
            (self.over_range_cm,) = struct.unpack("<H", payload)
        elif cid == 0x45 and len(payload) == 1:
            self.interface_can = bool(payload[0])
        elif cid == 0x11:
            self.saved += 1
        if cid in _ECHO:
            return frame
        if cid in _STATUS:
            return build(cid, b"\x00")
        return None


class FakeTF03(_TF03Model):
    """A TF-03 on a pty. ``path`` is the device to open (``/dev/pts/N``).

    Args:
        distance_cm: constant distance, or ``f(t) -> (cm, strength)`` of time since start (s).
        strength: signal strength for a constant distance.
        rate_hz: frames per second (the sensor's frame-rate setting; 0 = trigger only).
        mode: "frames" (a healthy sensor), "noise" (random bytes at the same byte rate, what a
            wrong baud rate looks like) or "silent" (powered off / wrong wire).
        corrupt_every: when > 0, every n-th frame goes out with a wrong checksum.
    """

    def __init__(
        self,
        distance_cm: int | Profile = 500,
        strength: int = 1200,
        rate_hz: float = 100.0,
        *,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
        mode: str = "frames",
        corrupt_every: int = 0,
        seed: int = 0,
    ) -> None:
        super().__init__(distance_cm, strength, rate_hz, over_range_cm)
        if mode not in ("frames", "noise", "silent"):
            raise ValueError(f"unknown mode {mode!r}")
        self.mode = mode
        self.corrupt_every = corrupt_every
        self.frames_sent = 0
        self._rng = random.Random(seed)
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self._parser = TF03Parser()
        self._stop = threading.Event()
        self._write_lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="fake-tf03", daemon=True)
        self._thread.start()

    def _send(self, data: bytes) -> None:
        with self._write_lock, contextlib.suppress(BlockingIOError, OSError):
            os.write(self.master, data)  # a full pty buffer drops bytes, like an unread UART

    def _frame(self) -> bytes:
        cm, strength = self.measurement()
        frame = bytearray(data_frame(cm, strength))
        self.frames_sent += 1
        if self.corrupt_every and self.frames_sent % self.corrupt_every == 0:
            frame[8] = (frame[8] + 1) & 0xFF
        return bytes(frame)

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            timeout = max(0.0, min(0.05, next_t - time.monotonic()))
            try:
                ready, _, _ = select.select([self.master], [], [], timeout)
            except (OSError, ValueError):
                return
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except (BlockingIOError, OSError):
                    data = b""
                for item in self._parser.feed(data):
                    if isinstance(item, Reply):
                        self._command(item.frame)
            now = time.monotonic()
            if now < next_t:
                continue
            period = 1.0 / self.rate_hz if self.rate_hz > 0 else 0.05
            next_t = max(next_t + period, now - period)
            if self.rate_hz <= 0 or not self.output_on or self.mode == "silent":
                continue
            if self.mode == "noise":
                self._send(bytes(self._rng.randrange(256) for _ in range(9)))
            else:
                self._send(self._frame())

    def _command(self, frame: bytes) -> None:
        if self.mode != "frames":
            return
        if frame[2] == 0x04:
            self._send(self._frame())
            return
        reply = self.answer(frame)
        if reply is not None:
            self._send(reply)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> FakeTF03:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FakeTF03Can(_TF03Model):
    """A TF-03 in CAN mode on a python-can bus (give it its own bus on the shared channel)."""

    def __init__(
        self,
        bus: can.BusABC,
        distance_cm: int | Profile = 500,
        strength: int = 1200,
        rate_hz: float = 100.0,
        *,
        over_range_cm: int = DEFAULT_OVER_RANGE_CM,
        tx_id: int = CAN_SENSOR_TX_ID,
        rx_id: int = CAN_SENSOR_RX_ID,
    ) -> None:
        import can

        super().__init__(distance_cm, strength, rate_hz, over_range_cm)
        self.interface_can = True
        self.bus = bus
        self.tx_id = tx_id
        self.rx_id = rx_id
        self._stop = threading.Event()
        self._notifier = can.Notifier(bus, [self._on_message], timeout=0.05)
        self._thread = threading.Thread(target=self._run, name="fake-tf03-can", daemon=True)
        self._thread.start()

    def _send(self, data: bytes) -> None:
        import can

        with contextlib.suppress(can.CanError):
            self.bus.send(can.Message(arbitration_id=self.tx_id, is_extended_id=False, data=data))

    def _on_message(self, msg: can.Message) -> None:
        if msg.arbitration_id != self.rx_id or len(msg.data) < 4:
            return
        frame = bytes(msg.data)
        if frame[0] != 0x5A or frame[1] != len(frame):
            return
        reply = self.answer(frame)
        if reply is not None:
            self._send(reply)

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.wait(max(0.0, next_t - time.monotonic())):
            next_t += 1.0 / self.rate_hz if self.rate_hz > 0 else 0.05
            if self.rate_hz > 0 and self.output_on:
                cm, strength = self.measurement()
                self._send(struct.pack("<HHH", cm, strength, 0))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._notifier.stop()


# -- command line ------------------------------------------------------------------------------


def serve_tf03(args: argparse.Namespace) -> int:
    """Serve a fake TF-03 on a pty until interrupted; prints the pty path first."""

    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    jitter = max(0.0, float(args.noise_cm))
    rng = random.Random(args.seed)
    base_cm = round(args.distance * 100.0)

    def profile(_t: float) -> tuple[int, int]:
        return round(base_cm + rng.gauss(0.0, jitter)) if jitter else base_cm, args.strength

    fake = FakeTF03(
        profile,
        rate_hz=args.rate,
        mode=args.mode,
        corrupt_every=args.corrupt_every,
        seed=args.seed,
    )
    print(fake.path, flush=True)
    try:
        while not done.wait(0.2):
            pass
    finally:
        fake.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gh_bt.drivers.fakes")
    sub = parser.add_subparsers(dest="device", required=True)
    p = sub.add_parser("tf03", help="a fake Benewake TF-03 on a pseudo-terminal")
    add_tf03_arguments(p)
    args = parser.parse_args(argv)
    return serve_tf03(args)


if __name__ == "__main__":
    sys.exit(main())
