"""Wheel drives over CANopen (CiA 402 profile velocity mode), one node per wheel.

Bring-up of every drive, with the ``canopen`` package (``BaseNode402`` for the power state
machine):

1. SDO: producer heartbeat time 0x1017; RPDO1 = controlword + target velocity (0x6040, 0x60FF),
   TPDO1 = statusword + velocity actual value (0x6041, 0x606C), event-driven with an event
   timer - unless ``use_rpdo`` is off, then every command is an SDO write of 0x60FF.
2. NMT start (OPERATIONAL); target velocity 0; modes of operation 0x6060 = 3 (profile
   velocity), confirmed in 0x6061.
3. Controlword through the CiA 402 states to OPERATION ENABLED (fault reset when needed).

While running, :class:`WheelDrives` converts wheel speeds (rad/s, positive rolls the robot
forward) into the drive's velocity unit (:class:`DriveUnits`), applies per-wheel inversion,
watches heartbeats and EMCY messages, and a watchdog thread commands zero on every drive when
no command arrived for ``watchdog_s`` - so the robot stops if the executive stops sending.
Faults (EMCY, lost heartbeat, a drive leaving OPERATIONAL) stop all drives and are raised as
:class:`~gh_bt.errors.DriverError` on the next command.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import canopen
from canopen.profiles.p402 import BaseNode402

from gh_bt.drivers.cia402 import (
    CONTROLWORD,
    HEARTBEAT_TIME,
    MODES_DISPLAY,
    MODES_OF_OPERATION,
    PROFILE_VELOCITY_MODE,
    STATUSWORD,
    TARGET_VELOCITY,
    VELOCITY_ACTUAL,
    velocity_drive_od,
)
from gh_bt.errors import DriverError
from gh_bt.messages import WheelSet

log = logging.getLogger(__name__)

WHEELS = ("fl", "fr", "rl", "rr")
VELOCITY_UNITS = ("counts_per_s", "rpm", "0.1rpm")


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
    """The drives on one CAN bus and how to run them (times in seconds)."""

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

    def wheels(self, wheel_set: WheelSet) -> tuple[WheelDrive, ...]:
        return self.outer if wheel_set is WheelSet.OUTER else self.inner


class CiA402Drive:
    """One CiA 402 drive node in profile velocity mode (see the module docstring)."""

    def __init__(
        self,
        network: canopen.Network,
        wheel: WheelDrive,
        config: DriveBusConfig,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.wheel = wheel
        self.config = config
        self.units = config.units
        self.clock = clock
        source = str(config.eds) if config.eds else velocity_drive_od(wheel.node_id)
        self.node = BaseNode402(wheel.node_id, source)
        network.add_node(self.node)
        self.name = f"node {wheel.node_id} ({wheel.wheel})"
        self.last_heartbeat: float | None = None
        self.heartbeat_state: int | None = None
        self.emcy: list[str] = []
        self.last_value = 0
        self.enabled = False
        #: True once configure() succeeded: an unconfigured drive was never started, stays still
        self.configured = False
        #: False after an SDO went unanswered: stop/close then skip SDO writes to this node
        self.answering = True
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
        self.node.emcy.add_callback(self._on_emcy)

    def _on_heartbeat(self, state: int) -> None:
        self.last_heartbeat = self.clock()
        self.heartbeat_state = state

    def _on_emcy(self, error: canopen.emcy.EmcyError) -> None:
        if error.code & 0xFF00 == 0:
            return  # error reset
        self.emcy.append(f"{self.name} emergency 0x{error.code:04X} ({error.get_desc()})")

    def _sdo(self, what: str, fn: Callable[[], object]) -> object:
        try:
            result = fn()
        except canopen.SdoCommunicationError:
            self.answering = False
            raise DriverError(
                f"{self.name} is not answering SDO ({what}): check power, node id and bitrate"
            ) from None
        except canopen.SdoAbortedError as exc:
            raise DriverError(f"{self.name} refused {what}: {exc}") from None
        self.answering = True
        return result

    def configure(self) -> None:
        """Heartbeat producer and PDO mapping over SDO (the node must be PRE-OPERATIONAL)."""

        sdo = self.node.sdo
        self._sdo(
            "heartbeat time", lambda: setattr(sdo[HEARTBEAT_TIME], "raw", self.config.heartbeat_ms)
        )

        def pdos() -> None:
            self.node.tpdo.read()
            tpdo = self.node.tpdo[1]
            tpdo.clear()
            tpdo.add_variable(STATUSWORD)
            tpdo.add_variable(VELOCITY_ACTUAL)
            tpdo.trans_type = 255
            tpdo.event_timer = self.config.tpdo_event_ms
            tpdo.enabled = True
            self.node.tpdo.save()
            if self.config.use_rpdo:
                self.node.rpdo.read()
                rpdo = self.node.rpdo[1]
                rpdo.clear()
                rpdo.add_variable(CONTROLWORD)
                rpdo.add_variable(TARGET_VELOCITY)
                rpdo.trans_type = 255
                rpdo.enabled = True
                self.node.rpdo.save()

        self._sdo("PDO mapping", pdos)
        self.configured = True
        # BaseNode402 then works the state machine through these PDOs (SDO for the rest).
        self.node.setup_pdos(upload=False)

    def enable(self) -> None:
        """NMT start, profile velocity mode, controlword to OPERATION ENABLED, target 0; then
        wait for a heartbeat that confirms OPERATIONAL."""

        self.heartbeat_state = None
        self.node.nmt.state = "OPERATIONAL"
        self.set_wheel_speed(0.0)
        sdo = self.node.sdo
        self._sdo(
            "modes of operation",
            lambda: setattr(sdo[MODES_OF_OPERATION], "raw", PROFILE_VELOCITY_MODE),
        )
        deadline = time.monotonic() + self.config.enable_timeout_s
        while self._sdo("mode display", lambda: sdo[MODES_DISPLAY].raw) != PROFILE_VELOCITY_MODE:
            if time.monotonic() > deadline:
                raise DriverError(f"{self.name} does not accept profile velocity mode (3)")
            time.sleep(0.01)
        try:
            self.node.state = "OPERATION ENABLED"
        except RuntimeError:
            raise DriverError(
                f"{self.name} did not reach OPERATION ENABLED (state {self.node.state}, "
                f"statusword 0x{self.node.statusword:04X})"
            ) from None
        except canopen.SdoCommunicationError:
            raise DriverError(f"{self.name} is not answering (enabling)") from None
        if self.config.heartbeat_ms > 0:
            wait_s = max(3.0 * self.config.heartbeat_ms / 1000.0, self.config.heartbeat_timeout_s)
            deadline = time.monotonic() + wait_s
            while self.heartbeat_state != 5:
                if time.monotonic() > deadline:
                    raise DriverError(
                        f"{self.name}: no heartbeat confirming OPERATIONAL within {wait_s:.2f} s "
                        f"(last NMT state {self.heartbeat_state})"
                    )
                time.sleep(0.005)
        self.enabled = True

    def set_wheel_speed(self, wheel_rad_s: float) -> int:
        """Command a wheel speed (rad/s); returns the value sent in drive units."""

        value = self.units.to_drive(-wheel_rad_s if self.wheel.invert else wheel_rad_s)
        if self.config.use_rpdo and TARGET_VELOCITY in self.node.rpdo_pointers:
            var = self.node.rpdo_pointers[TARGET_VELOCITY]
            var.raw = value
            var.pdo_parent.transmit()
        else:
            self._sdo(
                "target velocity", lambda: setattr(self.node.sdo[TARGET_VELOCITY], "raw", value)
            )
        self.last_value = value
        return value

    def actual_wheel_speed(self) -> float | None:
        """Velocity actual value from the last TPDO as wheel rad/s (None before the first)."""

        if VELOCITY_ACTUAL not in self.node.tpdo_values:
            return None
        value = self.units.from_drive(int(self.node.tpdo_values[VELOCITY_ACTUAL]))
        return -value if self.wheel.invert else value

    def disable(self) -> None:
        """Target 0 and controlword "shutdown" (READY TO SWITCH ON: power stage off)."""

        if not self.answering or not self.configured:
            self.enabled = False
            return
        try:
            self.set_wheel_speed(0.0)
            self.node.controlword = 0x0006
        except (DriverError, canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
            log.warning("%s: disable failed: %s", self.name, exc)
        self.enabled = False


class WheelDrives:
    """All wheel drives on one bus: outer (mecanum) and inner (rail) sets, watchdog, monitoring.

    Args:
        network: a connected ``canopen.Network``.
        config: nodes, units and timing.
        clock: monotonic seconds (for the watchdog and heartbeat ages).
    """

    def __init__(
        self,
        network: canopen.Network,
        config: DriveBusConfig,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.network = network
        self.config = config
        self.clock = clock
        ids = [w.node_id for w in config.outer + config.inner]
        if len(set(ids)) != len(ids):
            raise DriverError(f"a node id is used twice in the wheel map: {ids}")
        self.drives: dict[WheelSet, dict[str, CiA402Drive]] = {
            ws: {w.wheel: CiA402Drive(network, w, config, clock) for w in config.wheels(ws)}
            for ws in WheelSet
        }
        self.faults: list[str] = []
        self.watchdog_trips = 0
        self._lock = threading.RLock()
        self._last_command = clock()
        self._zeroed = True
        self._started_at = clock()
        self._stop = threading.Event()
        self._monitor: threading.Thread | None = None

    def all_drives(self) -> list[CiA402Drive]:
        return [d for ws in WheelSet for d in self.drives[ws].values()]

    def start(self) -> None:
        """Configure and enable every drive, then start the watchdog/monitor thread."""

        for drive in self.all_drives():
            drive.configure()
        for drive in self.all_drives():
            drive.node.nmt.state = "OPERATIONAL"
        for drive in self.all_drives():
            drive.enable()
        self._started_at = self.clock()
        self._last_command = self.clock()
        self._monitor = threading.Thread(target=self._run, name="wheel-drives", daemon=True)
        self._monitor.start()

    # -- commands --------------------------------------------------------------------------------
    def command(self, wheel_set: WheelSet, speeds: Mapping[str, float]) -> dict[str, int]:
        """Wheel speeds (rad/s by wheel name) for the drives of ``wheel_set``; the other set's
        drives get zero. Returns the drive-unit values sent. Raises on any drive fault."""

        self.raise_if_faulted()
        sent: dict[str, int] = {}
        with self._lock:
            for name, drive in self.drives[wheel_set].items():
                sent[name] = drive.set_wheel_speed(float(speeds[name]))
            for other in WheelSet:
                if other is not wheel_set:
                    for drive in self.drives[other].values():
                        if drive.last_value != 0:
                            drive.set_wheel_speed(0.0)
            self._last_command = self.clock()
            self._zeroed = all(v == 0 for v in sent.values())
        return sent

    def stop(self) -> None:
        """Zero velocity on every drive now; never raises."""

        with self._lock:
            for drive in self.all_drives():
                uses_sdo = TARGET_VELOCITY not in drive.node.rpdo_pointers
                if not drive.configured or (uses_sdo and not drive.answering):
                    continue  # never started, or an unanswered SDO would delay the others
                try:
                    drive.set_wheel_speed(0.0)
                except Exception as exc:  # noqa: BLE001 - stopping must go on for the others
                    log.error("%s: stop failed: %s", drive.name, exc)
            self._zeroed = True

    def raise_if_faulted(self) -> None:
        with self._lock:
            self._check_faults()
        if self.faults:
            raise DriverError("; ".join(self.faults))

    def clear_faults(self) -> None:
        """Forget recorded faults and re-enable the drives (after the cause is fixed)."""

        with self._lock:
            self.faults.clear()
            for drive in self.all_drives():
                drive.emcy.clear()
                drive.enable()

    # -- monitoring ------------------------------------------------------------------------------
    def _check_faults(self) -> None:
        """Collect new faults; any new one stops every drive at once."""

        if self._collect_faults():
            log.error("wheel drives: %s", "; ".join(self.faults))
            self.stop()

    def _collect_faults(self) -> bool:
        now = self.clock()
        new = False
        for drive in self.all_drives():
            while drive.emcy:
                self.faults.append(drive.emcy.pop(0))
                new = True
            if not drive.enabled:
                continue
            hb = drive.last_heartbeat
            timeout = self.config.heartbeat_timeout_s
            if self.config.heartbeat_ms > 0:
                if hb is None and now - self._started_at > timeout:
                    msg = f"{drive.name}: no heartbeat received"
                elif hb is not None and now - hb > timeout:
                    msg = f"{drive.name}: heartbeat lost ({now - hb:.2f} s since the last)"
                elif drive.heartbeat_state not in (None, 5):
                    msg = f"{drive.name}: left OPERATIONAL (NMT state {drive.heartbeat_state})"
                else:
                    msg = ""
                if msg and msg.split(":")[0] not in {f.split(":")[0] for f in self.faults}:
                    self.faults.append(msg)
                    new = True
        return new

    def _run(self) -> None:
        period = min(0.02, self.config.watchdog_s / 4.0)
        while not self._stop.wait(period):
            with self._lock:
                n_faults = len(self.faults)
                self._check_faults()
                if len(self.faults) > n_faults:
                    continue
                if not self._zeroed and self.clock() - self._last_command > self.config.watchdog_s:
                    log.warning(
                        "wheel drives: no command for %.2f s, stopping", self.config.watchdog_s
                    )
                    self.watchdog_trips += 1
                    self.stop()

    def close(self) -> None:
        """Stop, disable every drive and put the nodes back to PRE-OPERATIONAL."""

        self._stop.set()
        if self._monitor is not None:
            self._monitor.join(timeout=2.0)
        self.stop()
        for drive in self.all_drives():
            drive.disable()
            try:
                drive.node.nmt.state = "PRE-OPERATIONAL"
            except Exception as exc:  # noqa: BLE001
                log.warning("%s: NMT pre-operational failed: %s", drive.name, exc)
