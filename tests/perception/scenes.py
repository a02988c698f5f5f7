"""Simulator scenes for the perception tests (small, deterministic)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from gh_bt.camera import CameraModel, Mount
from gh_bt.geometry import RailGeometry
from gh_bt.messages import DepthFrame
from gh_bt.sim import DepthRenderer, GroundTruth, Pose2D, World, ground_truth

WORLD = World.from_layout(4, 1.6, 30.0, "left", seed=4)
CAMERA = CameraModel()  # D435i at 848x480, thesis mount (x 0.915, z 0.50, pitch 30 deg)


@lru_cache(maxsize=8)
def renderer(camera: CameraModel = CAMERA, world: World = WORLD) -> DepthRenderer:
    return DepthRenderer(world, camera)


def pose_for(lateral_m: float, yaw_deg: float, edge_ahead_m: float, rail: int = 0,
             camera: CameraModel = CAMERA, world: World = WORLD) -> Pose2D:  # fmt: skip
    """The robot pose with the given truth relative to ``rail`` (edge ahead of the camera)."""

    yaw = math.radians(yaw_deg)
    boundary = camera.mount.x + edge_ahead_m
    x = world.edge_x_m - boundary * math.cos(yaw)
    y = world.rail_centre_y(rail) - lateral_m * math.cos(yaw)
    return Pose2D(x, y, -yaw)


def frame(pose: Pose2D, condition: str = "night", seed: int = 0,
          camera: CameraModel = CAMERA, world: World = WORLD) -> tuple[DepthFrame, GroundTruth]:  # fmt: skip
    depth = renderer(camera, world).render(pose, condition, np.random.default_rng(seed))
    return DepthFrame(depth, camera, stamp=1.5, seq=seed), ground_truth(world, pose)


def robot_tilted_camera(
    camera: CameraModel, roll_deg: float = 0.0, pitch_deg: float = 0.0
) -> CameraModel:
    """The camera of a robot rolled/pitched about its origin (floor under its centre).

    The robot's tilt moves the camera with it: position and orientation are rotated about the
    robot origin, then expressed as the Mount's yaw/pitch/roll triple.
    """

    m = camera.mount
    from gh_bt.camera import rot_x, rot_y

    tilt = rot_x(math.radians(roll_deg)) @ rot_y(math.radians(pitch_deg))
    pos = tilt @ m.translation
    r = tilt @ camera.mount.rotation
    from gh_bt.camera import R_ROBOT_FROM_OPTICAL

    e = r @ R_ROBOT_FROM_OPTICAL.T  # = Rz(yaw) Ry(pitch) Rx(roll)
    yaw = math.atan2(e[1, 0], e[0, 0])
    pitch = -math.asin(max(-1.0, min(1.0, e[2, 0])))
    roll = math.atan2(e[2, 1], e[2, 2])
    mount = Mount(float(pos[0]), float(pos[1]), float(pos[2]), pitch, yaw, roll)
    assert np.allclose(mount.rotation, r, atol=1e-9)
    return camera.with_mount(mount)


@lru_cache(maxsize=16)
def site_world(geometry: RailGeometry, seed: int = 4) -> World:
    """The scenes' world on a site's rail."""

    return World.from_layout(4, 1.6, 30.0, "left", geometry=geometry, seed=seed)


def site_frame(
    geometry: RailGeometry,
    lateral_m: float = 0.03,
    yaw_deg: float = 1.0,
    edge_ahead_m: float = 0.8,
    condition: str = "night",
    seed: int = 0,
    camera: CameraModel = CAMERA,
) -> tuple[DepthFrame, GroundTruth]:
    """A frame of rail 1 of :func:`site_world` with the given truth (edge ahead of the camera)."""

    world = site_world(geometry)
    pose = pose_for(lateral_m, yaw_deg, edge_ahead_m, rail=1, camera=camera, world=world)
    return frame(pose, condition, seed, camera, world)
