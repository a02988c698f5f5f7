"""Which depth frames perception may use: the camera's size, uint16, and not a frozen camera.

A real depth frame is never bit-identical to the previous one (sensor noise sees to that), so a
frame whose pixels equal the last frame's, or the same array handed out again under a new stamp,
comes from a camera that stopped. Such frames, and frames of the wrong size or type, are rejected
and counted by the kind of rejection (``not a uint16 depth image``, ``size ...``, ``frozen``).

The check guards the image pipeline. A perception that does not read pixels (the stand-in frames
of :mod:`gh_bt.testing`) says so with ``reads_pixels = False`` and its frames pass unchecked.
"""

from __future__ import annotations

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.messages import DepthFrame

__all__ = ["FrameCheck"]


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
