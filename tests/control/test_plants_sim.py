"""Axis plants from the robot description, the discrete-time simulation and its metrics."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from gh_bt.control.gains import load_gains
from gh_bt.control.pid import PID
from gh_bt.control.plants import Timing, axis_plant, axis_plants
from gh_bt.control.responses import step
from gh_bt.control.simulate import simulate, step_metrics
from gh_bt.control.tuning import run_pid
from gh_bt.description import RobotDescription
from gh_bt.errors import ConfigError

DESC = RobotDescription.load("thesis")


def test_plant_gains_follow_the_camera_model():
    plants = axis_plants(DESC)
    theta, h, fx = math.radians(30.0), 0.50, 426.0
    assert plants["y"].gain == pytest.approx(fx * math.sin(theta) / h, rel=0.01)
    assert plants["yaw"].gain == pytest.approx(fx / math.cos(theta), rel=0.01)
    assert plants["x"].gain == 1.0
    assert plants["y"].step == pytest.approx(0.15 * plants["y"].gain)
    assert plants["yaw"].step == pytest.approx(math.radians(5.0) * plants["yaw"].gain)
    for p in plants.values():
        assert p.den == [DESC.drive_lag_s, 1.0, 0.0]
        assert p.delay_s == pytest.approx(1 / 30 + 0.030 + 0.025)


def test_delay_assumption_is_configurable():
    p = axis_plant("y", DESC, timing=Timing(frame_rate_hz=90.0, processing_s=0.01, tick_hz=50.0))
    assert p.delay_s == pytest.approx(1 / 90 + 0.01 + 0.01)
    assert p.measurement_delay_s == pytest.approx(1 / 90 + 0.01)


def test_pade_model_matches_the_exact_delay_near_crossover():
    p = axis_plant("yaw", DESC)
    w = np.array([0.3, 1.0, 3.0])
    exact = p.frequency_response(w)
    approx = np.array([complex(control.evalfr(p.delayed(5), 1j * x)) for x in w])
    assert np.allclose(approx, exact, rtol=1e-6)


def test_unknown_axis_is_refused():
    with pytest.raises(ConfigError, match="unknown axis 'z'"):
        axis_plant("z", DESC)


def test_fast_step_matches_python_control():
    sys = control.ss(control.feedback(control.tf([2.0], [0.2, 1.0, 0.0]), 1))
    t = np.linspace(0.0, 5.0, 200)
    assert np.allclose(step(sys, t), control.step_response(sys, t).outputs, atol=1e-12)


def test_simulation_of_p_control_without_lag_is_exponential():
    p = axis_plant("x", DESC)
    p = type(p)(**{**p.__dict__, "lag_s": 0.0, "measurement_delay_s": 0.0, "tick_s": 0.01})
    run = simulate(p, lambda e, dt: 2.0 * e, 1.0, 3.0, substeps=10)
    # sampled P control: e_{k+1} = (1 - 2 dt) e_k
    k = 100
    assert run.error[k * 10] == pytest.approx((1 - 2 * 0.01) ** k, rel=1e-9)


def test_step_metrics_on_known_curves():
    t = np.linspace(0.0, 10.0, 1001)
    e = np.exp(-t)
    m = step_metrics(t, e)
    assert m.settling_s == pytest.approx(-math.log(0.02), abs=0.011)
    assert m.rise_s == pytest.approx(math.log(9.0), abs=0.011)
    assert m.overshoot_pct == 0.0
    osc = np.cos(2 * t) * np.exp(-0.1 * t)
    m2 = step_metrics(t, osc)
    assert m2.settling_s is None
    assert m2.overshoot_pct == pytest.approx(100 * math.exp(-0.1 * math.pi / 2), rel=0.01)
    assert m2.limit_cycle_amplitude > 0.3


@pytest.mark.parametrize("axis", ["y", "yaw", "x"])
def test_no_windup_overshoot_after_a_long_saturated_stretch(axis):
    """Eight times the usual step keeps the command saturated for seconds; the committed gains
    and the back-calculation must still bring the error in without crossing the setpoint."""

    plant = axis_plant(axis, DESC)
    gains = load_gains("thesis").axis(axis).gains
    big = 8.0 * plant.step
    run = run_pid(plant, gains, big, 60.0)
    saturated_s = float(np.sum(np.abs(run.command) >= 0.999 * plant.speed_limit)) * (
        run.t[1] - run.t[0]
    )
    assert saturated_s > 3.0
    assert step_metrics(run.t, run.error).overshoot_pct <= 2.0
    # the same PID without anti-windup winds up and overshoots more
    naive = PID(gains, output_limit=plant.speed_limit, rate_limit=plant.accel_limit, kaw=0.0)
    naive_run = simulate(plant, lambda e, dt: naive.update_error(e, dt), big, 60.0)
    assert (
        step_metrics(naive_run.t, naive_run.error).overshoot_pct
        > step_metrics(run.t, run.error).overshoot_pct
    )


def test_slip_disturbance_is_rejected_by_the_integral():
    plant = axis_plant("y", DESC)
    gains = load_gains("thesis").axis("y").gains
    run = run_pid(
        plant, gains, plant.step, 120.0, disturbance=-plant.disturbance, disturbance_time=5.0
    )
    # P alone would hold the error at d / kp; the integral removes it
    p_only_error = plant.disturbance / gains.kp
    assert abs(run.error[-1]) < 0.2 * p_only_error
