"""The simulated robot behind the :class:`gh_bt.robot.Robot` interface.

Physics (see docs/simulator.md for the reasoning behind each number):

* On the floor the robot is holonomic (outer mecanum wheels): body velocity (vx, vy, wz)
  through :class:`~gh_bt.sim.dynamics.Drive` (first-order lag, acceleration limits) with random
  wheel slip. The inner (rail) wheels do not touch the floor: commanding them there moves
  nothing.
* Rail entry: when the front rail-wheel axle (robot x = +inner wheelbase / 2) reaches the pipe
  ends (world x = 0) driving forward, the entry succeeds if the robot's lateral offset from the
  rail centreline is at most :data:`ENTRY_TOLERANCE_M` (40 mm) and its yaw at most
  :data:`ENTRY_TOLERANCE_YAW_RAD` (3 deg); the pipes then guide it onto the centreline. A worse
  entry is a derailment: the robot is stuck on the pipe ends (it moves no more) and the event
  is recorded as a failure.
* On the rail the robot moves along it only (1-D, x); vy or wz commands are refused with
  :class:`CommandRefused`, as are vy/wz on the inner wheels anywhere. Driving the front into
  the end wall stops it dead and records a rail-end contact.
* Rail exit: backing off the pipe ends, the robot drops onto the floor with a small random
  lateral (sigma :data:`EXIT_LATERAL_SIGMA_M`) and yaw (sigma :data:`EXIT_YAW_SIGMA_RAD`,
  2.5 deg like the thesis's measured rotation error before Yaw-Correction) error. On the inner
  wheels it stops there (they no longer touch anything).
* A drive watchdog zeroes the command when no command came for :data:`WATCHDOG_S`.

Sensors, each with its own sample clock: proximity (50 Hz, hysteresis), TF-03 LiDAR (its
``rate_hz``), depth camera (``camera_fps``, rendered only when read with ``depth=True``; the
frame returned was captured at least one frame period earlier and is stamped with its capture
time).

Camera mount error (:mod:`gh_bt.sim.mount`): frames are rendered through the *true* camera,
``robot.camera`` (the believed one, which perception uses and which frames carry) plus
``mount_error``. Without an error the two are the same object.

Determinism: the same world, description, seed, start and sequence of calls give the same run
bit for bit (the physics draws from one generator in a fixed order; each camera frame has its
own generator keyed by seed and frame number).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.description import RobotDescription
from gh_bt.errors import GhBtError
from gh_bt.messages import BodyVelocity, DepthFrame, SensorSnapshot, WheelSet
from gh_bt.sim.clock import SimClock
from gh_bt.sim.depth_sensor import condition_named
from gh_bt.sim.dynamics import Drive, SlipModel
from gh_bt.sim.fault_injector import FaultInjector
from gh_bt.sim.faults import FaultPlan
from gh_bt.sim.mount import MountError
from gh_bt.sim.pose import Pose2D
from gh_bt.sim.render import DepthRenderer
from gh_bt.sim.sensors import LidarModel, LidarReading, ProximityModel, steel_distance
from gh_bt.sim.truth import GroundTruth, ground_truth
from gh_bt.sim.world import World

ENTRY_TOLERANCE_M = 0.040
ENTRY_TOLERANCE_YAW_RAD = math.radians(3.0)
EXIT_LATERAL_SIGMA_M = 0.015
EXIT_YAW_SIGMA_RAD = math.radians(2.5)
WATCHDOG_S = 0.5
EXIT_DROP_BACK_M = 0.02  # how far the robot rolls back as it drops off the pipe ends
FLOOR_SLIP = SlipModel()
RAIL_SLIP = SlipModel(longitudinal=0.005, lateral=0.0, yaw_rad_per_m=0.0)
_ZERO3 = (0.0, 0.0, 0.0)


class CommandRefused(GhBtError):
    """A command the robot cannot carry out in its current state (wrong wheel set, moving)."""


@dataclass(frozen=True)
class SimEvent:
    """Something the evaluation counts.

    Attributes:
        kind: "rail_entry", "derailment", "rail_exit" or "rail_end_contact".
        t: simulated time (s).
        pose: robot pose at the event.
        rail_index: the rail concerned.
        lateral_error_m: robot origin's offset from the rail centreline (m, +left), entries and
            exits.
        yaw_error_rad: robot yaw relative to the rail (rad, +CCW), entries and exits.
    """

    kind: str
    t: float
    pose: Pose2D
    rail_index: int
    lateral_error_m: float = 0.0
    yaw_error_rad: float = 0.0


class SimTruth:
    """Ground truth of a :class:`SimRobot` for evaluation code only (a live view)."""

    def __init__(self, robot: SimRobot) -> None:
        self._robot = robot

    @property
    def time(self) -> float:
        return self._robot.clock.now()

    @property
    def pose(self) -> Pose2D:
        return self._robot._pose

    @property
    def on_rail(self) -> bool:
        """The robot is carried by the rail (constrained to it)."""

        return self._robot._mode == "rail"

    @property
    def derailed(self) -> bool:
        return self._robot._mode == "derailed"

    @property
    def rail_index(self) -> int:
        """The rail the robot is on, or else the nearest rail."""

        r = self._robot
        return r._rail if r._rail is not None else r.world.rail_index_near(r._pose.y)

    @property
    def mount_error(self) -> MountError:
        """True camera mount minus the one the robot believes in (``robot.camera``)."""

        return self._robot.mount_error

    @property
    def camera(self) -> CameraModel:
        """The camera as it truly is (the simulator renders through it)."""

        return self._robot.true_camera

    @property
    def events(self) -> tuple[SimEvent, ...]:
        return tuple(self._robot._events)

    @property
    def velocity(self) -> BodyVelocity:
        v = self._robot._drive.velocity
        return BodyVelocity(float(v[0]), float(v[1]), float(v[2]))

    def relative_to(self, rail_index: int | None = None) -> GroundTruth:
        """Ground truth (lateral offset, yaw, boundary distance) relative to a rail."""

        return ground_truth(self._robot.world, self.pose, rail_index)

    def summary(self) -> dict[str, int]:
        counts = {"rail_entries": 0, "derailments": 0, "rail_exits": 0, "rail_end_contacts": 0}
        names = {
            "rail_entry": "rail_entries",
            "derailment": "derailments",
            "rail_exit": "rail_exits",
            "rail_end_contact": "rail_end_contacts",
        }
        for e in self._robot._events:
            counts[names[e.kind]] += 1
        faults = self._robot.faults
        if faults is not None:
            counts["faults_injected"] = faults.total
        return counts


class SimRobot:
    """The greenhouse robot simulated in ``world`` (implements :class:`gh_bt.robot.Robot`).

    Args:
        world: the greenhouse.
        description: the robot (limits, lag, sensor mounts).
        condition: "night" or "day" (depth camera noise and dropout).
        seed: all randomness (slip, sensor noise, exit errors, depth noise).
        camera: the depth camera the robot believes in (default: the description's); it is
            :attr:`camera`, what perception uses.
        dt: physics step (s).
        start: initial pose (default: 1.5 m before rail 0, square to it).
        camera_fps: depth frame rate (Hz).
        faults: faults to inject (:mod:`gh_bt.sim.faults`); default the world's ``faults``.
            Geometry faults change :attr:`world` (the greenhouse as it really is).
        mount_error: how the camera truly sits relative to ``camera`` (default: exactly as
            believed). Frames are rendered through ``mount_error.true_camera(camera)``.
    """

    def __init__(
        self,
        world: World,
        description: RobotDescription,
        condition: str = "night",
        seed: int = 0,
        camera: CameraModel | None = None,
        dt: float = 0.005,
        start: Pose2D | None = None,
        camera_fps: float = 30.0,
        faults: FaultPlan | None = None,
        mount_error: MountError | None = None,
    ) -> None:
        condition_named(condition)
        if int(seed) < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        if not 0.0 < dt <= 0.05:
            raise ValueError("dt must be within (0, 0.05] s")
        plan = faults if faults is not None else (world.faults or FaultPlan())
        world = plan.apply_to_world(world)
        self.world = world
        self.description = description
        #: the fault injector (None without faults); ``faults.injected`` counts what it did
        self.faults = FaultInjector(plan, seed, description) if plan else None
        self.camera = camera or description.camera
        self.mount_error = mount_error or MountError()
        #: the camera as it truly is: the renderer's (ground truth; perception never sees it)
        self.true_camera = self.mount_error.true_camera(self.camera)
        self.condition = condition
        self.seed = int(seed)
        self.dt = float(dt)
        self.camera_fps = float(camera_fps)
        self.clock = SimClock(self._advance_to)
        self.truth = SimTruth(self)
        self._rng = np.random.default_rng(self.seed)
        self._renderer: DepthRenderer | None = None
        self._pose = start or Pose2D(world.edge_x_m - 1.5, world.rail_centre_y(0), 0.0)
        self._mode = "floor"
        self._rail: int | None = None
        self._wheel_set = WheelSet.OUTER
        self._drive = Drive(description.limits, description.drive_lag_s)
        self._target = np.zeros(3)
        self._last_command_t = 0.0
        self._touching_wall = False
        self._events: list[SimEvent] = []
        self._closed = False
        self._front_axle_x = description.inner.wheelbase_m / 2.0
        # sensors
        p = description.proximity
        self._prox = ProximityModel(p.range_m, p.hysteresis)
        self._prox_period = 1.0 / p.rate_hz
        self._prox_next = 0.0
        self._prox_state: bool | None = None
        self._prox_stamp = -math.inf
        self._lidar = LidarModel()
        self._lidar_period = 1.0 / description.lidar.rate_hz
        self._lidar_next = 0.0
        self._lidar_reading: LidarReading | None = None
        self._lidar_sample: tuple[Pose2D, float, float] | None = None  # (pose, stamp, noise)
        self._frame: DepthFrame | None = None
        self._hist_t: list[float] = [0.0]
        self._hist_pose: list[Pose2D] = [self._pose]
        self._sample_sensors(0.0)

    # -- the Robot interface ---------------------------------------------------------------
    def read(self, depth: bool = False) -> SensorSnapshot:
        """The sensors now; the depth frame (rendered on demand) only when ``depth``."""

        now = self.clock.now()
        frame = self._depth_frame(now) if depth else None
        lidar = self._lidar_now()
        snap = SensorSnapshot(
            stamp=now,
            depth=frame,
            on_rail=self._prox_state,
            on_rail_stamp=self._prox_stamp,
            front_range_m=lidar.range_m if lidar else None,
            front_range_stamp=lidar.stamp if lidar else -math.inf,
            wheel_set=self._wheel_set,
        )
        if self.faults is not None:
            snap = self.faults.snapshot(snap, self._mode)
        return snap

    def command(self, velocity: BodyVelocity) -> None:
        """Set the body velocity for the active wheel set until the next command.

        Raises :class:`CommandRefused` for vy or wz on the inner wheels or on the rail, and for
        non-finite values; the robot then stops.
        """

        v = np.array([velocity.vx, velocity.vy, velocity.wz], dtype=float)
        if not np.all(np.isfinite(v)):
            self.stop()
            raise CommandRefused(f"non-finite velocity command {velocity}")
        if (v[1] != 0.0 or v[2] != 0.0) and (
            self._wheel_set is WheelSet.INNER or self._mode == "rail"
        ):
            self.stop()
            where = "on the inner wheels" if self._wheel_set is WheelSet.INNER else "on the rail"
            raise CommandRefused(
                f"vy={velocity.vy} m/s, wz={velocity.wz} rad/s requested {where}: "
                "only vx is possible there"
            )
        lim = self.description.limits
        vmax = lim.rail_speed_m_s if self._wheel_set is WheelSet.INNER else lim.floor_speed_m_s
        speed = math.hypot(v[0], v[1])
        if speed > vmax:
            v[:2] *= vmax / speed
        v[2] = min(max(v[2], -lim.yaw_rate_rad_s), lim.yaw_rate_rad_s)
        if self.faults is not None:  # the wire to the drives may lose or delay it
            self.faults.submit(self.clock.now(), BodyVelocity(*(float(a) for a in v)), self._mode)
            return
        self._target = v
        self._last_command_t = self.clock.now()

    def set_wheel_set(self, wheel_set: WheelSet) -> None:
        """Change kinematics; only at rest (a moving robot is stopped and the call refused)."""

        if wheel_set is self._wheel_set:
            return
        if self._drive.moving or np.any(self._target != 0.0):
            self.stop()
            raise CommandRefused(
                f"cannot change to the {wheel_set.value} wheels while moving: stop first"
            )
        self._wheel_set = wheel_set

    def stop(self) -> None:
        self._target = np.zeros(3)
        if self.faults is not None:
            self.faults.clear_commands()

    def close(self) -> None:
        self.stop()
        self._closed = True

    # -- simulation ------------------------------------------------------------------------
    def place_on_rail(self, rail: int = 0, x: float = 0.0) -> None:
        """Put the robot at rest on rail pair ``rail`` with its origin at world ``x`` (m), on
        the inner wheels, as if it had entered (for tests and experiments that start on the
        rail). Sensors are sampled at once."""

        if not self.world.has_rail(rail):
            raise ValueError(f"there is no rail {rail} in this world")
        self._mode = "rail"
        self._rail = int(rail)
        self._wheel_set = WheelSet.INNER
        self._drive.halt()
        self._target = np.zeros(3)
        self._pose = Pose2D(float(x), self.world.rail_centre_y(rail), 0.0)
        self._hist_pose[-1] = self._pose
        t = self.clock.now()
        self._prox_next = self._lidar_next = t
        self._sample_sensors(t)

    @property
    def wheel_set(self) -> WheelSet:
        return self._wheel_set

    def _advance_to(self, t_end: float) -> None:
        t = self.clock.now()
        while t < t_end - 1e-12:
            h = min(self.dt, t_end - t)
            self._step(t, h)
            t += h
            self._sample_sensors(t)
            self._hist_t.append(t)
            self._hist_pose.append(self._pose)
        keep = 2.0 + 2.0 / self.camera_fps
        if self._hist_t[0] < t - keep - 1.0:
            cut = bisect.bisect_left(self._hist_t, t - keep)
            del self._hist_t[:cut]
            del self._hist_pose[:cut]

    def _step(self, t: float, h: float) -> None:
        if self.faults is not None:
            arrived = self.faults.due(t)
            if arrived is not None:
                a, cmd = arrived
                self._target = np.array([cmd.vx, cmd.vy, cmd.wz])
                self._last_command_t = a
        # the target as three floats (the drive's step is plain float arithmetic)
        target: tuple[float, ...] = _ZERO3
        if t - self._last_command_t <= WATCHDOG_S:
            target = tuple(self._target.tolist())
        if self._mode == "derailed":
            self._drive.halt()
            return
        if self._mode == "floor" and self._wheel_set is WheelSet.INNER:
            target = _ZERO3  # the rail wheels do not touch the floor
            self._drive.halt()
        if self._mode == "rail":
            target = (target[0], 0.0, 0.0)
            if self._touching_wall and target[0] > 0.0:
                target = _ZERO3
        self._drive.step(target, h)
        if self._mode == "rail":
            vx = self._drive.slip(RAIL_SLIP, h, self._rng)[0]
            if self.faults is not None:
                vx = self.faults.wheel_slip(t, self._mode, (vx, 0.0, 0.0))[0]
            self._move_on_rail(t + h, vx * h)
        else:
            vx, vy, wz = self._drive.slip(FLOOR_SLIP, h, self._rng)
            if self.faults is not None:
                vx, vy, wz = self.faults.wheel_slip(t, self._mode, (vx, vy, wz))
            p = self._pose
            mid = p.yaw + 0.5 * wz * h
            c, s = math.cos(mid), math.sin(mid)
            new = Pose2D(p.x + (c * vx - s * vy) * h, p.y + (s * vx + c * vy) * h, p.yaw + wz * h)
            self._move_on_floor(t + h, new)

    def _move_on_floor(self, t: float, new: Pose2D) -> None:
        old = self._pose
        self._pose = new
        ax_old, _ = old.to_world(self._front_axle_x, 0.0)
        ax_new, _ = new.to_world(self._front_axle_x, 0.0)
        if not (ax_old < 0.0 <= ax_new):
            return
        k = self.world.rail_index_near(new.y)
        if not self.world.has_rail(k):
            return  # no pipes there: the robot rolls on over the floor
        lateral = new.y - self.world.rail_centre_y(k)
        yaw = math.remainder(new.yaw, 2 * math.pi)
        ok = abs(lateral) <= ENTRY_TOLERANCE_M and abs(yaw) <= ENTRY_TOLERANCE_YAW_RAD
        if ok:
            self._events.append(SimEvent("rail_entry", t, new, k, lateral, yaw))
            self._mode = "rail"
            self._rail = k
            self._pose = Pose2D(new.x, self.world.rail_centre_y(k), 0.0)
            v = self._drive.velocity
            v[1] = v[2] = 0.0
        else:
            self._events.append(SimEvent("derailment", t, new, k, lateral, yaw))
            self._mode = "derailed"
            self._rail = k
            self._drive.halt()

    def _move_on_rail(self, t: float, dx: float) -> None:
        w = self.world
        k = self._rail if self._rail is not None else 0
        x = self._pose.x + dx
        front = x + self.description.length_m / 2.0
        if front >= w.wall_x_m:
            x = w.wall_x_m - self.description.length_m / 2.0
            if not self._touching_wall:
                self._touching_wall = True
                self._events.append(SimEvent("rail_end_contact", t, Pose2D(x, self._pose.y), k))
            self._drive.halt()
        elif front < w.wall_x_m - 1e-3:
            self._touching_wall = False
        self._pose = Pose2D(x, w.rail_centre_y(k), 0.0)
        if x + self._front_axle_x < 0.0:  # the front rail wheels left the pipe ends
            lateral = float(self._rng.normal(0.0, EXIT_LATERAL_SIGMA_M))
            yaw = float(self._rng.normal(0.0, EXIT_YAW_SIGMA_RAD))
            dropped = Pose2D(x, w.rail_centre_y(k) + lateral, yaw)
            # the robot drops off the pipe ends: both front rail wheels end up behind them
            half = self.description.inner.track_m / 2.0
            ahead = max(dropped.to_world(self._front_axle_x, sy)[0] for sy in (-half, half))
            self._pose = Pose2D(x - max(ahead, 0.0) - EXIT_DROP_BACK_M, dropped.y, yaw)
            self._events.append(SimEvent("rail_exit", t, self._pose, k, lateral, yaw))
            self._mode = "floor"
            self._rail = None
            self._touching_wall = False
            if self._wheel_set is WheelSet.INNER:
                self._drive.halt()

    def _sample_sensors(self, t: float) -> None:
        eps = 1e-9
        while self._prox_next <= t + eps:
            p = self.description.proximity.mount
            sx, sy = self._pose.to_world(p.x, p.y)
            self._prox_state = self._prox.update(steel_distance(self.world, sx, sy, p.z))
            self._prox_stamp = self._prox_next
            self._prox_next += self._prox_period
        # a LiDAR sample draws its noise now (the generator's order is as if it were measured
        # now) and casts its beam only if read (_lidar_now): most are replaced unread
        while self._lidar_next <= t + eps:
            self._lidar_sample = (self._pose, self._lidar_next, float(self._rng.standard_normal()))
            self._lidar_next += self._lidar_period

    def _lidar_now(self) -> LidarReading | None:
        if self._lidar_sample is not None:
            pose, stamp, noise = self._lidar_sample
            m = self.description.lidar.mount
            raw = self._lidar.reading(self.world, pose, (m.x, m.y, m.z, m.yaw), noise)
            self._lidar_reading, self._lidar_sample = LidarReading(raw, stamp), None
        return self._lidar_reading

    def _pose_at(self, t: float) -> Pose2D:
        i = bisect.bisect_right(self._hist_t, t + 1e-9) - 1
        return self._hist_pose[max(i, 0)]

    def _depth_frame(self, now: float) -> DepthFrame | None:
        """The newest frame captured at least one frame period before ``now``."""

        k = math.floor(now * self.camera_fps + 1e-9) - 1
        if k < 0:
            return None
        if self._frame is not None and self._frame.seq == k:
            return self._frame
        if self._renderer is None:
            self._renderer = DepthRenderer(self.world, self.true_camera)
        stamp = k / self.camera_fps
        rng = np.random.default_rng([self.seed, 7, k])
        depth = self._renderer.render(self._pose_at(stamp), self.condition, rng)
        self._frame = DepthFrame(depth, self.camera, stamp, k)
        return self._frame
