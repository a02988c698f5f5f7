"""Depth perception for the thesis's three corrections: rail position, vanishing point, boundary.

``RailPerception(camera).measure(frame, want)`` turns one depth frame into a
:class:`~gh_bt.messages.RailMeasurement`. See docs/perception.md for how each figure is measured.
"""

from gh_bt.perception.params import PerceptionParams
from gh_bt.perception.rail_perception import RailPerception

__all__ = ["PerceptionParams", "RailPerception"]
