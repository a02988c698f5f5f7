"""Correction requests answered from depth frames: at the frame rate, only while asked, each
frame once."""

from __future__ import annotations

import numpy as np

from gh_bt.description import RobotDescription
from gh_bt.executive.corrector import Corrector
from gh_bt.messages import Correction, DepthFrame, RailMeasurement

CAM = RobotDescription.load("thesis").camera


class _Counting:
    reads_pixels = True

    def __init__(self):
        self.calls: list[Correction | None] = []

    def measure(self, frame, want=None):
        self.calls.append(want)
        return RailMeasurement(stamp=frame.stamp, rail_found=True, reason="")


def _frame(seq):
    depth = np.random.default_rng(seq).integers(1, 5000, (CAM.height, CAM.width), np.uint16)
    return DepthFrame(depth, CAM, stamp=seq * 0.05, seq=seq)


def test_frames_are_asked_for_at_the_rate_and_only_while_a_correction_is_requested():
    c = Corrector(_Counting(), CAM)
    ticks = [i * 0.05 for i in range(20)]  # 20 Hz ticks, 1 s
    asked = [t for t in ticks if c.wants_frame(Correction.Y, t, rate_hz=5.0)]
    assert len(asked) == 5 and asked[0] == 0.0
    assert not any(c.wants_frame(None, t, rate_hz=5.0) for t in ticks)


def test_each_new_frame_is_measured_once_and_numbered():
    p = _Counting()
    c = Corrector(p, CAM)
    a = c.answer(Correction.Y, _frame(1), 0.05)
    again = c.answer(Correction.Y, _frame(1), 0.10)  # the same frame (seq, stamp) again
    b = c.answer(Correction.YAW, _frame(2), 0.15)
    assert [a.result.seq, b.result.seq] == [1, 2] and again.result is None
    assert again.frame is not None  # still published, not measured twice
    assert p.calls == [Correction.Y, Correction.YAW] and c.corrections == 2
    assert c.depth_stamp == b.result.measurement.stamp


def test_no_request_clears_the_depth_stamp_and_a_bad_frame_is_rejected_not_measured():
    p = _Counting()
    c = Corrector(p, CAM)
    c.answer(Correction.X, _frame(1), 0.05)
    assert c.answer(None, _frame(2), 0.1).result is None and c.depth_stamp is None
    bad = DepthFrame(np.ones((4, 4), np.uint16), CAM, stamp=0.2, seq=3)
    ans = c.answer(Correction.X, bad, 0.2)
    assert ans.rejected.startswith("size") and ans.frame is None and len(p.calls) == 1
