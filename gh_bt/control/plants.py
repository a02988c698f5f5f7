"""python-control models of the three correction axes, built from the robot description.

Each axis is the same chain, in the error's own units (see ``AxisPlant``)::

    command u --> drive lag 1/(lag s + 1) --> integrator 1/s --> x gain --> delay e^(-s delay)
    (m/s, rad/s)  (actual velocity)          (m, rad)           (px, m)   (camera + processing)

so ``P(s) = gain / (lag s^2 + s) * e^(-s delay_s)`` from the velocity command to the measured
position ``p``, with ``error = setpoint - p`` (negative feedback: a positive command reduces a
positive error):

* ``y``: vy (m/s) -> CX position (px); gain = d(CXerror)/d(lateral offset) (px/m) at the
  reference row, from :func:`gh_bt.estimation.sensitivity.cx_gain_px_per_m` (CameraModel.project).
* ``yaw``: wz (rad/s) -> VX position (px); gain = d(VXerror)/d(yaw) (px/rad).
* ``x``: vx (m/s) -> position along the rail relative to the stop point (m); gain 1. The X error
  is ``boundary_distance - target_distance`` (m): positive means drive forward.

The delay is what a frame waits before it acts on the wheels (:class:`Timing`): one camera
frame (exposure and transfer, ``1 / frame_rate_hz``), perception's processing time, and half a
control tick (the sample-and-hold of a controller running at ``tick_hz``). For the thesis robot
at 30 fps, 30 ms processing and a 20 Hz tick that is 33.3 + 30 + 25 = 88.3 ms. python-control has
no delay type, so the continuous model uses a Pade approximation (:meth:`AxisPlant.delayed`); the
discrete-time simulation (:mod:`gh_bt.control.simulate`) uses the exact delay.

The drive lag is ``drive.lag_s`` of the robot description. Speed and acceleration limits of each
correction are in :class:`CorrectionLimits` (the thesis gives no numbers; the project's values are
documented there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.description import RobotDescription
from gh_bt.errors import ConfigError
from gh_bt.estimation.sensitivity import cx_gain_px_per_m, vx_gain_px_per_rad

AXES = ("y", "yaw", "x")


@dataclass(frozen=True)
class Timing:
    """Where the loop's delay comes from (project assumptions, configurable).

    Attributes:
        frame_rate_hz: depth frames per second (D435i at 848x480: 30 fps).
        processing_s: perception's time per frame (s).
        tick_hz: the executive's control rate (Hz).
    """

    frame_rate_hz: float = 30.0
    processing_s: float = 0.030
    tick_hz: float = 20.0

    @property
    def measurement_delay_s(self) -> float:
        """Capture to result: one frame plus processing (s)."""

        return 1.0 / self.frame_rate_hz + self.processing_s

    @property
    def tick_s(self) -> float:
        return 1.0 / self.tick_hz

    @property
    def delay_s(self) -> float:
        """The continuous model's delay: measurement delay plus half a tick (s)."""

        return self.measurement_delay_s + 0.5 * self.tick_s


@dataclass(frozen=True)
class CorrectionLimits:
    """Speed, acceleration and step sizes of the three corrections (SI, project values).

    Speeds are the corrections' own (thesis-like: slow, careful moves), not the robot's top
    speeds; accelerations default to the robot description's limits.

    Attributes:
        y_speed_m_s: sideways speed of the Y-correction (m/s).
        yaw_rate_rad_s: turn rate of the Yaw-correction (rad/s).
        x_speed_m_s: approach speed of the PID X-correction (m/s): the missions' ``pid:``
            ``x_speed_m_s``.
        y_step_m, yaw_step_rad, x_step_m: the initial errors that occur (0.15 m, 5 deg, 0.3 m).
            X: after a rail escape the X-correction backs up at its speed while the aisle edge
            is below the camera's view (nearer than ~1.2 m), so the PID takes over ~0.3 m
            before the 1.5 m target.
        slip_fraction: wheel slip as an input disturbance, a fraction of the speed limit.
    """

    y_speed_m_s: float = 0.25
    yaw_rate_rad_s: float = math.radians(10.0)
    x_speed_m_s: float = 0.3
    y_step_m: float = 0.15
    yaw_step_rad: float = math.radians(5.0)
    x_step_m: float = 0.3
    slip_fraction: float = 0.1


@dataclass(frozen=True)
class AxisPlant:
    """One axis: ``P(s) = gain / (lag_s s^2 + s)`` followed by ``delay_s``.

    Attributes:
        axis: ``y``, ``yaw`` or ``x``.
        gain: error units per metre or radian (px/m, px/rad, 1 m/m).
        lag_s: drive lag time constant (s).
        delay_s: pure delay of the continuous model (s).
        measurement_delay_s: capture-to-result delay for the discrete simulation (s).
        tick_s: controller period (s).
        speed_limit: largest command (output units).
        accel_limit: largest command change per second (output units/s).
        step: the initial error that occurs (error units).
        disturbance: input disturbance step for slip (output units).
        error_unit, output_unit: unit names for files and reports.
    """

    axis: str
    gain: float
    lag_s: float
    delay_s: float
    measurement_delay_s: float
    tick_s: float
    speed_limit: float
    accel_limit: float
    step: float
    disturbance: float
    error_unit: str
    output_unit: str
    physical_unit: str = field(default="m")

    @property
    def num(self) -> list[float]:
        """Numerator coefficients in descending powers of s."""

        return [float(self.gain)]

    @property
    def den(self) -> list[float]:
        """Denominator coefficients in descending powers of s."""

        return [float(self.lag_s), 1.0, 0.0] if self.lag_s > 0.0 else [1.0, 0.0]

    def tf(self) -> control.TransferFunction:
        """The delay-free part as a python-control transfer function."""

        return control.tf(self.num, self.den)

    def pade(self, order: int = 5) -> control.TransferFunction:
        """Pade approximation of ``e^(-s delay_s)``."""

        if self.delay_s <= 0.0:
            return control.tf([1.0], [1.0])
        num, den = control.pade(self.delay_s, order)
        return control.tf(num, den)

    def delayed(self, order: int = 5) -> control.TransferFunction:
        """``P(s)`` with the delay as a Pade approximation of ``order``."""

        return self.tf() * self.pade(order)

    def frequency_response(self, omega: np.ndarray) -> np.ndarray:
        """Exact complex response ``P(j omega)`` including the pure delay."""

        s = 1j * np.asarray(omega, dtype=float)
        return self.gain / (self.lag_s * s * s + s) * np.exp(-s * self.delay_s)


def axis_plant(
    axis: str,
    desc: RobotDescription,
    camera: CameraModel | None = None,
    timing: Timing | None = None,
    limits: CorrectionLimits | None = None,
) -> AxisPlant:
    """The plant of ``axis`` for a robot (its own camera unless ``camera`` is given)."""

    camera = camera or desc.camera
    timing = timing or Timing()
    limits = limits or CorrectionLimits()
    common = {
        "lag_s": desc.drive_lag_s,
        "delay_s": timing.delay_s,
        "measurement_delay_s": timing.measurement_delay_s,
        "tick_s": timing.tick_s,
    }
    if axis == "y":
        gain = cx_gain_px_per_m(camera)
        speed = limits.y_speed_m_s
        return AxisPlant(
            "y",
            gain,
            speed_limit=speed,
            accel_limit=desc.limits.accel_m_s2,
            step=limits.y_step_m * gain,
            disturbance=limits.slip_fraction * speed,
            error_unit="px",
            output_unit="m/s",
            physical_unit="m",
            **common,
        )
    if axis == "yaw":
        gain = vx_gain_px_per_rad(camera)
        speed = limits.yaw_rate_rad_s
        return AxisPlant(
            "yaw",
            gain,
            speed_limit=speed,
            accel_limit=desc.limits.yaw_accel_rad_s2,
            step=limits.yaw_step_rad * gain,
            disturbance=limits.slip_fraction * speed,
            error_unit="px",
            output_unit="rad/s",
            physical_unit="rad",
            **common,
        )
    if axis == "x":
        speed = limits.x_speed_m_s
        return AxisPlant(
            "x",
            1.0,
            speed_limit=speed,
            accel_limit=desc.limits.accel_m_s2,
            step=limits.x_step_m,
            disturbance=limits.slip_fraction * speed,
            error_unit="m",
            output_unit="m/s",
            physical_unit="m",
            **common,
        )
    raise ConfigError(f"unknown axis '{axis}'", hint=f"expected one of {', '.join(AXES)}")


def axis_plants(
    desc: RobotDescription,
    camera: CameraModel | None = None,
    timing: Timing | None = None,
    limits: CorrectionLimits | None = None,
) -> dict[str, AxisPlant]:
    """All three plants, keyed ``y``, ``yaw``, ``x``."""

    return {a: axis_plant(a, desc, camera, timing, limits) for a in AXES}
