"""Tuning and scene knowledge for depth perception (SI units: m, rad).

Everything perception assumes about the greenhouse is here. The site's rail (gauge, pipe diameter,
pipe-centre height) is one :class:`~gh_bt.geometry.RailGeometry`, the thesis's by default
(0.55 m, 51 mm, 0.10 m); a site with other pipes passes its own
(``PerceptionParams.for_site(geometry)``), and every limit that depends on the pipes follows it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry

__all__ = ["PerceptionParams"]

#: The canopy band starts at least this far (m) beyond the pipes' outer surface (the thesis's
#: band, 0.32 m out, starts 19.5 mm beyond its pipes).
_CANOPY_BEYOND_PIPES_M = 0.015
#: ... and open floor is looked for at least this far beyond it (the thesis's: 0.45 m out,
#: 0.1495 m beyond its pipes; a canopy face lies about 0.12 m beyond the pipes, plus its
#: jitter).
_FLOOR_CHECK_BEYOND_PIPES_M = 0.145


@dataclass(frozen=True)
class PerceptionParams:
    """Scene geometry, sampling and acceptance thresholds of :class:`RailPerception`.

    Scene geometry:
        geometry: the site's rail; ``gauge_m``, ``pipe_diameter_m``, ``pipe_height_m`` and
            ``pipe_radius_m`` read it.
        canopy_clearance_m: lateral distance from the rail centreline beyond which the floor beside
            the working path is searched for the crop canopy (m). Canopy starts 0.40-0.45 m out.
            On rails whose pipes reach within 15 mm of it, the search starts 15 mm beyond the
            pipes' outer surface instead (``canopy_inner_m``).
        canopy_outer_m: outer lateral limit of that search band (m).
        floor_check_m: open floor in front of the canopy is looked for this far or farther
            from the rail centreline, clear of the working path's own floor strip (m); on rails
            whose pipes' outer surface lies more than 0.305 m out, 0.145 m beyond it instead
            (``floor_check_lat_m``).

    Search range:
        max_lateral_m: largest |lateral offset| of a rail pair that is looked for (m).
        max_yaw: largest |yaw| of the rail in the robot frame that is looked for (rad).
        max_range_m: points farther than this along robot x from the camera are ignored (m).

    Sampling (pixels):
        coarse_stride: (row, column) step of the grid used for the floor and the pair search.
        floor_subsample: the floor is fitted to every n-th valid coarse-grid point.
        far_stride, far_floor_m: a denser grid is added where the nominal floor is farther
            than far_floor_m (m) from the camera, where pipes are only a few pixels wide.
        fine_row_density_m: rows along each predicted pipe image are taken every
            ``round(fine_row_density_m / z)`` rows (1..8), z the optical depth (m) at which the
            row sees the level floor at pipe height: sparse near, dense far, where each pixel
            carries less information (see ``windows.window_rows``).
        fine_samples_per_row: pixels sampled per row across each pipe's window.
        fine_margin_m: the window spans the pipe diameter plus this margin either side (m).

    Noise and acceptance:
        depth_rms_coeff: depth noise model sigma(z) = max(depth_rms_min_m, coeff * z^2) (1/m);
            the D435 formula z^2 * subpixel / (fx * baseline) gives about 0.0038 /m at 848x480.
        min_valid_fraction: below this fraction of valid pixels the frame is refused.
        min_pipe_inliers: inlier points each pipe needs to count as found.
        min_pipe_extent_m: length along the rail each pipe's inliers must span (m).
        min_pipe_agreement: of the pixels the fitted pipe covers, the share that agree with
            it among those that agree or see through it (deeper than the pipe: evidence that
            there is no pipe; nearer pixels, a leaf on the pipe, do not count against it).
        accept_confidence: a candidate pair this confident ends the search; below it the other
            candidates are fitted too and the most confident one is taken.
        min_confidence: a pair less confident than this is not reported (too little of it is
            in view to trust it).
        min_boundary_points: canopy-face points needed to report the ground boundary.
        roi_half_height_px: half height of the ROI-depth window around the reference row (px).
    """

    geometry: RailGeometry = THESIS_RAIL_GEOMETRY
    canopy_clearance_m: float = 0.32
    canopy_outer_m: float = 1.10
    floor_check_m: float = 0.45

    max_lateral_m: float = 0.60
    max_yaw: float = math.radians(8.0)
    max_range_m: float = 4.0

    coarse_stride: tuple[int, int] = (10, 10)
    far_stride: tuple[int, int] = (4, 3)
    far_floor_m: float = 1.8
    floor_subsample: int = 3
    fine_row_density_m: float = 2.0
    fine_samples_per_row: int = 7
    fine_margin_m: float = 0.035

    depth_rms_coeff: float = 0.0038
    depth_rms_min_m: float = 0.002
    min_valid_fraction: float = 0.05
    min_pipe_inliers: int = 40
    min_pipe_extent_m: float = 0.30
    min_pipe_agreement: float = 0.7
    accept_confidence: float = 0.5
    min_confidence: float = 0.3
    min_boundary_points: int = 25
    roi_half_height_px: int = 24

    @staticmethod
    def for_site(geometry: RailGeometry, **overrides: Any) -> PerceptionParams:
        """The default parameters on ``geometry``; ``overrides`` set any other field."""

        return PerceptionParams(geometry=geometry, **overrides)

    def with_geometry(self, geometry: RailGeometry) -> PerceptionParams:
        """These parameters on another site's rail."""

        return self if geometry == self.geometry else dataclasses.replace(self, geometry=geometry)

    @property
    def gauge_m(self) -> float:
        """Centre-to-centre distance of the two pipes of a rail (m)."""

        return self.geometry.gauge_m

    @property
    def pipe_diameter_m(self) -> float:
        """Outer pipe diameter (m)."""

        return self.geometry.pipe_diameter_m

    @property
    def pipe_height_m(self) -> float:
        """Height of the pipe centres above the floor (m)."""

        return self.geometry.pipe_height_m

    @property
    def pipe_radius_m(self) -> float:
        return self.geometry.pipe_radius_m

    @property
    def pipe_outer_m(self) -> float:
        """Lateral distance from the rail centreline to the pipes' outer surface (m)."""

        return self.geometry.gauge_m / 2.0 + self.geometry.pipe_radius_m

    @property
    def canopy_inner_m(self) -> float:
        """Where the canopy band beside the working path starts (m from the centreline)."""

        return max(self.canopy_clearance_m, self.pipe_outer_m + _CANOPY_BEYOND_PIPES_M)

    @property
    def floor_check_lat_m(self) -> float:
        """Where open floor in front of the canopy is looked for (m from the centreline)."""

        return max(self.floor_check_m, self.pipe_outer_m + _FLOOR_CHECK_BEYOND_PIPES_M)

    def sigma(self, z):  # type: ignore[no-untyped-def]
        """Depth noise (m) at optical depth ``z`` (m); works on floats and arrays."""

        import numpy as np

        return np.maximum(self.depth_rms_min_m, self.depth_rms_coeff * z * z)
