"""The greenhouse simulator: world, depth renderer, ground truth and a simulated robot."""

from gh_bt.sim.pose import Pose2D
from gh_bt.sim.render import CONDITIONS, DepthRenderer
from gh_bt.sim.truth import GroundTruth, ground_truth
from gh_bt.sim.world import World

__all__ = ["CONDITIONS", "DepthRenderer", "GroundTruth", "Pose2D", "World", "ground_truth"]
