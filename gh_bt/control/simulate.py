"""Discrete-time closed-loop simulation of one axis: the controller as it runs on the robot.

The plant is simulated exactly on a fine grid (first-order drive lag and integrator, the command
held between ticks); the controller runs every ``plant.tick_s`` on the error as it was
``plant.measurement_delay_s`` earlier (camera frame + processing). Saturation, rate limits and
the bang-bang law's nonlinearity are whatever the controller does, so this is the check of the
linear design with everything the linear model leaves out, and the only way to evaluate the
bang-bang law.

State: the error ``e`` (error units) and the actual velocity ``v`` (output units)::

    v' = (u + d - v) / lag        e' = -gain * v

``d`` is an input disturbance (wheel slip, output units) switched on at ``disturbance_time``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gh_bt.control.plants import AxisPlant

#: A controller: (measured error, dt s) -> command (output units).
Controller = Callable[[float, float], float]


@dataclass(frozen=True)
class SimResult:
    """Time series of one run (arrays of equal length, on the fine grid)."""

    t: np.ndarray
    error: np.ndarray
    command: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of an error decaying from its initial value toward 0.

    Attributes:
        rise_s: 10 % -> 90 % of the way (s), None if never reached.
        settling_s: time after which |error| stays within the band (s), None if it never does.
        overshoot_pct: largest excursion past 0, in % of the initial error.
        limit_cycle_amplitude: half the peak-to-peak error over the last quarter (error units).
        final_error: the error at the end (error units).
    """

    rise_s: float | None
    settling_s: float | None
    overshoot_pct: float
    limit_cycle_amplitude: float
    final_error: float


def simulate(
    plant: AxisPlant,
    controller: Controller,
    initial_error: float,
    duration_s: float,
    *,
    disturbance: float = 0.0,
    disturbance_time: float = 0.0,
    substeps: int = 25,
) -> SimResult:
    """Run ``controller`` on ``plant`` from rest at ``initial_error`` for ``duration_s`` seconds."""

    tick = plant.tick_s
    h = tick / substeps
    n_ticks = int(math.ceil(duration_s / tick))
    n = n_ticks * substeps + 1
    t = np.arange(n) * h
    # plain lists and locals in the loop (tens of thousands of fine steps per run); the
    # arithmetic is the same double precision as on numpy scalars
    e = [0.0] * n
    u_hist = [0.0] * n
    v_hist = [0.0] * n
    tau = plant.lag_s
    gain = plant.gain
    a = math.exp(-h / tau) if tau > 0.0 else 0.0
    lag_part = tau * (1.0 - a) if tau > 0.0 else 0.0
    lagged = tau > 0.0
    delay_steps = plant.measurement_delay_s / h
    err, v, u = float(initial_error), 0.0, 0.0
    e[0] = err
    k = 0
    for _tick in range(n_ticks):
        # the measurement the controller sees now: the error delay_steps fine steps ago
        pos = k - delay_steps
        if pos <= 0.0:
            measured = float(initial_error)
        else:
            i0 = int(pos)
            frac = pos - i0
            e0 = e[i0]
            measured = e0 + frac * (e[min(i0 + 1, k)] - e0)
        u = float(controller(measured, tick))
        for _ in range(substeps):
            d = disturbance if (k * h) >= disturbance_time else 0.0
            target = u + d
            # exact solution of v' = (target - v)/tau, e' = -gain v over one fine step
            distance = target * h + (v - target) * lag_part if lagged else target * h
            v = target + (v - target) * a
            err -= gain * distance
            k += 1
            e[k] = err
            u_hist[k] = u
            v_hist[k] = v
    return SimResult(t, np.array(e), np.array(u_hist), np.array(v_hist))


def step_metrics(t: np.ndarray, error: np.ndarray, band: float = 0.02) -> StepMetrics:
    """Metrics of an error time series that starts at ``error[0] != 0`` and should go to 0.

    ``band`` is the settling band as a fraction of ``|error[0]|`` (2 %).
    """

    e0 = float(error[0])
    if e0 == 0.0:
        raise ValueError("the error must start away from 0")
    x = np.asarray(error, dtype=float) / e0  # 1 -> 0
    rise_s = None
    below90 = np.nonzero(x <= 0.9)[0]
    below10 = np.nonzero(x <= 0.1)[0]
    if below90.size and below10.size:
        rise_s = float(t[below10[0]] - t[below90[0]])
    outside = np.nonzero(np.abs(x) > band)[0]
    if outside.size == 0:
        settling_s: float | None = 0.0
    elif outside[-1] == x.size - 1:
        settling_s = None
    else:
        settling_s = float(t[outside[-1] + 1])
    overshoot = max(0.0, float(-x.min())) * 100.0
    tail = error[int(0.75 * len(error)) :]
    amplitude = float(tail.max() - tail.min()) / 2.0
    return StepMetrics(rise_s, settling_s, overshoot, amplitude, float(error[-1]))
