"""The lighting conditions of the simulated depth camera: night (the IR pattern alone) and day.

A module of its own, without numpy, so that the command line can offer the names cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CONDITIONS", "Condition"]


@dataclass(frozen=True)
class Condition:
    """Lighting condition of the active IR stereo camera.

    Attributes:
        name: "night" or "day".
        subpixel: stereo matching error (px) in ``sigma_z = z^2 * subpixel / (fx * baseline)``.
        dropout: share of pixels lost at random.
        blob_dropout: share of the image lost in smooth blobs (sunlit patches).
        max_range_m: pixels farther than this read 0.
    """

    name: str
    subpixel: float
    dropout: float
    blob_dropout: float
    max_range_m: float


CONDITIONS: dict[str, Condition] = {
    "night": Condition("night", subpixel=0.08, dropout=0.004, blob_dropout=0.0, max_range_m=10.0),
    "day": Condition("day", subpixel=0.13, dropout=0.03, blob_dropout=0.06, max_range_m=8.0),
}
