"""One CiA 402 wheel drive in profile velocity mode, and the read-only probe of a drive.

:class:`CiA402Drive` brings one node up with the ``canopen`` package (``BaseNode402`` for the
power state machine, its timeouts set on this node from the hardware file):

1. :meth:`~CiA402Drive.configure`, by SDO in PRE-OPERATIONAL: producer heartbeat time 0x1017;
   consumer heartbeat 0x1016 sub 1 (the master's node id and time, so the drive stops by itself
   when this computer or the bus goes away); abort connection option 0x6007 (what it does then);
   RPDO1 = controlword + target velocity, TPDO1 = statusword + velocity actual value.
2. :meth:`~CiA402Drive.enable`: a drive in FAULT is refused with its error code (0x603F) and
   what it means, unless fault resets are allowed; NMT start, target 0, mode 3 confirmed in
   0x6061, the controlword through the CiA 402 states to OPERATION ENABLED, and a heartbeat that
   confirms OPERATIONAL.

:func:`probe_drive` reads a node's identity and state without changing anything, or resets a
fault when asked (``gh-bt probe motors [--clear-faults]``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import canopen
from canopen.profiles.p402 import BaseNode402

from gh_bt.drivers.cia402 import (
    ABORT_CONNECTION,
    CONSUMER_HEARTBEAT_TIME,
    CONTROLWORD,
    DEVICE_TYPE,
    ERROR_CODE,
    HEARTBEAT_TIME,
    MODES_DISPLAY,
    MODES_OF_OPERATION,
    PROFILE_VELOCITY_MODE,
    STATUSWORD,
    TARGET_VELOCITY,
    VELOCITY_ACTUAL,
    fault_meaning,
    state_name,
    velocity_drive_od,
)
from gh_bt.drivers.drive_config import DriveBusConfig, WheelDrive
from gh_bt.errors import DriverError

__all__ = ["FAULT_STATES", "CiA402Drive", "DriveStatus", "clear_fault", "probe_drive"]

log = logging.getLogger(__name__)

FAULT_STATES = ("FAULT", "FAULT REACTION ACTIVE")
CLEAR_FAULTS_HINT = (
    "fix the cause, then reset it with `gh-bt probe motors --clear-faults` "
    "(or set drives.clear_faults_on_start: true)"
)


class CiA402Drive:
    """One CiA 402 drive node in profile velocity mode (see the module docstring).

    Args:
        network: a connected ``canopen.Network``.
        wheel: the wheel's name, node id and inversion.
        config: units, timing and supervision of the drives.
        clock: monotonic seconds (heartbeat times).
    """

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
        self._set_timeouts()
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

    def _set_timeouts(self) -> None:
        """canopen's state-machine timeouts for this node (instance attributes, not the class's):
        a drive may take up to ``enable_timeout_s`` for a mode switch, a fault reset, one state
        transition and the way to OPERATION ENABLED."""

        t = self.config.enable_timeout_s
        self.node.TIMEOUT_SWITCH_STATE_FINAL = t
        self.node.TIMEOUT_SWITCH_STATE_SINGLE = t
        self.node.TIMEOUT_RESET_FAULT = t
        self.node.TIMEOUT_SWITCH_OP_MODE = t
        tpdo_s = 3.0 * self.config.tpdo_event_ms / 1000.0
        self.node.TIMEOUT_CHECK_TPDO = max(BaseNode402.TIMEOUT_CHECK_TPDO, tpdo_s)
        self.node.sdo.RESPONSE_TIMEOUT = self.config.sdo_timeout_s

    def _on_heartbeat(self, state: int) -> None:
        self.last_heartbeat = self.clock()
        self.heartbeat_state = state

    def _on_emcy(self, error: canopen.emcy.EmcyError) -> None:
        if error.code & 0xFF00 == 0:
            return  # error reset
        self.emcy.append(f"{self.name} emergency 0x{error.code:04X} ({fault_meaning(error.code)})")

    def _sdo(self, what: str, fn: Callable[[], Any]) -> Any:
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

    def _write(self, what: str, index: int, value: int, subindex: int | None = None) -> None:
        sdo = self.node.sdo
        if index not in self.node.object_dictionary:
            raise DriverError(
                f"{self.name}: the object dictionary has no 0x{index:04X} ({what}); "
                "use the drive's EDS (drives.eds) or see docs/hardware.md"
            )
        var = sdo[index] if subindex is None else sdo[index][subindex]
        self._sdo(what, lambda: setattr(var, "raw", value))

    def configure(self) -> None:
        """Heartbeats, abort connection option and PDO mapping over SDO (PRE-OPERATIONAL)."""

        cfg = self.config
        self._write("heartbeat time", HEARTBEAT_TIME, cfg.heartbeat_ms)
        if cfg.consumer_ms:
            entry = (cfg.master_node_id << 16) | cfg.consumer_ms
            self._write("consumer heartbeat time", CONSUMER_HEARTBEAT_TIME, entry, subindex=1)
        if cfg.abort_connection_code is not None:
            self._write("abort connection option", ABORT_CONNECTION, cfg.abort_connection_code)

        def pdos() -> None:
            self.node.tpdo.read()
            tpdo = self.node.tpdo[1]
            tpdo.clear()
            tpdo.add_variable(STATUSWORD)
            tpdo.add_variable(VELOCITY_ACTUAL)
            tpdo.trans_type = 255
            tpdo.event_timer = cfg.tpdo_event_ms
            tpdo.enabled = True
            self.node.tpdo.save()
            if cfg.use_rpdo:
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

    def enable(self, reset_faults: bool = False) -> None:
        """NMT start, profile velocity mode, controlword to OPERATION ENABLED, target 0; then
        wait for a heartbeat that confirms OPERATIONAL.

        A drive in FAULT raises :class:`DriverError` with its error code and meaning unless
        ``reset_faults`` (then the fault is reset on the way, by canopen's state machine).
        """

        self.heartbeat_state = None
        sdo = self.node.sdo
        statusword = self._sdo("statusword", lambda: sdo[STATUSWORD].raw)
        self.node.tpdo_values[STATUSWORD] = statusword  # the truth before the first TPDO
        if state_name(statusword) in FAULT_STATES:
            code = self._sdo("error code", lambda: sdo[ERROR_CODE].raw)
            what = f"error code 0x{code:04X} ({fault_meaning(code)})"
            if not reset_faults:
                raise DriverError(
                    f"{self.name} is in {state_name(statusword)} at start "
                    f"(statusword 0x{statusword:04X}), {what}: {CLEAR_FAULTS_HINT}"
                )
            log.warning("%s: resetting the fault, %s", self.name, what)
            self._sdo("controlword", lambda: setattr(sdo[CONTROLWORD], "raw", 0))  # edge next
        self.node.nmt.state = "OPERATIONAL"
        self.set_wheel_speed(0.0)
        self._sdo(
            "modes of operation",
            lambda: setattr(sdo[MODES_OF_OPERATION], "raw", PROFILE_VELOCITY_MODE),
        )
        deadline = time.monotonic() + self.config.enable_timeout_s
        while self._sdo("mode display", lambda: sdo[MODES_DISPLAY].raw) != PROFILE_VELOCITY_MODE:
            if time.monotonic() > deadline:
                raise DriverError(
                    f"{self.name} does not accept profile velocity mode (3) within "
                    f"{self.config.enable_timeout_s:g} s (drives.enable_timeout_s)"
                )
            time.sleep(0.01)
        try:
            self.node.state = "OPERATION ENABLED"
        except RuntimeError:
            raise DriverError(
                f"{self.name} did not reach OPERATION ENABLED within "
                f"{self.config.enable_timeout_s:g} s (drives.enable_timeout_s; state "
                f"{self.node.state}, statusword 0x{self.node.statusword:04X})"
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

    def reported_state(self) -> str:
        """The CiA 402 state of the last statusword received (TPDO1)."""

        return state_name(int(self.node.tpdo_values.get(STATUSWORD, 0)))

    def disable(self) -> None:
        """Target 0, controlword "shutdown" (READY TO SWITCH ON: power stage off), and the
        consumer heartbeat off, so that the master's heartbeat may end without a drive fault."""

        if not self.answering or not self.configured:
            self.enabled = False
            return
        try:
            self.set_wheel_speed(0.0)
            self.node.controlword = 0x0006
            if self.config.consumer_ms:
                self._write("consumer heartbeat time", CONSUMER_HEARTBEAT_TIME, 0, subindex=1)
        except (DriverError, canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
            log.warning("%s: disable failed: %s", self.name, exc)
        self.enabled = False


@dataclass(frozen=True)
class DriveStatus:
    """What :func:`probe_drive` read from one node (None: not read)."""

    node_id: int
    answering: bool
    device_type: int | None = None
    statusword: int | None = None
    heartbeat_ms: int | None = None
    error_code: int | None = None
    abort: str | None = None
    #: a fault reset was tried: the statusword before it (None: not tried)
    reset_from: int | None = None

    @property
    def state(self) -> str | None:
        return None if self.statusword is None else state_name(self.statusword)

    @property
    def faulted(self) -> bool:
        return self.state in FAULT_STATES

    def fault(self) -> str | None:
        """The error code and its meaning, for a drive in FAULT."""

        if not self.faulted or self.error_code is None:
            return None
        return f"0x{self.error_code:04X} ({fault_meaning(self.error_code)})"

    def to_dict(self) -> dict[str, Any]:
        """The JSON record of ``gh-bt probe motors --json`` (without node and wheel)."""

        out: dict[str, Any] = {"answering": self.answering}
        if self.device_type is not None:
            out["device_type"] = f"0x{self.device_type:08X}"
        if self.statusword is not None:
            out["statusword"] = f"0x{self.statusword:04X}"
            out["state"] = self.state
        if self.heartbeat_ms is not None:
            out["heartbeat_ms"] = self.heartbeat_ms
        if self.error_code is not None:
            out["error_code"] = f"0x{self.error_code:04X}"
        if self.faulted and self.error_code is not None:
            out["fault"] = fault_meaning(self.error_code)
        if self.reset_from is not None:
            out["fault_reset_from"] = f"0x{self.reset_from:04X}"
        if self.abort is not None:
            out["abort"] = self.abort
        return out


def _read(node: canopen.RemoteNode) -> DriveStatus:
    sdo = node.sdo
    got: dict[str, int] = {}
    try:
        for key, index in (
            ("device_type", DEVICE_TYPE),
            ("statusword", STATUSWORD),
            ("heartbeat_ms", HEARTBEAT_TIME),
            ("error_code", ERROR_CODE),
        ):
            got[key] = sdo[index].raw
    except canopen.SdoCommunicationError:
        if not got:
            return DriveStatus(node.id, answering=False)
        return DriveStatus(node.id, True, abort="stopped answering", **got)
    except canopen.SdoAbortedError as exc:
        return DriveStatus(node.id, True, abort=str(exc), **got)
    return DriveStatus(node.id, True, **got)


def clear_fault(node: canopen.RemoteNode, timeout_s: float = 1.0) -> DriveStatus:
    """Reset a drive's fault (controlword 0x00 then 0x80: a rising edge of bit 7, then 0x00
    again), wait up to ``timeout_s`` for it to leave FAULT, and read it again. Nothing is
    enabled: the drive ends in SWITCH ON DISABLED, or still in FAULT if the cause remains."""

    before = _read(node)
    if not before.faulted or before.statusword is None:
        return before
    for value in (0x00, 0x80):
        node.sdo[CONTROLWORD].raw = value
    deadline = time.monotonic() + timeout_s
    while state_name(node.sdo[STATUSWORD].raw) in FAULT_STATES and time.monotonic() < deadline:
        time.sleep(0.01)
    node.sdo[CONTROLWORD].raw = 0x00
    return replace(_read(node), reset_from=before.statusword)


def probe_drive(
    network: canopen.Network,
    node_id: int,
    eds: Path | None = None,
    clear_faults: bool = False,
) -> DriveStatus:
    """Read device type, statusword, heartbeat time and error code of one node by SDO (read
    only); with ``clear_faults``, a drive in FAULT gets a fault reset (:func:`clear_fault`)."""

    node = canopen.RemoteNode(node_id, str(eds) if eds else velocity_drive_od(node_id))
    network.add_node(node)
    try:
        if clear_faults:
            try:
                return clear_fault(node)
            except canopen.SdoCommunicationError:
                return _read(node)
            except canopen.SdoAbortedError as exc:
                return DriveStatus(node_id, True, abort=f"fault reset refused: {exc}")
        return _read(node)
    finally:
        del network[node_id]
