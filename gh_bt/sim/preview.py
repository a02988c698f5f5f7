"""A colour picture of a depth image for people to look at (``gh-bt sim render --preview``)."""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["colour_preview"]


def colour_preview(depth_mm: np.ndarray, near_m: float = 0.3, far_m: float = 5.0) -> np.ndarray:
    """A colour-mapped 8-bit BGR picture of a depth image: near red, far blue, invalid black.

    Depth is mapped on a log scale between ``near_m`` and ``far_m`` so that the pipes near the
    camera and the rows far away are both readable.
    """

    z = np.maximum(depth_mm.astype(np.float32) / 1000.0, 1e-3)
    scale = (np.log(z) - math.log(near_m)) / (math.log(far_m) - math.log(near_m))
    level = (255.0 * (1.0 - np.clip(scale, 0.0, 1.0))).astype(np.uint8)
    img = cv2.applyColorMap(level, cv2.COLORMAP_TURBO)
    img[depth_mm == 0] = 0
    return img
