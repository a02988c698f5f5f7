"""The greenhouse simulator: world, depth renderer, ground truth, camera mount error and a
simulated robot."""

from gh_bt.sim.clock import SimClock
from gh_bt.sim.mount import MountError, as_built_mount_error
from gh_bt.sim.pose import Pose2D
from gh_bt.sim.render import CONDITIONS, DepthRenderer
from gh_bt.sim.robot import CommandRefused, SimEvent, SimRobot, SimTruth
from gh_bt.sim.truth import GroundTruth, ground_truth
from gh_bt.sim.world import World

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
