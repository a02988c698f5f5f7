"""How the wheel drives are set up: units, the wheel-to-node map, timing and supervision.

These are the values of the hardware file's ``drives`` section (:mod:`gh_bt.drivers.hwconfig`,
docs/hardware.md), as the drivers (:mod:`gh_bt.drivers.drive`, :mod:`gh_bt.drivers.motors`)
use them. Times are in seconds unless the name says ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from gh_bt.messages import WheelSet

__all__ = [
    "ABORT_CONNECTION_OPTIONS",
    "VELOCITY_UNITS",
    "WHEELS",
    "DriveBusConfig",
    "DriveUnits",
    "WheelDrive",
]

WHEELS = ("fl", "fr", "rl", "rr")
VELOCITY_UNITS = ("counts_per_s", "rpm", "0.1rpm")

#: Abort connection option code 0x6007 (CiA 402): what a drive does when it loses the master's
#: heartbeat (or the bus, or leaves OPERATIONAL). ``unchanged`` leaves the drive's setting alone.
ABORT_CONNECTION_OPTIONS: dict[str, int | None] = {
    "no_action": 0,
    "fault": 1,
    "disable_voltage": 2,
    "quick_stop": 3,
    "unchanged": None,
}


@dataclass(frozen=True)
class DriveUnits:
    """How the drive counts velocity (0x60FF, 0x606C).

    Attributes:
        unit: "counts_per_s" (encoder counts per second at the motor), "rpm" or "0.1rpm"
            (motor shaft); check the drive manual's "velocity units" / factor group.
        counts_per_rev: encoder counts per motor revolution (for counts_per_s).
        gear_ratio: motor revolutions per wheel revolution.
    """

    unit: str = "rpm"
    counts_per_rev: int = 4096
    gear_ratio: float = 1.0

    def per_motor_rev_s(self) -> float:
        """Drive units of one motor revolution per second."""

        return {"counts_per_s": float(self.counts_per_rev), "rpm": 60.0, "0.1rpm": 600.0}[self.unit]

    def to_drive(self, wheel_rad_s: float) -> int:
        """Wheel speed (rad/s) -> drive velocity units (integer, rounded)."""

        motor_rev_s = wheel_rad_s / (2.0 * math.pi) * self.gear_ratio
        return round(motor_rev_s * self.per_motor_rev_s())

    def from_drive(self, value: int) -> float:
        """Drive velocity units -> wheel speed (rad/s)."""

        return value / self.per_motor_rev_s() / self.gear_ratio * 2.0 * math.pi


@dataclass(frozen=True)
class WheelDrive:
    """One wheel: its name (fl, fr, rl, rr), CANopen node id and whether its sign is flipped."""

    wheel: str
    node_id: int
    invert: bool = False


@dataclass(frozen=True)
class DriveBusConfig:
    """The drives on one CAN bus and how to run and supervise them.

    Attributes:
        heartbeat_ms: the drives' own (producer) heartbeat period, written to 0x1017.
        heartbeat_timeout_s: a drive silent this long is a fault.
        enable_timeout_s: how long one drive may take to accept mode 3 and to walk the CiA 402
            states to OPERATION ENABLED (canopen's ``BaseNode402`` timeouts of each node).
        master_node_id: the node id this computer's heartbeat is sent with (0x700 + id).
        master_heartbeat_ms: the period of that heartbeat.
        consumer_heartbeat_ms: written with ``master_node_id`` to 0x1016 sub 1 of every drive:
            the drive reacts (``abort_connection``) when the master is silent this long. None:
            three master periods; 0: 0x1016 is left as it is.
        abort_connection: key of :data:`ABORT_CONNECTION_OPTIONS`, written to 0x6007.
        clear_faults_on_start: reset drives that are in FAULT at start (otherwise refuse).
        sdo_timeout_s: how long one SDO request waits for the drive's answer before canopen
            retries it once (canopen's ``SdoClient.RESPONSE_TIMEOUT``, set on each node).
    """

    outer: tuple[WheelDrive, ...]
    inner: tuple[WheelDrive, ...]
    units: DriveUnits = field(default_factory=DriveUnits)
    use_rpdo: bool = True
    heartbeat_ms: int = 100
    heartbeat_timeout_s: float = 0.35
    watchdog_s: float = 0.3
    tpdo_event_ms: int = 50
    enable_timeout_s: float = 2.0
    eds: Path | None = None
    master_node_id: int = 127
    master_heartbeat_ms: int = 100
    consumer_heartbeat_ms: int | None = None
    abort_connection: str = "quick_stop"
    clear_faults_on_start: bool = False
    sdo_timeout_s: float = 0.3

    def wheels(self, wheel_set: WheelSet) -> tuple[WheelDrive, ...]:
        """The drives of one wheel set."""

        return self.outer if wheel_set is WheelSet.OUTER else self.inner

    @property
    def consumer_ms(self) -> int:
        """The consumer heartbeat time written to the drives (ms; 0: not written)."""

        if self.consumer_heartbeat_ms is None:
            return 3 * self.master_heartbeat_ms
        return self.consumer_heartbeat_ms

    @property
    def abort_connection_code(self) -> int | None:
        """The value written to 0x6007 (None: not written)."""

        return ABORT_CONNECTION_OPTIONS[self.abort_connection]
