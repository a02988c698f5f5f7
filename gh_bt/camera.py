"""The depth camera model: RealSense-style intrinsics plus a mount on the robot.

The camera file (YAML) read and written by every tool here::

    width: 848            # px
    height: 480           # px
    fx: 426.0             # px
    fy: 426.0             # px
    ppx: 424.0            # px, principal point column
    ppy: 240.0            # px, principal point row
    model: brown_conrady  # RealSense distortion model name
    coeffs: [0, 0, 0, 0, 0]
    depth_scale: 0.001    # metres per depth unit (z16 millimetres)
    mount:                # robot frame: x forward, y left, z up; pitch positive down
      x: 0.915
      y: 0.0
      z: 0.50
      pitch_deg: 30.0
      yaw_deg: 0.0
      roll_deg: 0.0

Distortion models, with RealSense's names and coefficient order ``[k1, k2, p1, p2, k3]``
(librealsense's ``rs2_project_point_to_pixel`` / ``rs2_deproject_pixel_to_point``):

* ``none``; ``brown_conrady`` (OpenCV's model; rays by ``cv2.undistortPoints``);
* ``modified_brown_conrady`` and ``inverse_brown_conrady``: librealsense projects both with the
  tangential terms on the radially distorted point; a pixel's ray is librealsense's
  ``inverse_brown_conrady`` deprojection (a fixed-point iteration that inverts that projection);
* ``kannala_brandt4``: the equidistant fisheye model ``theta_d = theta (1 + k1 theta^2 + ... +
  k4 theta^8)`` on ``[k1, k2, k3, k4]`` (OpenCV's fisheye model, rays by
  ``cv2.fisheye.undistortPoints``); ``coeffs[4]`` must be 0;
* ``ftheta`` only with all coefficients 0 (librealsense's projection and deprojection of it are
  not inverses of each other).

Frames. The optical frame is RealSense's: z along the optical axis, x right, y down in the image.
A depth pixel holds z (along the optical axis), not the ray length. The mount rotation is
``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` in the robot frame (pitch about +y tips the view down), applied
after the fixed turn from the optical frame to a level forward-looking camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache, cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from gh_bt.config import Section
from gh_bt.errors import ConfigError, InputError

if TYPE_CHECKING:
    import numpy as np

DISTORTION_MODELS = (
    "none",
    "brown_conrady",
    "modified_brown_conrady",
    "inverse_brown_conrady",
    "kannala_brandt4",
    "ftheta",
)

#: Models whose rays come from librealsense's inverse Brown-Conrady iteration.
_RS_BROWN = ("modified_brown_conrady", "inverse_brown_conrady")
_FIXED_POINT_STEPS = 50  # librealsense takes 10; more only tightens the same fixed point
#: the fixed-point iteration stops for a point once its ray moves by no more than this in a
#: step (far below the float32 the rays are kept in)
_SETTLED = 1e-15

#: Optical frame (x right, y down, z forward) to a level forward camera in the robot frame.
_R_ROBOT_FROM_OPTICAL = ((0.0, 0.0, 1.0), (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0))


@cache
def _robot_from_optical() -> np.ndarray:
    """:data:`_R_ROBOT_FROM_OPTICAL` as a read-only numpy array, made at first use: loading
    camera and robot files (``gh-bt validate``) does not import numpy."""

    import numpy as np

    value = np.array(_R_ROBOT_FROM_OPTICAL)
    value.setflags(write=False)
    return value


def __getattr__(name: str) -> Any:
    """``R_ROBOT_FROM_OPTICAL``: :func:`_robot_from_optical`."""

    if name == "R_ROBOT_FROM_OPTICAL":
        return _robot_from_optical()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def rot_x(a: float) -> np.ndarray:
    import numpy as np

    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    import numpy as np

    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    import numpy as np

    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def distort(
    model: str, coeffs: tuple[float, ...], x: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates of rays ``(x, y) = (X/Z, Y/Z)`` after the lens distortion
    of ``model`` (librealsense's ``rs2_project_point_to_pixel`` before fx, fy, ppx, ppy)."""

    import numpy as np

    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if model == "none" or not any(coeffs):
        return x, y
    k1, k2, p1, p2, k3 = coeffs
    r2 = x * x + y * y
    if model == "brown_conrady":
        f = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        return (
            x * f + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * f + 2.0 * p2 * x * y + p1 * (r2 + 2.0 * y * y),
        )
    if model in _RS_BROWN:
        f = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xf, yf = x * f, y * f
        return (
            xf + 2.0 * p1 * xf * yf + p2 * (r2 + 2.0 * xf * xf),
            yf + 2.0 * p2 * xf * yf + p1 * (r2 + 2.0 * yf * yf),
        )
    if model == "kannala_brandt4":
        c1, c2, c3, c4 = coeffs[:4]
        r = np.maximum(np.sqrt(r2), np.finfo(np.float64).eps)
        theta = np.arctan(r)
        t2 = theta * theta
        rd = theta * (1.0 + t2 * (c1 + t2 * (c2 + t2 * (c3 + t2 * c4))))
        return x * rd / r, y * rd / r
    raise ValueError(f"distortion model {model!r} with coefficients {coeffs} is not supported")


def undistort(
    model: str, coeffs: tuple[float, ...], xd: np.ndarray, yd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The rays ``(X/Z, Y/Z)`` seen at distorted normalised coordinates ``(xd, yd)``
    (``(u - ppx) / fx``, ``(v - ppy) / fy``): the inverse of :func:`distort`.

    Points the iteration cannot invert (far outside the field the coefficients were fitted on)
    get NaN rays rather than wrong ones.
    """

    import numpy as np

    xd, yd = np.asarray(xd, dtype=np.float64), np.asarray(yd, dtype=np.float64)
    if model == "none" or not any(coeffs):
        return xd, yd
    if model in ("brown_conrady", "kannala_brandt4"):
        import cv2

        pts = np.stack([xd.ravel(), yd.ravel()], axis=1).reshape(-1, 1, 2)
        eye = np.eye(3)
        until = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, _FIXED_POINT_STEPS, 1e-14)
        if model == "brown_conrady":
            d = np.asarray(coeffs, dtype=np.float64)
            und = cv2.undistortPoints(pts, eye, d, None, None, None, until)
        else:
            d = np.asarray(coeffs[:4], dtype=np.float64)
            und = cv2.fisheye.undistortPoints(pts, eye, d, None, None, None, until)
        x, y = und[:, 0, 0].reshape(xd.shape), und[:, 0, 1].reshape(xd.shape)
    elif model in _RS_BROWN:  # librealsense's inverse Brown-Conrady deprojection
        k1, k2, p1, p2, k3 = coeffs
        xf, yf = xd.ravel(), yd.ravel()
        x, y = xf.copy(), yf.copy()
        active = np.arange(x.size)  # the points still moving
        with np.errstate(all="ignore"):
            for _ in range(_FIXED_POINT_STEPS):
                xa, ya = x[active], y[active]
                r2 = xa * xa + ya * ya
                icdist = 1.0 / (1.0 + ((k3 * r2 + k2) * r2 + k1) * r2)
                xq, yq = xa / icdist, ya / icdist
                dx = 2.0 * p1 * xq * yq + p2 * (r2 + 2.0 * xq * xq)
                dy = 2.0 * p2 * xq * yq + p1 * (r2 + 2.0 * yq * yq)
                xn, yn = (xf[active] - dx) * icdist, (yf[active] - dy) * icdist
                x[active], y[active] = xn, yn
                # a point that diverges never settles (NaN below); the others stop here
                active = active[~((np.abs(xn - xa) <= _SETTLED) & (np.abs(yn - ya) <= _SETTLED))]
                if active.size == 0:
                    break
        x, y = x.reshape(xd.shape), y.reshape(xd.shape)
    else:
        raise ValueError(f"distortion model {model!r} with coefficients {coeffs} is not supported")
    with np.errstate(all="ignore"):
        bx, by = distort(model, coeffs, x, y)
        bad = ~(np.hypot(bx - xd, by - yd) < 1e-9)
    return np.where(bad, np.nan, x), np.where(bad, np.nan, y)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics with RealSense's field names (pixels)."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "brown_conrady"
    coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @staticmethod
    def d435(width: int = 848, height: int = 480) -> Intrinsics:
        """Typical D435i depth intrinsics (fx = fy = 426 px at 848x480), scaled to the resolution.

        A unit's own values come from the camera (``rs-enumerate-devices -c``) or its camera file.
        """

        fx = 426.0 * width / 848.0
        return Intrinsics(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def has_distortion(self) -> bool:
        return self.model != "none" and any(abs(c) > 0.0 for c in self.coeffs)


@dataclass(frozen=True)
class Mount:
    """Camera pose on the robot: position (m) and pitch/yaw/roll (rad), pitch positive down."""

    x: float = 0.915
    y: float = 0.0
    z: float = 0.50
    pitch: float = math.radians(30.0)
    yaw: float = 0.0
    roll: float = 0.0

    @cached_property
    def rotation(self) -> np.ndarray:
        """Rotation from the optical frame to the robot frame (3x3, read-only; computed once)."""

        r = rot_z(self.yaw) @ rot_y(self.pitch) @ rot_x(self.roll) @ _robot_from_optical()
        r.setflags(write=False)
        return r

    @property
    def translation(self) -> np.ndarray:
        import numpy as np

        return np.array([self.x, self.y, self.z])


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics, mount and depth scale: everything needed to turn depth pixels into 3-D."""

    intrinsics: Intrinsics = field(default_factory=Intrinsics.d435)
    mount: Mount = field(default_factory=Mount)
    depth_scale: float = 0.001

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height

    @cached_property
    def optical_rays(self) -> np.ndarray:
        """Per-pixel rays in the optical frame with z = 1, shape (H, W, 3), float32.

        Pixel centres are at integer coordinates (RealSense convention). Distortion is removed
        with the model's deprojection (:func:`undistort`).
        """

        import numpy as np

        k = self.intrinsics
        u, v = np.meshgrid(
            np.arange(k.width, dtype=np.float64), np.arange(k.height, dtype=np.float64)
        )
        xn, yn = (u - k.ppx) / k.fx, (v - k.ppy) / k.fy
        if k.has_distortion:
            xn, yn = undistort(k.model, k.coeffs, xn, yn)
        rays = np.stack([xn, yn, np.ones_like(xn)], axis=-1)
        return rays.astype(np.float32)

    @cached_property
    def robot_rays(self) -> np.ndarray:
        """Per-pixel directions in the robot frame for unit optical depth, shape (H, W, 3).

        A pixel with depth z (m) sees the robot-frame point ``mount.translation + z * ray``.
        """

        import numpy as np

        r = self.mount.rotation.astype(np.float32)
        return self.optical_rays @ r.T

    def points_robot(self, depth: np.ndarray) -> np.ndarray:
        """Robot-frame points (H, W, 3) in metres for a depth image in depth units.

        Invalid pixels (0) give NaN points.
        """

        import numpy as np

        z = depth.astype(np.float32) * np.float32(self.depth_scale)
        z[depth == 0] = np.nan
        return self.mount.translation.astype(np.float32) + z[..., None] * self.robot_rays

    def project(self, points_robot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project robot-frame points (N, 3) to pixel columns, rows and optical depth z (m),
        through the lens distortion of the intrinsics (:func:`distort`).

        Points behind the camera get z <= 0; callers must mask them.
        """

        import numpy as np

        k = self.intrinsics
        p = (
            np.asarray(points_robot, dtype=np.float64) - self.mount.translation
        ) @ self.mount.rotation
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = p[..., 0] / z, p[..., 1] / z
            if k.has_distortion:
                x, y = distort(k.model, k.coeffs, x, y)
            u = k.fx * x + k.ppx
            v = k.fy * y + k.ppy
        return u, v, z

    def with_mount(self, mount: Mount) -> CameraModel:
        return CameraModel(self.intrinsics, mount, self.depth_scale)

    # -- files -----------------------------------------------------------------------------
    @staticmethod
    def from_section(sec: Section) -> CameraModel:
        width = sec.integer("width", min=8, max=8192)
        height = sec.integer("height", min=8, max=8192)
        fx = sec.positive("fx", unit="px")
        fy = sec.positive("fy", unit="px")
        ppx = sec.number("ppx", min=0.0, max=float(width), unit="px")
        ppy = sec.number("ppy", min=0.0, max=float(height), unit="px")
        model = sec.string("model", "brown_conrady", choices=DISTORTION_MODELS)
        coeffs = tuple(sec.number_list("coeffs", [0.0] * 5, length=5))
        if model == "kannala_brandt4" and coeffs[4] != 0.0:
            raise sec.error(
                "coeffs", "kannala_brandt4 uses coeffs[0..3] (k1..k4); coeffs[4] must be 0"
            )
        if model == "ftheta" and any(coeffs):
            raise sec.error(
                "coeffs",
                "the ftheta model is not supported with non-zero coefficients",
                hint="librealsense's ftheta projection and deprojection are not inverses",
            )
        depth_scale = sec.positive("depth_scale", 0.001, unit="m per unit", max=1.0)
        m = sec.section("mount")
        mount = Mount(
            x=m.number("x", unit="m"),
            y=m.number("y", unit="m"),
            z=m.number("z", min=0.0, exclusive_min=True, unit="m"),
            pitch=math.radians(m.number("pitch_deg", min=-90.0, max=90.0, unit="deg")),
            yaw=math.radians(m.number("yaw_deg", 0.0, min=-180.0, max=180.0, unit="deg")),
            roll=math.radians(m.number("roll_deg", 0.0, min=-90.0, max=90.0, unit="deg")),
        )
        m.finish()
        sec.finish()
        return CameraModel(
            Intrinsics(width, height, fx, fy, ppx, ppy, model, coeffs), mount, depth_scale
        )

    @staticmethod
    def load(path: str | Path) -> CameraModel:
        """Read a camera file; raises :class:`~gh_bt.errors.ConfigError` naming file and line."""

        return CameraModel.from_section(Section.from_file(path, ConfigError))

    def to_dict(self) -> dict[str, object]:
        k, m = self.intrinsics, self.mount
        return {
            "width": k.width,
            "height": k.height,
            "fx": round(float(k.fx), 6),
            "fy": round(float(k.fy), 6),
            "ppx": round(float(k.ppx), 6),
            "ppy": round(float(k.ppy), 6),
            "model": k.model,
            "coeffs": [float(c) for c in k.coeffs],
            "depth_scale": float(self.depth_scale),
            "mount": {
                "x": float(m.x),
                "y": float(m.y),
                "z": float(m.z),
                "pitch_deg": round(math.degrees(m.pitch), 9),
                "yaw_deg": round(math.degrees(m.yaw), 9),
                "roll_deg": round(math.degrees(m.roll), 9),
            },
        }

    def save(self, path: str | Path) -> None:
        try:
            Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False), encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write camera file: {exc.strerror}") from None
