"""Extrinsic calibration of the depth camera's yaw and lateral position from a rail.

The commissioning procedure (docs/commissioning.md, "Camera extrinsics"): the robot stands on a
pipe rail on its inner wheels. The pipes hold it square to the rail and centred on it, so the
rail's true direction in the robot frame is 0 and its centreline runs through the robot origin.
Perception, run with the camera the robot *believes* in, measures the rail's yaw ``psi`` and its
lateral offset ``L`` at the robot origin. Any difference from (0, 0) is the camera's mount error.

The math, exact for a camera whose believed and true mounts differ by a yaw ``d`` (rad) and a
lateral offset ``dy`` (m) only (pitch, roll, x and z right). A point ``p`` of the true robot
frame appears to perception at ``p_b = Rz(-d) (p - t_true) + t_believed`` (the camera's rotation
is ``Rz(yaw) Ry(pitch) Rx(roll)``, so the two rotations differ by ``Rz(d)`` alone). The rail
(the line ``y = 0`` of the true frame) therefore appears turned by ``-d``, and crossing the
believed robot's y axis at ``L = L0(d) - dy / cos(d)`` where ``L0(d)`` is the crossing for
``dy = 0``. So::

    d  = -psi
    dy = (L0(d) - L) * cos(d)

The estimate takes the median of ``psi`` and ``L`` over N frames (robust to the odd bad frame)
and refuses, with :class:`CalibrationError`, when the robot is not on the rail, when the rail was
found in too few frames, when the measurements spread too much (the robot moved, or something
stands in the view), or when the error is implausibly large. The corrected camera is the
believed one with ``yaw + d`` and ``y + dy``; write it with :meth:`CameraModel.save`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gh_bt.camera import CameraModel, Mount
from gh_bt.errors import GhBtError
from gh_bt.messages import RailMeasurement

#: 1.4826 x the median absolute deviation estimates a normal distribution's sigma.
MAD_TO_SIGMA = 1.4826


class CalibrationError(GhBtError):
    """The camera calibration cannot be trusted (wrong set-up, rail not seen, unsteady data)."""


@dataclass(frozen=True)
class CalibrationLimits:
    """When the calibration refuses.

    Attributes:
        min_frames: fewest frames to read.
        min_found_fraction: the rail must be found in at least this share of the frames.
        max_yaw_spread_deg: largest robust spread (1.4826 x MAD) of the measured yaw (deg).
        max_offset_spread_m: largest robust spread of the measured lateral offset (m).
        max_yaw_error_deg: a larger estimated yaw error is a mounting fault, not a calibration.
        max_y_error_m: likewise for the lateral position (m).
    """

    min_frames: int = 5
    min_found_fraction: float = 0.8
    max_yaw_spread_deg: float = 0.2
    max_offset_spread_m: float = 0.005
    max_yaw_error_deg: float = 5.0
    max_y_error_m: float = 0.05


def mount_error_from_rail(
    believed: Mount, rail_yaw_rad: float, rail_offset_m: float
) -> tuple[float, float]:
    """The camera's (yaw error in rad, lateral error in m), true minus believed, from the rail's
    yaw (rad, +CCW) and lateral offset (m, +left) as perception measured them with the believed
    mount, for a robot standing square on the rail and centred on it."""

    d = -float(rail_yaw_rad)
    c, s = math.cos(d), math.sin(d)
    # where the true robot origin appears when dy = 0: Rz(-d) (-t) + t
    tx, ty = believed.x, believed.y
    qx = c * -tx + s * -ty + tx
    qy = -s * -tx + c * -ty + ty
    l0 = qy + qx * math.tan(d)
    dy = (l0 - float(rail_offset_m)) * c
    return d, dy


def corrected_camera(believed: CameraModel, yaw_error_rad: float, y_error_m: float) -> CameraModel:
    """``believed`` with its mount turned by ``yaw_error_rad`` and moved by ``y_error_m``."""

    m = believed.mount
    mount = Mount(m.x, m.y + y_error_m, m.z, m.pitch, m.yaw + yaw_error_rad, m.roll)
    return believed.with_mount(mount)


@dataclass(frozen=True)
class ExtrinsicCalibration:
    """The result: the estimated mount error and the corrected camera.

    Attributes:
        believed: the camera the frames were measured with.
        calibrated: the corrected camera (believed mount + the estimated error).
        yaw_error_deg: estimated true minus believed mount yaw (deg, +CCW).
        y_error_m: estimated true minus believed mount y (m, +left).
        rail_yaw_deg: median measured rail yaw (deg).
        rail_offset_m: median measured rail lateral offset (m).
        yaw_spread_deg: robust spread of the measured yaw (deg).
        offset_spread_m: robust spread of the measured offset (m).
        frames: frames read.
        found: frames in which the rail was measured.
    """

    believed: CameraModel
    calibrated: CameraModel
    yaw_error_deg: float
    y_error_m: float
    rail_yaw_deg: float
    rail_offset_m: float
    yaw_spread_deg: float
    offset_spread_m: float
    frames: int
    found: int

    def to_dict(self) -> dict[str, Any]:
        """Rounded figures for JSON (deg, m)."""

        m = self.calibrated.mount
        return {
            "yaw_error_deg": round(self.yaw_error_deg, 4) + 0.0,
            "y_error_m": round(self.y_error_m, 5) + 0.0,
            "rail_yaw_deg": round(self.rail_yaw_deg, 4) + 0.0,
            "rail_offset_m": round(self.rail_offset_m, 5) + 0.0,
            "yaw_spread_deg": round(self.yaw_spread_deg, 4),
            "offset_spread_m": round(self.offset_spread_m, 6),
            "frames": self.frames,
            "found": self.found,
            "calibrated_mount": {
                "y": round(m.y, 6) + 0.0,
                "yaw_deg": round(math.degrees(m.yaw), 4) + 0.0,
            },
        }


def _spread(values: np.ndarray) -> float:
    return float(MAD_TO_SIGMA * np.median(np.abs(values - np.median(values))))


def estimate_extrinsics(
    believed: CameraModel,
    measurements: list[RailMeasurement],
    frames: int | None = None,
    limits: CalibrationLimits | None = None,
) -> ExtrinsicCalibration:
    """The mount error from ``measurements`` of a rail the robot stands on (see the module).

    ``frames`` is how many frames were read (default: ``len(measurements)``); measurements
    without a rail (yaw or offset None) count as not found. Raises :class:`CalibrationError`
    when a limit is broken.
    """

    lim = limits or CalibrationLimits()
    n = len(measurements) if frames is None else int(frames)
    if n < lim.min_frames:
        raise CalibrationError(
            f"camera calibration needs at least {lim.min_frames} frames, got {n}"
        )
    good = [
        m
        for m in measurements
        if m.rail_found and m.yaw_rad is not None and m.lateral_offset_m is not None
    ]
    if len(good) < max(lim.min_frames, math.ceil(lim.min_found_fraction * n)):
        reasons = sorted({m.reason for m in measurements if m not in good and m.reason})
        why = f" ({'; '.join(reasons[:2])})" if reasons else ""
        raise CalibrationError(
            f"the rail was found in only {len(good)} of {n} frames{why}: stand the robot on a "
            "straight stretch of rail with a clear view ahead"
        )
    yaw = np.array([m.yaw_rad for m in good], dtype=float)
    off = np.array([m.lateral_offset_m for m in good], dtype=float)
    yaw_spread = math.degrees(_spread(yaw))
    off_spread = _spread(off)
    if yaw_spread > lim.max_yaw_spread_deg or off_spread > lim.max_offset_spread_m:
        raise CalibrationError(
            f"the rail measurements spread too much (yaw {yaw_spread:.3f} deg, offset "
            f"{1000 * off_spread:.1f} mm; limits {lim.max_yaw_spread_deg:g} deg, "
            f"{1000 * lim.max_offset_spread_m:g} mm): keep the robot still and the view clear"
        )
    psi, lat = float(np.median(yaw)), float(np.median(off))
    d, dy = mount_error_from_rail(believed.mount, psi, lat)
    if abs(math.degrees(d)) > lim.max_yaw_error_deg or abs(dy) > lim.max_y_error_m:
        raise CalibrationError(
            f"the camera seems {math.degrees(d):+.2f} deg / {1000 * dy:+.0f} mm off its mount "
            f"(limits {lim.max_yaw_error_deg:g} deg, {1000 * lim.max_y_error_m:g} mm): check "
            "the bracket and the camera file, and that the robot stands on the rail"
        )
    return ExtrinsicCalibration(
        believed=believed,
        calibrated=corrected_camera(believed, d, dy),
        yaw_error_deg=math.degrees(d),
        y_error_m=dy,
        rail_yaw_deg=math.degrees(psi),
        rail_offset_m=lat,
        yaw_spread_deg=yaw_spread,
        offset_spread_m=off_spread,
        frames=n,
        found=len(good),
    )


def calibrate_on_rail(
    robot: Any,
    frames: int = 30,
    *,
    perception: Any = None,
    limits: CalibrationLimits | None = None,
    frame_interval_s: float = 1.0 / 30.0,
    timeout_s: float | None = None,
) -> ExtrinsicCalibration:
    """Read ``frames`` new depth frames from ``robot`` (a :class:`gh_bt.robot.Robot` standing
    on a rail) and estimate its camera's mount error.

    The robot is stopped first and never commanded. Every snapshot's proximity sensor must say
    on-rail. ``perception`` defaults to ``RailPerception(robot.camera)``. Frames are polled
    every ``frame_interval_s`` (s, robot clock); a frame is used once (by its stamp). Raises
    :class:`CalibrationError` when the robot is not on the rail, when the camera delivers too
    few frames within ``timeout_s`` (default ``1 + frames * 0.5`` s) or when
    :func:`estimate_extrinsics` refuses.
    """

    if frames < 1:
        raise CalibrationError(f"frames must be at least 1, got {frames}")
    if perception is None:
        from gh_bt.perception.rail_perception import RailPerception

        perception = RailPerception(robot.camera)

    def on_rail(snap: Any) -> None:
        if snap.on_rail is not True:
            state = "unknown" if snap.on_rail is None else "off the rail"
            raise CalibrationError(
                f"the proximity sensor says {state}: stand the robot on a rail (inner wheels "
                "on the pipes) for the camera calibration"
            )

    from gh_bt.perception.capture import capture_frames

    taken = capture_frames(
        robot,
        frames,
        CalibrationError,
        frame_interval_s=frame_interval_s,
        timeout_s=timeout_s,
        check=on_rail,
    )
    # everything: Y gives the offset, YAW the yaw
    out: list[RailMeasurement] = [perception.measure(f) for f in taken]
    return estimate_extrinsics(robot.camera, out, limits=limits)


__all__ = [
    "CalibrationError",
    "CalibrationLimits",
    "ExtrinsicCalibration",
    "calibrate_on_rail",
    "corrected_camera",
    "estimate_extrinsics",
    "mount_error_from_rail",
]
