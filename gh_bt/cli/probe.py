"""``gh-bt probe lidar|proximity|motors|camera`` and ``gh-bt fake-tf03``: the commissioning tools.

::

    gh-bt probe lidar     [--hardware HW.yaml | --port P [--baud B] | --can IF:CH] [--count N]
                          [--json] [--timeout S] [--query-version]
    gh-bt probe proximity [--hardware HW.yaml | --port P [--line cts|dsr|cd|ri | --mcu]
                          | --can IF:CH --can-id ID [--byte B] [--bit b]] [--active-level high|low]
                          [--count N] [--interval S] [--json]
    gh-bt probe motors    [--hardware HW.yaml | --can IF:CH --nodes 1,2,3,4] [--json]
                          [--clear-faults]
    gh-bt probe camera    [--hardware HW.yaml | --serial SN | --recording FILE] [--count N] [--json]
    gh-bt fake-tf03       [--distance M] [--rate HZ] [--mode frames|noise|silent] ...

Each probe prints live readings (``--json``: one JSON object per line) or ends with a diagnosis
(port missing, no bytes, no frames - wrong baud rate suspected -, checksum errors, node not
answering) as one ``gh-bt: error:`` line and exit status 2. ``probe motors`` only reads: it
never enables a drive or moves a wheel; ``--clear-faults`` resets drives in FAULT.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from gh_bt.errors import DriverError


def _emit(args: argparse.Namespace, record: dict[str, Any], text: str) -> None:
    print(json.dumps(record) if args.json else text, flush=True)


def _note(args: argparse.Namespace, text: str) -> None:
    """Human hints go to stderr with --json, so stdout stays pure JSON lines."""

    print(text, file=sys.stderr if args.json else sys.stdout, flush=True)


def _hardware(args: argparse.Namespace):  # noqa: ANN202 - HardwareConfig, imported lazily
    from gh_bt.drivers.hwconfig import HardwareConfig

    return HardwareConfig.load(args.hardware)


def _common(p: argparse.ArgumentParser, count: int | None) -> None:
    p.add_argument("--hardware", metavar="HW.yaml", help="take ports and ids from a hardware file")
    if count is not None:
        p.add_argument(
            "--count", type=int, default=count, help=f"readings to print (default {count})"
        )
    p.add_argument("--json", action="store_true", help="one JSON object per line")


# -- lidar ---------------------------------------------------------------------------------------


def probe_lidar(args: argparse.Namespace) -> int:
    from gh_bt.drivers import tf03
    from gh_bt.drivers.serialport import open_can, parse_can_spec

    min_strength, over_range = tf03.MIN_STRENGTH, tf03.DEFAULT_OVER_RANGE_CM
    port, baud, can_spec, bus = args.port, args.baud, args.can, None
    if args.hardware:
        hw = _hardware(args)
        lc = hw.lidar
        min_strength, over_range = lc.min_strength, lc.over_range_cm
        if lc.interface == "uart":
            port, baud = lc.port, lc.baud
        else:
            assert hw.can is not None
            can_spec = f"{hw.can.interface}:{hw.can.channel}"
    if not port and not can_spec:
        raise DriverError("probe lidar: give --port PORT, --can INTERFACE:CHANNEL or --hardware")
    if port:
        reader: tf03.TF03Reader = tf03.TF03Serial(
            port, baud, over_range_cm=over_range, min_strength=min_strength
        )
        where = f"{port} at {baud} baud"
    else:
        interface, channel = parse_can_spec(can_spec)
        bus = open_can(interface, channel, tf03.CAN_BITRATE)
        reader = tf03.TF03Can(bus, over_range_cm=over_range, min_strength=min_strength)
        where = f"CAN {can_spec} (id 0x{tf03.CAN_SENSOR_TX_ID:X})"
    try:
        if not args.json:
            print(f"TF-03 on {where}", flush=True)
        if args.query_version:
            version = tf03.version_text(reader.send(tf03.cmd_version(), timeout=args.timeout))
            _note(args, f"firmware {version}")
        got = usable = 0
        deadline = time.monotonic() + args.timeout
        first = last = None
        while got < args.count:
            reading = reader.get(max(0.0, deadline - time.monotonic()))
            if reading is None:
                break
            got += 1
            usable += bool(reading.valid)
            first = first or reading.stamp
            last = reading.stamp
            deadline = time.monotonic() + args.timeout
            text = (
                f"{reading.distance_m:7.2f} m  strength {reading.strength}"
                if reading.valid
                else f"   no valid range (raw {reading.raw_cm} cm, strength {reading.strength})"
            )
            _emit(args, reading.to_dict(), text)
        stats = reader.stats if isinstance(reader, tf03.TF03Serial) else None
        if got < args.count:
            raise DriverError(_lidar_diagnosis(where, got, args.count, args.timeout, stats))
        if stats is not None and stats.checksum_errors > max(2, stats.frames // 10):
            _note(
                args,
                f"warning: {stats.checksum_errors} checksum errors in {stats.frames} frames "
                "(noise on the wire, a loose ground or a marginal baud rate)",
            )
        if not args.json and got > 1 and last is not None and first is not None and last > first:
            print(f"{got} readings, about {(got - 1) / (last - first):.0f} Hz", flush=True)
        if usable == 0:
            print(
                f"gh-bt: probe lidar: nothing usable was read: {got} readings, none with a valid "
                f"range (strength below {min_strength}, or out of range: aim it at a surface "
                "within range, clean the lens)",
                file=sys.stderr,
            )
            return 1
        return 0
    finally:
        reader.close()
        if bus is not None:
            bus.shutdown()


def _lidar_diagnosis(where: str, got: int, want: int, timeout: float, stats: Any) -> str:
    head = f"TF-03 on {where}: {got} of {want} readings"
    if stats is None:
        return (
            f"{head}; no more frames within {timeout:g} s on the CAN bus (is the sensor in CAN "
            "mode, at 1 Mbit/s, sending on id 0x3? is the bus terminated?)"
        )
    if stats.bytes_in == 0:
        return (
            f"{head}; no bytes at all within {timeout:g} s: check power, the TX->RX wiring "
            "and ground; the sensor may be in CAN mode or its output switched off"
        )
    if stats.frames == 0:
        return (
            f"{head}; {stats.bytes_in} bytes but no valid frame: wrong baud rate suspected "
            "(factory 115200), or another device on this port"
        )
    return (
        f"{head}; frames stopped ({stats.frames} good, {stats.checksum_errors} checksum "
        f"errors): the sensor went quiet for {timeout:g} s"
    )


# -- proximity -----------------------------------------------------------------------------------


def probe_proximity(args: argparse.Namespace) -> int:
    from gh_bt.drivers import proximity as px
    from gh_bt.drivers.serialport import open_can, parse_can_spec

    bus = None
    active_high = args.active_level == "high"
    kind, port, line, baud = None, args.port, args.line, args.baud
    can_id, byte, bit = args.can_id, args.byte, args.bit
    can_spec = args.can
    if args.hardware:
        hw = _hardware(args)
        pc = hw.proximity
        kind, port, line, baud = pc.backend, pc.port, pc.line, pc.baud
        can_id, byte, bit, active_high = pc.can_id, pc.byte, pc.bit, pc.active_high
        if kind == "can_io":
            assert hw.can is not None
            can_spec = f"{hw.can.interface}:{hw.can.channel}"
    elif port:
        kind = "serial_line" if args.mcu else "modem_line"
    elif can_spec:
        kind = "can_io"
        if can_id is None:
            raise DriverError("probe proximity --can needs --can-id (the I/O module's frame id)")
    else:
        raise DriverError(
            "probe proximity: give --port PORT, --can INTERFACE:CHANNEL or --hardware"
        )
    backend: px.InputBackend
    if kind == "modem_line":
        backend = px.ModemLineInput(port, line)
    elif kind == "serial_line":
        backend = px.SerialLineInput(port, baud)
    else:
        interface, channel = parse_can_spec(can_spec)
        bus = open_can(interface, channel)
        backend = px.CanInput(bus, can_id, byte, bit)
    sensor = px.ProximitySensor(backend, active_high, debounce_s=0.02)
    try:
        _note(
            args,
            f"proximity on {backend.name}, steel = raw {'high' if active_high else 'low'}; "
            "move a pipe under the sensor: 'raw' must follow it",
        )
        deadline = time.monotonic() + max(1.0, 10 * args.interval)
        while sensor.latest() is None:
            if time.monotonic() > deadline:
                raise DriverError(f"proximity on {backend.name}: no input data (is it sending?)")
            time.sleep(0.01)
        for _ in range(args.count):
            time.sleep(args.interval)
            r = sensor.latest()
            assert r is not None
            if sensor.age() > 1.0:
                raise DriverError(
                    f"proximity on {backend.name}: input went quiet ({sensor.age():.1f} s)"
                )
            state = {True: "ON RAIL (steel)", False: "off rail", None: "settling"}[r.on_rail]
            _emit(args, r.to_dict(), f"{state:16s} raw {'high' if r.raw else 'low'}")
        return 0
    finally:
        sensor.close()
        if bus is not None:
            bus.shutdown()


# -- motors --------------------------------------------------------------------------------------


def probe_motors(args: argparse.Namespace) -> int:
    from gh_bt.drivers.drive import probe_drive
    from gh_bt.drivers.hardware import connect_network
    from gh_bt.drivers.serialport import parse_can_spec

    nodes: list[tuple[int, str]] = []
    eds = None
    options: dict[str, object] = {}
    if args.hardware:
        hw = _hardware(args)
        assert hw.can is not None
        interface, channel, bitrate = hw.can.interface, hw.can.channel, hw.can.bitrate
        nodes = [(w.node_id, f"outer {w.wheel}") for w in hw.drives.outer]
        nodes += [(w.node_id, f"inner {w.wheel}") for w in hw.drives.inner]
        eds = hw.drives.eds
        options = hw.can.options()
    elif args.can:
        interface, channel = parse_can_spec(args.can)
        bitrate = args.bitrate
        try:
            nodes = [(int(n, 0), "") for n in args.nodes.split(",") if n.strip()]
        except ValueError:
            raise DriverError(f"--nodes {args.nodes!r}: expected node ids like 1,2,3,4") from None
    else:
        raise DriverError("probe motors: give --can INTERFACE:CHANNEL --nodes 1,2 or --hardware")
    network = connect_network(interface, channel, bitrate, **options)
    missing, still_faulted = [], []
    quiet = _quiet_canopen(args)
    try:
        for node_id, role in nodes:
            status = probe_drive(network, node_id, eds, clear_faults=args.clear_faults)
            name = f"node {node_id}" + (f" ({role})" if role else "")
            record: dict[str, Any] = {"node": node_id, "wheel": role, **status.to_dict()}
            if status.answering:
                text = (
                    f"{name}: answering, device type {record.get('device_type')}, "
                    f"{record.get('state', '?')} (statusword {record.get('statusword', '?')}), "
                    f"error code {record.get('error_code', '?')}"
                )
                if status.reset_from is not None:
                    text += f", after a fault reset (statusword was {record['fault_reset_from']})"
                if status.faulted:
                    text += f" ({record.get('fault', 'no error code')})"
                    if args.clear_faults:
                        still_faulted.append(f"{name} is still in FAULT, {status.fault()}")
                    else:
                        text += " (`gh-bt probe motors --clear-faults` resets it)"
            else:
                missing.append(name)
                text = f"{name}: NOT ANSWERING"
            _emit(args, record, text)
        if missing:
            raise DriverError(
                f"{', '.join(missing)} not answering on {interface}:{channel} at {bitrate} bit/s "
                "(check power, node id, bitrate and termination)"
            )
        if still_faulted:
            raise DriverError(
                "; ".join(still_faulted) + " (the cause remains: see the drive manual)"
            )
        return 0
    finally:
        quiet.close()
        network.disconnect()


class _quiet_canopen:  # noqa: N801 (used like a function)
    """canopen logs its own errors (``Transfer aborted ...``) beside the one line this command
    prints: hidden unless ``-v`` was given, until :meth:`close`."""

    def __init__(self, args: argparse.Namespace) -> None:
        import logging

        self.logger = logging.getLogger("canopen")
        self.level = self.logger.level
        if not getattr(args, "verbose", 0):
            self.logger.setLevel(logging.CRITICAL)

    def close(self) -> None:
        self.logger.setLevel(self.level)


# -- camera --------------------------------------------------------------------------------------


def probe_camera(args: argparse.Namespace) -> int:
    import numpy as np

    from gh_bt.drivers.realsense import RealSenseCamera

    serial, recording = args.serial, args.recording
    if args.hardware and not (serial or recording):
        hw = _hardware(args)
        if hw.camera is not None:
            serial, recording = hw.camera.serial, hw.camera.recording
    with RealSenseCamera(serial=serial, recording=recording, real_time=False) as cam:
        k = cam.camera.intrinsics
        _note(
            args,
            f"{cam.source} serial {cam.serial}: {k.width}x{k.height} @ {cam.fps} fps, "
            f"fx {k.fx:.2f} fy {k.fy:.2f} ppx {k.ppx:.2f} ppy {k.ppy:.2f} {k.model}, "
            f"depth scale {cam.camera.depth_scale:g} m",
        )
        for _ in range(args.count):
            frame = cam.read(timeout_s=2.0)
            if frame is None:
                raise DriverError(f"{cam.source}: no depth frame within 2 s")
            valid = frame.depth > 0
            median = (
                float(np.median(frame.depth[valid])) * cam.camera.depth_scale
                if valid.any()
                else None
            )
            record = {
                "seq": frame.seq,
                "width": int(frame.depth.shape[1]),
                "height": int(frame.depth.shape[0]),
                "valid_fraction": round(float(valid.mean()), 4),
                "median_depth_m": None if median is None else round(median, 4),
                "stamp": round(frame.stamp, 6),
            }
            _emit(
                args,
                record,
                f"frame {frame.seq}: {100 * record['valid_fraction']:.1f} % valid, "
                f"median {record['median_depth_m']} m",
            )
    return 0


# -- registration --------------------------------------------------------------------------------


def register(subparsers: Any) -> None:
    probe = subparsers.add_parser(
        "probe",
        help="check a device of the real robot (commissioning)",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    sub = probe.add_subparsers(dest="device", metavar="DEVICE", required=True)

    p = sub.add_parser("lidar", help="Benewake TF-03 readings")
    _common(p, 20)
    p.add_argument("--port", help="serial port (UART mode), e.g. /dev/ttyUSB0")
    p.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200)")
    p.add_argument("--can", metavar="IF:CH", help="CAN mode, e.g. socketcan:can0")
    p.add_argument("--timeout", type=float, default=2.0, help="give up after S s without a frame")
    p.add_argument("--query-version", action="store_true", help="ask the firmware version first")
    p.set_defaults(func=probe_lidar)

    p = sub.add_parser("proximity", help="inductive on-rail sensor")
    _common(p, 20)
    p.add_argument("--port", help="serial port whose modem line (or MCU lines) carry the sensor")
    p.add_argument("--line", choices=("cts", "dsr", "cd", "ri"), default="cts")
    p.add_argument("--mcu", action="store_true", help="the port carries P0/P1 text lines")
    p.add_argument("--baud", type=int, default=115200, help="baud rate for --mcu")
    p.add_argument("--can", metavar="IF:CH", help="CAN I/O module bus")
    p.add_argument("--can-id", type=lambda s: int(s, 0), help="the I/O module's input frame id")
    p.add_argument("--byte", type=int, default=0)
    p.add_argument("--bit", type=int, default=0)
    p.add_argument("--active-level", choices=("high", "low"), default="high")
    p.add_argument("--interval", type=float, default=0.1, help="seconds between readings")
    p.set_defaults(func=probe_proximity)

    p = sub.add_parser("motors", help="CANopen wheel drives (read only, nothing moves)")
    _common(p, None)
    p.add_argument("--can", metavar="IF:CH", help="e.g. socketcan:can0")
    p.add_argument("--bitrate", type=int, default=1_000_000)
    p.add_argument("--nodes", default="1,2,3,4", help="node ids, e.g. 1,2,3,4")
    p.add_argument(
        "--clear-faults",
        action="store_true",
        help="reset drives that are in FAULT (they end in SWITCH ON DISABLED; nothing moves)",
    )
    p.set_defaults(func=probe_motors)

    p = sub.add_parser("camera", help="RealSense depth frames (live or a recording)")
    _common(p, 5)
    p.add_argument("--serial", help="camera serial number (default: the first one)")
    p.add_argument("--recording", "--camera-bag", dest="recording", help=".bag/.db3 to play")
    p.set_defaults(func=probe_camera)

    fake = subparsers.add_parser(
        "fake-tf03", help="serve a fake TF-03 on a pseudo-terminal (to try the probe)"
    )
    from gh_bt.drivers.fake_args import add_tf03_arguments

    add_tf03_arguments(fake)
    fake.set_defaults(func=_serve_fake_tf03)


def _serve_fake_tf03(args: argparse.Namespace) -> int:
    from gh_bt.drivers.fakes import serve_tf03

    return serve_tf03(args)
