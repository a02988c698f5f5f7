"""Trial plans: which trials to run, their seeds and their randomized arrivals.

Every trial is identified by (seed, condition, controller, index). Its simulator seed comes from
``numpy.random.SeedSequence(seed, spawn_key=(SIM, condition, controller, index))``, so it does
not depend on how many trials or jobs there are, or on the order they run in. The start pose
(the arrival in front of rail 0) depends on (seed, index) only: trial ``i`` starts from the same
pose under every controller and condition, so the comparisons are paired.

Arrivals are drawn like a real one at the end of the main aisle: lateral offset of rail 0 from
the robot uniform in +/-``max_offset_m`` (0.15 m), yaw uniform in +/-``max_yaw_deg`` (3 deg), the
robot origin ``standoff_m`` in front of the aisle edge (the mission's X target).

The robot itself is drawn "as built" too: its camera's mount yaw error
(:func:`gh_bt.sim.mount.as_built_mount_error`, N(0, ``mount_error_deg``)) comes from
``SeedSequence(seed, spawn_key=(MOUNT, index))``, so trial ``i`` is the same robot under every
controller and condition. A *commissioned* trial (``camera_calibration``: the PID's by default)
first calibrates that robot's camera on a rail (:mod:`gh_bt.perception.extrinsics`) with its own
simulator seed ``SeedSequence(seed, spawn_key=(CALIBRATION, condition, index))`` (the same for
both controllers: with ``all`` both get the same calibration).

With ``sites="random"`` every trial runs in a greenhouse of its own rail geometry
(:func:`random_site`: gauge, pipe diameter and pipe-centre height uniform over the accepted
ranges, from ``SeedSequence(seed, spawn_key=(SITE, index))``, so trial ``i`` is the same site
under every controller and condition). Its robot's rail wheels are built for that gauge, and
the site is surveyed at commissioning (:func:`gh_bt.evaluation.runner.survey_site`) before the
mission runs on the surveyed geometry.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gh_bt.evaluation.options import CALIBRATION_CHOICES, MOUNT_ERROR_SIGMA_DEG
from gh_bt.geometry import DIAMETER_RANGE_M, GAUGE_RANGE_M, HEIGHT_MAX_M, RailGeometry

_SIM_STREAM = 1
_POSE_STREAM = 2
_MOUNT_STREAM = 3
_CALIBRATION_STREAM = 4
_SITE_STREAM = 5

#: ``plan``'s choices of where the trials run: the mission's rail, or a random site per trial
SITE_CHOICES = ("mission", "random")

MAX_OFFSET_M = 0.15
MAX_YAW_DEG = 3.0


def name_code(name: str) -> int:
    """A stable non-negative integer for a name (CRC-32; Python's ``hash`` is salted)."""

    return zlib.crc32(name.encode("utf-8"))


def sim_seed(seed: int, condition: str, controller: str, index: int) -> int:
    """The simulator seed of one trial (a 63-bit integer) from numpy's SeedSequence."""

    ss = np.random.SeedSequence(
        int(seed), spawn_key=(_SIM_STREAM, name_code(condition), name_code(controller), int(index))
    )
    return _seed_of(ss)


def _seed_of(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(2, dtype=np.uint32).view(np.uint64)[0] >> np.uint64(1))


def calibration_seed(seed: int, condition: str, index: int) -> int:
    """The simulator seed of trial ``index``'s camera calibration (same for every controller)."""

    ss = np.random.SeedSequence(
        int(seed), spawn_key=(_CALIBRATION_STREAM, name_code(condition), int(index))
    )
    return _seed_of(ss)


def mount_yaw_error(seed: int, index: int, sigma_deg: float = MOUNT_ERROR_SIGMA_DEG) -> float:
    """The as-built camera mount yaw error of trial ``index``'s robot (deg, +CCW)."""

    from gh_bt.sim.mount import as_built_mount_error

    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_MOUNT_STREAM, index)))
    return as_built_mount_error(rng, sigma_deg).yaw_deg


def calibrates(controller: str, camera_calibration: str) -> bool:
    """Whether ``controller``'s robot is calibrated under ``camera_calibration`` (pid, all,
    none)."""

    if camera_calibration not in CALIBRATION_CHOICES:
        raise ValueError(f"camera_calibration must be one of {CALIBRATION_CHOICES}")
    return camera_calibration == "all" or camera_calibration == controller


def start_pose(
    seed: int, index: int, max_offset_m: float = MAX_OFFSET_M, max_yaw_deg: float = MAX_YAW_DEG
) -> tuple[float, float]:
    """The arrival of trial ``index``: (rail 0 lateral offset in m, +left; yaw in deg, +CCW)."""

    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_POSE_STREAM, index)))
    offset, yaw = rng.uniform(-1.0, 1.0, size=2)
    return float(offset * max_offset_m), float(yaw * max_yaw_deg)


def random_site(seed: int, index: int) -> RailGeometry:
    """Trial ``index``'s site: gauge, pipe diameter and pipe-centre height (from the pipe
    radius up) uniform over the accepted ranges."""

    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_SITE_STREAM, index)))
    u_gauge, u_diameter, u_height = rng.uniform(0.0, 1.0, size=3)
    gauge = GAUGE_RANGE_M[0] + u_gauge * (GAUGE_RANGE_M[1] - GAUGE_RANGE_M[0])
    diameter = DIAMETER_RANGE_M[0] + u_diameter * (DIAMETER_RANGE_M[1] - DIAMETER_RANGE_M[0])
    height = diameter / 2.0 + u_height * (HEIGHT_MAX_M - diameter / 2.0)
    return RailGeometry(round(float(gauge), 4), round(float(diameter), 4), round(float(height), 4))


@dataclass(frozen=True)
class TrialSpec:
    """Everything one worker needs to run one trial (picklable).

    Attributes:
        mission: path of the mission file.
        condition: lighting, "day" or "night".
        controller: "pid" or "bangbang" (replaces the mission's ``params.controller``).
        index: trial number within its (condition, controller) group.
        seed: the simulator's seed for this trial (:func:`sim_seed`).
        start_offset_m: rail 0's lateral offset from the robot at the start (m, +left).
        start_yaw_deg: the robot's yaw at the start (deg, +CCW).
        path_every_s: record the true pose this often (s) for the path plot; 0 = not at all.
        mount_yaw_error_deg: the robot's camera mount yaw error as built (deg, true minus the
            description's).
        calibrate_camera: calibrate the camera on a rail before the mission (commissioning).
        calibration_seed: the calibration's simulator seed (:func:`calibration_seed`).
        site: the trial's true rail geometry (:func:`random_site`); None: the mission's. A
            trial with a site is surveyed at commissioning and runs on the surveyed geometry.
    """

    mission: str
    condition: str
    controller: str
    index: int
    seed: int
    start_offset_m: float
    start_yaw_deg: float
    path_every_s: float = 0.0
    mount_yaw_error_deg: float = 0.0
    calibrate_camera: bool = False
    calibration_seed: int = 0
    site: RailGeometry | None = None


def plan(
    mission: str,
    trials: int,
    conditions: Sequence[str],
    controllers: Sequence[str],
    seed: int,
    *,
    path_every_s: float = 0.0,
    mount_error_deg: float = MOUNT_ERROR_SIGMA_DEG,
    camera_calibration: str = "pid",
    sites: str = "mission",
) -> list[TrialSpec]:
    """All trials, grouped by condition, then controller, then index.

    ``mount_error_deg``: sigma of the as-built camera mount yaw error (deg; 0: none);
    ``camera_calibration``: whose robots are calibrated before the mission (pid, all, none);
    ``sites``: "mission" (the mission's rail) or "random" (:func:`random_site` per trial).
    """

    for ctrl in controllers:
        calibrates(ctrl, camera_calibration)  # refuses a bad choice before anything runs
    if sites not in SITE_CHOICES:
        raise ValueError(f"sites must be one of {SITE_CHOICES}, got {sites!r}")
    poses = [start_pose(seed, i) for i in range(trials)]
    mounts = [mount_yaw_error(seed, i, mount_error_deg) for i in range(trials)]
    return [
        TrialSpec(
            mission=str(mission),
            condition=cond,
            controller=ctrl,
            index=i,
            seed=sim_seed(seed, cond, ctrl, i),
            start_offset_m=poses[i][0],
            start_yaw_deg=poses[i][1],
            path_every_s=path_every_s,
            mount_yaw_error_deg=mounts[i],
            calibrate_camera=calibrates(ctrl, camera_calibration),
            calibration_seed=calibration_seed(seed, cond, i),
            site=random_site(seed, i) if sites == "random" else None,
        )
        for cond in conditions
        for ctrl in controllers
        for i in range(trials)
    ]
