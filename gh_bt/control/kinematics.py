"""Wheel kinematics for the two wheel sets: outer mecanum wheels and inner rail wheels.

Conventions (REP-103, as ros2_controllers' ``mecanum_drive_controller``): body velocity ``vx``
forward (m/s), ``vy`` left (m/s), ``wz`` counter-clockwise (rad/s); wheel speeds in rad/s,
positive when the wheel rolls the robot forward. With ``r`` the wheel radius, ``lx`` half the
wheelbase and ``ly`` half the track (``k = lx + ly``)::

    w_fl = (vx - vy - k wz) / r        w_fr = (vx + vy + k wz) / r
    w_rl = (vx + vy - k wz) / r        w_rr = (vx - vy + k wz) / r

and the forward kinematics (the least-squares inverse of the above)::

    vx = r (w_fl + w_fr + w_rl + w_rr) / 4
    vy = r (-w_fl + w_fr + w_rl - w_rr) / 4
    wz = r (-w_fl + w_fr - w_rl + w_rr) / (4 k)

The rail wheels all roll at ``vx / r``; on a rail the robot cannot move sideways or turn, so a
command with ``vy`` or ``wz`` is refused with :class:`KinematicsError`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from gh_bt.description import RobotDescription
from gh_bt.errors import GhBtError

#: Body velocity components smaller than this (m/s or rad/s) count as zero for the rail wheels.
ZERO_TOLERANCE = 1e-9


class KinematicsError(GhBtError, ValueError):
    """A body velocity the active wheel set cannot produce, or a bad kinematic parameter."""


class WheelSpeeds(NamedTuple):
    """Wheel angular speeds (rad/s, or rpm after :meth:`to_rpm`): front/rear, left/right."""

    fl: float
    fr: float
    rl: float
    rr: float

    def to_rpm(self) -> WheelSpeeds:
        """The same speeds in revolutions per minute."""

        return WheelSpeeds(*(rad_s_to_rpm(w) for w in self))

    @property
    def peak(self) -> float:
        """The largest wheel speed magnitude."""

        return max(abs(w) for w in self)


def rad_s_to_rpm(w: float) -> float:
    """rad/s -> rpm."""

    return w * 60.0 / (2.0 * math.pi)


def rpm_to_rad_s(rpm: float) -> float:
    """rpm -> rad/s."""

    return rpm * 2.0 * math.pi / 60.0


def saturate(wheels: WheelSpeeds, max_speed: float) -> WheelSpeeds:
    """Scale all wheel speeds by one factor so that none exceeds ``max_speed`` (same units).

    Keeping the ratios keeps the direction of the body motion (and the turn centre): the robot
    moves the way it was asked, only slower. Speeds already within the limit are returned as is.
    """

    if not max_speed > 0.0:
        raise KinematicsError(f"max wheel speed must be > 0, got {max_speed}")
    peak = wheels.peak
    if peak <= max_speed:
        return wheels
    scale = max_speed / peak
    return WheelSpeeds(*(w * scale for w in wheels))


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
        raise KinematicsError(f"{name} must be a positive number of metres, got {value!r}")
    return float(value)


class Mecanum:
    """Four mecanum wheels in the ros2_controllers convention (see the module docstring).

    Args:
        wheel_radius: r (m).
        half_wheelbase: lx, half the front-rear wheel distance (m).
        half_track: ly, half the left-right wheel distance (m).
        max_wheel_speed: optional wheel limit (rad/s) used by :meth:`limited`.
    """

    def __init__(
        self,
        wheel_radius: float,
        half_wheelbase: float,
        half_track: float,
        max_wheel_speed: float | None = None,
    ) -> None:
        self.wheel_radius = _positive("wheel_radius", wheel_radius)
        self.half_wheelbase = _positive("half_wheelbase", half_wheelbase)
        self.half_track = _positive("half_track", half_track)
        self.max_wheel_speed = max_wheel_speed

    @classmethod
    def from_description(cls, desc: RobotDescription) -> Mecanum:
        """The outer wheel set of a robot description (radius, wheelbase/2, track/2, max rpm)."""

        g = desc.outer
        return cls(g.radius_m, g.wheelbase_m / 2.0, g.track_m / 2.0, g.max_wheel_speed_rad_s)

    @property
    def k(self) -> float:
        """lx + ly (m): the lever arm of a turn in the mecanum equations."""

        return self.half_wheelbase + self.half_track

    def wheel_speeds(self, vx: float, vy: float, wz: float) -> WheelSpeeds:
        """Inverse kinematics: body velocity (m/s, m/s, rad/s) -> (fl, fr, rl, rr) in rad/s."""

        r, k = self.wheel_radius, self.k
        return WheelSpeeds(
            (vx - vy - k * wz) / r,
            (vx + vy + k * wz) / r,
            (vx + vy - k * wz) / r,
            (vx - vy + k * wz) / r,
        )

    def body_velocity(
        self, fl: float, fr: float, rl: float, rr: float
    ) -> tuple[float, float, float]:
        """Forward kinematics: wheel speeds (rad/s) -> (vx m/s, vy m/s, wz rad/s)."""

        r, k = self.wheel_radius, self.k
        vx = r * (fl + fr + rl + rr) / 4.0
        vy = r * (-fl + fr + rl - rr) / 4.0
        wz = r * (-fl + fr - rl + rr) / (4.0 * k)
        return vx, vy, wz

    def wheel_rpm(self, vx: float, vy: float, wz: float) -> WheelSpeeds:
        """Inverse kinematics in rpm."""

        return self.wheel_speeds(vx, vy, wz).to_rpm()

    def limited(
        self, vx: float, vy: float, wz: float, max_wheel_speed: float | None = None
    ) -> WheelSpeeds:
        """Wheel speeds (rad/s) scaled down, direction kept, so none exceeds the wheel limit.

        ``max_wheel_speed`` (rad/s) defaults to the one given at construction.
        """

        limit = self.max_wheel_speed if max_wheel_speed is None else max_wheel_speed
        if limit is None:
            raise KinematicsError("no wheel speed limit given")
        return saturate(self.wheel_speeds(vx, vy, wz), limit)


class RailWheels:
    """The inner wheels on the pipe rail: every wheel rolls at ``vx / r``; no vy, no wz.

    Args:
        wheel_radius: r (m).
        gauge: rail gauge, the left-right wheel distance (m); kept for the description.
        max_wheel_speed: optional wheel limit (rad/s) used by :meth:`limited`.
    """

    def __init__(
        self, wheel_radius: float, gauge: float, max_wheel_speed: float | None = None
    ) -> None:
        self.wheel_radius = _positive("wheel_radius", wheel_radius)
        self.gauge = _positive("gauge", gauge)
        self.max_wheel_speed = max_wheel_speed

    @classmethod
    def from_description(cls, desc: RobotDescription) -> RailWheels:
        """The inner wheel set of a robot description (radius, gauge, max rpm)."""

        g = desc.inner
        return cls(g.radius_m, g.track_m, g.max_wheel_speed_rad_s)

    def wheel_speeds(self, vx: float, vy: float = 0.0, wz: float = 0.0) -> WheelSpeeds:
        """Body velocity -> (fl, fr, rl, rr) rad/s, all equal; raises for vy or wz != 0."""

        if abs(vy) > ZERO_TOLERANCE or abs(wz) > ZERO_TOLERANCE:
            raise KinematicsError(
                f"the rail wheels can only drive along the rail (vx); got vy={vy:g} m/s, "
                f"wz={wz:g} rad/s (switch to the outer mecanum wheels to move sideways or turn)"
            )
        w = vx / self.wheel_radius
        return WheelSpeeds(w, w, w, w)

    def body_velocity(
        self, fl: float, fr: float, rl: float, rr: float
    ) -> tuple[float, float, float]:
        """Wheel speeds (rad/s) -> (vx, 0, 0): the mean rolling speed along the rail."""

        return self.wheel_radius * (fl + fr + rl + rr) / 4.0, 0.0, 0.0

    def wheel_rpm(self, vx: float, vy: float = 0.0, wz: float = 0.0) -> WheelSpeeds:
        """Inverse kinematics in rpm."""

        return self.wheel_speeds(vx, vy, wz).to_rpm()

    def limited(
        self, vx: float, vy: float = 0.0, wz: float = 0.0, max_wheel_speed: float | None = None
    ) -> WheelSpeeds:
        """Wheel speeds (rad/s) clipped to the wheel limit (rad/s, default from construction)."""

        limit = self.max_wheel_speed if max_wheel_speed is None else max_wheel_speed
        if limit is None:
            raise KinematicsError("no wheel speed limit given")
        return saturate(self.wheel_speeds(vx, vy, wz), limit)
