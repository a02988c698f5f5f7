"""The robot description: geometry, wheel sets, limits and sensor mounts, loaded from YAML.

``RobotDescription.load("thesis")`` reads the packaged description of the thesis robot
(``gh_bt/data/robots/thesis.yaml``); any other argument is a path. Every field is validated on
load; an error names the file, line and field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from gh_bt.camera import CameraModel
from gh_bt.config import Section
from gh_bt.errors import ConfigError
from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry

#: Largest difference (m) between a site's gauge and a robot's rail-wheel gauge that runs.
MAX_GAUGE_MISMATCH_M = 0.010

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

    def rail_misfit(self, site: RailGeometry) -> str | None:
        """Why this robot cannot run on ``site``'s rail, or None when it can: its rail wheels'
        gauge (``inner_wheels.gauge_m``) must be within :data:`MAX_GAUGE_MISMATCH_M` of the
        site's, and its proximity sensor over the left pipe, its face no lower than the pipe
        top and within its range above it (on the rail the sensor is what says "on-rail")."""

        gauge = self.inner.track_m
        if abs(site.gauge_m - gauge) > MAX_GAUGE_MISMATCH_M + 1e-12:
            return (
                f"the site's gauge {site.gauge_m:g} m differs from the robot's rail wheels "
                f"(inner_wheels.gauge_m {gauge:g} m) by {1e3 * abs(site.gauge_m - gauge):.0f} mm;"
                f" at most {1e3 * MAX_GAUGE_MISMATCH_M:.0f} mm, or the rail wheels miss the pipes"
            )
        p = self.proximity
        left_pipe = site.gauge_m / 2.0
        if abs(p.mount.y - left_pipe) > site.pipe_radius_m:
            return (
                f"the proximity sensor (y {p.mount.y:g} m) is not over the left pipe "
                f"(y {left_pipe:g} m, {1e3 * site.pipe_diameter_m:g} mm across)"
            )
        gap = p.mount.z - site.pipe_top_m
        if not 0.0 <= gap <= p.range_m:
            where = f"{1e3 * gap:.1f} mm above" if gap >= 0 else f"{-1e3 * gap:.1f} mm below"
            return (
                f"the proximity sensor's face (z {p.mount.z:g} m) is {where} the pipe tops "
                f"({site.pipe_top_m:.4g} m); it must be 0 to {1e3 * p.range_m:g} mm (its range) "
                "above them to see the rail"
            )
        return None

    def built_for(
        self, site: RailGeometry, reference: RailGeometry = THESIS_RAIL_GEOMETRY
    ) -> RobotDescription:
        """This robot as built for ``site``'s rail instead of ``reference``'s (the rail its
        file is for): rail wheels at the site's gauge, the proximity sensor moved with the
        left pipe (half the gauge change sideways, the pipe-top change up)."""

        inner = replace(self.inner, track_m=site.gauge_m)
        m = self.proximity.mount
        mount = replace(
            m,
            y=m.y + (site.gauge_m - reference.gauge_m) / 2.0,
            z=m.z + site.pipe_top_m - reference.pipe_top_m,
        )
        proximity = replace(self.proximity, mount=mount)
        return replace(self, inner=inner, proximity=proximity)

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
