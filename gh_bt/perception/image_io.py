"""Reading and writing 16-bit depth PNGs (millimetres, 0 = invalid), with clear errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.errors import ImageError, Location


def read_depth_png(path: str | Path, camera: CameraModel | None = None) -> np.ndarray:
    """Read a 16-bit single-channel depth PNG as uint16 (H, W) in depth units.

    Raises:
        ImageError: naming the file, when it is missing or not an image, is 8-bit or colour,
            or does not have the camera's size.
    """

    where = Location(str(path))
    p = Path(path)
    if not p.is_file():
        raise ImageError("no such file", where)
    data = np.fromfile(p, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise ImageError("not a readable image", where, hint="expected a 16-bit PNG depth image")
    if img.ndim != 2:
        raise ImageError(
            f"image has {img.shape[2]} channels, expected 1",
            where,
            hint="expected a single-channel 16-bit depth image, not a colour preview",
        )
    if img.dtype != np.uint16:
        bits = img.dtype.itemsize * 8
        raise ImageError(
            f"image is {bits}-bit {img.dtype}, expected 16-bit unsigned",
            where,
            hint="depth images hold millimetres as uint16 (RealSense z16)",
        )
    if camera is not None and img.shape != (camera.height, camera.width):
        raise ImageError(
            f"image is {img.shape[1]}x{img.shape[0]}, expected {camera.width}x{camera.height} "
            "for this camera file",
            where,
        )
    return img


def write_depth_png(path: str | Path, depth: np.ndarray) -> None:
    """Write a uint16 (H, W) depth image as a 16-bit PNG."""

    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise ImageError(f"expected a uint16 (H, W) depth array, got {depth.dtype} {depth.shape}")
    ok, buf = cv2.imencode(".png", depth)
    if not ok:
        raise ImageError("cannot encode the depth image", Location(str(path)))
    try:
        Path(path).write_bytes(buf.tobytes())
    except OSError as exc:
        raise ImageError(f"cannot write: {exc.strerror}", Location(str(path))) from None
