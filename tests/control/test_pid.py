"""The discrete PID: each term, saturation, rate limit, anti-windup, bumpless reset."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.control.pid import PID, PIDGains


def test_proportional_only_is_kp_times_error():
    pid = PID(PIDGains(kp=2.0))
    assert pid.update(1.0, 0.1, setpoint=3.0) == pytest.approx(4.0)
    assert pid.update_error(-0.5, 0.1) == pytest.approx(-1.0)


def test_integral_accumulates_error_times_dt():
    pid = PID(PIDGains(kp=0.0, ki=0.5))
    outputs = [pid.update_error(2.0, 0.1) for _ in range(3)]
    # forward Euler: the integral adds ki*e*dt after each output
    assert outputs == pytest.approx([0.0, 0.1, 0.2])


def test_derivative_acts_on_measurement_not_setpoint():
    pid = PID(PIDGains(kp=0.0, kd=1.0, tf=0.0))
    pid.reset(measurement=0.0)
    # A setpoint jump gives no derivative kick.
    assert pid.update(0.0, 0.1, setpoint=10.0) == pytest.approx(0.0)
    # The measurement rising at 2 units/s gives -kd * 2.
    assert pid.update(0.2, 0.1) == pytest.approx(-2.0)


def test_derivative_filter_is_first_order_lag():
    tf, dt = 0.1, 0.01
    pid = PID(PIDGains(kp=0.0, kd=1.0, tf=tf))
    pid.reset(measurement=0.0)
    outputs = [pid.update(0.01 * (k + 1), dt) for k in range(200)]  # rate 1 unit/s
    # backward Euler of 1/(tf s + 1): after n steps 1 - (tf/(tf+dt))^n
    n = 10
    assert outputs[n - 1] == pytest.approx(-(1 - (tf / (tf + dt)) ** n), rel=1e-9)
    assert outputs[-1] == pytest.approx(-1.0, abs=1e-6)


def test_estimator_rate_replaces_differencing():
    pid = PID(PIDGains(kp=0.0, kd=2.0, tf=0.0))
    pid.reset(measurement=5.0)
    # The measurement jumps (noise), but the estimator says the rate is 0.5/s.
    assert pid.update(9.0, 0.1, measurement_rate=0.5) == pytest.approx(-1.0)
    # error shrinking at 0.25/s: kd * de/dt = -0.5 (damps the approach)
    assert pid.update_error(1.0, 0.1, error_rate=-0.25) == pytest.approx(-0.5)


def test_output_saturation():
    pid = PID(PIDGains(kp=10.0), output_limit=0.2)
    assert pid.update_error(1.0, 0.05) == pytest.approx(0.2)
    assert pid.update_error(-1.0, 0.05) == pytest.approx(-0.2)
    assert pid.last is not None and pid.last.saturated


def test_rate_limit_ramps_the_output():
    pid = PID(PIDGains(kp=10.0), output_limit=1.0, rate_limit=0.6)
    outs = [pid.update_error(1.0, 0.1) for _ in range(20)]
    assert outs[0] == pytest.approx(0.06)
    assert outs[4] == pytest.approx(0.30)
    assert max(outs) == pytest.approx(1.0)
    diffs = [b - a for a, b in zip([0.0] + outs, outs, strict=False)]
    assert max(diffs) <= 0.06 + 1e-12


def test_back_calculation_stops_windup():
    gains = PIDGains(kp=1.0, ki=1.0)
    plain = PID(gains, output_limit=0.1, kaw=0.0)
    guarded = PID(gains, output_limit=0.1)
    for _ in range(200):  # 10 s saturated at a large error
        plain.update_error(5.0, 0.05)
        guarded.update_error(5.0, 0.05)
    assert plain.integral > 40.0
    # back-calculation holds the integrator near the saturation level
    assert abs(guarded.integral) < 1.0
    # and the output leaves saturation as soon as the error reverses
    assert guarded.update_error(-0.2, 0.05) < 0.0
    assert plain.update_error(-0.2, 0.05) == pytest.approx(0.1)


def test_bumpless_reset_continues_current_command():
    pid = PID(PIDGains(kp=1.0, ki=0.5, kd=1.0, tf=0.05), output_limit=1.0, rate_limit=0.5)
    pid.reset(measurement=-3.0, output=0.4)
    first = pid.update(-3.0, 0.1)
    # no derivative kick, output moved from 0.4 by at most rate_limit * dt
    assert abs(first - 0.4) <= 0.05 + 1e-12
    assert pid.last is not None and pid.last.d == pytest.approx(0.0)


def test_reset_clears_history():
    pid = PID(PIDGains(kp=1.0, ki=1.0, kd=1.0))
    for _ in range(10):
        pid.update_error(1.0, 0.1)
    pid.reset()
    assert pid.integral == 0.0
    assert pid.update_error(0.0, 0.1) == pytest.approx(0.0)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        PIDGains(kp=-1.0)
    with pytest.raises(ValueError):
        PIDGains(kp=math.nan)
    pid = PID(PIDGains(kp=1.0))
    with pytest.raises(ValueError, match="dt"):
        pid.update(0.0, 0.0)
    with pytest.raises(ValueError):
        PID(PIDGains(kp=1.0), output_limit=0.0)


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-50.0, 50.0), min_size=1, max_size=40),
    st.floats(0.01, 0.2),
    st.floats(0.05, 2.0),
    st.floats(0.1, 5.0),
)
def test_output_respects_limit_and_rate_for_any_error_sequence(errors, dt, limit, rate):
    pid = PID(PIDGains(kp=3.0, ki=2.0, kd=0.5, tf=0.05), output_limit=limit, rate_limit=rate)
    previous = 0.0
    for e in errors:
        out = pid.update_error(e, dt)
        assert abs(out) <= limit + 1e-12
        assert abs(out - previous) <= rate * dt + 1e-12
        previous = out


def test_integral_band_integrates_only_near_the_target():
    pid = PID(PIDGains(kp=0.5, ki=0.1, kd=0.0, tf=0.05), output_limit=10.0, integral_band=0.02)
    for _ in range(100):  # 10 s at an error of 0.5: far outside the band
        pid.update_error(0.5, 0.1)
    assert pid.integral == 0.0
    pid.update_error(0.01, 0.1)
    assert pid.integral == pytest.approx(0.1 * 0.1 * 0.01)


def test_saturation_does_not_charge_an_empty_integrator():
    # outside the band the integrator is 0; saturation must not push it the other way (it would
    # then carry the robot past the target once the error is small)
    pid = PID(PIDGains(kp=1.0, ki=0.1, kd=0.0, tf=0.05), output_limit=0.3, integral_band=0.01)
    for _ in range(50):
        assert pid.update_error(-1.0, 0.1) == pytest.approx(-0.3)
    assert pid.integral == 0.0
    without_band = PID(PIDGains(kp=1.0, ki=0.1, kd=0.0, tf=0.05), output_limit=0.3)
    for _ in range(50):
        without_band.update_error(-1.0, 0.1)
    assert without_band.integral <= 0.0  # unwound toward zero at most, never charged positive
