"""Trial plans: which trials to run, their seeds and their randomized arrivals.

Every trial is identified by (seed, condition, controller, index). Its simulator seed comes from
``numpy.random.SeedSequence(seed, spawn_key=(SIM, condition, controller, index))``, so it does
not depend on how many trials or jobs there are, or on the order they run in. The start pose
(the arrival in front of rail 0) depends on (seed, index) only: trial ``i`` starts from the same
pose under every controller and condition, so the comparisons are paired.

Arrivals are drawn like a real one at the end of the main aisle: lateral offset of rail 0 from
the robot uniform in +/-``max_offset_m`` (0.15 m), yaw uniform in +/-``max_yaw_deg`` (3 deg), the
robot origin ``standoff_m`` in front of the aisle edge (the mission's X target).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_SIM_STREAM = 1
_POSE_STREAM = 2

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
    return int(ss.generate_state(2, dtype=np.uint32).view(np.uint64)[0] >> np.uint64(1))


def start_pose(
    seed: int, index: int, max_offset_m: float = MAX_OFFSET_M, max_yaw_deg: float = MAX_YAW_DEG
) -> tuple[float, float]:
    """The arrival of trial ``index``: (rail 0 lateral offset in m, +left; yaw in deg, +CCW)."""

    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_POSE_STREAM, index)))
    offset, yaw = rng.uniform(-1.0, 1.0, size=2)
    return float(offset * max_offset_m), float(yaw * max_yaw_deg)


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
    """

    mission: str
    condition: str
    controller: str
    index: int
    seed: int
    start_offset_m: float
    start_yaw_deg: float
    path_every_s: float = 0.0


def plan(
    mission: str,
    trials: int,
    conditions: Sequence[str],
    controllers: Sequence[str],
    seed: int,
    *,
    path_every_s: float = 0.0,
) -> list[TrialSpec]:
    """All trials, grouped by condition, then controller, then index."""

    poses = [start_pose(seed, i) for i in range(trials)]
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
        )
        for cond in conditions
        for ctrl in controllers
        for i in range(trials)
    ]
