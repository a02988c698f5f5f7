"""The robot description: geometry, wheel sets, limits and sensor mounts, loaded from YAML.

``RobotDescription.load("thesis")`` reads the packaged description of the thesis robot
(``gh_bt/data/robots/thesis.yaml``); any other argument is a path. Every field is validated on
load; an error names the file, line and field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from gh_bt.camera import CameraModel
from gh_bt.config import Section
from gh_bt.errors import ConfigError

DATA_DIR = Path(__file__).parent / "data"


@dataclass(frozen=True)
class WheelSetGeometry:
    """One wheel set. ``track_m`` is the left-right wheel distance (the gauge for rail wheels)."""

    diameter_m: float
    track_m: float
    wheelbase_m: float
    max_rpm: float

    @property
    def radius_m(self) -> float:
        return self.diameter_m / 2.0

    @property
    def max_wheel_speed_rad_s(self) -> float:
        return self.max_rpm * 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class Limits:
    """Speed and acceleration limits (SI)."""

    floor_speed_m_s: float
    rail_speed_m_s: float
    accel_m_s2: float
    decel_m_s2: float
    yaw_rate_rad_s: float
    yaw_accel_rad_s2: float


@dataclass(frozen=True)
class SensorMount:
    """Position (m) and orientation (rad) of a sensor in the robot frame."""

    x: float
    y: float
    z: float
    pitch: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class LidarSpec:
    mount: SensorMount
    rate_hz: float = 100.0


@dataclass(frozen=True)
class ProximitySpec:
    mount: SensorMount
    range_m: float = 0.030
    rate_hz: float = 50.0
    hysteresis: float = 0.10


@dataclass(frozen=True)
class RobotDescription:
    name: str
    mass_kg: float
    length_m: float
    width_m: float
    height_m: float
    outer: WheelSetGeometry
    inner: WheelSetGeometry
    limits: Limits
    drive_lag_s: float
    camera: CameraModel
    lidar: LidarSpec
    proximity: ProximitySpec
    source: str = field(default="<built-in>", compare=False)

    @staticmethod
    def resolve(name_or_path: str | Path) -> Path:
        """A built-in name (``thesis``) or a path to a robot file."""

        text = str(name_or_path)
        builtin = DATA_DIR / "robots" / f"{text}.yaml"
        if "/" not in text and not text.endswith((".yaml", ".yml")) and builtin.exists():
            return builtin
        return Path(text)

    @staticmethod
    def load(name_or_path: str | Path = "thesis") -> RobotDescription:
        path = RobotDescription.resolve(name_or_path)
        return RobotDescription.from_section(Section.from_file(path, ConfigError))

    @staticmethod
    def from_section(sec: Section) -> RobotDescription:
        name = sec.string("name")
        mass = sec.positive("mass_kg", unit="kg")
        length = sec.positive("length_m", unit="m")
        width = sec.positive("width_m", unit="m")
        height = sec.positive("height_m", unit="m")

        def wheels(key: str, track_key: str) -> WheelSetGeometry:
            w = sec.section(key)
            g = WheelSetGeometry(
                diameter_m=w.positive("diameter_m", unit="m", max=2.0),
                track_m=w.positive(track_key, unit="m"),
                wheelbase_m=w.positive("wheelbase_m", unit="m"),
                max_rpm=w.positive("max_rpm", unit="rpm"),
            )
            w.finish()
            return g

        outer = wheels("outer_wheels", "track_m")
        inner = wheels("inner_wheels", "gauge_m")

        lim = sec.section("limits")
        limits = Limits(
            floor_speed_m_s=lim.positive("floor_speed_m_s", unit="m/s"),
            rail_speed_m_s=lim.positive("rail_speed_m_s", unit="m/s"),
            accel_m_s2=lim.positive("accel_m_s2", unit="m/s^2"),
            decel_m_s2=lim.positive("decel_m_s2", unit="m/s^2"),
            yaw_rate_rad_s=math.radians(lim.positive("yaw_rate_deg_s", unit="deg/s")),
            yaw_accel_rad_s2=math.radians(lim.positive("yaw_accel_deg_s2", unit="deg/s^2")),
        )
        lim.finish()
        for key, speed, geometry in (
            ("floor_speed_m_s", limits.floor_speed_m_s, outer),
            ("rail_speed_m_s", limits.rail_speed_m_s, inner),
        ):
            wheel_limit = geometry.max_wheel_speed_rad_s * geometry.radius_m
            if speed > wheel_limit * 1.02:
                raise lim.error(
                    key,
                    f"{speed} m/s needs more than the wheels' max_rpm allows ({wheel_limit:.2f} m/s)",
                )

        drive = sec.section("drive")
        lag = drive.number("lag_s", min=0.0, max=5.0, unit="s")
        drive.finish()

        if isinstance(sec.raw("camera"), str):
            camera = CameraModel.load(sec.path_value("camera"))
        else:
            camera = CameraModel.from_section(sec.section("camera"))

        def mount(s: Section) -> SensorMount:
            return SensorMount(
                x=s.number("x", unit="m"),
                y=s.number("y", unit="m"),
                z=s.number("z", min=0.0, unit="m"),
                pitch=math.radians(s.number("pitch_deg", 0.0, min=-90.0, max=90.0, unit="deg")),
                yaw=math.radians(s.number("yaw_deg", 0.0, min=-180.0, max=180.0, unit="deg")),
            )

        ls = sec.section("lidar")
        lidar = LidarSpec(mount(ls), ls.positive("rate_hz", 100.0, unit="Hz", max=1000.0))
        ls.finish()
        ps = sec.section("proximity")
        proximity = ProximitySpec(
            mount(ps),
            range_m=ps.positive("range_m", 0.030, unit="m"),
            rate_hz=ps.positive("rate_hz", 50.0, unit="Hz"),
            hysteresis=ps.number("hysteresis", 0.10, min=0.0, max=0.5),
        )
        ps.finish()
        sec.finish()
        return RobotDescription(
            name,
            mass,
            length,
            width,
            height,
            outer,
            inner,
            limits,
            lag,
            camera,
            lidar,
            proximity,
            source=sec.file,
        )
