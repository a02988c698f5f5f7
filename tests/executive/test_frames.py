"""Which depth frames perception may use: size, type, and a frozen camera."""

from __future__ import annotations

import numpy as np

from gh_bt.description import RobotDescription
from gh_bt.executive.frames import FrameCheck
from gh_bt.messages import DepthFrame

CAM = RobotDescription.load("thesis").camera


def _frame(depth, seq, stamp=None):
    return DepthFrame(depth, CAM, stamp=float(seq) if stamp is None else stamp, seq=seq)


def _depth(seed):
    return np.random.default_rng(seed).integers(1, 5000, (CAM.height, CAM.width), dtype=np.uint16)


def test_new_noisy_frames_pass_and_the_same_frame_again_is_not_a_rejection():
    check = FrameCheck(CAM)
    a = _frame(_depth(1), 1)
    assert check.why_unusable(a, None) is None
    assert check.why_unusable(a, (1, 1.0)) is None  # the frame perception already used
    assert check.why_unusable(_frame(_depth(2), 2), (1, 1.0)) is None
    assert check.rejected == {}


def test_a_frozen_camera_is_rejected_both_ways():
    check = FrameCheck(CAM)
    depth = _depth(3)
    assert check.why_unusable(_frame(depth, 1), None) is None
    # the same array handed out again under a new stamp
    assert check.why_unusable(_frame(depth, 2), (1, 1.0)).startswith("frozen: the previous frame")
    # a copy with identical pixels
    why = check.why_unusable(_frame(depth.copy(), 3), (1, 1.0))
    assert why == "frozen: same pixels as the previous frame"
    assert check.rejected == {"frozen": 2}


def test_wrong_type_and_size_are_rejected_and_counted_by_kind():
    check = FrameCheck(CAM)
    assert check.why_unusable(_frame(_depth(4).astype(np.float32), 1), None) == (
        "not a uint16 depth image"
    )
    small = np.ones((10, 20), np.uint16)
    assert check.why_unusable(_frame(small, 2), None).startswith("size (20, 10) is not")
    assert sum(check.rejected.values()) == 2 and "not a uint16 depth image" in check.rejected


def test_a_perception_that_reads_no_pixels_gets_every_frame():
    check = FrameCheck(CAM, enabled=False)
    assert check.why_unusable(_frame(np.ones((2, 2), np.uint16), 1), None) is None
    assert check.rejected == {}
