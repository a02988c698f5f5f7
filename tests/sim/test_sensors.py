"""Proximity sensor hysteresis and the TF-03 LiDAR model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.sim import Pose2D, World
from gh_bt.sim.sensors import (
    TF03_OUT_OF_RANGE_CM,
    LidarModel,
    LidarReading,
    ProximityModel,
    lidar_hit_m,
    steel_distance,
)

WORLD = World.from_layout(2, 1.6, 10.0, "left")


def test_proximity_switches_on_at_30_mm_and_off_only_beyond_33_mm() -> None:
    p = ProximityModel(0.030, 0.10)
    assert p.update(0.0305) is False
    assert p.update(0.0300) is True  # on at <= 30 mm
    assert p.update(0.0320) is True  # inside the hysteresis band: stays on
    assert p.update(0.0330) is True
    assert p.update(0.0331) is False  # off only beyond 33 mm
    assert p.update(0.0320) is False  # and stays off inside the band
    assert p.update(math.inf) is False


def test_steel_distance_over_the_pipe_and_the_floor() -> None:
    yp = WORLD.pipe_centres_y(0)[1]
    top = WORLD.pipe_top_m
    assert steel_distance(WORLD, 1.0, yp, 0.145) == pytest.approx(0.145 - top)
    # off the pipe's centre the surface below is lower
    assert steel_distance(WORLD, 1.0, yp + 0.02, 0.145) > 0.145 - top
    assert steel_distance(WORLD, 1.0, yp + 0.03, 0.145) == math.inf  # concrete beside it
    assert steel_distance(WORLD, -0.01, yp, 0.145) == math.inf  # before the pipe ends


def test_lidar_sees_the_end_wall_along_the_rail() -> None:
    pose = Pose2D(4.0, 0.0, 0.0)
    d = lidar_hit_m(WORLD, pose, 0.915, 0.0, 0.30, 0.0)
    assert d == pytest.approx(WORLD.wall_x_m - 4.915)
    # turned towards the canopy, the face beside the path is nearer
    a = math.radians(20)
    turned = lidar_hit_m(WORLD, Pose2D(4.0, 0.0, a), 0.915, 0.0, 0.30, 0.0)
    assert turned == pytest.approx((WORLD.canopy_offset_m - 0.915 * math.sin(a)) / math.sin(a))


def test_lidar_out_of_range_is_the_raw_over_range_value_and_none() -> None:
    lidar = LidarModel()
    rng = np.random.default_rng(0)
    away = Pose2D(-3.0, 0.0, math.pi)  # facing out into the open aisle: nothing to hit
    raw = lidar.measure(WORLD, away, (0.915, 0.0, 0.30, 0.0), rng)
    assert raw == TF03_OUT_OF_RANGE_CM == 18000
    assert LidarReading(raw, 0.0).range_m is None
    assert LidarReading(1234, 0.0).range_m == pytest.approx(12.34)


def test_lidar_quantises_to_one_centimetre_with_noise() -> None:
    lidar = LidarModel(sigma_m=0.03)
    rng = np.random.default_rng(1)
    pose = Pose2D(5.0, 0.0, 0.0)
    true = WORLD.wall_x_m - 5.915
    raws = [lidar.measure(WORLD, pose, (0.915, 0.0, 0.30, 0.0), rng) for _ in range(400)]
    assert all(isinstance(r, int) for r in raws)
    metres = np.array(raws) / 100.0
    assert np.allclose(metres * 100.0, np.round(metres * 100.0))
    assert abs(metres.mean() - true) < 0.01
    assert 0.02 < metres.std() < 0.04
    exact = LidarModel(sigma_m=0.0)
    assert exact.measure(WORLD, pose, (0.915, 0.0, 0.30, 0.0), rng) == round(true * 100)
