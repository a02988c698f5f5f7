"""An emulated CiA 402 wheel drive for the driver tests: a ``canopen.LocalNode`` on a CAN bus.

The emulator is a device, not a mock of the driver: it has its own object dictionary
(``tests/drivers/data/emulated_drive.eds``, written apart from the driver's built-in one), and
answers SDO, NMT, RPDO1 and heartbeat traffic the way a drive does:

* boot: boot-up message, PRE-OPERATIONAL, NOT READY TO SWITCH ON, then SWITCH ON DISABLED after
  ``timings.boot_s`` - or FAULT with an error code (0x603F) and an EMCY (``fault_at_boot``);
* the CiA 402 power state machine run on controlword *writes* (SDO or RPDO1), each transition
  taking ``timings.transition_s`` (statuswords as drives report them: bit 9 remote, bit 4 voltage
  enabled when ``mains_on``, bit 5 quick stop, bit 10 target reached);
* modes of operation 0x6060 shown in 0x6061 after ``timings.mode_switch_s``;
* a motor that follows the target velocity 0x60FF only in OPERATION ENABLED and mode 3, ramps
  to zero at the quick stop deceleration 0x6085 in QUICK STOP ACTIVE and FAULT REACTION ACTIVE,
  and has no torque in every other state;
* TPDO1 (statusword, velocity actual) on change and on its event timer while OPERATIONAL;
* producer heartbeat 0x1017 (``canopen``'s NMT slave) and consumer heartbeat 0x1016: once a
  watched node's first heartbeat arrived, silence longer than its time is a heartbeat event:
  EMCY 0x8130, error register bit 4, and the abort connection option 0x6007
  (0 nothing, 1 fault, 2 disable voltage, 3 quick stop); leaving OPERATIONAL while enabled
  triggers the same reaction;
* quick stop option code 0x605A: 1..4 end in SWITCH ON DISABLED once stopped, 5..8 stay in
  QUICK STOP ACTIVE (where "enable operation" resumes).

``history`` records every change of (state, velocity actual) with its monotonic time,
``targets`` every target velocity applied, ``events`` what the drive did on its own.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import canopen

__all__ = ["EDS", "DriveEmulator", "DriveTimings", "STATUS_BITS"]

EDS = Path(__file__).resolve().parent / "data" / "emulated_drive.eds"

NRTSO, SOD, RTSO, SO, OE = (
    "NOT READY TO SWITCH ON",
    "SWITCH ON DISABLED",
    "READY TO SWITCH ON",
    "SWITCHED ON",
    "OPERATION ENABLED",
)
QSA, FRA, FAULT = "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT"

#: Low statusword bits of each state (CiA 402 table), before remote/voltage/target bits.
STATUS_BITS = {
    NRTSO: 0x0000,
    SOD: 0x0040 | 0x0020,
    RTSO: 0x0021,
    SO: 0x0023,
    OE: 0x0027,
    QSA: 0x0007,
    FRA: 0x000F | 0x0020,
    FAULT: 0x0008 | 0x0020,
}
REMOTE, VOLTAGE_ENABLED, TARGET_REACHED = 0x0200, 0x0010, 0x0400
HEARTBEAT_ERROR = 0x8130


@dataclass(frozen=True)
class DriveTimings:
    """How long the emulated drive takes (seconds) and how fast its motor is (units/s^2)."""

    boot_s: float = 0.0
    transition_s: float = 0.0
    mode_switch_s: float = 0.0
    acceleration: float = 0.0  # drive units per second squared; 0: the motor follows at once
    tick_s: float = 0.005


class DriveEmulator:
    """One emulated drive on ``network`` (a connected ``canopen.Network`` of its own).

    Args:
        network: the emulator's side of the bus.
        node_id: CANopen node id.
        timings: state machine and motor timing.
        fault_at_boot: power up in FAULT with this error code (0x603F), EMCY sent.
        mains_on: the power stage has its supply (statusword bit 4).
    """

    def __init__(
        self,
        network: canopen.Network,
        node_id: int,
        timings: DriveTimings | None = None,
        fault_at_boot: int | None = None,
        mains_on: bool = True,
    ) -> None:
        self.network = network
        self.node_id = node_id
        self.timings = timings or DriveTimings()
        self.mains_on = mains_on
        self.node = canopen.LocalNode(node_id, canopen.import_od(str(EDS), node_id))
        network.add_node(self.node)
        self.node.add_write_callback(self._on_write)
        network.subscribe(0, self._on_nmt)
        self._lock = threading.RLock()
        self.state = NRTSO
        self.mode = 0
        self.target = 0
        self.actual = 0.0
        self._cw = 0
        self._pending: list[tuple[float, str]] = []
        self._mode_due: tuple[float, int] | None = None
        self._operational = False
        self._consumers: dict[int, int] = {}  # node id -> consumer time (ms)
        self._consumer_sub: dict[int, int] = {}  # node id -> sub-index of 0x1016
        self._last_seen: dict[int, float] = {}
        self._last_tpdo = 0.0
        self.history: list[tuple[float, str, int]] = []
        self.targets: list[tuple[float, int]] = []
        self.events: list[tuple[float, str]] = []
        self.node.nmt.send_command(0x81)  # reset node: boot-up message
        self.node.nmt.send_command(0x80)  # -> PRE-OPERATIONAL
        if fault_at_boot is not None:
            self._store(0x603F, "<H", fault_at_boot)
            self._store(0x1001, "<B", 0x01)
            self._set_state(FAULT)
            self.node.emcy.send(fault_at_boot, 0x01)
        else:
            self._set_state(NRTSO)
            self._pending.append((time.monotonic() + self.timings.boot_s, SOD))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"drive-{node_id}", daemon=True)
        self._thread.start()

    # -- object dictionary -------------------------------------------------------------------
    def _store(self, index: int, fmt: str, value: int, subindex: int = 0) -> None:
        self.node.data_store.setdefault(index, {})[subindex] = struct.pack(fmt, value)

    def _read(self, index: int, fmt: str, subindex: int = 0) -> int:
        return struct.unpack(fmt, self.node.get_data(index, subindex))[0]

    @property
    def statusword(self) -> int:
        sw = STATUS_BITS[self.state] | REMOTE
        if self.mains_on:
            sw |= VOLTAGE_ENABLED
        if self.state == OE and round(self.actual) == self.target:
            sw |= TARGET_REACHED
        return sw

    @property
    def error_code(self) -> int:
        return self._read(0x603F, "<H")

    # -- state ---------------------------------------------------------------------------------
    def _set_state(self, state: str) -> None:
        with self._lock:
            if state != self.state:
                self.events.append((time.monotonic(), f"state {state}"))
            if self.state == FAULT and state == SOD:  # fault reset
                self._store(0x603F, "<H", 0)
                self._store(0x1001, "<B", 0)
                self.node.emcy.send(0x0000, 0)
            self.state = state
            if state not in (OE, QSA, FRA):
                self.actual = 0.0  # no torque
            self._publish(force=True)

    def _publish(self, force: bool = False) -> None:
        sw, actual = self.statusword, round(self.actual)
        self._store(0x6041, "<H", sw)
        self._store(0x606C, "<l", actual)
        if not self.history or self.history[-1][1:] != (self.state, actual):
            self.history.append((time.monotonic(), self.state, actual))
        now = time.monotonic()
        if self._operational and (force or now - self._last_tpdo >= 0.01):
            tpdo = self.node.tpdo[1]
            if tpdo.enabled:
                for var in tpdo:
                    if var.index == 0x6041:
                        var.raw = sw
                    elif var.index == 0x606C:
                        var.raw = actual
                tpdo.transmit()
                self._last_tpdo = now

    def _path(self, cw: int, previous: int) -> list[str]:
        """The states a controlword command leads through, from the current state."""

        s = self.state
        if s == FAULT:
            return [SOD] if cw & 0x80 and not previous & 0x80 else []
        if s in (NRTSO, FRA):
            return []
        if not cw & 0x02:  # disable voltage
            return [SOD] if s in (RTSO, SO, OE, QSA) else []
        if not cw & 0x04:  # quick stop
            return [QSA] if s == OE else [SOD] if s in (RTSO, SO) else []
        if not cw & 0x01:  # shutdown
            return [RTSO] if s in (SOD, SO, OE) else []
        if not cw & 0x08:  # switch on / disable operation
            return [SO] if s in (RTSO, OE) else []
        if s == RTSO:  # switch on + enable operation
            return [SO, OE]
        if s == SO or (s == QSA and 5 <= self._read(0x605A, "<h") <= 8):
            return [OE]
        return []

    def _schedule(self, states: list[str]) -> None:
        if states == [state for _, state in self._pending]:
            return  # the same command again: the transitions under way go on
        due = time.monotonic()
        self._pending = []
        for state in states:
            due += self.timings.transition_s
            self._pending.append((due, state))

    def _on_write(self, index: int, subindex: int, od: object, data: bytes) -> None:
        with self._lock:
            if index == 0x6040:
                (cw,) = struct.unpack("<H", bytes(data))
                previous, self._cw = self._cw, cw
                self._schedule(self._path(cw, previous))
                self._apply_due(time.monotonic())
            elif index == 0x6060:
                (mode,) = struct.unpack("<b", bytes(data))
                self._mode_due = (time.monotonic() + self.timings.mode_switch_s, mode)
            elif index == 0x60FF:
                (self.target,) = struct.unpack("<l", bytes(data))
                self.targets.append((time.monotonic(), self.target))
            elif index == 0x1016 and subindex > 0:
                (entry,) = struct.unpack("<L", bytes(data))
                self._watch(subindex, (entry >> 16) & 0x7F, entry & 0xFFFF)

    def _watch(self, subindex: int, node_id: int, time_ms: int) -> None:
        self._consumers = {
            n: t for n, t in self._consumers.items() if self._consumer_sub.get(n) != subindex
        }
        if node_id and time_ms:
            self._consumers[node_id] = time_ms
            self._consumer_sub[node_id] = subindex
            self.network.subscribe(0x700 + node_id, self._on_heartbeat)

    def _on_heartbeat(self, can_id: int, data: bytes, timestamp: float) -> None:
        self._last_seen[can_id - 0x700] = time.monotonic()

    def _on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        operational = self.node.nmt.state == "OPERATIONAL"
        with self._lock:
            if operational and not self._operational:
                self._operational = True
                self.node.rpdo.read()
                self.node.tpdo.read()
                for pdo in self.node.rpdo.map.values():
                    pdo.callbacks = [self._on_rpdo]
                tpdo = self.node.tpdo[1]
                if tpdo.enabled and tpdo.event_timer:
                    tpdo.start(tpdo.event_timer / 1000.0)
                self._publish(force=True)
            elif not operational and self._operational:
                self._operational = False
                self.node.tpdo.stop()
                if self.state == OE:
                    self._abort_connection("left OPERATIONAL")

    def _on_rpdo(self, pdo: canopen.pdo.PdoMap) -> None:
        if not self._operational:
            return
        for var in pdo:
            self.node.set_data(var.index, var.subindex, var.get_data())

    # -- what the drive does by itself -------------------------------------------------------------
    def _abort_connection(self, why: str) -> None:
        option = self._read(0x6007, "<h")
        self.events.append((time.monotonic(), f"{why}: abort connection option {option}"))
        if option == 1:
            self._store(0x603F, "<H", HEARTBEAT_ERROR)
            self._pending = [(time.monotonic(), FAULT)]
            self._set_state(FRA)
        elif option == 2:
            self._pending = []
            self._set_state(SOD)
        elif option == 3 and self.state == OE:
            self._pending = []
            self._set_state(QSA)

    def _heartbeat_event(self, node_id: int, silent_s: float) -> None:
        self.events.append((time.monotonic(), f"heartbeat event: node {node_id} {silent_s:.3f} s"))
        self._store(0x1001, "<B", self._read(0x1001, "<B") | 0x10)
        self.node.emcy.send(HEARTBEAT_ERROR, self._read(0x1001, "<B"))
        if self.state in (OE, QSA):
            self._abort_connection(f"heartbeat of node {node_id} lost")

    def _ramp(self, goal: float, rate: float, dt: float) -> None:
        if rate <= 0.0:
            self.actual = goal
        elif self.actual < goal:
            self.actual = min(goal, self.actual + rate * dt)
        else:
            self.actual = max(goal, self.actual - rate * dt)

    def _apply_due(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            _, state = self._pending.pop(0)
            self._set_state(state)

    def _step(self, now: float, dt: float) -> None:
        self._apply_due(now)
        if self._mode_due is not None and self._mode_due[0] <= now:
            self.mode = self._mode_due[1]
            self._store(0x6061, "<b", self.mode)
            self._mode_due = None
        for node_id, time_ms in list(self._consumers.items()):
            seen = self._last_seen.get(node_id)
            if seen is not None and now - seen > time_ms / 1000.0:
                del self._last_seen[node_id]  # re-armed by the next heartbeat
                self._heartbeat_event(node_id, now - seen)
        if self.state == OE:
            goal = float(self.target) if self.mode == 3 else 0.0
            self._ramp(goal, self.timings.acceleration, dt)
        elif self.state in (QSA, FRA):
            self._ramp(0.0, float(self._read(0x6085, "<L")), dt)
            if self.actual == 0.0:
                if self.state == FRA:
                    self._set_state(FAULT)
                elif 0 <= self._read(0x605A, "<h") <= 4:
                    self._set_state(SOD)
        self._publish()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self.timings.tick_s):
            now = time.monotonic()
            with self._lock:
                self._step(now, now - last)
            last = now

    # -- what a test does to the drive -----------------------------------------------------------
    def fault(self, code: int = 0x2310) -> None:
        """Trip the drive (default: continuous over current): FAULT, no torque, EMCY sent."""

        with self._lock:
            self._store(0x603F, "<H", code)
            self._store(0x1001, "<B", 0x01)
            self._pending = []
            self._set_state(FAULT)
        self.node.emcy.send(code, 0x01)

    def lose_heartbeat(self) -> None:
        """Stop producing heartbeats (cable cut, drive reset or power loss)."""

        self.node.nmt.stop_heartbeat()

    def stopped_since(self, t0: float) -> float | None:
        """The first time after ``t0`` at which the motor stood still (velocity actual 0)."""

        for t, _state, actual in self.history:
            if t >= t0 and actual == 0:
                return t
        return None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.node.nmt.stop_heartbeat()
        self.node.tpdo.stop()
