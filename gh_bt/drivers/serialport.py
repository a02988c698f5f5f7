"""Opening serial ports and CAN buses with errors a technician can act on.

``open_serial`` accepts device paths (``/dev/ttyUSB0``, a pty path) and pyserial URLs
(``loop://``, ``socket://host:port``); ``open_can`` takes python-can's interface and channel
(``socketcan``/``can0``, ``virtual``/``test-1``, ``pcan``/``PCAN_USBBUS1``, ...). Both raise
:class:`~gh_bt.errors.DriverError` naming the port and the likely cause.
"""

from __future__ import annotations

import os

import can
import serial

from gh_bt.errors import DriverError


def open_serial(port: str, baudrate: int = 115200, timeout: float = 0.05) -> serial.SerialBase:
    """Open ``port`` at ``baudrate`` 8N1 with a read timeout (s)."""

    if "://" not in port and not os.path.exists(port):
        raise DriverError(
            f"serial port {port} does not exist (is the adapter plugged in? "
            "list ports with: python -m serial.tools.list_ports)"
        )
    try:
        return serial.serial_for_url(port, baudrate=baudrate, timeout=timeout)
    except PermissionError:
        raise DriverError(
            f"no permission to open {port} (add the user to the 'dialout' group)"
        ) from None
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DriverError(f"cannot open serial port {port}: {exc}") from None


def parse_can_spec(spec: str) -> tuple[str, str]:
    """``INTERFACE:CHANNEL`` (``socketcan:can0``, ``virtual:bench``) -> (interface, channel)."""

    interface, sep, channel = spec.partition(":")
    if not sep or not interface or not channel:
        raise DriverError(f"--can {spec!r}: expected INTERFACE:CHANNEL, for example socketcan:can0")
    return interface, channel


def open_can(interface: str, channel: str, bitrate: int | None = None) -> can.BusABC:
    """Open a python-can bus; ``bitrate`` (bit/s) is passed where the interface takes one."""

    kwargs: dict[str, object] = {"interface": interface, "channel": channel}
    if bitrate is not None and interface not in ("virtual", "socketcan"):
        kwargs["bitrate"] = bitrate
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        raise DriverError(
            f"cannot open CAN {interface}:{channel}: {exc} "
            "(is the adapter up? for socketcan: ip link set can0 up type can bitrate ...)"
        ) from None
