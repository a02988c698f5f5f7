"""Sensor models of the simulated robot: inductive proximity sensor and TF-03 1D LiDAR.

Both are sampled at their own rate by the simulated robot; each reading carries the time it
was taken. The depth camera is rendered by :mod:`gh_bt.sim.render`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gh_bt.sim.pose import Pose2D
from gh_bt.sim.world import World

#: TF-03 raw distance reported when there is no valid return (cm), as the real sensor does.
TF03_OUT_OF_RANGE_CM = 18000
TF03_MIN_RANGE_M = 0.10
TF03_MAX_RANGE_M = 180.0


class ProximityModel:
    """Inductive NPN-NO proximity sensor with hysteresis.

    The output switches on when steel is within ``range_m`` of the sensing face and switches off
    only when it is farther than ``range_m * (1 + hysteresis)`` (30 mm and 33 mm for the
    thesis's sensor).
    """

    def __init__(self, range_m: float = 0.030, hysteresis: float = 0.10) -> None:
        self.range_m = float(range_m)
        self.release_m = float(range_m) * (1.0 + float(hysteresis))
        self.state = False

    def update(self, distance_m: float) -> bool:
        """Feed the distance (m) from the face to the nearest steel (inf: none); the output."""

        if self.state:
            if distance_m > self.release_m:
                self.state = False
        elif distance_m <= self.range_m:
            self.state = True
        return self.state


def steel_distance(world: World, x: float, y: float, face_z: float) -> float:
    """Vertical distance (m) from a downward sensing face at (x, y, face_z) to a pipe below.

    ``inf`` when no pipe is under the face (the concrete floor is not metal).
    """

    if not 0.0 <= x <= world.rail_length_m:
        return math.inf
    r = world.pipe_radius_m
    k = world.rail_index_near(y)
    if k in world.missing_rails:
        return math.inf
    best = math.inf
    for yp in world.pipe_centres_y(k):
        dy = y - yp
        if abs(dy) < r:
            top = world.pipe_height_m + math.sqrt(r * r - dy * dy)
            best = min(best, face_z - top)
    return best if best >= 0.0 else 0.0


def lidar_hit_m(
    world: World, pose: Pose2D, mount_x: float, mount_y: float, mount_z: float, yaw: float
) -> float:
    """Distance (m) along a horizontal beam from the LiDAR to the first surface, inf if none.

    The beam starts at the mount (robot frame) and points along robot heading + ``yaw``. Surfaces:
    the end wall and the canopy (its face ``canopy_offset_m`` from each rail centreline, and its
    front at ``x = edge_x``), up to their heights.
    """

    ox, oy = pose.to_world(mount_x, mount_y)
    return _beam_hit(_Scene.of(world), ox, oy, mount_z, pose.yaw + yaw)


@dataclass(frozen=True)
class _Scene:
    """The world's numbers a LiDAR beam needs, read once for the beam's three rays."""

    wall_x: float
    wall_height: float
    canopy_height: float
    edge_x: float
    side_sign: float
    pitch: float
    rails: int
    offset: float

    @staticmethod
    def of(world: World) -> _Scene:
        return _Scene(
            world.wall_x_m, world.wall_height_m, world.canopy_height_m, world.edge_x_m,
            world.side_sign, world.rail_pitch_m, world.rails, world.canopy_offset_m,
        )  # fmt: skip


def _beam_hit(w: _Scene, ox: float, oy: float, mount_z: float, heading: float) -> float:
    """:func:`lidar_hit_m` of a ray from (ox, oy, mount_z) (world) along ``heading``."""

    dx, dy = math.cos(heading), math.sin(heading)
    best = math.inf
    if dx > 1e-12 and mount_z <= w.wall_height:
        t = (w.wall_x - ox) / dx
        if t > 0:
            best = t
    if mount_z > w.canopy_height:
        return best
    # the canopy region: edge_x <= x <= wall_x and lateral offset from the nearest rail >= off
    if abs(dx) > 1e-12:
        ta, tb = (w.edge_x - ox) / dx, (w.wall_x - ox) / dx
        t_lo, t_hi = max(min(ta, tb), 0.0), max(ta, tb)
    elif w.edge_x <= ox <= w.wall_x:
        t_lo, t_hi = 0.0, math.inf
    else:
        return best
    if t_lo >= min(t_hi, best):
        return best
    s = w.side_sign
    yr = (oy + t_lo * dy) * s
    dyr = dy * s
    k = min(max(round(yr / w.pitch), 0), w.rails - 1)
    dd = yr - k * w.pitch
    off = w.offset
    if abs(dd) >= off:
        t_e = t_lo
    elif abs(dyr) > 1e-12:
        t_e = t_lo + (math.copysign(off, dyr) - dd) / dyr
    else:
        return best
    if t_e < min(t_hi, best):
        best = t_e
    return best


@dataclass(frozen=True)
class LidarReading:
    """One TF-03 sample: the raw distance (cm, 18000 = no valid return) and its time (s)."""

    raw_cm: int
    stamp: float

    @property
    def range_m(self) -> float | None:
        """Distance in metres, or None when out of range (the raw over-range value)."""

        if self.raw_cm >= TF03_OUT_OF_RANGE_CM:
            return None
        return self.raw_cm / 100.0


class LidarModel:
    """Benewake TF-03: 0.5 deg beam, 1 cm resolution, 0.1-180 m, Gaussian range noise.

    Noise: sigma = ``sigma_m`` (default 0.03 m) within 10 m, 0.3 % of the range beyond (the
    manual gives +/-10 cm accuracy within 10 m, 1 % beyond). The beam is cast as its centre
    and its two edges (+/-0.25 deg); the nearest return wins.
    """

    def __init__(self, beam_deg: float = 0.5, sigma_m: float = 0.03) -> None:
        self.half_beam = math.radians(beam_deg) / 2.0
        self.sigma_m = float(sigma_m)
        self._world: World | None = None  # the (frozen) world whose numbers _scene holds
        self._scene: _Scene | None = None

    def measure(
        self,
        world: World,
        pose: Pose2D,
        mount: tuple[float, float, float, float],
        rng: np.random.Generator,
    ) -> int:
        """A raw reading (cm) for the robot at ``pose``; mount = (x, y, z, yaw) robot frame.
        Draws one standard normal from ``rng`` (the range noise), whatever the beam hits."""

        return self.reading(world, pose, mount, float(rng.standard_normal()))

    def reading(
        self,
        world: World,
        pose: Pose2D,
        mount: tuple[float, float, float, float],
        noise: float,
    ) -> int:
        """:meth:`measure` with its standard normal ``noise`` already drawn (a robot draws it
        when the sample is taken and casts the beam only if the sample is read)."""

        mx, my, mz, myaw = mount
        scene = self._scene
        if world is not self._world or scene is None:
            scene = self._scene = _Scene.of(world)
            self._world = world
        ox, oy = pose.to_world(mx, my)
        half = self.half_beam
        d = min(  # the beam's two edges and its centre
            _beam_hit(scene, ox, oy, mz, pose.yaw + (myaw - half)),
            _beam_hit(scene, ox, oy, mz, pose.yaw + (myaw + 0.0)),
            _beam_hit(scene, ox, oy, mz, pose.yaw + (myaw + half)),
        )
        if not math.isfinite(d) or d > TF03_MAX_RANGE_M or d < TF03_MIN_RANGE_M:
            return TF03_OUT_OF_RANGE_CM
        sigma = self.sigma_m if d <= 10.0 else 0.003 * d
        measured = max(d + sigma * noise, TF03_MIN_RANGE_M)
        return min(int(round(measured * 100.0)), TF03_OUT_OF_RANGE_CM - 1)
