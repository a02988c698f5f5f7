"""Pre-drawn textures of the crop and the leaves, looked up by the renderer.

Every texture is a periodic grid in world coordinates drawn once per world (from its ``seed``)
with OpenCV shapes, so a surface looks the same from every pose and the renderer needs one
gather per pixel instead of hashing. Sizes are powers of two so that indices wrap with a mask.

* ``face``: how far (m) the view goes into the canopy behind its nominal face, over
  (height z, position along the face): per-plant jitter, holes (ellipses 4-20 cm), missing
  plants, and more holes low down where tomato growers strip the old leaves.
* ``leaves``: True where a hanging leaf (an ellipse 5-14 cm long at a random angle, in
  clusters) stands in the leaf layer in front of the face.
* ``floor``: True where a fallen leaf lies on the floor.
* ``rail``: half-width (m) of a leaf lying across a pipe, per centimetre of pipe (0: none).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from gh_bt.sim.world import World

FACE_RES_M = 0.01
FACE_SHAPE = (256, 4096)  # z up to 2.56 m, 40.96 m along the face
FACE_STEP_M = 0.004  # the face texture holds depths in steps of 4 mm (uint8)
LEAF_RES_M = 0.005
LEAF_SHAPE = (512, 4096)  # z up to 2.56 m, 20.48 m along the layer
FLOOR_RES_M = 0.01
FLOOR_SHAPE = (1024, 1024)  # 10.24 m square tiles
RAIL_RES_M = 0.01
RAIL_LEN = 4096  # 40.96 m of pipe
LEAF_MIN_Z_M = 0.15  # hanging leaves reach down to this height
STRIPPED_Z_M = 0.30  # below this the plants have few leaves left


@dataclass(frozen=True)
class Textures:
    face: np.ndarray  # uint8 (FACE_SHAPE), steps of FACE_STEP_M
    leaves: np.ndarray  # bool (LEAF_SHAPE)
    floor: np.ndarray  # bool (FLOOR_SHAPE)
    rail: np.ndarray  # float32 (n_pipes, RAIL_LEN), m


def _ellipses(
    img: np.ndarray,
    rng: np.random.Generator,
    coverage: float,
    axes_px: tuple[float, float],
    value: float | None = None,
    rows: tuple[int, int] | None = None,
    clusters: int = 0,
) -> None:
    """Draw random filled ellipses into ``img`` so that about ``coverage`` of it is covered.

    Semi-axes are uniform in 0.5..1 times ``axes_px``; the count follows from the coverage of
    overlapping random shapes (``1 - exp(-n * area / total)``). ``value`` None draws a random
    value in 0..1 per ellipse; ``rows`` limits the centres; ``clusters`` > 0 groups the centres
    around that many cluster centres (leaf bunches).
    """

    h, w = img.shape
    r0, r1 = rows or (0, h)
    total = (r1 - r0) * w
    mean_area = math.pi * 0.75 * axes_px[0] * 0.75 * axes_px[1]
    n = int(-math.log(max(1.0 - coverage, 1e-6)) * total / mean_area) + 1
    if clusters:
        centres = np.column_stack([rng.uniform(0, w, clusters), rng.uniform(r0, r1, clusters)])
        pick = centres[rng.integers(0, clusters, n)]
        xy = pick + rng.normal(0.0, 3.0 * axes_px[0], (n, 2))
    else:
        xy = np.column_stack([rng.uniform(0, w, n), rng.uniform(r0, r1, n)])
    a = np.maximum(rng.uniform(0.5, 1.0, n) * axes_px[0], 1.0).astype(int)
    b = np.maximum(rng.uniform(0.5, 1.0, n) * axes_px[1], 1.0).astype(int)
    angle = rng.uniform(0.0, 180.0, n)
    colour = rng.uniform(0.0, 1.0, n) if value is None else np.full(n, value, dtype=float)
    cx = xy[:, 0].astype(int) % w
    cy = np.clip(xy[:, 1], 0, h - 1).astype(int)
    for i in range(n):
        centre = (int(cx[i]), int(cy[i]))
        axes = (int(a[i]), int(b[i]))
        cv2.ellipse(img, centre, axes, float(angle[i]), 0, 360, float(colour[i]), -1)


@functools.lru_cache(maxsize=8)
def make_textures(world: World) -> Textures:
    """The textures of ``world`` (deterministic for its seed; read-only arrays, made once per
    world and process: every renderer of a world shares them)."""

    rng = np.random.default_rng([world.seed, 4242])
    # canopy face: per-plant jitter, holes, missing plants
    fz, fh = FACE_SHAPE
    plant_cells = max(int(round(world.plant_spacing_m / FACE_RES_M)), 1)
    n_plants = fh // plant_cells + 1
    jitter = rng.uniform(0.0, 1.0, n_plants) * world.canopy_face_jitter_m
    cols = np.arange(fh) // plant_cells
    face = np.repeat(jitter[cols][None, :], fz, axis=0).astype(np.float32)
    if world.hole_fraction > 0:
        holes = np.zeros(FACE_SHAPE, np.float32)
        _ellipses(holes, rng, world.hole_fraction, (12.0, 7.0))
        low = int(STRIPPED_Z_M / FACE_RES_M)
        _ellipses(holes, rng, min(1.0, 2.5 * world.hole_fraction), (10.0, 6.0), rows=(0, low))
        face += np.where(holes > 0, 0.05 + 0.30 * holes, 0.0).astype(np.float32)
    if world.gap_fraction > 0:
        gaps = rng.uniform(0.0, 1.0, n_plants) < world.gap_fraction
        depth = rng.uniform(0.25, 0.75, (fz, fh)).astype(np.float32)
        face += np.where(gaps[cols][None, :], depth, 0.0).astype(np.float32)
    # hanging leaves in clusters
    leaves = np.zeros(LEAF_SHAPE, np.uint8)
    if world.leaf_density > 0 and world.leaf_reach_m > 0:
        low = int(LEAF_MIN_Z_M / LEAF_RES_M)
        top = min(int(world.canopy_height_m / LEAF_RES_M), LEAF_SHAPE[0])
        n_clusters = max(int(LEAF_SHAPE[1] * LEAF_RES_M / 0.6 * (top - low) * LEAF_RES_M), 1)
        _ellipses(leaves, rng, world.leaf_density, (14.0, 6.0), 1, (low, top), n_clusters)
        leaves[:low] = 0  # nothing hangs lower (the ellipses drawn near it reach below)
    # fallen leaves on the floor
    floor = np.zeros(FLOOR_SHAPE, np.uint8)
    if world.floor_leaf_density > 0:
        _ellipses(floor, rng, world.floor_leaf_density, (6.0, 3.5), 1)
    # leaves lying across the pipes: half-widths per centimetre of pipe
    n_pipes = 2 * world.rails
    rail = np.zeros((n_pipes, RAIL_LEN), np.float32)
    if world.rail_leaf_density > 0:
        for p in range(n_pipes):
            covered = 0
            while covered < world.rail_leaf_density * RAIL_LEN:
                start = int(rng.integers(0, RAIL_LEN))
                length = int(rng.integers(6, 18))
                half = float(rng.uniform(0.03, 0.06))
                profile = half * np.sin(np.linspace(0.2, math.pi - 0.2, length))
                idx = (start + np.arange(length)) % RAIL_LEN
                rail[p, idx] = np.maximum(rail[p, idx], profile)
                covered += length
    face_steps = np.clip(np.rint(face / FACE_STEP_M), 0, 255).astype(np.uint8)
    textures = Textures(face_steps, leaves.astype(bool), floor.astype(bool), rail)
    for array in (textures.face, textures.leaves, textures.floor, textures.rail):
        array.flags.writeable = False
    return textures
