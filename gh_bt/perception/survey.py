"""Measure a site's rail geometry from depth frames: the algorithm behind ``gh-bt survey``.

The robot stands in front of a rail (as after an X-correction) and looks at it. Each frame is
searched for the two pipes with no prior on their geometry (:mod:`gh_bt.perception.open_search`:
any gauge, diameter and height in the accepted ranges), and the pair found is fitted with its
geometry free (:mod:`gh_bt.perception.geometry_fit`): :func:`survey_frame`. Over the frames,
:func:`survey` takes the median of each quantity and its spread, and refuses (``ok`` False,
with the reason) when fewer than half of the frames show a rail pair or when the frames
disagree by more than :data:`MAX_SPREAD_MM` on any of the three. A refusal is a result, not an
exception: the caller prints the reason and the numbers (``gh-bt survey`` exits 1).

The spread of a quantity is the robust standard deviation of the per-frame values: 1.4826
times their median absolute deviation (the standard deviation for normal scatter, not pulled by
one odd frame).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.errors import ImageError
from gh_bt.geometry import RailGeometry
from gh_bt.messages import DepthFrame
from gh_bt.perception.open_search import find_pair
from gh_bt.perception.params import PerceptionParams
from gh_bt.perception.rail_perception import FramePoints, RailPerception

__all__ = [
    "MAX_SPREAD_MM",
    "MIN_FRAME_SHARE",
    "QUANTITIES",
    "SurveyFrame",
    "SurveyResult",
    "survey",
    "survey_frame",
    "survey_frame_why",
]

#: The three quantities, by the names of :class:`~gh_bt.geometry.RailGeometry`'s fields.
QUANTITIES = ("gauge_m", "pipe_diameter_m", "pipe_height_m")
#: Largest spread (mm) of any quantity over the frames that the survey accepts.
MAX_SPREAD_MM = 5.0
#: Share of the frames that must show a rail pair.
MIN_FRAME_SHARE = 0.5
#: Rounds of the free-geometry fit per pass of a frame's refinement. Perception's two passes
#: (3, 2) leave the diameter of high pipes on a wide gauge, seen mostly from inside, up to
#: 25 mm short (the gauge follows it); two more passes on the windows of the geometry found
#: bring every frame within 1.5 mm (10 frames at night of a 0.667 m / 52 mm / 0.24 m rail:
#: diameter 26-53 mm with two passes, 50-53 mm with four).
SURVEY_PASSES = (3, 2, 2, 2)


@dataclass(frozen=True)
class SurveyFrame:
    """What one frame shows of the rail in front of the robot.

    Attributes:
        geometry: gauge, pipe diameter and pipe-centre height above the floor (m).
        std_m: their standard errors from the fit (m).
        lateral_offset_m, yaw_rad: where the rail lies (robot frame, as perception reports it).
        inliers: the weaker pipe's supporting pixels.
    """

    geometry: RailGeometry
    std_m: tuple[float, float, float]
    lateral_offset_m: float
    yaw_rad: float
    inliers: int


@dataclass(frozen=True)
class SurveyResult:
    """The site's rail geometry measured over frames, or a refusal.

    Attributes:
        ok: the frames agree and enough of them show a rail pair; when False, ``reason`` says
            why and ``geometry`` holds the medians of what was seen (None when nothing was).
        reason: why the survey refuses ("" when ok).
        geometry: the median gauge, diameter and height over the frames used.
        spread_mm: per quantity (``gauge_m``, ``pipe_diameter_m``, ``pipe_height_m``) the
            robust standard deviation of the per-frame values (mm).
        frames_used: frames that showed a rail pair; frames_total: frames given.
        frames: per frame what it showed (None where no rail pair was found).
        misses: per frame without a pair, why (same order as those frames).
    """

    ok: bool
    reason: str
    geometry: RailGeometry | None
    spread_mm: dict[str, float]
    frames_used: int
    frames_total: int
    frames: tuple[SurveyFrame | None, ...] = field(repr=False, default=())
    misses: tuple[str, ...] = field(repr=False, default=())

    def to_dict(self) -> dict[str, Any]:
        """The result as ``gh-bt survey --json`` prints it (values in m, spreads in mm)."""

        g = self.geometry
        out: dict[str, Any] = {
            q: (None if g is None else round(getattr(g, q), 5)) for q in QUANTITIES
        }
        out.update(
            frames_used=self.frames_used,
            frames_total=self.frames_total,
            spread_mm={q: round(v, 2) for q, v in self.spread_mm.items()},
            ok=self.ok,
            reason=self.reason,
        )
        return out


def survey_frame(
    frame: DepthFrame, camera: CameraModel | None = None, perception: RailPerception | None = None
) -> SurveyFrame | None:
    """Find the two pipes in one frame with no prior on their geometry and measure it.

    Args:
        frame: the depth frame; camera: its camera (``frame.camera`` when None);
        perception: a :class:`RailPerception` of that camera to reuse its tables (one is built
            when None; building costs more than a frame).

    Returns:
        What the frame shows, or None when it shows no rail pair (:func:`survey_frame_why`
        says why).
    """

    return survey_frame_why(frame, camera, perception)[0]


def survey_frame_why(
    frame: DepthFrame, camera: CameraModel | None = None, perception: RailPerception | None = None
) -> tuple[SurveyFrame | None, str]:
    """:func:`survey_frame` and, when it finds no pair, why (else "")."""

    cam = camera or frame.camera
    rp = perception or RailPerception(cam, PerceptionParams())
    depth = frame.depth
    if depth.dtype != np.uint16 or depth.shape != (cam.height, cam.width):
        raise ImageError(
            f"depth frame is {depth.dtype} {depth.shape}, expected uint16 "
            f"({cam.height}, {cam.width}) for this camera"
        )
    points = rp.frame_points(depth)
    if isinstance(points, str):
        return None, points
    seen, why = find_pair(rp, depth, points, passes=SURVEY_PASSES)
    if seen is None:
        return None, why
    lateral, yaw = _robot_frame(points, seen.c, seen.m)
    inliers = min(p.inliers for p in seen.pipes)
    return SurveyFrame(seen.geometry, seen.std_m, lateral, yaw, inliers), ""


def _robot_frame(points: FramePoints, c: float, m: float) -> tuple[float, float]:
    """Lateral offset (m) and yaw (rad) in the robot frame of the floor-frame centreline
    ``qy = c + m qx`` (as perception reports them)."""

    (r00, r01, _), (r10, r11, _), _ = points.floor.rotation.tolist()
    o0, o1, _ = points.floor.origin.tolist()
    a0, a1 = o0 + r01 * c, o1 + r11 * c
    d0, d1 = r00 + r01 * m, r10 + r11 * m
    return a1 - a0 * d1 / d0, math.atan2(d1, d0)


def _spread_mm(values: list[float]) -> float:
    if len(values) < 2:
        return 0.0
    med = statistics.median(values)
    return 1e3 * 1.4826 * statistics.median(abs(v - med) for v in values)


def survey(frames: Iterable[DepthFrame], camera: CameraModel | None = None) -> SurveyResult:
    """Measure the rail geometry over ``frames`` (all of one camera, ``camera`` or the first
    frame's): the median of each quantity over the frames that show a rail pair, the spread,
    and a refusal (``ok`` False) when fewer than half of the frames show a pair or the spread
    of any quantity exceeds :data:`MAX_SPREAD_MM`."""

    frames = list(frames)
    total = len(frames)
    if total == 0:
        return SurveyResult(False, "no frames given", None, dict.fromkeys(QUANTITIES, 0.0), 0, 0)
    cam = camera or frames[0].camera
    rp = RailPerception(cam, PerceptionParams())
    seen: list[SurveyFrame | None] = []
    misses: list[str] = []
    for f in frames:
        sf, why = survey_frame_why(f, cam, rp)
        seen.append(sf)
        if sf is None:
            misses.append(why)
    used = [s for s in seen if s is not None]
    spread = {q: _spread_mm([getattr(s.geometry, q) for s in used]) for q in QUANTITIES}
    geometry = (
        RailGeometry(*(statistics.median(getattr(s.geometry, q) for s in used) for q in QUANTITIES))
        if used
        else None
    )
    reason = ""
    if len(used) < MIN_FRAME_SHARE * total:
        common = max(set(misses), key=misses.count) if misses else "no rail pair in view"
        reason = (
            f"only {len(used)} of {total} frames show a rail pair (at least half must; "
            f"most often: {common})"
        )
    else:
        wide = [q for q in QUANTITIES if spread[q] > MAX_SPREAD_MM]
        if wide:
            reason = (
                "the frames disagree: "
                + ", ".join(f"{_LABELS[q]} spread {spread[q]:.1f} mm" for q in wide)
                + f" (at most {MAX_SPREAD_MM:.0f} mm)"
            )
    return SurveyResult(
        not reason, reason, geometry, spread, len(used), total, tuple(seen), tuple(misses)
    )


_LABELS = {"gauge_m": "gauge", "pipe_diameter_m": "pipe diameter", "pipe_height_m": "pipe height"}
