"""ROS 2 messages as plain dicts with ROS's field names, built from gh-bt's own types.

The CDR encoder of ``mcap-ros2-support`` (and the Foxglove channels through it) takes these
dicts as they are. Times are seconds on the robot clock; :func:`ros_time` splits them into
``sec``/``nanosec``. Frames follow :mod:`gh_bt.topics`. The inverse functions
(:func:`camera_from_info`, :func:`mount_from_transform`) rebuild the camera from what was
recorded, for ``gh-bt replay``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from gh_bt.camera import DISTORTION_MODELS, R_ROBOT_FROM_OPTICAL, CameraModel, Intrinsics, Mount
from gh_bt.errors import InputError
from gh_bt.messages import BodyVelocity

__all__ = [
    "ERROR",
    "OK",
    "WARN",
    "Msg",
    "bool_msg",
    "camera_from_info",
    "camera_info",
    "diagnostic_array",
    "diagnostic_status",
    "image",
    "matrix_from_quaternion",
    "mount_from_transform",
    "mount_transform",
    "point_stamped",
    "pose_stamped",
    "quaternion_from_matrix",
    "range_msg",
    "ros_time",
    "seconds",
    "string_msg",
    "tf_message",
    "transform",
    "twist",
    "yaw_quaternion",
]

Msg = dict[str, Any]

#: the depth camera's distortion models by ROS's names where ROS has one (others keep theirs)
_ROS_MODEL = {"brown_conrady": "plumb_bob", "kannala_brandt4": "equidistant"}
_OUR_MODEL = {v: k for k, v in _ROS_MODEL.items()}

#: diagnostic levels (diagnostic_msgs/DiagnosticStatus)
OK, WARN, ERROR = 0, 1, 2

#: the front LiDAR (Benewake TF-03): 0.1 to 180 m, a beam of about 0.5 deg
_LIDAR_MIN_M, _LIDAR_MAX_M, _LIDAR_FOV_RAD = 0.1, 180.0, math.radians(0.5)


def ros_time(t: float) -> Msg:
    """``builtin_interfaces/Time`` of ``t`` seconds (sec may be negative, nanosec in [0, 1e9))."""

    ns = round(t * 1e9)
    sec, nanosec = divmod(ns, 1_000_000_000)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def seconds(stamp: Any) -> float:
    """Seconds of a decoded ``builtin_interfaces/Time`` (an object or a dict)."""

    if isinstance(stamp, dict):
        return stamp["sec"] + stamp["nanosec"] * 1e-9
    return stamp.sec + stamp.nanosec * 1e-9


def _header(t: float, frame_id: str) -> Msg:
    return {"stamp": ros_time(t), "frame_id": frame_id}


def image(pixels: np.ndarray, t: float, frame_id: str) -> Msg:
    """``sensor_msgs/Image`` of a uint16 (H, W) depth image (``16UC1``, little-endian) or a
    uint8 (H, W, 3) RGB image (``rgb8``)."""

    h, w = pixels.shape[:2]
    if pixels.ndim == 2:
        data, encoding, step = pixels.astype("<u2", copy=False).tobytes(), "16UC1", 2 * w
    else:
        data, encoding, step = np.ascontiguousarray(pixels, np.uint8).tobytes(), "rgb8", 3 * w
    return {
        "header": _header(t, frame_id),
        "height": h,
        "width": w,
        "encoding": encoding,
        "is_bigendian": 0,
        "step": step,
        "data": data,
    }


def camera_info(camera: CameraModel, t: float, frame_id: str) -> Msg:
    """``sensor_msgs/CameraInfo`` of the camera's intrinsics (K, P, distortion; R identity)."""

    k = camera.intrinsics
    d = list(k.coeffs[:4]) if k.model == "kannala_brandt4" else list(k.coeffs)
    return {
        "header": _header(t, frame_id),
        "height": k.height,
        "width": k.width,
        "distortion_model": _ROS_MODEL.get(k.model, k.model),
        "d": [float(c) for c in d],
        "k": [k.fx, 0.0, k.ppx, 0.0, k.fy, k.ppy, 0.0, 0.0, 1.0],
        "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "p": [k.fx, 0.0, k.ppx, 0.0, 0.0, k.fy, k.ppy, 0.0, 0.0, 0.0, 1.0, 0.0],
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def camera_from_info(info: Any, mount: Mount, depth_scale: float = 0.001) -> CameraModel:
    """The camera of a decoded ``sensor_msgs/CameraInfo`` and a mount.

    Raises:
        InputError: the distortion model is not one this project knows.
    """

    model = _OUR_MODEL.get(info.distortion_model, info.distortion_model)
    d = [float(c) for c in info.d]
    if info.distortion_model == "rational_polynomial" and not any(d[5:]):
        model, d = "brown_conrady", d[:5]
    if model not in DISTORTION_MODELS:
        raise InputError(
            f"/camera_info: distortion model {info.distortion_model!r} is not supported "
            "(give the camera file with --camera)"
        )
    coeffs = tuple((d + [0.0] * 5)[:5])
    k = [float(v) for v in info.k]
    intrinsics = Intrinsics(
        int(info.width), int(info.height), k[0], k[4], k[2], k[5], model, coeffs
    )
    return CameraModel(intrinsics, mount, depth_scale)


def range_msg(range_m: float | None, t: float, frame_id: str) -> Msg:
    """``sensor_msgs/Range`` of the front LiDAR (NaN: no valid range)."""

    return {
        "header": _header(t, frame_id),
        "radiation_type": 1,  # INFRARED: a laser
        "field_of_view": _LIDAR_FOV_RAD,
        "min_range": _LIDAR_MIN_M,
        "max_range": _LIDAR_MAX_M,
        "range": math.nan if range_m is None else float(range_m),
    }


def bool_msg(value: bool) -> Msg:
    """``std_msgs/Bool``."""

    return {"data": bool(value)}


def string_msg(text: str) -> Msg:
    """``std_msgs/String``."""

    return {"data": text}


def twist(v: BodyVelocity) -> Msg:
    """``geometry_msgs/Twist`` of a body velocity (robot frame)."""

    return {
        "linear": {"x": float(v.vx), "y": float(v.vy), "z": 0.0},
        "angular": {"x": 0.0, "y": 0.0, "z": float(v.wz)},
    }


def yaw_quaternion(yaw: float) -> Msg:
    """``geometry_msgs/Quaternion`` of a rotation by ``yaw`` about +z."""

    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def quaternion_from_matrix(r: np.ndarray) -> Msg:
    """``geometry_msgs/Quaternion`` of a 3x3 rotation matrix (w >= 0)."""

    m = np.asarray(r, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return {"x": x / n, "y": y / n, "z": z / n, "w": w / n}


def matrix_from_quaternion(q: Any) -> np.ndarray:
    """The 3x3 rotation matrix of a quaternion (an object or a dict with x, y, z, w)."""

    get = q.get if isinstance(q, dict) else lambda k: getattr(q, k)
    x, y, z, w = (float(get(k)) for k in "xyzw")
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def transform(
    parent: str, child: str, t: float, xyz: tuple[float, float, float], rotation: Msg
) -> Msg:
    """``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent``."""

    x, y, z = (float(a) for a in xyz)
    return {
        "header": _header(t, parent),
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": z}, "rotation": rotation},
    }


def mount_transform(mount: Mount, t: float, parent: str, child: str) -> Msg:
    """The camera's optical frame in the robot frame, from its mount."""

    return transform(
        parent, child, t, (mount.x, mount.y, mount.z), quaternion_from_matrix(mount.rotation)
    )


def mount_from_transform(tr: Any) -> Mount:
    """The camera mount of a decoded ``base_link -> optical frame`` transform (inverse of
    :func:`mount_transform`)."""

    r = matrix_from_quaternion(tr.rotation) @ R_ROBOT_FROM_OPTICAL.T  # Rz(yaw) Ry(pitch) Rx(roll)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    yaw = math.atan2(r[1, 0], r[0, 0])
    roll = math.atan2(r[2, 1], r[2, 2])
    p = tr.translation
    return Mount(x=float(p.x), y=float(p.y), z=float(p.z), pitch=pitch, yaw=yaw, roll=roll)


def tf_message(transforms: list[Msg]) -> Msg:
    """``tf2_msgs/TFMessage``."""

    return {"transforms": transforms}


def pose_stamped(t: float, frame_id: str, xyz: tuple[float, float, float], yaw: float) -> Msg:
    """``geometry_msgs/PoseStamped`` at ``xyz`` turned by ``yaw`` about z."""

    x, y, z = (float(a) for a in xyz)
    return {
        "header": _header(t, frame_id),
        "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": yaw_quaternion(yaw)},
    }


def point_stamped(t: float, frame_id: str, xyz: tuple[float, float, float]) -> Msg:
    """``geometry_msgs/PointStamped``."""

    x, y, z = (float(a) for a in xyz)
    return {"header": _header(t, frame_id), "point": {"x": x, "y": y, "z": z}}


def diagnostic_status(level: int, name: str, message: str, values: dict[str, Any]) -> Msg:
    """``diagnostic_msgs/DiagnosticStatus``; each value as its JSON text (``null``, ``true``,
    ``0.0123``, ``"text"`` as plain text)."""

    kv = [
        {"key": k, "value": v if isinstance(v, str) else json.dumps(v)} for k, v in values.items()
    ]
    return {"level": level, "name": name, "message": message, "hardware_id": "", "values": kv}


def diagnostic_array(t: float, statuses: list[Msg]) -> Msg:
    """``diagnostic_msgs/DiagnosticArray``."""

    return {"header": _header(t, ""), "status": statuses}
