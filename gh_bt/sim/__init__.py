"""The greenhouse simulator: world, depth renderer, ground truth, camera mount error and a
simulated robot.

The names below are imported when first used, so that ``gh_bt.sim.conditions`` (the lighting
names the command line offers) can be read without loading numpy and the renderer.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_API: dict[str, str] = {
    "CONDITIONS": "gh_bt.sim.conditions",
    "CommandRefused": "gh_bt.sim.robot",
    "DepthRenderer": "gh_bt.sim.render",
    "GroundTruth": "gh_bt.sim.truth",
    "MountError": "gh_bt.sim.mount",
    "Pose2D": "gh_bt.sim.pose",
    "SimClock": "gh_bt.sim.clock",
    "SimEvent": "gh_bt.sim.robot",
    "SimRobot": "gh_bt.sim.robot",
    "SimTruth": "gh_bt.sim.robot",
    "World": "gh_bt.sim.world",
    "as_built_mount_error": "gh_bt.sim.mount",
    "ground_truth": "gh_bt.sim.truth",
}

__all__ = [
    "CONDITIONS",
    "CommandRefused",
    "DepthRenderer",
    "GroundTruth",
    "MountError",
    "Pose2D",
    "SimClock",
    "SimEvent",
    "SimRobot",
    "SimTruth",
    "World",
    "as_built_mount_error",
    "ground_truth",
]

if TYPE_CHECKING:
    from gh_bt.sim.clock import SimClock
    from gh_bt.sim.conditions import CONDITIONS
    from gh_bt.sim.mount import MountError, as_built_mount_error
    from gh_bt.sim.pose import Pose2D
    from gh_bt.sim.render import DepthRenderer
    from gh_bt.sim.robot import CommandRefused, SimEvent, SimRobot, SimTruth
    from gh_bt.sim.truth import GroundTruth, ground_truth
    from gh_bt.sim.world import World


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'gh_bt.sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
