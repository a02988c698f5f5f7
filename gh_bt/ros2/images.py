"""Depth images and camera intrinsics from ROS message fields, with numpy alone.

The same functions serve live messages (rclpy's) and recorded ones (``rosbags``'): they take the
fields, not a message class. Depth comes out the way perception reads it: uint16 millimetres,
0 = invalid (RealSense z16).

* ``sensor_msgs/Image``: ``16UC1`` (and ``mono16``) in millimetres; ``32FC1`` in metres
  (NaN, infinite, zero or negative: invalid; beyond 65.535 m: invalid);
* ``sensor_msgs/CompressedImage`` as image_transport's ``compressedDepth`` plugin writes it: a
  12-byte header (int32 format, float32 quantisation A and B) and then a PNG or RVL image;
  ``16UC1`` holds millimetres, ``32FC1`` inverse depth (``depth = A / (q - B)``, q = 0 invalid);
  the plain ``compressed`` plugin's 16-bit PNGs are read too;
* ``sensor_msgs/CameraInfo`` to :class:`~gh_bt.camera.Intrinsics` (``plumb_bob`` and
  ``rational_polynomial`` as ``brown_conrady``, ``equidistant`` as ``kannala_brandt4``,
  RealSense's own model names as they are).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

from gh_bt.camera import DISTORTION_MODELS, Intrinsics
from gh_bt.errors import ImageError

__all__ = [
    "COMPRESSED_DEPTH_HEADER",
    "depth_from_compressed",
    "depth_from_image",
    "depth_to_image_fields",
    "intrinsics_difference",
    "intrinsics_from_camera_info",
    "rvl_decode",
]

#: the compressedDepth header: int32 format, float32 depthQuantA, float32 depthQuantB
COMPRESSED_DEPTH_HEADER = struct.Struct("<iff")

_MAX_MM = 65535


def depth_from_image(
    encoding: str, height: int, width: int, step: int, is_bigendian: int, data: bytes
) -> np.ndarray:
    """The uint16 millimetre image (height, width) of a ``sensor_msgs/Image``'s fields.

    Raises :class:`~gh_bt.errors.ImageError` for another encoding or too little data."""

    enc = str(encoding)
    if enc in ("16UC1", "mono16"):
        itemsize, dtype = 2, np.dtype(">u2" if is_bigendian else "<u2")
    elif enc == "32FC1":
        itemsize, dtype = 4, np.dtype(">f4" if is_bigendian else "<f4")
    else:
        raise ImageError(
            f"depth image encoding {enc!r} is not a depth encoding",
            hint="expected 16UC1 (mm) or 32FC1 (m)",
        )
    height, width, step = int(height), int(width), int(step)
    if height <= 0 or width <= 0 or step < width * itemsize:
        raise ImageError(f"bad image geometry: {width}x{height}, step {step} bytes")
    buf = _buffer(data)
    if buf.size < step * height:
        raise ImageError(
            f"image data has {buf.size} bytes, expected {step * height} ({width}x{height}, "
            f"step {step})"
        )
    rows = buf[: step * height].reshape(height, step)[:, : width * itemsize]
    pixels = np.ascontiguousarray(rows).view(dtype).reshape(height, width)
    if enc == "32FC1":
        return _metres_to_mm(pixels)
    return pixels.astype(np.uint16, copy=True)


def _buffer(data: object) -> np.ndarray:
    """The bytes of a message's ``uint8[]`` field (bytes, array.array, numpy) without a copy."""

    try:
        return np.frombuffer(data, np.uint8)  # type: ignore[call-overload]
    except TypeError:
        return np.asarray(data, dtype=np.uint8)


def _metres_to_mm(z: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", over="ignore"):
        mm = np.rint(z.astype(np.float64) * 1000.0)
        bad = ~np.isfinite(mm) | (mm <= 0.0) | (mm > _MAX_MM)
    mm[bad] = 0.0
    return mm.astype(np.uint16)


def depth_from_compressed(fmt: str, data: bytes) -> np.ndarray:
    """The uint16 millimetre image of a ``sensor_msgs/CompressedImage`` (see the module doc)."""

    import cv2

    fmt = str(fmt)
    raw = _buffer(data).tobytes()
    encoding = fmt.split(";", 1)[0].strip()
    if "compressedDepth" not in fmt:  # the plain compressed plugin: a 16-bit PNG, if anything
        img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED) if raw else None
        if img is None or img.ndim != 2 or img.dtype != np.uint16:
            raise ImageError(
                f"compressed image (format {fmt!r}) is not a 16-bit depth image",
                hint="depth is recorded as compressedDepth or as a raw 16UC1/32FC1 Image",
            )
        return img
    if encoding not in ("16UC1", "32FC1"):
        raise ImageError(f"compressedDepth of encoding {encoding!r}: expected 16UC1 or 32FC1")
    tail = fmt.split("compressedDepth", 1)[1].strip()
    codec = tail.split()[0] if tail else "png"
    if codec not in ("png", "rvl"):
        raise ImageError(f"compressedDepth codec {codec!r} is not known (png or rvl)")
    head = COMPRESSED_DEPTH_HEADER.size
    if len(raw) <= head:
        raise ImageError(f"compressedDepth data of {len(raw)} bytes has no image after its header")
    _, quant_a, quant_b = COMPRESSED_DEPTH_HEADER.unpack_from(raw)
    body = raw[head:]
    if codec == "png":
        img = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 2 or img.dtype != np.uint16:
            raise ImageError("compressedDepth PNG does not decode to a 16-bit image")
    else:
        if len(body) < 8:
            raise ImageError("compressedDepth RVL data is shorter than its size header")
        cols, rows = struct.unpack_from("<II", body)
        img = rvl_decode(body[8:], int(cols) * int(rows)).reshape(int(rows), int(cols))
    if encoding == "16UC1":
        return img.astype(np.uint16, copy=False)
    q = img.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(img > 0, float(quant_a) / (q - float(quant_b)), np.nan)
    return _metres_to_mm(z)


def rvl_decode(data: bytes, pixels: int) -> np.ndarray:
    """Decode RVL (Wilson's run-length / variable-length code, as compressed_depth_image_transport
    writes it: 32-bit little-endian words, nibbles from the top, 3 value bits each) into
    ``pixels`` uint16 values."""

    words = np.frombuffer(data[: len(data) // 4 * 4], dtype="<u4")
    shifts = np.arange(28, -4, -4, dtype=np.uint32)
    nibbles = ((words[:, None] >> shifts) & 0xF).astype(np.int64).ravel()
    ends = (nibbles & 0x8) == 0
    if not ends.any():
        raise ImageError("RVL data holds no complete value")
    last = int(np.flatnonzero(ends)[-1])
    nibbles, ends = nibbles[: last + 1], ends[: last + 1]
    group = np.concatenate(([0], np.cumsum(ends)[:-1]))
    starts = np.flatnonzero(np.concatenate(([True], ends[:-1])))
    pos = np.arange(nibbles.size) - starts[group]
    values = np.zeros(int(group[-1]) + 1, dtype=np.int64)
    np.add.at(values, group, (nibbles & 0x7) << (3 * pos))
    out = np.zeros(pixels, dtype=np.uint16)
    deltas: list[np.ndarray] = []
    where: list[np.ndarray] = []
    i = n = 0
    while n < pixels:
        if i + 1 >= values.size:
            raise ImageError(f"RVL data ends after {n} of {pixels} pixels")
        zeros, nonzeros = int(values[i]), int(values[i + 1])
        i += 2
        n += zeros
        if nonzeros:
            if i + nonzeros > values.size or n + nonzeros > pixels:
                raise ImageError(f"RVL data ends inside a run at pixel {n} of {pixels}")
            deltas.append(values[i : i + nonzeros])
            where.append(np.arange(n, n + nonzeros))
            i += nonzeros
            n += nonzeros
    if deltas:
        zig = np.concatenate(deltas)
        delta = (zig >> 1) ^ -(zig & 1)
        out[np.concatenate(where)] = (np.cumsum(delta) & 0xFFFF).astype(np.uint16)
    return out


def depth_to_image_fields(depth: np.ndarray) -> tuple[str, int, bytes]:
    """``(encoding, step, data)`` of a uint16 millimetre image as a ``16UC1`` Image."""

    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise ImageError(f"expected a uint16 (H, W) depth array, got {depth.dtype} {depth.shape}")
    little = depth.astype("<u2", copy=False)
    return "16UC1", int(depth.shape[1]) * 2, little.tobytes()


_ROS_MODELS = {
    "plumb_bob": "brown_conrady",
    "rational_polynomial": "brown_conrady",
    "equidistant": "kannala_brandt4",
}


def intrinsics_from_camera_info(
    width: int, height: int, k: Sequence[float], d: Sequence[float], distortion_model: str
) -> Intrinsics:
    """:class:`~gh_bt.camera.Intrinsics` of a ``sensor_msgs/CameraInfo``'s fields.

    Raises :class:`~gh_bt.errors.ImageError` for a model gh-bt does not know, or
    coefficients beyond the five it keeps."""

    k = [float(v) for v in k]
    d = [float(v) for v in d]
    if len(k) != 9 or not all(math.isfinite(v) for v in k) or k[0] <= 0 or k[4] <= 0:
        raise ImageError(f"camera_info K is not a camera matrix: {k}")
    name = str(distortion_model).strip()
    model = _ROS_MODELS.get(name, name)
    if not name or not any(d):
        model = "none" if not name or model not in DISTORTION_MODELS else model
    if model not in DISTORTION_MODELS:
        raise ImageError(
            f"camera_info distortion model {name!r} is not supported",
            hint=f"known: plumb_bob, rational_polynomial, equidistant, {', '.join(DISTORTION_MODELS)}",
        )
    if any(d[5:]):
        raise ImageError(f"camera_info has {len(d)} distortion coefficients; at most 5 are used")
    coeffs = tuple((d + [0.0] * 5)[:5])
    return Intrinsics(int(width), int(height), k[0], k[4], k[2], k[5], model, coeffs)


def intrinsics_difference(a: Intrinsics, b: Intrinsics, tol_px: float = 0.01) -> str | None:
    """What differs between two intrinsics (None: nothing beyond ``tol_px``)."""

    out = []
    if (a.width, a.height) != (b.width, b.height):
        out.append(f"size {a.width}x{a.height} vs {b.width}x{b.height}")
    for name in ("fx", "fy", "ppx", "ppy"):
        va, vb = getattr(a, name), getattr(b, name)
        if abs(va - vb) > tol_px:
            out.append(f"{name} {va:g} vs {vb:g}")
    if a.has_distortion or b.has_distortion:
        if a.model != b.model:
            out.append(f"model {a.model} vs {b.model}")
        if any(abs(x - y) > 1e-6 for x, y in zip(a.coeffs, b.coeffs, strict=True)):
            out.append(f"coeffs {list(a.coeffs)} vs {list(b.coeffs)}")
    return ", ".join(out) or None
