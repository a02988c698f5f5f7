"""Which depth frames perception may use: the camera's own, its size, uint16, and not a frozen
camera.

A real depth frame is never bit-identical to the previous one (sensor noise sees to that), so a
frame whose pixels equal the last frame's, or the same array handed out again under a new stamp,
comes from a camera that stopped. Such frames, and frames of the wrong size or type, are rejected
and counted by the kind of rejection (``not a uint16 depth image``, ``size ...``, ``frozen``).

A frame whose intrinsics (size, focal lengths, principal point, distortion) or depth scale are
not the camera's comes from another camera: a RealSense that reconnected as another unit (a
replaced camera, a second camera on the hub). Its frames are rejected (``camera changed``) for
the rest of the run rather than adopted: the camera file pairs a unit's intrinsics with the
mount measured for that unit (``gh-bt calibrate``), and a new unit in the same bracket has its
own mount error, so adopting its intrinsics alone would steer by an uncalibrated camera. With
no usable frame the depth goes stale, the governor stops the robot, and the running
correction fails after its lost timeout; the summary's ``rejected_frames`` and the log's
``frame_rejected`` records say which camera was seen. Give the new unit's camera file (or
re-run ``gh-bt calibrate``) and start again.

The check guards the image pipeline. A perception that does not read pixels (the stand-in frames
of :mod:`gh_bt.testing`) says so with ``reads_pixels = False`` and its frames pass unchecked.
"""

from __future__ import annotations

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.messages import DepthFrame

__all__ = ["FrameCheck", "camera_change"]

#: intrinsics closer than this (px) are the same (a camera file round-trips to a few decimals)
SAME_PX = 0.01


def camera_change(expected: CameraModel, seen: CameraModel) -> str:
    """How the camera of a frame differs from the expected one ("" when it does not), e.g.
    ``fx 438.78 px (camera file 426 px), ppx 429.5 px (423.5 px)``."""

    a, b = expected.intrinsics, seen.intrinsics
    out = []
    if (a.width, a.height) != (b.width, b.height):
        out.append(f"size {b.width}x{b.height} ({a.width}x{a.height})")
    for name in ("fx", "fy", "ppx", "ppy"):
        va, vb = getattr(a, name), getattr(b, name)
        if abs(va - vb) > SAME_PX:
            out.append(f"{name} {vb:.2f} px ({va:g} px)")
    if (
        a.model != b.model
        or len(a.coeffs) != len(b.coeffs)
        or any(abs(x - y) > 1e-9 for x, y in zip(a.coeffs, b.coeffs, strict=False))
    ):
        out.append(f"distortion {b.model} {list(b.coeffs)} ({a.model} {list(a.coeffs)})")
    if abs(expected.depth_scale - seen.depth_scale) > 1e-12:
        out.append(f"depth scale {seen.depth_scale:g} ({expected.depth_scale:g})")
    if not out:
        return ""
    out[0] = out[0].replace("(", "(camera file ", 1)
    return ", ".join(out)


class FrameCheck:
    """Accepts or rejects each new depth frame of one camera (see the module docstring).

    Args:
        camera: the camera the frames come from (their expected width and height).
        enabled: False to pass every frame (a perception that does not read pixels).
    """

    def __init__(self, camera: CameraModel, *, enabled: bool = True):
        self.camera = camera
        self.enabled = enabled
        #: rejections by kind
        self.rejected: dict[str, int] = {}
        self._last_pixels: np.ndarray | None = None

    def why_unusable(self, frame: DepthFrame, last_key: tuple[int, float] | None) -> str | None:
        """Why ``frame`` may not be used (None: it may). ``last_key`` is the ``(seq, stamp)``
        of the frame perception used last; a frame with that key is the same frame, not a
        frozen one."""

        if not self.enabled:
            return None
        cam = self.camera
        depth = frame.depth
        why = None
        if not isinstance(depth, np.ndarray) or depth.dtype != np.uint16:
            why = "not a uint16 depth image"
        elif frame.camera is not cam and (changed := camera_change(cam, frame.camera)):
            why = f"camera changed: {changed}"
        elif depth.shape != (cam.height, cam.width):
            why = f"size {depth.shape[::-1]} is not the camera's ({cam.width}, {cam.height})"
        elif (frame.seq, frame.stamp) != last_key:
            last = self._last_pixels
            if last is not None and last is not depth and np.array_equal(last, depth):
                why = "frozen: same pixels as the previous frame"
            elif last is depth and last_key is not None:
                why = "frozen: the previous frame again under a new stamp"
            self._last_pixels = depth
        if why is not None:
            kind = why.split(":")[0]
            self.rejected[kind] = self.rejected.get(kind, 0) + 1
        return why
