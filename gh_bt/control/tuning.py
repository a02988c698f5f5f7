"""PID gain tuning per axis with python-control and scipy.optimize, and the bang-bang baseline.

For each axis plant ``P(s)`` (:mod:`gh_bt.control.plants`, delay as a 5th-order Pade) and the
controller ``C(s) = kp + ki/s + kd s/(tf s + 1)``, :func:`tune_axis` minimises

    J = max(Ts_1dof, Ts_impl) + w * IAE_dist / (0.02 * step),    w = DISTURBANCE_WEIGHT = 0.02

where ``Ts_1dof`` is the 2 % settling time of ``C P / (1 + C P)`` (the loop as the JSON states it),
``Ts_impl`` that of the loop as :class:`~gh_bt.control.pid.PID` implements it (derivative on the
measurement: ``C_pi P / (1 + C P)``), and ``IAE_dist`` the integrated absolute error after a
wheel-slip step ``d`` at the plant input (``-P / (1 + C P)``), in units of seconds spent at the
edge of the 2 % band: it makes the integral gain matter. Subject to

* phase margin >= 50 deg (``control.stability_margins`` of the loop ``C P``);
* overshoot <= 2 % (crossing the rail centre / passing the stop point) for both structures;
* the command never above the axis speed limit for the step that occurs: the peak of
  ``|u|`` of the implemented loop (``C_pi / (1 + C P)``) for the step ``plant.step``;
* a stable closed loop and a derivative filter no faster than half a control tick;
* and, for gains that meet the above, the same overshoot bound for the real
  :class:`~gh_bt.control.pid.PID` (saturation, rate limit, 20 Hz sampling, exact delay) in the
  discrete-time simulation.

Constraints are penalties; the search is Nelder-Mead over the logarithms of the gains in
normalised units (gains times the plant gain), from a few starts. Afterwards the winner is run
through the nonlinear discrete-time simulation (:mod:`gh_bt.control.simulate`) with saturation,
rate limit and the exact delay, and so is the thesis's bang-bang law on the same plant.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import control
import numpy as np
from scipy import optimize

from gh_bt.control.bangbang import BangBang, default_slow_zone
from gh_bt.control.pid import PID, PIDGains
from gh_bt.control.plants import AxisPlant
from gh_bt.control.responses import modal_pair_steps, modes
from gh_bt.control.simulate import SimResult, StepMetrics, simulate, step_metrics

PM_MIN_DEG = 50.0
OVERSHOOT_MAX_PCT = 2.0
BAND = 0.02
PADE_ORDER = 5
TIME_POINTS = 600
DISTURBANCE_WEIGHT = 0.02


@dataclass(frozen=True)
class Margins:
    """Stability margins of the loop C P: gain margin (factor, not dB; inf if none), phase
    margin (deg) and gain-crossover frequency (rad/s)."""

    gm: float
    pm_deg: float
    wc_rad_s: float


@dataclass(frozen=True)
class LinearMetrics:
    """Step metrics of a linear closed loop (``control.step_info``)."""

    rise_s: float
    settling_s: float
    overshoot_pct: float


@dataclass(frozen=True)
class BangBangSpec:
    """The thesis-like bang-bang law used as the baseline of one axis."""

    law: BangBang
    description: str


@dataclass(frozen=True)
class AxisResult:
    """Everything ``gh-bt tune`` reports for one axis."""

    plant: AxisPlant
    gains: PIDGains
    margins: Margins
    pid: LinearMetrics
    pid_implemented: LinearMetrics
    peak_command: float
    disturbance_settling_s: float | None
    horizon_s: float
    pid_sim: StepMetrics
    bangbang: StepMetrics
    bangbang_spec: BangBangSpec
    pid_run: SimResult
    bangbang_run: SimResult
    evaluations: int


def _pid_polys(g: PIDGains) -> tuple[list[float], list[float]]:
    # (kp + ki/s)(tf s + 1) + kd s, over s (tf s + 1)
    num = [g.kp * g.tf + g.kd, g.kp + g.ki * g.tf, g.ki]
    den = [g.tf, 1.0, 0.0]
    if g.tf == 0.0:
        num, den = [g.kd, g.kp, g.ki], [1.0, 0.0]
    return num, den


def pid_tf(g: PIDGains) -> control.TransferFunction:
    """C(s) = kp + ki/s + kd s/(tf s + 1) as one transfer function."""

    return control.tf(*_pid_polys(g))


def _loop_tf(plant: AxisPlant, g: PIDGains) -> control.TransferFunction:
    """The loop C P (delay as Pade), ``pid_tf(g) * plant.delayed(PADE_ORDER)``: the products of
    the two numerators and of the two denominators (the same coefficients, bit for bit, as
    python-control's product, without building C(s) first; the optimiser builds thousands)."""

    p = _delayed(plant)
    c_num, c_den = _pid_polys(g)
    return control.tf(np.polymul(c_num, p.num_array[0, 0]), np.polymul(c_den, p.den_array[0, 0]))


def margins(plant: AxisPlant, g: PIDGains) -> Margins:
    """Gain margin, phase margin and crossover of the loop C P (delay as Pade)."""

    gm, pm, _sm, _wpc, wgc, _wms = control.stability_margins(_loop_tf(plant, g))
    return Margins(float(gm), float(pm), float(wgc))


def _horizon(plant: AxisPlant) -> float:
    # long enough for the integral's slow tail, where an integrating plant's overshoot hides
    return 30.0 * plant.step / (plant.gain * plant.speed_limit) + 10.0


def _settling(t: np.ndarray, y: np.ndarray, final: float, scale: float) -> float:
    """Last time |y - final| > BAND * scale (t[-1] if still outside at the end)."""

    outside = np.nonzero(np.abs(y - final) > BAND * scale)[0]
    if outside.size == 0:
        return 0.0
    if outside[-1] == y.size - 1:
        return float(t[-1]) * 2.0
    return float(t[outside[-1] + 1])


@dataclass(frozen=True)
class _Evaluation:
    cost: float
    margins: Margins | None
    one_dof: LinearMetrics | None
    implemented: LinearMetrics | None
    peak_command: float
    disturbance_settling_s: float | None


def _linear_metrics(t: np.ndarray, y: np.ndarray) -> LinearMetrics:
    info = control.step_info(y, t, SettlingTimeThreshold=BAND)
    return LinearMetrics(
        float(info["RiseTime"]), float(info["SettlingTime"]), float(info["Overshoot"])
    )


@functools.lru_cache(maxsize=16)
def _delayed(plant: AxisPlant) -> control.TransferFunction:
    # the same for every gain the optimiser tries (read only: products make new systems)
    return plant.delayed(PADE_ORDER)


@functools.lru_cache(maxsize=16)
def _plant_ss(plant: AxisPlant) -> control.StateSpace:
    return control.ss(_delayed(plant))


def time_grid(plant: AxisPlant, points: int = TIME_POINTS) -> np.ndarray:
    """The time points (s) of the linear step responses."""

    return np.linspace(0.0, _horizon(plant), points)


def closed_loops(plant: AxisPlant, g: PIDGains) -> tuple[control.StateSpace, control.StateSpace]:
    """The two closed loops as minimal state-space systems (``tf > 0``).

    * implemented (:class:`~gh_bt.control.pid.PID`): inputs ``[r, d]`` (setpoint, input
      disturbance), outputs ``[y, u]``; ``u = kp e + ki int(e) - kd s/(tf s + 1) y``;
    * 1-DOF: input ``r``, output ``y``; ``u = C(s) e`` with the whole C(s) on the error.

    States: the plant's (drive lag, integrator, Pade), the integral and the derivative filter.
    Both share the closed-loop poles (those of ``1 + C P = 0``).
    """

    (a, b, c, d), (a1, b1, c1, d1) = _closed_loop_matrices(plant, g)
    return control.ss(a, b, c, d), control.ss(a1, b1, c1, d1)


_Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _closed_loop_matrices(plant: AxisPlant, g: PIDGains) -> tuple[_Matrices, _Matrices]:
    # (A, B, C, D) of the two loops of closed_loops(), without building the systems
    p = _plant_ss(plant)
    ap, bp, cp = (np.asarray(m, dtype=float) for m in (p.A, p.B, p.C))
    n = ap.shape[0]
    kd_tf = g.kd / g.tf
    cy = cp[0]
    # x = [xp, xi, xd]
    a = np.zeros((n + 2, n + 2))
    a1 = np.zeros((n + 2, n + 2))
    bcol = bp[:, 0]
    # implemented: u = kp (r - y) + ki xi - kd/tf (y - xd)
    u_x = np.concatenate([-(g.kp + kd_tf) * cy, [g.ki, kd_tf]])
    a[:n] = np.outer(bcol, u_x)
    a[:n, :n] += ap
    a[n, :n] = -cy
    a[n + 1, :n] = cy / g.tf
    a[n + 1, n + 1] = -1.0 / g.tf
    b = np.zeros((n + 2, 2))
    b[:n, 0] = bcol * g.kp
    b[:n, 1] = bcol
    b[n, 0] = 1.0
    c = np.zeros((2, n + 2))
    c[0, :n] = cy
    c[1] = u_x
    d = np.array([[0.0, 0.0], [g.kp, 0.0]])
    # 1-DOF: e = r - y, u = kp e + ki xi + kd/tf (e - xd), xd' = (e - xd)/tf
    u1_x = np.concatenate([-(g.kp + kd_tf) * cy, [g.ki, -kd_tf]])
    a1[:n] = np.outer(bcol, u1_x)
    a1[:n, :n] += ap
    a1[n, :n] = -cy
    a1[n + 1, :n] = -cy / g.tf
    a1[n + 1, n + 1] = -1.0 / g.tf
    b1 = np.zeros((n + 2, 1))
    b1[:n, 0] = bcol * (g.kp + kd_tf)
    b1[n, 0] = 1.0
    b1[n + 1, 0] = 1.0 / g.tf
    c1 = np.zeros((1, n + 2))
    c1[0, :n] = cy
    return (a, b, c, d), (a1, b1, c1, np.zeros((1, 1)))


def evaluate(plant: AxisPlant, g: PIDGains, t: np.ndarray | None = None) -> _Evaluation:
    """Cost and metrics of gains ``g`` on ``plant`` (see the module docstring)."""

    if t is None:
        t = time_grid(plant)
    if g.tf <= 0.0:
        raise ValueError("tuning needs a derivative filter tf > 0")
    (a, b, c, d), (a1, b1, c1, d1) = _closed_loop_matrices(plant, g)
    impl_modes = modes(a, b, c)
    if np.any(np.real(impl_modes[3]) >= -1e-9):  # the closed-loop poles
        return _Evaluation(1e6, None, None, None, math.inf, math.inf)
    try:
        gm, pm, _sm, _wpc, wgc, _wms = control.stability_margins(_loop_tf(plant, g))
    except Exception:  # noqa: BLE001 - python-control raises assorted errors on odd loops
        return _Evaluation(1e6, None, None, None, math.inf, math.inf)
    m = Margins(float(gm), float(pm), float(wgc))
    # only the responses used: y and u after a setpoint step, y after a slip step
    y2, u2, ed = modal_pair_steps(impl_modes, d, t, [(0, 0), (1, 0), (0, 1)])
    (y1,) = modal_pair_steps(modes(a1, b1, c1), d1, t, [(0, 0)])
    u2 = u2 * plant.step
    ed = -ed * plant.disturbance
    one = _linear_metrics(t, y1)
    impl_m = _linear_metrics(t, y2)
    ts1 = _settling(t, y1, 1.0, 1.0)
    ts2 = _settling(t, y2, 1.0, 1.0)
    tsd_raw = _settling(t, ed, 0.0, plant.step)
    tsd = tsd_raw if tsd_raw <= t[-1] else None  # None: not back in the band within t[-1]
    peak = float(np.max(np.abs(u2)))
    # slip: integrated absolute error, in seconds-outside-the-band, so every bit of integral
    # action that the overshoot bound allows counts (a settling time would be flat here)
    iae_d = float(np.sum(np.abs(ed)) * (t[1] - t[0])) / (BAND * plant.step)
    base = max(ts1, ts2) + DISTURBANCE_WEIGHT * iae_d
    cost = base
    if not math.isfinite(m.pm_deg) or m.pm_deg < PM_MIN_DEG + 0.2:
        pm_short = PM_MIN_DEG + 0.2 - (m.pm_deg if math.isfinite(m.pm_deg) else 0.0)
        cost += 10.0 + 2.0 * pm_short
    for over in (one.overshoot_pct, impl_m.overshoot_pct):
        if over > OVERSHOOT_MAX_PCT - 0.1:
            cost += 10.0 + 5.0 * (over - OVERSHOOT_MAX_PCT + 0.1)
    if peak > 0.995 * plant.speed_limit:  # 0.5 % margin for the rounding of the gains
        cost += 10.0 + 50.0 * (peak / (0.995 * plant.speed_limit) - 1.0)
    if g.tf < 0.5 * plant.tick_s:
        # a derivative filter faster than half a control tick means nothing for a controller
        # sampled at tick_s and only passes noise
        cost += 2.0 * (0.5 * plant.tick_s - g.tf) / (0.5 * plant.tick_s)
    if cost == base:
        # only feasible gains: the real PID (saturation, rate limit, sampling, exact delay)
        # must keep the overshoot bound too
        run = run_pid(plant, g, plant.step, float(t[-1]), substeps=2)
        sim_over = step_metrics(run.t, run.error, BAND).overshoot_pct
        if sim_over > OVERSHOOT_MAX_PCT - 0.1:
            cost += 10.0 + 5.0 * (sim_over - OVERSHOOT_MAX_PCT + 0.1)
    return _Evaluation(cost, m, one, impl_m, peak, tsd)


def _gains_from(x: np.ndarray, plant: AxisPlant) -> PIDGains:
    kp_n, ki_n, kd_n, tf = np.exp(np.clip(x, -12.0, 6.0))
    return PIDGains(kp_n / plant.gain, ki_n / plant.gain, kd_n / plant.gain, float(tf))


def tune_gains(plant: AxisPlant, max_iter: int = 120) -> tuple[PIDGains, int]:
    """Optimise (kp, ki, kd, tf) for ``plant``; returns the gains and the number of evaluations."""

    t = time_grid(plant)
    kp0 = 0.9 * plant.speed_limit * plant.gain / plant.step  # normalised 1/s
    starts = [
        [kp0, kp0**2 / 10.0, 0.05, 0.05],
        [0.8 * kp0, kp0**2 / 40.0, 0.1, 0.1],
        [kp0, kp0**2 / 30.0, 0.1, 0.3],
    ]
    evaluations = 0
    best: tuple[float, np.ndarray] | None = None

    def cost(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        return evaluate(plant, _gains_from(x, plant), t).cost

    for start in starts:
        res = optimize.minimize(
            cost,
            np.log(np.asarray(start)),
            method="Nelder-Mead",
            options={"maxiter": max_iter, "xatol": 1e-3, "fatol": 1e-3},
        )
        if best is None or res.fun < best[0]:
            best = (float(res.fun), res.x)
    assert best is not None
    g = _gains_from(best[1], plant)
    rounded = PIDGains(*(float(f"{v:.4g}") for v in (g.kp, g.ki, g.kd, g.tf)))
    return rounded, evaluations


def bangbang_for(plant: AxisPlant) -> BangBangSpec:
    """The thesis's bang-bang law for an axis (speeds and thresholds documented here).

    * threshold T = the 2 % band of the step that occurs, the accuracy the PID is held to
      (about 1.3 px for Y, 0.9 px for yaw, 10 mm for X on the thesis robot);
    * Y: full speed = the axis speed limit, 0.1 x speed in the slow zone of
      :func:`~gh_bt.control.bangbang.default_slow_zone` (dead time = delay + drive lag), as
      the thesis flowchart slows Y near alignment;
    * yaw: the thesis rotates at +/- speed_yaw until inside the band: full speed, no slow zone;
    * X: the thesis drives back at 0.1 x speed_x throughout (speed_x = 0.5 m/s: 0.05 m/s).
    """

    threshold = BAND * plant.step
    if plant.axis == "x":
        law = BangBang(speed=0.05, threshold=threshold, slow_zone=0.0)
        text = f"constant 0.1 x speed_x = 0.05 m/s, T = {threshold:.3g} m"
    elif plant.axis == "yaw":
        law = BangBang(speed=plant.speed_limit, threshold=threshold, slow_zone=0.0)
        text = (
            f"{math.degrees(plant.speed_limit):.3g} deg/s, no slow zone, "
            f"T = {threshold:.3g} {plant.error_unit}"
        )
    else:
        dead = plant.delay_s + plant.lag_s
        zone = default_slow_zone(plant.speed_limit, dead, plant.gain, threshold)
        law = BangBang(speed=plant.speed_limit, threshold=threshold, slow_zone=zone)
        text = (
            f"{plant.speed_limit:g} {plant.output_unit}, 0.1 x within {zone:.3g} "
            f"{plant.error_unit}, T = {threshold:.3g} {plant.error_unit}"
        )
    return BangBangSpec(law, text)


def sim_duration(plant: AxisPlant) -> float:
    """Long enough for the slow bang-bang approach and a view of its limit cycle (s)."""

    return _horizon(plant)


def run_pid(
    plant: AxisPlant,
    g: PIDGains,
    initial_error: float,
    duration_s: float,
    substeps: int = 25,
    **kwargs: float,
) -> SimResult:
    """The real :class:`PID` (saturation, rate limit, anti-windup) on the discrete-time plant."""

    pid = PID(g, output_limit=plant.speed_limit, rate_limit=plant.accel_limit)
    pid.reset()
    return simulate(
        plant,
        pid.update_error,
        initial_error,
        duration_s,
        substeps=substeps,
        **kwargs,
    )


def tune_axis(plant: AxisPlant, max_iter: int = 120) -> AxisResult:
    """Tune one axis and evaluate PID and bang-bang on it."""

    g, evaluations = tune_gains(plant, max_iter)
    ev = evaluate(plant, g)
    assert ev.margins is not None and ev.one_dof is not None and ev.implemented is not None
    duration = sim_duration(plant)
    pid_run = run_pid(plant, g, plant.step, duration)
    spec = bangbang_for(plant)
    bb_run = simulate(plant, lambda e, dt: spec.law(e), plant.step, duration)
    return AxisResult(
        plant=plant,
        gains=g,
        margins=ev.margins,
        pid=ev.one_dof,
        pid_implemented=ev.implemented,
        peak_command=ev.peak_command,
        disturbance_settling_s=ev.disturbance_settling_s,
        horizon_s=_horizon(plant),
        pid_sim=step_metrics(pid_run.t, pid_run.error, BAND),
        bangbang=step_metrics(bb_run.t, bb_run.error, BAND),
        bangbang_spec=spec,
        pid_run=pid_run,
        bangbang_run=bb_run,
        evaluations=evaluations,
    )
