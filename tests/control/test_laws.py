"""PidLaw's Kalman filter is fed the law's own commands between frames."""

from __future__ import annotations

import math

import numpy as np

from gh_bt.control.gains import load_gains
from gh_bt.control.laws import LawSpec, make_law
from gh_bt.description import RobotDescription
from gh_bt.messages import Correction

DESC = RobotDescription.load("thesis")


def closed_loop_estimate_rms(use_command: bool, seed: int) -> float:
    """Y-correction from 0.1 m off: error px, 30 fps frames 0.1 s old, noise 2 px, 20 Hz ticks,
    first-order drive lag; RMS of (filter estimate at its stamp - true error at that stamp)."""

    gain = 426.87  # px per m at the reference row
    spec = LawSpec(Correction.Y, "pid", 0.2, 2.0, 0.1, DESC.limits.accel_m_s2, 4.0)
    law = make_law(spec, DESC, load_gains("thesis"))
    law.use_command = use_command and law.kf.command_gain is not None
    rng = np.random.default_rng(seed)
    dt_phys, tick, frame, latency = 0.005, 0.05, 1.0 / 30.0, 0.1
    t, y, v, u = 0.0, 0.1, 0.0, 0.0
    history: list[tuple[float, float]] = []
    next_tick, next_frame, errors = 0.0, 0.0, []
    law.reset(0.0)
    while t < 6.0:
        if t >= next_frame - 1e-9:
            history.append((t, gain * y))
            next_frame += frame
        if t >= next_tick - 1e-9:
            seen = [(ts, e) for ts, e in history if ts <= t - latency]
            if seen:
                ts, e = seen[-1]
                u = law.update(e + rng.normal(0.0, 2.0), ts, t)
                if law.value is not None and t > 0.5:
                    truth = next(e for s, e in history if s == law.kf.stamp)
                    errors.append(law.value - truth)
            else:
                u = law.update(None, t, t)
            next_tick += tick
        v += (u - v) * dt_phys / DESC.drive_lag_s
        y -= v * dt_phys  # moving left (+vy) brings a rail on the left (+error) nearer
        t += dt_phys
    return math.sqrt(float(np.mean(np.square(errors))))


def test_the_filter_knows_the_commands_and_tracks_the_motion_better():
    with_cmd = [closed_loop_estimate_rms(True, s) for s in range(3)]
    without = [closed_loop_estimate_rms(False, s) for s in range(3)]
    assert np.mean(with_cmd) < 0.8 * np.mean(without), (with_cmd, without)
