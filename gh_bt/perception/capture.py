"""Depth frames from a standing robot, for the commissioning measurements (camera calibration,
rail survey): the robot is stopped and never commanded; each new frame (by its stamp) is used
once; a camera that delivers too few frames in time is an error, not a hang."""

from __future__ import annotations

import math
from collections.abc import Callable

from gh_bt.errors import GhBtError
from gh_bt.messages import DepthFrame, SensorSnapshot
from gh_bt.robot import Robot

__all__ = ["capture_frames"]


def capture_frames(
    robot: Robot,
    frames: int,
    error: Callable[[str], GhBtError],
    *,
    frame_interval_s: float = 1.0 / 30.0,
    timeout_s: float | None = None,
    check: Callable[[SensorSnapshot], None] | None = None,
) -> list[DepthFrame]:
    """Stop ``robot`` and read ``frames`` new depth frames from it.

    Args:
        robot: the robot (any :class:`gh_bt.robot.Robot`); it is stopped first.
        frames: how many frames (>= 1).
        error: builds the exception raised when the camera is too slow (from the message).
        frame_interval_s: how long to wait between polls (s, robot clock).
        timeout_s: the longest wait for all frames (default ``1 + 0.5 * frames`` s).
        check: called with every snapshot before its frame is taken (raise to refuse).
    """

    clock = robot.clock
    robot.stop()
    timeout = 1.0 + 0.5 * frames if timeout_s is None else float(timeout_s)
    deadline = clock.now() + timeout
    out: list[DepthFrame] = []
    last_stamp = -math.inf
    while len(out) < frames:
        snap = robot.read(depth=True)
        if check is not None:
            check(snap)
        f = snap.depth
        if f is not None and f.stamp > last_stamp:
            last_stamp = f.stamp
            out.append(f)
            continue
        if clock.now() >= deadline:
            raise error(f"the camera delivered {len(out)} of {frames} frames in {timeout:.1f} s")
        clock.sleep_until(clock.now() + frame_interval_s)
    return out
