"""Loading perception's compiled loops before a robot drives.

A process loads the compiled loops (:mod:`gh_bt.perception.kernel`) at their first call: 1.4-1.7
s with numba's import on a warm cache, a minute of CPU on a cold one. Inside a run that first
call is the first correction's measurement, and the tick waits for it. :func:`preload` makes
those first calls beforehand, by measuring a synthetic frame of the site's rail: the floor and
the two pipes ahead of the camera, exact depths, no noise. Perception keeps no state between
frames, so what it measures afterwards is the same.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.messages import DepthFrame

if TYPE_CHECKING:
    from gh_bt.perception.rail_perception import RailPerception

__all__ = ["preload", "rail_frame"]

#: the synthetic rail's pipes run from this far ahead of the robot's origin to this far (m)
RAIL_FROM_M, RAIL_TO_M = 1.0, 8.0
MAX_DEPTH_M = 10.0
_loaded = False  # this process has made the first calls


def rail_frame(camera: CameraModel, gauge_m: float, radius_m: float, height_m: float) -> np.ndarray:
    """The depth frame (uint16, depth units) of a level floor (z = 0) and a rail pair centred
    on the robot's x axis (pipe centres at y = +/- gauge / 2, height ``height_m``; none for a
    radius of 0), seen by ``camera``."""

    rays = camera.robot_rays.astype(np.float64).reshape(-1, 3)  # per unit optical depth
    t = camera.mount.translation.astype(np.float64)
    rx, ry, rz = rays[:, 0], rays[:, 1], rays[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(rz < 0.0, -t[2] / rz, np.inf)  # the floor
    if radius_m > 0.0:
        a = ry * ry + rz * rz
        for yc in (-gauge_m / 2.0, gauge_m / 2.0):
            dy, dz = t[1] - yc, t[2] - height_m
            b = 2.0 * (ry * dy + rz * dz)
            c = dy * dy + dz * dz - radius_m * radius_m
            disc = b * b - 4.0 * a * c
            near = np.flatnonzero(disc >= 0.0)  # the rays that meet the pipe's cylinder
            z = (-b[near] - np.sqrt(disc[near])) / (2.0 * a[near])
            x = t[0] + z * rx[near]
            hit = (z > 0.0) & (x >= RAIL_FROM_M) & (x <= RAIL_TO_M)
            near, z = near[hit], z[hit]
            depth[near] = np.minimum(depth[near], z)
    valid = np.isfinite(depth) & (depth > 0.0) & (depth <= MAX_DEPTH_M)
    units = np.rint(np.where(valid, depth, 0.0) / camera.depth_scale)
    return np.clip(units, 0, 65535).astype(np.uint16).reshape(camera.height, camera.width)


def preload(perception: RailPerception) -> None:
    """Make the first calls of ``perception``'s compiled loops, once a process (nothing to do
    on its numpy path, or when this process has made them already: every perception calls the
    same loops)."""

    global _loaded
    if _loaded or not perception.kernel:
        return
    p, cam = perception.params, perception.camera
    # pipes a quarter thicker than the site's (the geometry check's loops), the floor alone (the
    # open search's), the site's rail (the rest)
    for radius in (1.25 * p.pipe_radius_m, 0.0, p.pipe_radius_m):
        depth = rail_frame(cam, p.gauge_m, radius, p.pipe_height_m)
        perception.measure(DepthFrame(depth, cam, 0.0, 0))
    _loaded = True
