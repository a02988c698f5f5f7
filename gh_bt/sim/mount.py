"""Camera mount error: the difference between where the camera truly sits and where the robot
believes it sits (an extrinsic calibration error).

A D435 screwed to a bracket is rarely within a degree of its drawing. The simulator renders
through the *true* camera (the believed one's mount plus a :class:`MountError`) while
``robot.camera``, which perception uses, stays the believed camera: perception then measures the
rails in a slightly wrong robot frame, just as on the real robot.

The error is added to the mount's position (m) and to its Euler angles (``Mount``'s
``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, pitch positive down). A yaw error is therefore exactly a turn
of the camera about the robot's vertical axis through the camera's optical centre.

:func:`as_built_mount_error` draws the error of one robot as built (docs/simulator.md, "Camera
mount error"): yaw ~ N(0, 1 deg); pitch, roll and position exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gh_bt.camera import CameraModel, Mount

#: Standard deviation of the as-built mount yaw error (deg).
AS_BUILT_YAW_SIGMA_DEG = 1.0


@dataclass(frozen=True)
class MountError:
    """True camera mount minus believed mount.

    Attributes:
        yaw_deg: yaw error (deg, +CCW: the camera truly looks further left than believed).
        pitch_deg: pitch error (deg, +down).
        roll_deg: roll error (deg).
        x_m, y_m, z_m: position error in the robot frame (m; x forward, y left, z up).
    """

    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0

    def __post_init__(self) -> None:
        values = (self.yaw_deg, self.pitch_deg, self.roll_deg, self.x_m, self.y_m, self.z_m)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"mount error must be finite, got {self}")
        if max(abs(self.yaw_deg), abs(self.pitch_deg), abs(self.roll_deg)) > 45.0:
            raise ValueError("mount angle errors must be within +/-45 deg")

    @property
    def is_zero(self) -> bool:
        """No error at all (the simulator then renders through the believed camera itself)."""

        return self == MountError()

    def apply(self, mount: Mount) -> Mount:
        """The true mount of a camera believed to be at ``mount``."""

        return Mount(
            x=mount.x + self.x_m,
            y=mount.y + self.y_m,
            z=mount.z + self.z_m,
            pitch=mount.pitch + math.radians(self.pitch_deg),
            yaw=mount.yaw + math.radians(self.yaw_deg),
            roll=mount.roll + math.radians(self.roll_deg),
        )

    def true_camera(self, believed: CameraModel) -> CameraModel:
        """The camera as it truly is when the robot believes in ``believed``."""

        if self.is_zero:
            return believed
        return believed.with_mount(self.apply(believed.mount))

    def __add__(self, other: MountError) -> MountError:
        return MountError(
            self.yaw_deg + other.yaw_deg,
            self.pitch_deg + other.pitch_deg,
            self.roll_deg + other.roll_deg,
            self.x_m + other.x_m,
            self.y_m + other.y_m,
            self.z_m + other.z_m,
        )

    @staticmethod
    def between(believed: Mount, true: Mount) -> MountError:
        """The error of a robot that believes in ``believed`` while the camera is at ``true``."""

        return MountError(
            yaw_deg=math.degrees(true.yaw - believed.yaw),
            pitch_deg=math.degrees(true.pitch - believed.pitch),
            roll_deg=math.degrees(true.roll - believed.roll),
            x_m=true.x - believed.x,
            y_m=true.y - believed.y,
            z_m=true.z - believed.z,
        )

    def to_dict(self) -> dict[str, float]:
        """Rounded figures for JSON (deg, m)."""

        return {
            "yaw_deg": round(self.yaw_deg, 6) + 0.0,
            "pitch_deg": round(self.pitch_deg, 6) + 0.0,
            "roll_deg": round(self.roll_deg, 6) + 0.0,
            "x_m": round(self.x_m, 6) + 0.0,
            "y_m": round(self.y_m, 6) + 0.0,
            "z_m": round(self.z_m, 6) + 0.0,
        }


def as_built_mount_error(
    rng: np.random.Generator | int, yaw_sigma_deg: float = AS_BUILT_YAW_SIGMA_DEG
) -> MountError:
    """The mount error of one robot as built: yaw ~ N(0, ``yaw_sigma_deg``), the rest exact.

    ``rng`` is a generator or a seed. Pitch is left exact on purpose: a pitch error biases the
    X-correction (docs/evaluation.md) and the rail calibration of
    :mod:`gh_bt.perception.extrinsics` does not measure it. ``yaw_sigma_deg`` 0 gives no error.
    """

    if not math.isfinite(yaw_sigma_deg) or yaw_sigma_deg < 0.0:
        raise ValueError(f"yaw_sigma_deg must be finite and >= 0, got {yaw_sigma_deg}")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(int(rng))
    yaw = float(gen.normal(0.0, 1.0)) * yaw_sigma_deg
    return MountError(yaw_deg=yaw)
