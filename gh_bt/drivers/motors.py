"""Wheel drives over CANopen (CiA 402 profile velocity mode), one node per wheel.

:class:`WheelDrives` runs all drives of the robot on one bus:

* at start it sends this computer's heartbeat (CAN id 0x700 + ``master_node_id``, NMT state
  OPERATIONAL, every ``master_heartbeat_ms``) with python-can's periodic send, then brings every
  drive up in parallel, one thread each (:class:`~gh_bt.drivers.drive.CiA402Drive`: heartbeats,
  consumer heartbeat 0x1016, abort connection option 0x6007, PDO mapping, fault check, NMT
  start, mode 3, OPERATION ENABLED), so eight drives take about as long as the slowest one;
* while running it converts wheel speeds (rad/s, positive rolls the robot forward) into the
  drive's velocity unit (:class:`DriveUnits`), applies per-wheel inversion, and watches every
  drive: its heartbeat, its EMCY messages and its statusword (TPDO1). A watchdog thread commands
  zero on every drive when no command arrived for ``watchdog_s``, so the robot stops if the
  executive stops sending; and the drives stop by themselves (their consumer heartbeat) if this
  process or the bus dies;
* faults (EMCY, a lost heartbeat, a drive leaving OPERATIONAL or OPERATION ENABLED) stop all
  drives and are raised as :class:`~gh_bt.errors.DriverError` naming the node on the next
  command;
* the bus itself is watched too (:class:`BusWatch`): a CAN error frame saying the controller
  went bus-off or error-passive (SocketCAN delivers them; python-can's ``socketcan`` interface
  asks for all error classes), or an interface whose ``bus.state`` reports ``ERROR`` or
  ``PASSIVE`` (PCAN, Kvaser, ...), is a fault like a drive's: every drive is told to stop (a
  bus-off controller cannot send that; the drives then stop on their consumer heartbeat) and
  the next command raises :class:`~gh_bt.errors.DriverError`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import can
import canopen

from gh_bt.drivers.cia402 import TARGET_VELOCITY
from gh_bt.drivers.drive import CiA402Drive
from gh_bt.drivers.drive_config import (
    VELOCITY_UNITS,
    WHEELS,
    DriveBusConfig,
    DriveUnits,
    WheelDrive,
)
from gh_bt.errors import DriverError
from gh_bt.messages import WheelSet

__all__ = [
    "BUS_OFF",
    "ERROR_PASSIVE",
    "VELOCITY_UNITS",
    "BusWatch",
    "WHEELS",
    "CiA402Drive",
    "DriveBusConfig",
    "DriveUnits",
    "WheelDrive",
    "WheelDrives",
]

log = logging.getLogger(__name__)

NMT_OPERATIONAL = 0x05

# Linux SocketCAN error frames (include/uapi/linux/can/error.h): the error class is in the
# identifier, the controller's state in data[1]
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20
BUS_OFF = "drive bus: CAN bus-off (the CAN controller left the bus after too many errors)"
ERROR_PASSIVE = "drive bus: CAN controller error-passive (more than 127 errors counted)"


def bus_error(msg: can.Message) -> str | None:
    """What a CAN error frame says about the controller's state that stops the drives: bus-off
    or error-passive (None for other error frames and for data frames)."""

    if not msg.is_error_frame:
        return None
    if msg.arbitration_id & CAN_ERR_BUSOFF:
        return BUS_OFF
    data = bytes(msg.data)
    passive = CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE
    if msg.arbitration_id & CAN_ERR_CRTL and len(data) > 1 and data[1] & passive:
        side = "transmit" if data[1] & CAN_ERR_CRTL_TX_PASSIVE else "receive"
        return f"{ERROR_PASSIVE}, {side} side"
    return None


class BusWatch(can.Listener):
    """Watches the drive bus for bus-off and error-passive (see the module docstring); added to
    the network's notifier, it only records what it sees (:meth:`take`)."""

    def __init__(self, bus: Any = None) -> None:
        self.bus = bus
        self._seen: list[str] = []
        self._lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        why = bus_error(msg)
        if why is not None:
            with self._lock:
                self._seen.append(why)

    def poll_state(self) -> None:
        """Ask the interface for its state (interfaces without one report ACTIVE)."""

        if self.bus is None:
            return
        try:
            state = self.bus.state
        except Exception:  # noqa: BLE001 - an interface that cannot say is not a fault
            return
        if state is can.BusState.ERROR:
            why = f"{BUS_OFF}; the interface reports state ERROR"
        elif state is can.BusState.PASSIVE:
            why = f"{ERROR_PASSIVE}; the interface reports state PASSIVE"
        else:
            return
        with self._lock:
            self._seen.append(why)

    def take(self) -> list[str]:
        """What was seen since the last call, each once."""

        with self._lock:
            seen, self._seen = self._seen, []
        return list(dict.fromkeys(seen))


class WheelDrives:
    """All wheel drives on one bus: outer (mecanum) and inner (rail) sets, watchdog, monitoring.

    Args:
        network: a connected ``canopen.Network``.
        config: nodes, units, timing and supervision.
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
        if config.master_node_id in ids:
            raise DriverError(f"the master's node id {config.master_node_id} is a drive's too")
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
        self._heartbeat: canopen.network.PeriodicMessageTask | None = None
        self.bus_watch = BusWatch(getattr(network, "bus", None))
        notifier = getattr(network, "notifier", None)
        if notifier is not None:
            notifier.add_listener(self.bus_watch)

    def all_drives(self) -> list[CiA402Drive]:
        return [d for ws in WheelSet for d in self.drives[ws].values()]

    def start(self, clear_faults: bool | None = None) -> None:
        """Send the master heartbeat, bring every drive up in parallel, then start the
        watchdog/monitor thread. Raises one :class:`DriverError` naming every drive that
        failed. ``clear_faults`` (default: the config's ``clear_faults_on_start``) allows
        resetting drives that are in FAULT; otherwise they are refused with their error code."""

        reset = self.config.clear_faults_on_start if clear_faults is None else clear_faults
        self._start_heartbeat()
        drives = self.all_drives()
        errors: list[str] = []

        def bring_up(drive: CiA402Drive) -> None:
            drive.configure()
            drive.enable(reset_faults=reset)

        with ThreadPoolExecutor(max(1, len(drives)), thread_name_prefix="drive-up") as pool:
            futures = [(d, pool.submit(bring_up, d)) for d in drives]
            for drive, future in futures:
                exc = future.exception()
                if isinstance(exc, DriverError):
                    errors.append(str(exc))
                elif exc is not None:
                    errors.append(f"{drive.name}: {type(exc).__name__}: {exc}")
        if errors:
            raise DriverError("; ".join(errors))
        self._started_at = self.clock()
        self._last_command = self.clock()
        self._monitor = threading.Thread(target=self._run, name="wheel-drives", daemon=True)
        self._monitor.start()

    def _start_heartbeat(self) -> None:
        if self._heartbeat is not None:
            return
        cfg = self.config
        self._heartbeat = self.network.send_periodic(
            0x700 + cfg.master_node_id, bytes([NMT_OPERATIONAL]), cfg.master_heartbeat_ms / 1000.0
        )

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
        """Forget recorded faults and re-enable the drives, resetting drive faults (the
        operator's decision, after the cause is fixed)."""

        with self._lock:
            self.faults.clear()
            for drive in self.all_drives():
                drive.emcy.clear()
                drive.enable(reset_faults=True)

    # -- monitoring ------------------------------------------------------------------------------
    def _check_faults(self) -> None:
        """Collect new faults; any new one stops every drive at once."""

        if self._collect_faults():
            log.error("wheel drives: %s", "; ".join(self.faults))
            self.stop()

    def _supervision(self, drive: CiA402Drive, now: float) -> str:
        """Why an enabled drive is not fit to drive ("" if it is)."""

        state = drive.reported_state()
        if state != "OPERATION ENABLED":
            sw = int(drive.node.tpdo_values.get(0x6041, 0))
            return f"{drive.name}: left OPERATION ENABLED ({state}, statusword 0x{sw:04X})"
        if self.config.heartbeat_ms <= 0:
            return ""
        hb = drive.last_heartbeat
        timeout = self.config.heartbeat_timeout_s
        if hb is None and now - self._started_at > timeout:
            return f"{drive.name}: no heartbeat received"
        if hb is not None and now - hb > timeout:
            return f"{drive.name}: heartbeat lost ({now - hb:.2f} s since the last)"
        if drive.heartbeat_state not in (None, NMT_OPERATIONAL):
            return f"{drive.name}: left OPERATIONAL (NMT state {drive.heartbeat_state})"
        return ""

    def _collect_faults(self) -> bool:
        now = self.clock()
        new = False
        self.bus_watch.poll_state()
        for why in self.bus_watch.take():
            if why not in self.faults:
                self.faults.append(why)
                new = True
        for drive in self.all_drives():
            while drive.emcy:
                self.faults.append(drive.emcy.pop(0))
                new = True
            if not drive.enabled:
                continue
            msg = self._supervision(drive, now)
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
        """Stop, disable every drive (consumer heartbeat off), put the nodes back to
        PRE-OPERATIONAL, then end the master heartbeat."""

        self._stop.set()
        if self._monitor is not None:
            self._monitor.join(timeout=2.0)
        notifier = getattr(self.network, "notifier", None)
        if notifier is not None and self.bus_watch in notifier.listeners:
            notifier.remove_listener(self.bus_watch)
        self.stop()
        for drive in self.all_drives():
            drive.disable()
            try:
                drive.node.nmt.state = "PRE-OPERATIONAL"
            except Exception as exc:  # noqa: BLE001
                log.warning("%s: NMT pre-operational failed: %s", drive.name, exc)
        if self._heartbeat is not None:
            try:
                self._heartbeat.stop()
            except Exception as exc:  # noqa: BLE001 - the bus may already be gone
                log.warning("stopping the master heartbeat failed: %s", exc)
            self._heartbeat = None
