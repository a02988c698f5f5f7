"""Accuracy and speed evaluation of rail perception on simulator frames.

Used by ``benchmarks/eval_perception.py``, ``benchmarks/bench_perception.py`` and the tests.
Frames come from :class:`gh_bt.sim.DepthRenderer` with random poses around random rails of
random worlds, by day and by night, from several camera mounts; ground truth from
:func:`gh_bt.sim.ground_truth`.

"Both rails in view" is decided from the noise-free frame: each pipe of the current rail must
show at least ``MIN_PIPE_PIXELS`` pixels that lie on its surface, spread over at least
``MIN_PIPE_SPAN_M`` along the rail, within the perception range (``max_range_m`` from the
camera). "No rail" frames show no pipe pixel at all.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from gh_bt.camera import CameraModel, Mount
from gh_bt.geometry import RailGeometry
from gh_bt.messages import DepthFrame, RailMeasurement
from gh_bt.perception.params import PerceptionParams
from gh_bt.sim import DepthRenderer, GroundTruth, Pose2D, World, ground_truth

__all__ = [
    "CONDITIONS",
    "DEFAULT_MOUNTS",
    "MIN_PIPE_PIXELS",
    "MIN_PIPE_SPAN_M",
    "Method",
    "Sample",
    "Score",
    "any_pipe_pixels",
    "make_samples",
    "mount_camera",
    "nearest_floor_ahead",
    "pipe_pixels",
    "score",
    "time_method",
]

#: Camera mounts of the evaluation: (height m, pitch deg), all at x = 0.915 m, centred.
DEFAULT_MOUNTS: tuple[tuple[float, float], ...] = (
    (0.50, 30.0),
    (0.40, 20.0),
    (0.55, 40.0),
    (0.45, 25.0),
)
MIN_PIPE_PIXELS = 150
MIN_PIPE_SPAN_M = 0.75
CONDITIONS = ("night", "day")


@dataclass(frozen=True)
class Sample:
    """One evaluation frame with its ground truth.

    Attributes:
        frame: the rendered depth frame.
        truth: ground truth relative to the current rail (None for no-rail frames).
        rails_in_view: both pipes of the current rail are in view (see module docstring).
        has_rails: any pipe pixel is in the image.
        condition: "day" or "night".
        mount: index into the mounts used.
        edge_ahead_m: aisle edge distance ahead of the camera (m).
    """

    frame: DepthFrame
    truth: GroundTruth | None
    rails_in_view: bool
    has_rails: bool
    condition: str
    mount: int
    edge_ahead_m: float


def mount_camera(base: CameraModel, height_m: float, pitch_deg: float) -> CameraModel:
    return base.with_mount(Mount(x=0.915, y=0.0, z=height_m, pitch=math.radians(pitch_deg)))


def nearest_floor_ahead(camera: CameraModel) -> float:
    """Distance along robot x from the camera to the nearest floor point in view (m)."""

    rz = camera.robot_rays[..., 2]
    rx = camera.robot_rays[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(rz < 0, -camera.mount.z / rz, np.inf)
    return float(np.min(lam * rx))


def pipe_pixels(world: World, pose: Pose2D, camera: CameraModel, clean: np.ndarray, k: int,
                max_range_m: float) -> list[tuple[int, float]]:  # fmt: skip
    """For each pipe of rail k: (pixels on its surface, span along the rail in m)."""

    return _rail_pixels(world, k, _world_points(pose, camera, clean, max_range_m))


def any_pipe_pixels(world: World, pose: Pose2D, camera: CameraModel, clean: np.ndarray) -> bool:
    """Whether any valid pixel of the noise-free frame ``clean`` (uint16 mm), seen from
    ``pose``, lies on a pipe of any rail (within 4 mm of its surface, at any range): a
    sample's ``has_rails``."""

    pts = _world_points(pose, camera, clean, 1e9)  # once for every rail
    return any(n > 0 for k in range(world.rails) for n, _ in _rail_pixels(world, k, pts))


def _world_points(
    pose: Pose2D, camera: CameraModel, clean: np.ndarray, max_range_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World x, y and height (m) of the valid pixels of ``clean`` within ``max_range_m``
    ahead of the camera, seen from ``pose``."""

    pts = camera.points_robot(clean).reshape(-1, 3)
    ok = np.isfinite(pts[:, 0]) & (pts[:, 0] - camera.mount.x < max_range_m)
    pts = pts[ok]
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    xw = pose.x + c * pts[:, 0] - s * pts[:, 1]
    yw = pose.y + s * pts[:, 0] + c * pts[:, 1]
    return xw, yw, pts[:, 2]


def _rail_pixels(
    world: World, k: int, pts: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> list[tuple[int, float]]:
    xw, yw, zw = pts
    out = []
    for yp in world.pipe_centres_y(k):
        d = np.hypot(yw - yp, zw - world.pipe_height_m) - world.pipe_radius_m
        on = (np.abs(d) < 0.004) & (xw >= 0) & (xw <= world.rail_length_m)
        n = int(on.sum())
        out.append((n, float(np.ptp(xw[on])) if n > 1 else 0.0))
    return out


def make_samples(
    n_frames: int = 240,
    n_no_rail: int = 40,
    seed: int = 7,
    mounts: Sequence[tuple[float, float]] = DEFAULT_MOUNTS,
    base_camera: CameraModel | None = None,
    n_worlds: int = 6,
    max_lateral_m: float = 0.15,
    max_yaw_deg: float = 5.0,
    max_edge_ahead_m: float = 2.0,
    params: PerceptionParams | None = None,
    geometry: RailGeometry | None = None,
) -> list[Sample]:
    """Render the evaluation frames (deterministic for a seed), in worlds on ``geometry``'s
    rail (:meth:`~gh_bt.sim.World.with_geometry`; None: the thesis's).

    Rail frames: lateral offset uniform in +/-max_lateral_m, yaw in +/-max_yaw_deg, the aisle
    edge uniformly between the nearest floor in view and ``max_edge_ahead_m`` ahead of the
    camera, a random rail of a random world, mounts and day/night taken in turn. No-rail frames:
    the robot stands beside the outermost rails, looking at the canopy and the aisle floor.
    """

    rng = np.random.default_rng(seed)
    base = base_camera or CameraModel()
    p = params or PerceptionParams()
    cams = [mount_camera(base, h, pd) for h, pd in mounts]
    worlds = [
        World.from_layout(4, 1.6, 30.0, "left", geometry=geometry, seed=1000 + i)
        for i in range(n_worlds)
    ]
    renderers: dict[tuple[int, int], DepthRenderer] = {}

    def renderer(wi: int, mi: int) -> DepthRenderer:
        if (wi, mi) not in renderers:
            renderers[(wi, mi)] = DepthRenderer(worlds[wi], cams[mi])
        return renderers[(wi, mi)]

    samples: list[Sample] = []
    for i in range(n_frames + n_no_rail):
        mi = i % len(cams)
        cond = CONDITIONS[(i // len(cams)) % 2]
        wi = int(rng.integers(n_worlds))
        world, cam = worlds[wi], cams[mi]
        near = nearest_floor_ahead(cam)
        ahead = float(rng.uniform(near + 0.02, max_edge_ahead_m))
        yaw = math.radians(float(rng.uniform(-max_yaw_deg, max_yaw_deg)))
        boundary = cam.mount.x + ahead
        x = world.edge_x_m - boundary * math.cos(yaw)
        rail_frame = i < n_frames
        if rail_frame:
            k = int(rng.integers(world.rails))
            lateral = float(rng.uniform(-max_lateral_m, max_lateral_m))
            y = world.rail_centre_y(k) - lateral * math.cos(yaw)
        else:
            side = -1.0 if i % 2 else 1.0
            far_y = world.rail_centre_y(world.rails - 1) if side > 0 else world.rail_centre_y(0)
            y = far_y + side * float(rng.uniform(2.2, 3.0))
        pose = Pose2D(x, y, yaw)
        rend = renderer(wi, mi)
        depth = rend.render(pose, cond, rng)
        clean = rend.render_clean(pose)
        frame = DepthFrame(depth, cam, stamp=float(i), seq=i)
        if rail_frame:
            truth = ground_truth(world, pose)
            pipes = pipe_pixels(world, pose, cam, clean, truth.rail_index, p.max_range_m)
            in_view = all(n >= MIN_PIPE_PIXELS and span >= MIN_PIPE_SPAN_M for n, span in pipes)
            has = True
        else:
            truth, in_view = None, False
            has = any_pipe_pixels(world, pose, cam, clean)
        samples.append(Sample(frame, truth, in_view, has, cond, mi, ahead))
    return samples


Method = Callable[[DepthFrame], RailMeasurement]


@dataclass
class Score:
    """Accuracy of one method over a sample set (errors in mm and deg)."""

    name: str
    in_view: int = 0
    found_in_view: int = 0
    no_rail: int = 0
    false_found: int = 0
    lateral_mm: list[float] = field(default_factory=list)
    yaw_deg: list[float] = field(default_factory=list)
    boundary_mm: list[float] = field(default_factory=list)
    boundary_asked: int = 0
    times_s: list[float] = field(default_factory=list)

    @staticmethod
    def _rmse(v: list[float]) -> float:
        return float(np.sqrt(np.mean(np.square(v)))) if v else float("nan")

    @property
    def found_rate(self) -> float:
        return self.found_in_view / self.in_view if self.in_view else float("nan")

    @property
    def boundary_rate(self) -> float:
        return len(self.boundary_mm) / self.boundary_asked if self.boundary_asked else float("nan")

    def summary(self) -> dict[str, float | int | str]:
        return {
            "method": self.name,
            "frames_in_view": self.in_view,
            "found_rate": self.found_rate,
            "rmse_lateral_mm": self._rmse(self.lateral_mm),
            "rmse_yaw_deg": self._rmse(self.yaw_deg),
            "rmse_boundary_mm": self._rmse(self.boundary_mm),
            "boundary_rate": self.boundary_rate,
            "no_rail_frames": self.no_rail,
            "false_rail_reports": self.false_found,
            "median_ms": float(np.median(self.times_s) * 1e3) if self.times_s else float("nan"),
        }


def score(name: str, method: Method, samples: Sequence[Sample]) -> Score:
    """Run ``method`` once on every sample and collect its errors and step times.

    Lateral and yaw errors are counted on in-view frames where the method found the rail; the
    boundary error on every rail frame where it reported a boundary.
    """

    sc = Score(name)
    for s in samples:
        t0 = time.perf_counter()
        m = method(s.frame)
        sc.times_s.append(time.perf_counter() - t0)
        if s.truth is None:
            if not s.has_rails:
                sc.no_rail += 1
                sc.false_found += int(m.rail_found)
            continue
        sc.boundary_asked += 1
        if m.boundary_distance_m is not None:
            sc.boundary_mm.append(1e3 * (m.boundary_distance_m - s.truth.boundary_distance_m))
        if not s.rails_in_view:
            continue
        sc.in_view += 1
        if m.rail_found and m.lateral_offset_m is not None and m.yaw_rad is not None:
            sc.found_in_view += 1
            sc.lateral_mm.append(1e3 * (m.lateral_offset_m - s.truth.lateral_offset_m))
            sc.yaw_deg.append(math.degrees(m.yaw_rad - s.truth.yaw_rad))
    return sc


def time_method(method: Method, frames: Sequence[DepthFrame], repeats: int = 5) -> list[float]:
    """Per-call times (s) of ``method`` over ``frames``, each run ``repeats`` times."""

    out = []
    for f in frames:
        for _ in range(repeats):
            t0 = time.perf_counter()
            method(f)
            out.append(time.perf_counter() - t0)
    return out
