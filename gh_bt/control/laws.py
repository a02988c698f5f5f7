"""The correction control laws the correction behaviours drive with: PID + Kalman, or the
thesis's bang-bang.

A :class:`Law` turns the error of one correction (CXerror px, VXerror px, boundary error m) into
a velocity (m/s or rad/s) and says when the robot is aligned and settled:

* :class:`PidLaw` -- :class:`gh_bt.estimation.error_filter.ErrorFilter` (filterpy Kalman,
  [error, rate], predicts through missed detections and through the law's own velocity
  commands between frames, so it knows the robot's deliberate motion) feeding
  :class:`gh_bt.control.pid.PID`
  (derivative on the filter's rate, anti-windup, saturation at the behaviour's speed, rate limit
  at the robot's acceleration). Settled: ``|error| < T`` and ``|rate| < rate_tol``.
* :class:`BangBangLaw` -- :class:`gh_bt.control.bangbang.BangBang` (eq. 2.9 with its slow
  zone) on the raw error, as in the thesis; aligned inside ``-T..T`` (the command is then 0).

The behaviour adds the hold time: it succeeds once the law has said "settled" for ``hold_s``.
:func:`load_gains` loads the tuned gains a mission names (``params.gains``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gh_bt.control import gains as gains_mod
from gh_bt.control.bangbang import BangBang, default_slow_zone
from gh_bt.control.pid import PID, PIDGains
from gh_bt.description import RobotDescription
from gh_bt.errors import ConfigError, Location, MissionError
from gh_bt.messages import Correction

if TYPE_CHECKING:  # the filters (numpy, filterpy) are imported when a law is built
    from gh_bt.estimation.error_filter import ErrorFilter

__all__ = [
    "BangBangLaw",
    "Law",
    "LawSpec",
    "PidLaw",
    "axis_gains",
    "error_gain",
    "load_gains",
    "make_law",
]

#: Camera-to-command latency the bang-bang slow zone allows for, besides the drive lag (s).
PERCEPTION_LATENCY_S = 0.1
#: The PID integrates only while |error| is within this many tolerances of the target.
INTEGRAL_BAND_TOLERANCES = 5.0


def load_gains(name_or_path: str, mission_file: str | Path | None = None) -> Any:
    """Load the tuned gains (a built-in name such as ``thesis`` or a path next to the mission).

    Raises MissionError naming the mission's ``params.gains`` when the file cannot be loaded.
    """

    text = str(name_or_path)
    if mission_file is not None and ("/" in text or text.endswith((".yaml", ".yml"))):
        path = Path(text)
        if not path.is_absolute():
            path = Path(mission_file).parent / path
        text = str(path)
    try:
        return gains_mod.load_gains(text)
    except ConfigError as exc:
        if mission_file is None:
            raise
        raise MissionError(
            f"the gains file does not load: {exc}",
            Location(str(mission_file)),
            field="params.gains",
        ) from None


def axis_gains(gains: Any, correction: Correction) -> tuple[PIDGains, float | None]:
    """The PID gains of one correction axis (``y``, ``yaw``, ``x``) and the file's rate limit."""

    axis = gains.axis(correction.value)
    return axis.gains, axis.rate_limit


class Law(ABC):
    """Error -> command, plus the settled test. ``update`` is called once per tick."""

    threshold: float

    @abstractmethod
    def reset(self, now: float, output: float = 0.0) -> None:
        """Forget the past: a correction starts (bumpless from ``output``)."""

    @abstractmethod
    def update(self, error: float | None, stamp: float, now: float) -> float:
        """The command for this tick; ``error`` None means no new measurement."""

    @abstractmethod
    def settled(self) -> bool:
        """True while the error is inside the threshold (and, for the PID, barely moving)."""

    @property
    @abstractmethod
    def value(self) -> float | None:
        """The error the law acts on now (filtered for PID, raw for bang-bang)."""


class PidLaw(Law):
    """Kalman-filtered error into a PID (see the module docstring)."""

    def __init__(
        self,
        pid: PID,
        kf: ErrorFilter,
        threshold: float,
        rate_tolerance: float,
        *,
        use_command: bool = True,
    ) -> None:
        self.pid = pid
        self.kf = kf
        self.threshold = threshold
        self.rate_tolerance = rate_tolerance
        #: feed the filter the commands (False: its constant-velocity model only)
        self.use_command = use_command and kf.command_gain is not None
        self._last_t: float | None = None
        self._have = False
        #: (time s, output) of every command given: each holds until the next
        self._commands: list[tuple[float, float]] = []

    def reset(self, now: float, output: float = 0.0) -> None:
        self.pid.reset(output=output)
        self.kf.stamp = None
        self._last_t = None
        self._have = False
        self._commands = [(now, float(output))]

    def _predict_through_commands(self, stamp: float) -> float | None:
        """Predict the filter up to ``stamp`` piece by piece, one piece per command given in
        between; returns the command in force at the end (None without the command model)."""

        if not self.use_command:
            return None
        assert self.kf.stamp is not None
        t0 = self.kf.stamp
        u = 0.0
        for t, out in self._commands:
            if t <= t0:
                u = out
            elif t < stamp:
                self.kf.predict(t, u)
                u = out
            else:
                break
        # keep the command in force at ``stamp`` and the ones after it
        keep = 0
        for i, (t, _) in enumerate(self._commands):
            if t <= stamp:
                keep = i
        del self._commands[:keep]
        return u

    def update(self, error: float | None, stamp: float, now: float) -> float:
        if error is not None and math.isfinite(error):
            if not self._have:
                self.kf.reset(error, stamp)
                self._have = True
            elif self.kf.stamp is not None and stamp > self.kf.stamp:
                command = self._predict_through_commands(stamp)
                self.kf.update(error, stamp, command=command)
        # Between frames the filter is left at the last frame's capture time (advancing it to
        # "now" would make the next frame, captured before now, look old and be ignored); the
        # command below extrapolates the estimate to now with its rate instead.
        if not self._have:
            self._last_t = now
            return 0.0
        dt = now - self._last_t if self._last_t is not None else 0.0
        self._last_t = now
        # latency compensation: act on the error extrapolated to now
        value = self.kf.value + self.kf.rate * max(0.0, now - (self.kf.stamp or now))
        if dt <= 0.0:
            return self.pid.output
        out = self.pid.update_error(value, dt, error_rate=self.kf.rate)
        self._commands.append((now, out))
        return out

    def settled(self) -> bool:
        return (
            self._have
            and abs(self.kf.value) < self.threshold
            and abs(self.kf.rate) < self.rate_tolerance
        )

    @property
    def value(self) -> float | None:
        return self.kf.value if self._have else None


class BangBangLaw(Law):
    """The thesis's law on the raw error: full speed, the slow zone, stop inside -T..T."""

    def __init__(self, law: BangBang) -> None:
        self.law = law
        self.threshold = law.threshold
        self._error: float | None = None

    def reset(self, now: float, output: float = 0.0) -> None:
        self._error = None

    def update(self, error: float | None, stamp: float, now: float) -> float:
        if error is not None and math.isfinite(error):
            self._error = error
        if self._error is None:
            return 0.0  # nothing measured yet: the law has nothing to act on
        # between frames the last command holds, as a velocity topic does; the behaviour's
        # lost timeout and the governor's depth age limit end it when frames stop coming
        return self.law.command(self._error)

    def settled(self) -> bool:
        return self._error is not None and self.law.aligned(self._error)

    @property
    def value(self) -> float | None:
        return self._error


@dataclass(frozen=True)
class LawSpec:
    """What a correction behaviour asks for.

    Attributes:
        correction: which correction (decides the filter and the error's gain).
        controller: "pid" or "bangbang".
        speed: the largest command (m/s or rad/s).
        threshold: T (error units).
        slow_factor: the bang-bang slow-zone speed fraction.
        accel: rate limit of the PID output (m/s^2 or rad/s^2).
        rate_tolerance: largest settled error rate for the PID (error units/s).
    """

    correction: Correction
    controller: str
    speed: float
    threshold: float
    slow_factor: float
    accel: float
    rate_tolerance: float


def error_gain(correction: Correction, desc: RobotDescription) -> float:
    """Error units per metre (Y), per radian (yaw) or per metre (X) of robot motion."""

    from gh_bt.estimation.sensitivity import cx_gain_px_per_m, vx_gain_px_per_rad

    if correction is Correction.Y:
        return cx_gain_px_per_m(desc.camera)
    if correction is Correction.YAW:
        return vx_gain_px_per_rad(desc.camera)
    return 1.0


def make_law(spec: LawSpec, desc: RobotDescription, gains: Any) -> Law:
    """Build the law a correction behaviour drives with."""

    if spec.controller == "bangbang":
        dead = desc.drive_lag_s + PERCEPTION_LATENCY_S
        if spec.correction is Correction.X:
            slow = 0.0  # the thesis's X-correction runs at one constant slow speed
        else:
            slow = default_slow_zone(
                spec.speed, dead, error_gain(spec.correction, desc), spec.threshold
            )
        return BangBangLaw(BangBang(spec.speed, spec.threshold, slow, spec.slow_factor))
    from gh_bt.estimation.error_filter import boundary_filter, cx_filter, vx_filter

    if spec.correction is Correction.Y:
        kf = cx_filter(desc.camera, desc)
    elif spec.correction is Correction.YAW:
        kf = vx_filter(desc.camera, desc)
    else:
        kf = boundary_filter(desc.camera, desc)
    pid_gains, rate_limit = axis_gains(gains, spec.correction)
    rate = spec.accel if rate_limit is None else min(rate_limit, spec.accel)
    # integral separation: the integral acts near the target only (a long approach from far
    # away would otherwise charge it and carry the robot through a tight tolerance)
    band = INTEGRAL_BAND_TOLERANCES * spec.threshold
    pid = PID(pid_gains, output_limit=spec.speed, rate_limit=rate, integral_band=band)
    return PidLaw(pid, kf, spec.threshold, spec.rate_tolerance)
