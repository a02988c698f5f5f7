"""A discrete PID controller for the corrections, in the velocity-command form the robot needs.

The controller is the textbook parallel form with a filtered derivative::

    C(s) = kp + ki / s + kd s / (tf s + 1)

implemented for a real actuator:

* the derivative acts on the measurement, not the error, so a setpoint change gives no kick;
  its first-order filter ``1 / (tf s + 1)`` is discretised with backward Euler (stable for any
  ``dt``); with ``measurement_rate`` given (the Kalman filter's rate estimate) it uses that rate
  instead of differencing the measurement;
* output saturation to ``[-output_limit, +output_limit]`` and a rate (acceleration) limit of
  ``rate_limit`` units per second;
* back-calculation anti-windup: the integrator is driven by ``ki * e + kaw * (u_applied -
  u_unsaturated)``, so it stops growing while the output is saturated or rate-limited; the
  back-calculation only unwinds the integrator toward zero and never drives it past zero (so a
  rate-limited start leaves no opposite integral that would stall the approach);
* optional integral separation (``integral_band``): the integrator only integrates while
  ``|error| <= integral_band``, so a long approach from far away (unsaturated but with a large
  error for many seconds) charges no integral that would then carry the robot past the target;
* the time step is given on every update (no hidden clock);
* :meth:`PID.reset` is bumpless: the output continues from the value you pass (for example the
  velocity the robot is already driving at) within the rate limit, with no derivative kick.

Units: the error is in the correction's own units (px for CXerror/VXerror, m for the boundary
distance); the output is the velocity command (m/s or rad/s); so ``kp`` is output per error unit,
``ki`` output per error unit per second, ``kd`` output * s per error unit, ``tf`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PIDGains:
    """PID gains of C(s) = kp + ki/s + kd*s/(tf*s + 1).

    Attributes:
        kp: proportional gain (output units per error unit).
        ki: integral gain (output units per error unit per second).
        kd: derivative gain (output units * s per error unit).
        tf: derivative filter time constant (s, >= 0).
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    tf: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "tf"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"PID gain {name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class PIDTerms:
    """What the last update computed, for logging and tests (output units)."""

    p: float
    i: float
    d: float
    unsaturated: float
    output: float
    saturated: bool


class PID:
    """Discrete PID with derivative on measurement, anti-windup, saturation and rate limit.

    Args:
        gains: the :class:`PIDGains`.
        output_limit: symmetric output saturation (output units, > 0); ``inf`` for none.
        rate_limit: largest change of the output per second (output units/s, e.g. the
            acceleration limit in m/s^2 for a velocity output); ``None`` for none.
        kaw: back-calculation gain (1/s). Default: ``1 / Tt`` with the tracking time
            ``Tt = sqrt(Ti * Td)`` (``Ti = kp/ki``, ``Td = kd/kp``), or ``ki / kp`` when there
            is no derivative, Astrom and Hagglund's rule.
        setpoint: the setpoint (error units); the error is ``setpoint - measurement``.

    Typical use in a behaviour, on the CX error (setpoint 0 is the aligned robot)::

        pid = PID(gains, output_limit=0.2, rate_limit=0.6)
        pid.reset(output=current_vy)
        vy = pid.update_error(cx_error_px, dt, error_rate=kf.rate)
    """

    def __init__(
        self,
        gains: PIDGains,
        *,
        output_limit: float = math.inf,
        rate_limit: float | None = None,
        kaw: float | None = None,
        setpoint: float = 0.0,
        integral_band: float | None = None,
    ) -> None:
        if not output_limit > 0.0:
            raise ValueError(f"output_limit must be > 0, got {output_limit}")
        if rate_limit is not None and not rate_limit > 0.0:
            raise ValueError(f"rate_limit must be > 0 or None, got {rate_limit}")
        self.gains = gains
        self.output_limit = float(output_limit)
        self.rate_limit = rate_limit
        self.kaw = self._default_kaw(gains) if kaw is None else float(kaw)
        self.setpoint = float(setpoint)
        if integral_band is not None and not integral_band > 0.0:
            raise ValueError(f"integral_band must be > 0 or None, got {integral_band}")
        self.integral_band = integral_band
        self._integral = 0.0
        self._d = 0.0
        self._last_measurement: float | None = None
        self._last_output = 0.0
        self._terms: tuple[float, float, float, float, float, bool] | None = None

    @property
    def last(self) -> PIDTerms | None:
        """What the last update computed (None before the first update after a reset)."""

        return None if self._terms is None else PIDTerms(*self._terms)

    @staticmethod
    def _default_kaw(g: PIDGains) -> float:
        if g.kp <= 0.0 or g.ki <= 0.0:
            return 0.0
        ti = g.kp / g.ki
        td = g.kd / g.kp
        tt = math.sqrt(ti * td) if td > 0.0 else ti
        return 1.0 / tt

    @property
    def output(self) -> float:
        """The last output (after saturation and rate limit)."""

        return self._last_output

    @property
    def integral(self) -> float:
        """The integrator state (output units)."""

        return self._integral

    def reset(
        self,
        measurement: float | None = None,
        output: float = 0.0,
        *,
        setpoint: float | None = None,
    ) -> None:
        """Bumpless restart, e.g. when a correction starts.

        Afterwards the integrator holds ``output`` (the command the actuator already has, 0 for
        a robot at rest), the rate limiter starts from it, and the derivative's memory holds
        ``measurement``, so the first update gives ``kp * e + output`` moved from ``output`` by at
        most ``rate_limit * dt`` and with no derivative kick.

        Args:
            measurement: the current measurement (error units), if known; without it the first
                update's derivative is 0 (when it differences the measurement).
            output: the actuator's current value (output units).
            setpoint: a new setpoint, if it changes.
        """

        if setpoint is not None:
            self.setpoint = float(setpoint)
        self._d = 0.0
        self._last_output = max(-self.output_limit, min(self.output_limit, float(output)))
        self._integral = self._last_output
        self._last_measurement = None if measurement is None else float(measurement)
        self._terms = None

    def update(
        self,
        measurement: float,
        dt: float,
        *,
        measurement_rate: float | None = None,
        setpoint: float | None = None,
    ) -> float:
        """One control step: returns the command (output units).

        Args:
            measurement: the measured position (error units).
            dt: time since the previous update (s, > 0).
            measurement_rate: d(measurement)/dt from an estimator (error units/s); when given,
                the derivative term uses it instead of differencing the measurement.
            setpoint: a new setpoint (error units), if it changes.
        """

        if not dt > 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        if setpoint is not None:
            self.setpoint = float(setpoint)
        g = self.gains
        y = float(measurement)
        error = self.setpoint - y

        # Derivative of the measurement through 1/(tf s + 1), backward Euler.
        if measurement_rate is not None:
            raw_rate = float(measurement_rate)
        elif self._last_measurement is None:
            raw_rate = 0.0
        else:
            raw_rate = (y - self._last_measurement) / dt
        self._last_measurement = y
        a = g.tf / (g.tf + dt)
        self._d = a * self._d + (1.0 - a) * (-g.kd * raw_rate)

        p = g.kp * error
        unsat = p + self._integral + self._d
        out = max(-self.output_limit, min(self.output_limit, unsat))
        if self.rate_limit is not None:
            step = self.rate_limit * dt
            out = max(self._last_output - step, min(self._last_output + step, out))
        saturated = out != unsat
        i_now = self._integral
        integrating = self.integral_band is None or abs(error) <= self.integral_band
        integral = self._integral + (dt * g.ki * error if integrating else 0.0)
        if saturated:
            # Back-calculation unwinds the integrator toward zero but never charges it the
            # other way: a rate-limited start must not leave a negative integral behind.
            # (clamped between 0 and the integral: an integrator at 0, e.g. outside the
            # integral band, is not charged by the saturation either)
            tracked = integral + dt * self.kaw * (out - unsat)
            lo, hi = min(0.0, integral), max(0.0, integral)
            integral = min(max(tracked, lo), hi)
        self._integral = integral
        self._last_output = out
        self._terms = (p, i_now, self._d, unsat, out, saturated)
        return out

    def update_error(self, error: float, dt: float, *, error_rate: float | None = None) -> float:
        """One step from the error itself (``setpoint - measurement``) with setpoint 0.

        The corrections measure the error directly (CXerror, VXerror, boundary error); this is
        ``update(-error, dt, measurement_rate=-error_rate, setpoint=0)``. ``error_rate`` is the
        Kalman filter's rate estimate (error units/s), or None to difference the error.
        """

        rate = None if error_rate is None else -float(error_rate)
        return self.update(-float(error), dt, measurement_rate=rate, setpoint=0.0)
