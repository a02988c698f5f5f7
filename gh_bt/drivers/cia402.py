"""CiA 402 profile-velocity object dictionary, and a fake drive that answers like a real one.

:func:`velocity_drive_od` builds the objects a wheel drive in profile velocity mode needs
(CiA 301 communication objects plus the CiA 402 ones below); the master uses it when no vendor
EDS is given, and :class:`FakeCiA402Drive` serves it from a ``canopen.LocalNode`` on a
python-can bus, so the driver is tested against SDO, PDO, NMT, heartbeat and EMCY traffic as a
drive produces it, not against mocks.

=========  ====================================  ======  ==========
index      object                                type    access
=========  ====================================  ======  ==========
0x1000     device type (0x00020192: CiA 402)     U32     ro
0x1001     error register                        U8      ro
0x1016/01  consumer heartbeat time (node, ms)    U32     rw
0x1017     producer heartbeat time (ms)          U16     rw
0x1018     identity (vendor, product, rev, sn)   U32     ro
0x1400/01  RPDO1 communication / mapping         rec     rw
0x1600
0x1800/01  TPDO1 communication / mapping         rec     rw
0x1A00
0x6007     abort connection option code          I16     rw
0x603F     error code                            U16     ro
0x6040     controlword                           U16     rw
0x6041     statusword                            U16     ro
0x6060     modes of operation (3 = profile vel)  I8      rw
0x6061     modes of operation display            I8      ro
0x606C     velocity actual value                 I32     ro
0x60FF     target velocity                       I32     rw
0x6502     supported drive modes                 U32     ro
=========  ====================================  ======  ==========

:func:`state_name` reads a statusword with canopen's ``State402`` masks, and
:func:`fault_meaning` says what an error code (0x603F, EMCY) means.
"""

from __future__ import annotations

import struct
import threading
import time

import canopen
from canopen import objectdictionary as od
from canopen.profiles.p402 import State402

CONTROLWORD = 0x6040
STATUSWORD = 0x6041
MODES_OF_OPERATION = 0x6060
MODES_DISPLAY = 0x6061
VELOCITY_ACTUAL = 0x606C
TARGET_VELOCITY = 0x60FF
ERROR_CODE = 0x603F
HEARTBEAT_TIME = 0x1017
CONSUMER_HEARTBEAT_TIME = 0x1016
ABORT_CONNECTION = 0x6007
DEVICE_TYPE = 0x1000
PROFILE_VELOCITY_MODE = 3
HEARTBEAT_ERROR = 0x8130

#: Error codes of CiA 301 and CiA 402 (IEC 61800-7-201) that wheel drives commonly report.
FAULT_CODES = {
    0x1000: "generic error",
    0x2310: "continuous over current",
    0x2320: "short circuit or earth leakage",
    0x3210: "DC link over-voltage",
    0x3220: "DC link under-voltage",
    0x4210: "excess temperature of the device",
    0x4310: "excess temperature of the drive",
    0x6010: "software reset (watchdog)",
    0x6320: "parameter error",
    0x7121: "motor blocked",
    0x7300: "sensor error",
    0x7305: "incremental sensor 1 fault",
    0x7500: "communication error",
    0x8110: "CAN overrun (messages lost)",
    0x8120: "CAN in error passive mode",
    HEARTBEAT_ERROR: (
        "heartbeat or life guard error: the drive lost a heartbeat it watches (the computer "
        "stopped, or the bus was cut)"
    ),
    0x8140: "recovered from bus off",
    0x8611: "following error",
    0x9000: "external error",
}


def state_name(statusword: int) -> str:
    """The CiA 402 state a statusword reports (canopen's ``State402`` masks), or UNKNOWN."""

    for state, (mask, bits) in State402.SW_MASK.items():
        if statusword & mask == bits:
            return state
    return "UNKNOWN"


def fault_meaning(code: int) -> str:
    """What an error code (0x603F or EMCY) means: CiA 402's name, else canopen's class."""

    if code in FAULT_CODES:
        return FAULT_CODES[code]
    kind = canopen.emcy.EmcyError(code, 0, b"", 0.0).get_desc().lower()
    return f"{kind or 'unlisted'} error, code not in the CiA 402 list (see the drive manual)"


#: Statusword of each CiA 402 state (bit 9 "remote" set, as drives under CAN control report).
STATUSWORDS = {
    "NOT READY TO SWITCH ON": 0x0200,
    "SWITCH ON DISABLED": 0x0240,
    "READY TO SWITCH ON": 0x0221,
    "SWITCHED ON": 0x0223,
    "OPERATION ENABLED": 0x0227,
    "QUICK STOP ACTIVE": 0x0207,
    "FAULT": 0x0208,
}


def _var(
    name: str,
    index: int,
    subindex: int,
    data_type: int,
    access: str,
    default: int = 0,
    mappable: bool = False,
) -> od.ODVariable:
    v = od.ODVariable(name, index, subindex)
    v.data_type = data_type
    v.access_type = access
    v.default = default
    v.pdo_mappable = mappable
    return v


def _pdo_records(
    d: od.ObjectDictionary, com: int, cob_id: int, mapping: list[int], tpdo: bool
) -> None:
    kind = "TPDO" if tpdo else "RPDO"
    n = (com & 0xFF) + 1
    rec = od.ODRecord(f"{kind}{n} communication parameter", com)
    rec.add_member(
        _var("Highest sub-index supported", com, 0, od.UNSIGNED8, "const", 6 if tpdo else 5)
    )
    rec.add_member(_var("COB-ID", com, 1, od.UNSIGNED32, "rw", cob_id))
    rec.add_member(_var("Transmission type", com, 2, od.UNSIGNED8, "rw", 255))
    rec.add_member(_var("Inhibit time", com, 3, od.UNSIGNED16, "rw", 0))
    rec.add_member(_var("Event timer", com, 5, od.UNSIGNED16, "rw", 0))
    if tpdo:
        rec.add_member(_var("SYNC start value", com, 6, od.UNSIGNED8, "rw", 0))
    d.add_object(rec)
    mindex = com + 0x200
    mrec = od.ODRecord(f"{kind}{n} mapping parameter", mindex)
    mrec.add_member(_var("Number of mapped objects", mindex, 0, od.UNSIGNED8, "rw", len(mapping)))
    for i in range(8):
        value = mapping[i] if i < len(mapping) else 0
        mrec.add_member(_var(f"Mapped object {i + 1}", mindex, i + 1, od.UNSIGNED32, "rw", value))
    d.add_object(mrec)


def velocity_drive_od(node_id: int) -> od.ObjectDictionary:
    """The object dictionary of a CiA 402 drive in profile velocity mode (see module table)."""

    d = od.ObjectDictionary()
    d.node_id = node_id
    d.add_object(_var("Device type", 0x1000, 0, od.UNSIGNED32, "ro", 0x00020192))
    d.add_object(_var("Error register", 0x1001, 0, od.UNSIGNED8, "ro", 0, mappable=True))
    consumer = od.ODArray("Consumer heartbeat time", CONSUMER_HEARTBEAT_TIME)
    consumer.add_member(
        _var("Highest sub-index supported", CONSUMER_HEARTBEAT_TIME, 0, od.UNSIGNED8, "ro", 1)
    )
    consumer.add_member(
        _var("Consumer heartbeat time 1", CONSUMER_HEARTBEAT_TIME, 1, od.UNSIGNED32, "rw", 0)
    )
    d.add_object(consumer)
    d.add_object(_var("Producer heartbeat time", HEARTBEAT_TIME, 0, od.UNSIGNED16, "rw", 0))
    ident = od.ODRecord("Identity object", 0x1018)
    ident.add_member(_var("Highest sub-index supported", 0x1018, 0, od.UNSIGNED8, "const", 4))
    for sub, name in enumerate(
        ("Vendor-ID", "Product code", "Revision number", "Serial number"), 1
    ):
        ident.add_member(_var(name, 0x1018, sub, od.UNSIGNED32, "ro", 0))
    d.add_object(ident)
    # RPDO1: controlword + target velocity; TPDO1: statusword + velocity actual value
    _pdo_records(d, 0x1400, 0x200 + node_id, [0x60400010, 0x60FF0020], tpdo=False)
    _pdo_records(d, 0x1800, 0x180 + node_id, [0x60410010, 0x606C0020], tpdo=True)
    d.add_object(_var("Abort connection option code", ABORT_CONNECTION, 0, od.INTEGER16, "rw", 1))
    d.add_object(_var("Error code", ERROR_CODE, 0, od.UNSIGNED16, "ro", 0, mappable=True))
    d.add_object(_var("Controlword", CONTROLWORD, 0, od.UNSIGNED16, "rw", 0, mappable=True))
    d.add_object(_var("Statusword", STATUSWORD, 0, od.UNSIGNED16, "ro", 0x0200, mappable=True))
    d.add_object(_var("Modes of operation", MODES_OF_OPERATION, 0, od.INTEGER8, "rw", 0, True))
    d.add_object(_var("Modes of operation display", MODES_DISPLAY, 0, od.INTEGER8, "ro", 0, True))
    d.add_object(_var("Velocity actual value", VELOCITY_ACTUAL, 0, od.INTEGER32, "ro", 0, True))
    d.add_object(_var("Target velocity", TARGET_VELOCITY, 0, od.INTEGER32, "rw", 0, True))
    d.add_object(_var("Supported drive modes", 0x6502, 0, od.UNSIGNED32, "ro", 0x0000000D))
    return d


def next_state(state: str, controlword: int, previous_controlword: int) -> str:
    """The CiA 402 power state machine: the state after ``controlword`` is written."""

    cw = controlword
    if state == "FAULT":
        fault_reset_edge = cw & 0x80 and not previous_controlword & 0x80
        return "SWITCH ON DISABLED" if fault_reset_edge else "FAULT"
    if cw & 0x02 == 0:  # disable voltage
        return "SWITCH ON DISABLED"
    if cw & 0x04 == 0:  # quick stop (bit 2 low)
        return "QUICK STOP ACTIVE" if state == "OPERATION ENABLED" else "SWITCH ON DISABLED"
    if cw & 0x8F == 0x06:  # shutdown
        if state in ("SWITCH ON DISABLED", "SWITCHED ON", "OPERATION ENABLED"):
            return "READY TO SWITCH ON"
        return state
    if cw & 0x8F == 0x07:  # switch on
        if state in ("READY TO SWITCH ON", "OPERATION ENABLED"):
            return "SWITCHED ON"
        return state
    if cw & 0x8F == 0x0F:  # enable operation
        if state in ("SWITCHED ON", "QUICK STOP ACTIVE"):
            return "OPERATION ENABLED"
        return state
    return state


class FakeCiA402Drive:
    """A CiA 402 wheel drive on a ``canopen.Network`` (give it its own bus on the channel).

    It boots (boot-up message, PRE-OPERATIONAL), produces heartbeats once 0x1017 is written,
    runs the power state machine on controlword writes (SDO or RPDO1), follows the target
    velocity only in OPERATION ENABLED with mode 3, sends TPDO1 (statusword, velocity actual) on
    change and on its event timer while OPERATIONAL, and sends EMCY on :meth:`fault`.

    ``targets`` records every target velocity it applied (drive units) with its time.
    """

    def __init__(self, network: canopen.Network, node_id: int) -> None:
        self.network = network
        self.node_id = node_id
        self.node = canopen.LocalNode(node_id, velocity_drive_od(node_id))
        network.add_node(self.node)
        self.node.add_write_callback(self._on_write)
        network.subscribe(0, self._on_nmt)
        self.state = "NOT READY TO SWITCH ON"
        self._cw = 0
        self.mode = 0
        self.target = 0
        self.actual = 0
        self.targets: list[tuple[float, int]] = []
        self._lock = threading.RLock()
        self._operational = False
        self.node.nmt.send_command(0x81)  # reset node: boot-up message
        self.node.nmt.send_command(0x80)  # -> PRE-OPERATIONAL
        self._set_state("SWITCH ON DISABLED")

    # -- state ---------------------------------------------------------------------------------
    def _store(self, index: int, fmt: str, value: int) -> None:
        self.node.data_store.setdefault(index, {})[0] = struct.pack(fmt, value)

    def _set_state(self, state: str) -> None:
        with self._lock:
            self.state = state
            if state != "OPERATION ENABLED":
                self.actual = 0
            elif self.mode == 3:
                self.actual = self.target
            self._store(STATUSWORD, "<H", STATUSWORDS[state])
            self._store(VELOCITY_ACTUAL, "<l", self.actual)
            self._send_tpdo()

    @property
    def statusword(self) -> int:
        return STATUSWORDS[self.state]

    def _on_write(self, index: int, subindex: int, od: od.ODVariable, data: bytes) -> None:
        with self._lock:
            if index == CONTROLWORD:
                (cw,) = struct.unpack("<H", bytes(data))
                new = next_state(self.state, cw, self._cw)
                self._cw = cw
                self._set_state(new)
            elif index == MODES_OF_OPERATION:
                (self.mode,) = struct.unpack("<b", bytes(data))
                self._store(MODES_DISPLAY, "<b", self.mode)
            elif index == TARGET_VELOCITY:
                (self.target,) = struct.unpack("<l", bytes(data))
                self.targets.append((time.monotonic(), self.target))
                self._set_state(self.state)

    def _on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        operational = self.node.nmt.state == "OPERATIONAL"
        if operational and not self._operational:
            self._operational = True
            self.node.rpdo.read()
            self.node.tpdo.read()
            for pdo in self.node.rpdo.map.values():
                pdo.callbacks = [self._on_rpdo]
            tpdo = self.node.tpdo[1]
            if tpdo.enabled and tpdo.event_timer:
                tpdo.start(tpdo.event_timer / 1000.0)
            self._set_state(self.state)
        elif not operational and self._operational:
            self._operational = False
            self.node.tpdo.stop()
            if self.state == "OPERATION ENABLED":  # losing OPERATIONAL stops the motor
                self.target = 0
                self._set_state("SWITCH ON DISABLED")

    def _on_rpdo(self, pdo: canopen.pdo.PdoMap) -> None:
        if not self._operational:
            return
        for var in pdo:
            self.node.set_data(var.index, var.subindex, var.get_data())

    def _send_tpdo(self) -> None:
        if not self._operational:
            return
        tpdo = self.node.tpdo[1]
        if not tpdo.enabled:
            return
        for var in tpdo:
            if var.index == STATUSWORD:
                var.raw = STATUSWORDS[self.state]
            elif var.index == VELOCITY_ACTUAL:
                var.raw = self.actual
        tpdo.transmit()

    # -- what a test does to the drive -----------------------------------------------------------
    def fault(self, code: int = 0x2310, register: int = 0x03) -> None:
        """Trip the drive (default: overcurrent): FAULT state, motor off, EMCY sent."""

        with self._lock:
            self._store(ERROR_CODE, "<H", code)
            self._set_state("FAULT")
        self.node.emcy.send(code, register)

    def lose_heartbeat(self) -> None:
        """Stop producing heartbeats (cable cut, drive reset or power loss)."""

        self.node.nmt.stop_heartbeat()

    def close(self) -> None:
        self.node.nmt.stop_heartbeat()
        self.node.tpdo.stop()
