"""The real robot: :class:`HardwareRobot` implements :class:`gh_bt.robot.Robot` with the drivers.

Composed from a hardware file (:mod:`gh_bt.drivers.hwconfig`, docs/hardware.md): the CANopen
wheel drives, the TF-03 LiDAR (UART or CAN), the proximity input and the RealSense camera (live
or a recording). Body velocities go through :mod:`gh_bt.control.kinematics` for the active wheel
set and are scaled down, direction kept, to the wheels' maximum speed.

Safety: the drives' watchdog stops the robot when commands stop arriving; the drives stop by
themselves when this process or the bus dies (they watch its heartbeat); any drive fault stops
every drive and raises :class:`~gh_bt.errors.DriverError` from :meth:`command`; a LiDAR reading
older than ``lidar.max_age_s`` is reported as no range with its old stamp, so the executive's
governor sees it as stale; ``stop()`` never raises.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import canopen

from gh_bt.camera import CameraModel
from gh_bt.clock import WallClock
from gh_bt.control.kinematics import Mecanum, RailWheels
from gh_bt.description import RobotDescription
from gh_bt.drivers.hwconfig import HardwareConfig
from gh_bt.drivers.motors import WheelDrives
from gh_bt.drivers.proximity import (
    CanInput,
    InputBackend,
    ModemLineInput,
    ProximitySensor,
    SerialLineInput,
)
from gh_bt.drivers.tf03 import TF03Can, TF03Reader, TF03Serial, cmd_frame_rate
from gh_bt.errors import DriverError
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet

log = logging.getLogger(__name__)


def connect_network(
    interface: str, channel: str, bitrate: int, **options: object
) -> canopen.Network:
    """A connected ``canopen.Network`` (errors as :class:`DriverError`); ``options`` go to the
    python-can bus (``host`` and ``port`` of a socketcand server)."""

    network = canopen.Network()
    network.NOTIFIER_CYCLE = 0.1
    kwargs: dict[str, object] = {"interface": interface, "channel": channel, **options}
    if interface not in ("virtual", "socketcan", "socketcand"):
        kwargs["bitrate"] = bitrate
    try:
        network.connect(**kwargs)
    except Exception as exc:  # python-can raises many types for a missing adapter
        raise DriverError(
            f"cannot open CAN {interface}:{channel}: {exc} "
            f"(for socketcan: sudo ip link set {channel} up type can bitrate {bitrate})"
        ) from None
    return network


class HardwareRobot:
    """The robot on real devices. Build it with :meth:`load` (a hardware file).

    Args:
        config: the validated hardware file.
        description: the robot description (default: the one the hardware file names).
    """

    def __init__(self, config: HardwareConfig, description: RobotDescription | None = None) -> None:
        self.config = config
        self.description = description or RobotDescription.load(config.robot)
        self.clock = WallClock()
        self.wheel_set = WheelSet.OUTER
        self.mecanum = Mecanum.from_description(self.description)
        self.rail = RailWheels.from_description(self.description)
        self.camera: CameraModel = self.description.camera
        self.network: canopen.Network | None = None
        self.drives: WheelDrives | None = None
        self.lidar: TF03Reader | None = None
        self.proximity: ProximitySensor | None = None
        self.depth_camera = None
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    @staticmethod
    def load(path: str | Path, *, camera_recording: str | Path | None = None) -> HardwareRobot:
        """Open every device of a hardware file; ``camera_recording`` replaces the live camera."""

        config = HardwareConfig.load(path)
        if camera_recording is not None:
            from dataclasses import replace

            from gh_bt.drivers.hwconfig import CameraConfig

            base = config.camera or CameraConfig()
            config = replace(config, camera=replace(base, recording=Path(camera_recording)))
        return HardwareRobot(config)

    def _open(self) -> None:
        cfg = self.config
        now = self.clock.now
        if cfg.can is not None:
            can_cfg = cfg.can
            self.network = connect_network(
                can_cfg.interface, can_cfg.channel, can_cfg.bitrate, **can_cfg.options()
            )
        assert self.network is not None  # the config requires a CAN bus for the drives
        self.drives = WheelDrives(self.network, cfg.drives, now)
        self.drives.start()

        lc = cfg.lidar
        if lc.interface == "uart":
            assert lc.port is not None
            self.lidar = TF03Serial(
                lc.port,
                lc.baud,
                over_range_cm=lc.over_range_cm,
                min_strength=lc.min_strength,
                clock=now,
            )
        else:
            self.lidar = TF03Can(
                network=self.network,
                tx_id=lc.tx_id,
                rx_id=lc.rx_id,
                over_range_cm=lc.over_range_cm,
                min_strength=lc.min_strength,
                clock=now,
            )
        if lc.frame_rate_hz is not None:
            self.lidar.send(cmd_frame_rate(lc.frame_rate_hz))

        pc = cfg.proximity
        backend: InputBackend
        if pc.backend == "modem_line":
            assert pc.port is not None
            backend = ModemLineInput(pc.port, pc.line, clock=now)
        elif pc.backend == "serial_line":
            assert pc.port is not None
            backend = SerialLineInput(pc.port, pc.baud, clock=now)
        else:
            backend = CanInput(None, pc.can_id, pc.byte, pc.bit, network=self.network, clock=now)
        self.proximity = ProximitySensor(
            backend, pc.active_high, pc.debounce_s, pc.poll_hz, clock=now
        )

        cc = cfg.camera
        if cc is not None:
            from gh_bt.drivers.realsense import RealSenseCamera

            self.depth_camera = RealSenseCamera(
                serial=cc.serial,
                recording=cc.recording,
                width=cc.width,
                height=cc.height,
                fps=cc.fps,
                mount=self.description.camera.mount,
                clock=now,
                real_time=cc.real_time,
            )
            if cc.device_intrinsics:
                self.camera = self.depth_camera.camera
            else:
                self.camera = self.description.camera

    # -- Robot -----------------------------------------------------------------------------------
    def read(self, depth: bool = False) -> SensorSnapshot:
        now = self.clock.now()
        front, front_stamp = None, -math.inf
        if self.lidar is not None:
            reading = self.lidar.latest()
            if reading is not None:
                front_stamp = reading.stamp
                if now - reading.stamp <= self.config.lidar.max_age_s:
                    front = reading.distance_m
        on_rail, on_rail_stamp = None, -math.inf
        if self.proximity is not None:
            p = self.proximity.latest()
            if p is not None:
                on_rail, on_rail_stamp = p.on_rail, p.stamp
        frame = None
        if depth and self.depth_camera is not None:
            frame = self.depth_camera.read(
                self.config.camera.timeout_s if self.config.camera else 0.5
            )
            if frame is not None and frame.camera is not self.camera:
                frame = type(frame)(frame.depth, self.camera, frame.stamp, frame.seq)
        return SensorSnapshot(
            stamp=now,
            depth=frame,
            on_rail=on_rail,
            on_rail_stamp=on_rail_stamp,
            front_range_m=front,
            front_range_stamp=front_stamp,
            wheel_set=self.wheel_set,
        )

    def command(self, velocity: BodyVelocity) -> None:
        """Drive the active wheel set; on any error the drives are stopped and it is raised."""

        if self.drives is None:
            raise DriverError("the wheel drives are not open")
        try:
            if self.wheel_set is WheelSet.OUTER:
                speeds = self.mecanum.limited(velocity.vx, velocity.vy, velocity.wz)
            else:
                speeds = self.rail.limited(velocity.vx, velocity.vy, velocity.wz)
            self.drives.command(self.wheel_set, speeds._asdict())
        except BaseException:
            self.stop()
            raise

    def set_wheel_set(self, wheel_set: WheelSet) -> None:
        """Stop, wait until the active wheels are still (up to 2 s), then switch kinematics."""

        if wheel_set is self.wheel_set:
            return
        self.stop()
        if self.drives is not None:
            deadline = time.monotonic() + 2.0
            drives = self.drives.drives[self.wheel_set].values()
            while time.monotonic() < deadline:
                speeds = [d.actual_wheel_speed() for d in drives]
                if all(s is None or abs(s) < 0.05 for s in speeds):
                    break
                time.sleep(0.01)
        self.wheel_set = wheel_set

    def stop(self) -> None:
        if self.drives is not None:
            try:
                self.drives.stop()
            except Exception:  # noqa: BLE001 - stop never raises
                log.exception("stopping the drives failed")

    def close(self) -> None:
        self.stop()
        for name in ("drives", "lidar", "proximity", "depth_camera"):
            device = getattr(self, name, None)
            if device is not None:
                try:
                    device.close()
                except Exception:  # noqa: BLE001 - close every device even if one fails
                    log.exception("closing %s failed", name)
                setattr(self, name, None)
        if self.network is not None:
            try:
                self.network.disconnect()
            except Exception:  # noqa: BLE001
                log.exception("closing the CAN bus failed")
            self.network = None
