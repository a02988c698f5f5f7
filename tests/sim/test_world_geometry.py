"""The simulated world on a site's rail geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.errors import ConfigError
from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry
from gh_bt.sim import DepthRenderer, Pose2D, World
from gh_bt.sim.world import CANOPY_BEYOND_PIPES_M


def test_defaults_are_the_thesis_rail() -> None:
    w = World()
    assert w.geometry == THESIS_RAIL_GEOMETRY
    assert w.with_geometry(THESIS_RAIL_GEOMETRY) == w


def test_with_geometry_sets_the_rail_and_keeps_the_canopy_off_the_pipes() -> None:
    narrow = World().with_geometry(RailGeometry(0.40, 0.030, 0.05))
    assert (narrow.gauge_m, narrow.pipe_diameter_m, narrow.pipe_height_m) == (0.40, 0.030, 0.05)
    assert narrow.canopy_offset_m == World().canopy_offset_m
    wide = World().with_geometry(RailGeometry(0.70, 0.080, 0.30))
    assert wide.canopy_offset_m == pytest.approx(0.35 + 0.04 + CANOPY_BEYOND_PIPES_M)
    assert wide.pipe_centres_y(1) == pytest.approx((1.6 - 0.35, 1.6 + 0.35))
    assert wide.pipe_top_m == pytest.approx(0.34)


def test_from_layout_takes_a_geometry_once() -> None:
    g = RailGeometry(0.60, 0.045, 0.15)
    w = World.from_layout(2, 1.4, 10.0, "right", geometry=g, seed=3)
    assert w.geometry == g and w.seed == 3
    with pytest.raises(ConfigError, match="both given"):
        World.from_layout(2, 1.4, 10.0, "right", geometry=g, gauge_m=0.55)


def test_renders_the_pipes_where_the_geometry_puts_them() -> None:
    from gh_bt.camera import CameraModel

    g = RailGeometry(0.66, 0.070, 0.22)
    world = World.from_layout(2, 1.6, 10.0, "left", geometry=g, seed=1)
    cam = CameraModel()
    pose = Pose2D(1.0, 0.0, 0.0)  # on rail 0, 1 m along it
    pts = cam.points_robot(DepthRenderer(world, cam).render_clean(pose)).reshape(-1, 3)
    pts = pts[np.isfinite(pts[:, 0]) & (pts[:, 0] < 3.0)]
    for y in world.pipe_centres_y(0):
        d = np.hypot(pts[:, 1] - y, pts[:, 2] - g.pipe_height_m) - g.pipe_radius_m
        assert np.count_nonzero(np.abs(d) < 0.002) > 500
    assert math.isclose(world.pipe_top_m, 0.255)
