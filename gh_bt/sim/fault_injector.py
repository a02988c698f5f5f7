"""Fault injection for the simulator: :class:`FaultInjector` applies a
:class:`~gh_bt.sim.faults.FaultPlan` inside a :class:`~gh_bt.sim.robot.SimRobot` (what each
fault kind does is in :mod:`gh_bt.sim.faults`).

Randomness (flicker, garbage, out-of-range, loss) is drawn per sensor sample or command from a
generator keyed by ``(seed, fault number, sample time)``, so a run is deterministic for a seed
and does not depend on how often the executive reads.
"""

from __future__ import annotations

import dataclasses
import functools
from collections import deque
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from gh_bt.camera import CameraModel, Intrinsics
from gh_bt.errors import DriverError
from gh_bt.messages import BodyVelocity, DepthFrame, SensorSnapshot
from gh_bt.sim.faults import BUS_OFF_MESSAGE, GEOMETRY_KINDS, WHEELS, Fault, FaultPlan

TF03_MIN_M, TF03_MAX_M = 0.10, 180.0


def swapped_camera(f: Fault, camera: CameraModel) -> CameraModel:
    """The camera a ``camera_swap`` fault reconnects as: the file's (with the described mount:
    the new unit sits in the same bracket), else ``camera`` with longer focal lengths and a
    shifted principal point."""

    if f.camera:
        new = CameraModel.load(f.camera)
        return dataclasses.replace(new, mount=camera.mount)
    k = camera.intrinsics
    scale = 1.0 + f.focal_change
    return dataclasses.replace(
        camera,
        intrinsics=dataclasses.replace(
            k, fx=k.fx * scale, fy=k.fy * scale, ppx=k.ppx + f.ppx_shift_px
        ),
    )


def reproject(depth: np.ndarray, old: CameraModel, new: CameraModel) -> np.ndarray:
    """The depth image ``old`` saw, as ``new`` sees it from the same place (pinhole, nearest
    pixel; what ``new`` sees outside ``old``'s view is invalid, 0). The z-depth along a ray is
    the same for both cameras, so pixel values are kept."""

    rows, cols, inside = _reprojection(old.intrinsics, new.intrinsics)
    return np.where(inside, depth[rows, cols], 0).astype(depth.dtype)


@functools.lru_cache(maxsize=8)
def _reprojection(old: Intrinsics, new: Intrinsics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column in ``old``'s image of every pixel of ``new``'s, and which are inside."""

    u = np.arange(new.width, dtype=np.float64)
    v = np.arange(new.height, dtype=np.float64)
    cols = np.rint(old.ppx + old.fx * (u - new.ppx) / new.fx).astype(np.int64)
    rows = np.rint(old.ppy + old.fy * (v - new.ppy) / new.fy).astype(np.int64)
    inside = ((rows >= 0) & (rows < old.height))[:, None] & ((cols >= 0) & (cols < old.width))
    rows2 = np.broadcast_to(np.clip(rows, 0, old.height - 1)[:, None], inside.shape)
    cols2 = np.broadcast_to(np.clip(cols, 0, old.width - 1)[None, :], inside.shape)
    return rows2, cols2, inside


def _key(t: float) -> int:
    return int(round(t * 1e4))


class FaultInjector:
    """Applies a :class:`FaultPlan` inside a simulated robot (the hooks of ``SimRobot``).

    The simulator calls :meth:`snapshot` on every read, :meth:`submit` / :meth:`due` for every
    wheel command and :meth:`wheel_slip` on every physics step. :attr:`injected` counts, per
    kind, how many samples, frames or commands were changed (what a report calls "faults
    injected"); :attr:`log` keeps the first and last time each fault acted.
    """

    def __init__(self, plan: FaultPlan, seed: int, description: Any) -> None:
        self.plan = plan
        self.seed = int(seed)
        self.injected: dict[str, int] = {}
        self.active_s: dict[int, list[float]] = {}
        self._frozen: dict[int, DepthFrame] = {}
        self._lidar_held: tuple[float | None, float] | None = None
        self._queue: deque[tuple[float, BodyVelocity]] = deque()
        #: the last command that reached the drives (arrival time, command): what they hold
        #: while the bus is off
        self._delivered: tuple[float, BodyVelocity] | None = None
        self._mode = "floor"
        self._swapped: dict[int, CameraModel] = {}
        from gh_bt.control.kinematics import Mecanum

        self._mecanum = Mecanum.from_description(description)
        for i, f in enumerate(plan.faults):  # the greenhouse is changed from the start
            if f.kind in GEOMETRY_KINDS:
                self._hit(i, f, 0.0)

    # -- bookkeeping --------------------------------------------------------------------------
    def _hit(self, i: int, f: Fault, t: float) -> None:
        self.injected[f.kind] = self.injected.get(f.kind, 0) + 1
        span = self.active_s.setdefault(i, [t, t])
        span[1] = t

    def _active(self, kinds: Iterable[str], t: float, mode: str) -> list[tuple[int, Fault]]:
        ks = set(kinds)
        return [
            (i, f) for i, f in enumerate(self.plan.faults) if f.kind in ks and f.active(t, mode)
        ]

    def _draw(self, i: int, t: float) -> float:
        """A uniform 0..1 number for fault ``i`` at sample time ``t`` (deterministic)."""

        return float(np.random.default_rng([self.seed, 11, i, _key(t)]).random())

    @property
    def total(self) -> int:
        return sum(self.injected.values())

    # -- sensors ------------------------------------------------------------------------------
    def snapshot(self, snap: SensorSnapshot, mode: str) -> SensorSnapshot:
        """The snapshot as the faulty sensors report it."""

        t = snap.stamp
        self._mode = mode
        depth, on_rail = snap.depth, snap.on_rail
        rng, rng_t = snap.front_range_m, snap.front_range_stamp
        changed = False
        for i, f in self._active(("depth_dropout", "depth_frozen"), t, mode):
            if depth is None:
                break
            if f.kind == "depth_dropout":
                depth = None
            else:
                held = self._frozen.setdefault(i, depth)
                if f.restamp:
                    depth = DepthFrame(held.depth, held.camera, depth.stamp, depth.seq)
                else:
                    depth = held
            self._hit(i, f, t)
            changed = True
        for i in [i for i in self._frozen if not self.plan.faults[i].active(t, mode)]:
            del self._frozen[i]
        for i, f in self._active(("camera_swap",), t, mode):
            if depth is None:
                break
            new = self._swapped.get(i)
            if new is None:
                new = self._swapped[i] = swapped_camera(f, depth.camera)
            pixels = reproject(depth.depth, depth.camera, new)
            depth = DepthFrame(pixels, new, depth.stamp, depth.seq)
            self._hit(i, f, t)
            changed = True
        for i, f in self._active(
            ("proximity_flicker", "proximity_stuck", "proximity_phantom"), t, mode
        ):
            if f.kind == "proximity_phantom":
                if mode == "rail" or on_rail is not False:
                    continue  # it reads on-rail over bare floor only
                on_rail = True
            elif f.kind == "proximity_stuck":
                on_rail = f.value
            elif on_rail is not None and self._draw(i, snap.on_rail_stamp) < f.probability:
                on_rail = not on_rail
            else:
                continue
            self._hit(i, f, t)
            changed = True
        lidar = self._active(
            ("lidar_timeout", "lidar_garbage", "lidar_out_of_range", "lidar_long"), t, mode
        )
        timeout = [(i, f) for i, f in lidar if f.kind == "lidar_timeout"]
        if timeout:
            if self._lidar_held is None:
                self._lidar_held = (rng, rng_t)
            rng, rng_t = self._lidar_held
            self._hit(timeout[0][0], timeout[0][1], t)
            changed = True
        else:
            self._lidar_held = None
            for i, f in lidar:
                u = self._draw(i, rng_t)
                if f.kind == "lidar_long" and rng is not None:
                    rng = min(rng + f.offset_m, TF03_MAX_M)
                elif f.kind == "lidar_garbage" and u < f.probability:
                    v = self._draw(i + 1000, rng_t)
                    rng = round(TF03_MIN_M + v * (TF03_MAX_M - TF03_MIN_M), 2)
                elif f.kind == "lidar_out_of_range" and u < f.probability:
                    rng = None
                else:
                    continue
                self._hit(i, f, t)
                changed = True
        for i, f in self._active(("clock_jump",), t, mode):
            dt = f.offset_s
            on_rail_t = snap.on_rail_stamp + dt
            if depth is not None:
                depth = DepthFrame(depth.depth, depth.camera, depth.stamp + dt, depth.seq)
            rng_t = rng_t + dt
            self._hit(i, f, t)
            return dataclasses.replace(
                snap,
                depth=depth,
                on_rail=on_rail,
                on_rail_stamp=on_rail_t,
                front_range_m=rng,
                front_range_stamp=rng_t,
            )
        if not changed:
            return snap
        return dataclasses.replace(
            snap, depth=depth, on_rail=on_rail, front_range_m=rng, front_range_stamp=rng_t
        )

    # -- wheel commands -----------------------------------------------------------------------
    def submit(self, t: float, v: BodyVelocity, mode: str) -> None:
        """A wheel command sent at ``t``: queued for :meth:`due`, delayed or lost."""

        self._mode = mode
        for i, f in self._active(("can_bus_off",), t, mode):
            self._hit(i, f, t)
            raise DriverError(BUS_OFF_MESSAGE)
        delay = 0.0
        for i, f in self._active(("command_loss", "command_delay"), t, mode):
            if f.kind == "command_loss":
                if self._draw(i, t) < f.probability:
                    self._hit(i, f, t)
                    return
            else:
                delay = max(delay, f.delay_s)
                self._hit(i, f, t)
        self._queue.append((t + delay, v))

    def due(self, t: float) -> tuple[float, BodyVelocity] | None:
        """The newest command that has reached the drives by ``t`` (its arrival time), if any."""

        if self._active(("can_bus_off",), t, self._mode):
            # nothing reaches the drives, not even a stop: they hold the last set point
            # until their own watchdog zeroes it
            self._queue.clear()
            return self._delivered
        out = None
        while self._queue and self._queue[0][0] <= t + 1e-12:
            out = self._queue.popleft()
        if out is not None:
            self._delivered = out
        return out

    def clear_commands(self) -> None:
        """Forget queued commands (a stop that goes straight to the drives)."""

        self._queue.clear()

    # -- physics ------------------------------------------------------------------------------
    def wheel_slip(self, t: float, mode: str, v: Sequence[float]) -> tuple[float, float, float]:
        """The body velocity the wheels realise with a slipping wheel (vx, vy, wz)."""

        vx, vy, wz = float(v[0]), float(v[1]), float(v[2])
        for i, f in self._active(("wheel_slip",), t, mode):
            if vx == 0.0 and vy == 0.0 and wz == 0.0:
                continue
            if mode == "rail":
                # the rail wheels are coupled along the rail: one slipping slows the robot
                vx *= 1.0 - f.slip / 4.0
            else:
                w = list(self._mecanum.wheel_speeds(vx, vy, wz))
                w[WHEELS.index(f.wheel)] *= 1.0 - f.slip
                vx, vy, wz = self._mecanum.body_velocity(*w)
            self._hit(i, f, t)
        return vx, vy, wz
