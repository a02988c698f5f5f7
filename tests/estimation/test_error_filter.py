"""The correction-error Kalman filters: noise reduction, lag, gating, missed detections."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.description import RobotDescription
from gh_bt.estimation.error_filter import (
    ErrorFilter,
    boundary_filter,
    cx_filter,
    vx_filter,
)
from gh_bt.estimation.sensitivity import cx_gain_px_per_m

DESC = RobotDescription.load("thesis")
FRAME = 1.0 / 30.0  # s, D435i depth at 30 fps


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


@pytest.mark.parametrize("use_command", [True, False])
def test_ramp_noise_reduction_and_lag(use_command):
    """Robot strafing at a constant 0.1 m/s: CXerror is a ramp of -42.7 px/s."""

    rng = np.random.default_rng(7)
    f = cx_filter(DESC.camera, DESC)
    slope = -0.1 * cx_gain_px_per_m(DESC.camera)
    t = np.arange(150) * FRAME
    truth = 80.0 + slope * t
    z = truth + rng.normal(0.0, f.measurement_std, t.size)
    f.reset(z[0], 0.0, rate0=slope)
    est = np.array(
        [z[0]]
        + [
            f.update(z[k], t[k], command=0.1 if use_command else None).value
            for k in range(1, t.size)
        ]
    )
    tail = slice(30, None)  # after one second
    lag_frames = float(np.mean(truth[tail] - est[tail]) / slope / FRAME)
    assert abs(lag_frames) <= 2.0
    ratio = rms(z[tail] - truth[tail]) / rms(est[tail] - truth[tail])
    assert ratio >= (3.0 if use_command else 2.0)
    # The rate estimate is what the PID's derivative uses: it must match the true slope.
    assert f.rate == pytest.approx(slope, rel=0.1)


def test_outliers_are_gated_and_counted():
    rng = np.random.default_rng(3)
    f = cx_filter(DESC.camera, DESC)
    f.reset(20.0, 0.0)
    outliers = {30, 60, 90}
    for k in range(1, 120):
        z = 20.0 + rng.normal(0.0, f.measurement_std)
        if k in outliers:
            z += 60.0  # a leaf taken for a rail
        est = f.update(z, k * FRAME)
        if k in outliers:
            assert est.accepted is False and est.mahalanobis > f.gate_sigma
    # every outlier is counted; a 3.5-sigma gate may also drop the odd genuine sample
    assert 3 <= f.rejections <= 4
    assert f.value == pytest.approx(20.0, abs=1.5)


def test_persistent_jump_reinitialises_the_filter():
    f = ErrorFilter(1.0, 5.0, max_consecutive_rejections=4)
    f.reset(0.0, 0.0)
    for k in range(1, 20):
        f.update(0.0, k * FRAME)
    for k in range(20, 24):
        f.update(50.0, k * FRAME)
    # the fourth rejection in a row re-initialises on the new level
    assert f.rejections == 4 and f.reinitialisations == 1
    assert f.value == pytest.approx(50.0)


def test_missed_detections_predict_along_the_ramp():
    f = ErrorFilter(1.0, 5.0)
    f.reset(0.0, 0.0, rate0=10.0)
    for k in range(1, 60):
        f.update(10.0 * k * FRAME, k * FRAME)
    before = f.estimate()
    for k in range(60, 66):  # six frames without a detection
        est = f.update(None, k * FRAME)
        assert est.accepted is None
    assert f.missed == 6
    assert est.value == pytest.approx(10.0 * 65 * FRAME, abs=0.5)
    assert est.value_std > before.value_std
    assert f.update(math.nan, 66 * FRAME).accepted is None  # NaN is a missed detection too
    assert f.missed == 7


def test_variable_frame_intervals_use_the_stamps():
    rng = np.random.default_rng(5)
    f = ErrorFilter(0.5, 2.0)
    stamps = np.cumsum(rng.uniform(0.02, 0.09, 100))
    f.reset(0.0, 0.0, rate0=-3.0)
    for s in stamps:
        f.update(-3.0 * s + rng.normal(0.0, 0.5), float(s))
    assert f.rate == pytest.approx(-3.0, abs=0.5)
    assert f.estimate().at(stamps[-1] + 0.1) == pytest.approx(-3.0 * (stamps[-1] + 0.1), abs=1.0)


def test_same_frame_twice_is_ignored():
    f = ErrorFilter(1.0, 5.0)
    f.reset(0.0, 1.0)
    f.update(1.0, 1.1)
    value = f.value
    assert f.update(100.0, 1.1).accepted is None
    assert f.value == value


def test_reset_starts_afresh():
    f = ErrorFilter(1.0, 5.0)
    f.update(3.0, 0.0)  # the first measurement initialises
    assert f.initialised and f.value == 3.0
    f.update(100.0, 0.1)
    f.reset(-4.0, 2.0)
    assert (f.value, f.rate, f.rejections, f.stamp) == (-4.0, 0.0, 0, 2.0)


def test_constructors_take_noise_from_the_camera_model():
    cx = cx_filter(DESC.camera, DESC)
    gain = cx_gain_px_per_m(DESC.camera)
    assert cx.measurement_std == pytest.approx(math.hypot(0.005 * gain, 1 / math.sqrt(12)))
    assert cx.command_gain == pytest.approx(-gain)
    assert cx.drive_lag_s == DESC.drive_lag_s
    vx = vx_filter(DESC.camera, DESC)
    assert vx.measurement_std > 2.0 and vx.command_gain < -400.0
    b = boundary_filter(DESC.camera, DESC)
    assert 0.015 < b.measurement_std < 0.02 and b.command_gain == -1.0
    # A higher camera sees a metre of offset as fewer pixels: R in px shrinks.
    from gh_bt.camera import Mount

    high = DESC.camera.with_mount(Mount(z=0.8))
    assert cx_filter(high, DESC).measurement_std < cx.measurement_std


def test_uninitialised_filter_needs_a_measurement():
    f = ErrorFilter(1.0, 1.0)
    with pytest.raises(RuntimeError):
        f.update(None, 0.0)
    with pytest.raises(ValueError):
        ErrorFilter(0.0, 1.0)


def test_clear_waits_for_the_next_measurement():
    f = ErrorFilter(1.0, 5.0)
    f.reset(3.0, 0.0)
    f.update(None, 0.1)
    f.clear()
    assert not f.initialised and f.missed == 0
    assert f.update(7.0, 0.2).value == 7.0
