"""The hardware file: which port, bus and node every device of the real robot is on.

Validated on load with :class:`gh_bt.config.Section`: a wrong type, a value out of range, an
unknown key (with "did you mean ...?"), a wheel name that is not fl/fr/rl/rr or a node id used
twice is a :class:`~gh_bt.errors.ConfigError` naming the file, line and field. Every field is
described in docs/hardware.md; ``gh_bt/data/hardware/thesis.yaml`` is the example.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gh_bt.config import Section, did_you_mean
from gh_bt.drivers.drive_config import (
    ABORT_CONNECTION_OPTIONS,
    VELOCITY_UNITS,
    WHEELS,
    DriveBusConfig,
    DriveUnits,
    WheelDrive,
)
from gh_bt.drivers.proximity import MODEM_LINES
from gh_bt.drivers.tf03 import (
    CAN_SENSOR_RX_ID,
    CAN_SENSOR_TX_ID,
    DEFAULT_OVER_RANGE_CM,
    MIN_STRENGTH,
    UART_BAUD_RATES,
)
from gh_bt.errors import ConfigError

DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "hardware"
PROXIMITY_BACKENDS = ("modem_line", "can_io", "serial_line")


@dataclass(frozen=True)
class CanBusConfig:
    """The CAN bus: python-can interface and channel; host and port for ``socketcand``."""

    interface: str
    channel: str
    bitrate: int = 1_000_000
    host: str | None = None
    port: int | None = None

    def options(self) -> dict[str, object]:
        """Extra keyword arguments of the python-can bus (the socketcand server's address)."""

        if self.host is None:
            return {}
        return {"host": self.host, "port": self.port}


@dataclass(frozen=True)
class LidarConfig:
    """TF-03: on a serial port (``interface: uart``) or on the CAN bus (``interface: can``)."""

    interface: str = "uart"
    port: str | None = None
    baud: int = 115200
    tx_id: int = CAN_SENSOR_TX_ID
    rx_id: int = CAN_SENSOR_RX_ID
    min_strength: int = MIN_STRENGTH
    over_range_cm: int = DEFAULT_OVER_RANGE_CM
    max_age_s: float = 0.1
    frame_rate_hz: int | None = None


@dataclass(frozen=True)
class ProximityConfig:
    backend: str = "modem_line"
    port: str | None = None
    line: str = "cts"
    baud: int = 115200
    can_id: int = 0x181
    byte: int = 0
    bit: int = 0
    active_high: bool = False
    debounce_s: float = 0.03
    poll_hz: float = 200.0


@dataclass(frozen=True)
class CameraConfig:
    serial: str | None = None
    recording: Path | None = None
    width: int = 848
    height: int = 480
    fps: int = 30
    device_intrinsics: bool = True
    timeout_s: float = 0.5
    real_time: bool = True


@dataclass(frozen=True)
class HardwareConfig:
    robot: str
    can: CanBusConfig | None
    drives: DriveBusConfig
    lidar: LidarConfig
    proximity: ProximityConfig
    camera: CameraConfig | None
    source: str = "<built-in>"

    @staticmethod
    def resolve(name_or_path: str | Path) -> Path:
        text = str(name_or_path)
        builtin = DATA_DIR / f"{text}.yaml"
        if "/" not in text and not text.endswith((".yaml", ".yml")) and builtin.exists():
            return builtin
        return Path(text)

    @staticmethod
    def load(name_or_path: str | Path) -> HardwareConfig:
        path = HardwareConfig.resolve(name_or_path)
        return HardwareConfig.from_section(Section.from_file(path, ConfigError))

    @staticmethod
    def from_section(sec: Section) -> HardwareConfig:
        robot_value = sec.string("robot", "thesis")
        robot = robot_value
        if "/" in robot_value or robot_value.endswith((".yaml", ".yml")):
            robot = str(sec.path_value("robot"))
        for optional in ("can", "camera"):
            sec.raw(optional, None)  # known keys, so a typo of them gets a "did you mean"
        can_cfg = None
        if sec.has("can"):
            can_cfg = _can(sec.section("can"))
        drives = _drives(sec.section("drives"))
        if can_cfg is None:
            raise sec.error("drives", "the wheel drives need a 'can' section (interface, channel)")
        lidar = _lidar(sec.section("lidar"), can_cfg)
        proximity = _proximity(sec.section("proximity"), can_cfg)
        camera = _camera(sec.section("camera")) if sec.has("camera") else None
        sec.finish()
        return HardwareConfig(robot, can_cfg, drives, lidar, proximity, camera, source=sec.file)


def _scalar(sec: Section, key: str) -> str | int:
    value = sec.raw(key)
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise sec.error(key, f"expected a name or number, got {value!r}")
    return value


def _can(c: Section) -> CanBusConfig:
    interface = c.string("interface")
    host = port = None
    if interface == "socketcand":
        host = c.string("host")
        port = c.integer("port", 29536, min=1, max=65535)
    else:
        for key in ("host", "port"):
            if c.has(key):
                raise c.error(key, f"'{key}' is only for the socketcand interface")
    cfg = CanBusConfig(
        interface=interface,
        channel=str(_scalar(c, "channel")),
        bitrate=c.integer("bitrate", 1_000_000, min=10_000, max=8_000_000),
        host=host,
        port=port,
    )
    c.finish()
    return cfg


def _can_id(sec: Section, key: str, default: int) -> int:
    return sec.integer(key, default, min=0, max=0x1FFFFFFF)


def _drives(d: Section) -> DriveBusConfig:
    unit = d.string("units", "rpm", choices=VELOCITY_UNITS)
    units = DriveUnits(
        unit=unit,
        counts_per_rev=d.integer("counts_per_rev", 4096, min=1),
        gear_ratio=d.positive("gear_ratio", 1.0),
    )
    seen: dict[int, str] = {}

    def wheel_map(key: str) -> tuple[WheelDrive, ...]:
        m = d.section(key)
        out = []
        for name in list(m.data):
            if name not in WHEELS:
                raise m.error_class(
                    f"unknown wheel '{name}'",
                    m.where(name, of_key=True),
                    field=m.field_path(str(name)),
                    hint=did_you_mean(str(name), WHEELS) or f"wheels are {', '.join(WHEELS)}",
                )
            w = m.section(name)
            node = w.integer("node", min=1, max=127)
            if node in seen:
                raise w.error("node", f"node id {node} is already used by {seen[node]}")
            seen[node] = f"{key}.{name}"
            out.append(WheelDrive(name, node, w.boolean("invert", False)))
            w.finish()
        if not out:
            raise d.error(key, "expected at least one wheel (fl, fr, rl, rr) with its node id")
        m.finish()
        return tuple(out)

    outer = wheel_map("outer")
    if len(outer) != 4:
        raise d.error("outer", "the outer mecanum set needs all four wheels: fl, fr, rl, rr")
    inner = wheel_map("inner")
    master = d.integer("master_node_id", 127, min=1, max=127)
    if master in seen:
        raise d.error("master_node_id", f"node id {master} is already used by {seen[master]}")
    master_ms = d.integer("master_heartbeat_ms", 100, min=10, max=10_000)
    consumer_ms = None
    if d.has("consumer_heartbeat_ms"):
        consumer_ms = d.integer("consumer_heartbeat_ms", min=0, max=65_535)
        if 0 < consumer_ms < 2 * master_ms:
            raise d.error(
                "consumer_heartbeat_ms",
                f"must be at least two master heartbeat periods ({2 * master_ms} ms), or 0",
            )
    cfg = DriveBusConfig(
        outer=outer,
        inner=inner,
        units=units,
        use_rpdo=d.boolean("use_rpdo", True),
        heartbeat_ms=d.integer("heartbeat_ms", 100, min=0, max=10_000),
        heartbeat_timeout_s=d.positive("heartbeat_timeout_s", 0.35, unit="s", max=10.0),
        watchdog_s=d.positive("watchdog_s", 0.3, unit="s", max=5.0),
        tpdo_event_ms=d.integer("tpdo_event_ms", 50, min=0, max=10_000),
        enable_timeout_s=d.positive("enable_timeout_s", 2.0, unit="s", max=60.0),
        eds=d.path_value("eds", None),
        master_node_id=master,
        master_heartbeat_ms=master_ms,
        consumer_heartbeat_ms=consumer_ms,
        abort_connection=d.string(
            "abort_connection", "quick_stop", choices=tuple(ABORT_CONNECTION_OPTIONS)
        ),
        clear_faults_on_start=d.boolean("clear_faults_on_start", False),
        sdo_timeout_s=d.positive("sdo_timeout_s", 0.3, unit="s", max=10.0),
    )
    if cfg.heartbeat_ms and cfg.heartbeat_timeout_s * 1000.0 < 2 * cfg.heartbeat_ms:
        raise d.error(
            "heartbeat_timeout_s",
            f"must be at least two heartbeat periods ({2 * cfg.heartbeat_ms / 1000:g} s)",
        )
    if cfg.eds is not None and not cfg.eds.is_file():
        raise d.error("eds", f"EDS file {cfg.eds} not found")
    d.finish()
    return cfg


def _lidar(s: Section, can_cfg: CanBusConfig | None) -> LidarConfig:
    interface = s.string("interface", "uart", choices=("uart", "can"))
    port = s.string("port", None)
    if interface == "uart" and not port:
        raise s.error("port", "a UART LiDAR needs 'port' (for example /dev/ttyUSB0)")
    if interface == "can" and can_cfg is None:
        raise s.error("interface", "a CAN LiDAR needs the 'can' section")
    baud = s.integer("baud", 115200)
    if baud not in UART_BAUD_RATES:
        raise s.error("baud", f"the TF-03 does not support {baud} baud", hint="factory: 115200")
    rate = s.integer("frame_rate_hz", None, min=1, max=1000) if s.has("frame_rate_hz") else None
    cfg = LidarConfig(
        interface=interface,
        port=port,
        baud=baud,
        tx_id=_can_id(s, "tx_id", CAN_SENSOR_TX_ID),
        rx_id=_can_id(s, "rx_id", CAN_SENSOR_RX_ID),
        min_strength=s.integer("min_strength", MIN_STRENGTH, min=0, max=65535),
        over_range_cm=s.integer("over_range_cm", DEFAULT_OVER_RANGE_CM, min=0, max=65534),
        max_age_s=s.positive("max_age_s", 0.1, unit="s", max=10.0),
        frame_rate_hz=rate,
    )
    s.finish()
    return cfg


def _proximity(s: Section, can_cfg: CanBusConfig | None) -> ProximityConfig:
    backend = s.string("backend", "modem_line", choices=PROXIMITY_BACKENDS)
    port = s.string("port", None)
    if backend in ("modem_line", "serial_line") and not port:
        raise s.error("port", f"the {backend} backend needs 'port' (for example /dev/ttyUSB1)")
    if backend == "can_io" and can_cfg is None:
        raise s.error("backend", "the can_io backend needs the 'can' section")
    level = s.string("active_level", "low", choices=("high", "low"))
    cfg = ProximityConfig(
        backend=backend,
        port=port,
        line=s.string("line", "cts", choices=MODEM_LINES),
        baud=s.integer("baud", 115200, min=300, max=4_000_000),
        can_id=_can_id(s, "can_id", 0x181),
        byte=s.integer("byte", 0, min=0, max=7),
        bit=s.integer("bit", 0, min=0, max=7),
        active_high=level == "high",
        debounce_s=s.number("debounce_s", 0.03, min=0.0, max=1.0, unit="s"),
        poll_hz=s.positive("poll_hz", 200.0, unit="Hz", max=5000.0),
    )
    s.finish()
    return cfg


def _camera(s: Section) -> CameraConfig:
    serial = _scalar(s, "serial") if s.has("serial") else None
    recording = s.path_value("recording", None)
    if recording is not None and not recording.is_file():
        raise s.error("recording", f"camera recording {recording} not found")
    cfg = CameraConfig(
        serial=None if serial is None else str(serial),
        recording=recording,
        width=s.integer("width", 848, min=8, max=4096),
        height=s.integer("height", 480, min=8, max=4096),
        fps=s.integer("fps", 30, min=1, max=300),
        device_intrinsics=s.boolean("device_intrinsics", True),
        timeout_s=s.positive("timeout_s", 0.5, unit="s", max=10.0),
        real_time=s.boolean("real_time", True),
    )
    s.finish()
    return cfg
