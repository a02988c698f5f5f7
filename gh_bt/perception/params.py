"""Tuning and scene knowledge for depth perception (SI units: m, rad).

Everything perception assumes about the greenhouse is here, with the thesis's values as defaults
(pipe-rail gauge 0.55 m, pipe diameter 51 mm, pipe centres 0.10 m above the floor). A site with
other pipes changes these numbers, not the code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PerceptionParams:
    """Scene geometry, sampling and acceptance thresholds of :class:`RailPerception`.

    Scene geometry:
        gauge_m: centre-to-centre distance of the two pipes of a rail (m).
        pipe_diameter_m: outer pipe diameter (m).
        pipe_height_m: height of the pipe centres above the floor (m).
        canopy_clearance_m: lateral distance from the rail centreline beyond which the floor beside
            the working path is searched for the crop canopy (m). Canopy starts 0.40-0.45 m out.
        canopy_outer_m: outer lateral limit of that search band (m).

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
            carries less information (see ``rail_perception.window_rows``).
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

    gauge_m: float = 0.55
    pipe_diameter_m: float = 0.051
    pipe_height_m: float = 0.10
    canopy_clearance_m: float = 0.32
    canopy_outer_m: float = 1.10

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

    @property
    def pipe_radius_m(self) -> float:
        return self.pipe_diameter_m / 2.0

    def sigma(self, z):  # type: ignore[no-untyped-def]
        """Depth noise (m) at optical depth ``z`` (m); works on floats and arrays."""

        import numpy as np

        return np.maximum(self.depth_rms_min_m, self.depth_rms_coeff * z * z)
