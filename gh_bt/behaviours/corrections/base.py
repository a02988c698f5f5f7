"""What the three corrections share: their common parameters and :class:`CorrectionAction`.

A correction asks for its measurement (``/correction_request``), reads the executive's answer
(``/correction_result``), drives its law (:mod:`gh_bt.control.laws`: PID + Kalman or the
thesis's bang-bang, as the mission configures) and succeeds once the robot has been aligned and
settled for ``hold_s``. The subclasses say what the error is and which axis it drives.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any

from py_trees.common import Status

from gh_bt.behaviours.base import CAMERA_INFO, Action, MissionContext
from gh_bt.behaviours.events import Aligned, AlignedY
from gh_bt.behaviours.schema import Param, seconds
from gh_bt.control.laws import LawSpec, make_law
from gh_bt.messages import Correction, RailMeasurement

__all__ = ["CONTROLLER", "HOLD", "LOST", "SLOW", "CorrectionAction", "common_params"]

CONTROLLER = Param(
    "controller", "choice", unit="", choices=("pid", "bangbang"), inherit="controller",
    description="control law: pid (Kalman-filtered PID) or bangbang (thesis eq. 2.9)",
)  # fmt: skip
HOLD = seconds(
    "hold_s", None, "how long the error must stay inside the tolerance", inherit="hold_s"
)
LOST = seconds(
    "lost_timeout_s",
    None,
    "fail when the measurement is missing this long",
    inherit="lost_timeout_s",
)
SLOW = Param(
    "slow_factor", "number", min=0.0, exclusive_min=True, max=1.0, inherit="slow_factor",
    description="bangbang: speed fraction of the slow zone (the thesis's 0.1)",
)  # fmt: skip


def common_params(timeout: float) -> tuple[Param, ...]:
    """The parameters every correction takes (``timeout_s`` defaults to ``timeout``)."""

    return (
        CONTROLLER,
        HOLD,
        LOST,
        seconds("timeout_s", timeout, "fail when not aligned within this time"),
        Param(
            "frame_rate_hz", "number", unit="Hz", min=0.0, exclusive_min=True, max=200.0,
            inherit="perception_rate_hz", description="depth frames per second to measure while it runs",
        ),
        SLOW,
    )  # fmt: skip


class CorrectionAction(Action):
    """Shared logic of the three corrections (see the package docstring).

    * initialise: requests the correction, resets the law (filter and PID).
    * update: on each new result for this correction: law update -> command; success after
      ``hold_s`` settled; FAILURE when no usable measurement came for ``lost_timeout_s`` or on
      ``timeout_s``.
    * terminate: zero velocity, request withdrawn (the :class:`Action` contract).
    """

    correction = Correction.Y
    #: the event it emits on success
    aligned: type[Aligned] = AlignedY
    needs = frozenset({"depth"})
    #: unit of the error, for messages
    unit = "px"

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        controller: str,
        speed: float,
        tolerance: float,
        hold_s: float,
        lost_timeout_s: float,
        timeout_s: float,
        accel: float,
        slow_factor: float,
        frame_rate_hz: float | None = None,
        rate_tolerance: float | None = None,
    ):
        super().__init__(name, ctx, timeout_s)
        self.frame_rate_hz = frame_rate_hz
        self.hold_s = hold_s
        self.lost_timeout_s = lost_timeout_s
        self.spec = LawSpec(
            self.correction,
            controller,
            speed,
            tolerance,
            slow_factor,
            accel,
            rate_tolerance if rate_tolerance is not None else 2.0 * tolerance,
        )
        self.law = make_law(self.spec, ctx.description, ctx.gains)
        self.read(CAMERA_INFO)
        self.last_seq = -1
        self.last_seen = 0.0
        self.settled_since: float | None = None
        self.last_measurement: RailMeasurement | None = None
        self.measurements = 0
        self.searching = False

    @abstractmethod
    def error_of(self, m: RailMeasurement) -> float | None:
        """This correction's error in one measurement (its unit), None when not measured."""

    def _lost_message(self, now: float) -> str:
        m = self.last_measurement
        why = (m.reason or "not found") if m is not None else "no frames"
        return (
            f"lost the {self.correction.value} measurement for {now - self.last_seen:.1f} s ({why})"
        )

    def search_output(self, m: RailMeasurement) -> float | None:
        """The output to drive while ``m`` says the target is out of view in a known direction
        (the X-correction's aisle edge below the view), or None to stand still and wait."""

        return None

    @abstractmethod
    def output(self, u: float) -> None:
        """Drive the law's output ``u`` on this correction's axis."""

    def believed_camera(self) -> Any:
        """The camera the robot believes in (calibrated at commissioning), as the executive
        publishes it on ``/camera_info``; the robot description's when none is published."""

        camera = self.get(CAMERA_INFO)
        return camera if hasattr(camera, "mount") else self.ctx.description.camera

    def start(self) -> None:
        self.request(self.correction)
        self.law.reset(self.now())
        self.last_seen = self.started
        self.settled_since = None
        self.measurements = 0
        self.searching = False
        self.last_seq = self.result_seq()

    def step(self, now: float) -> Status:
        result = self.fresh_result(self.correction, self.last_seq)
        error: float | None = None
        stamp = now
        if result is not None:
            self.last_seq = result.seq
            self.last_measurement = result.measurement
            error = self.error_of(result.measurement)
            stamp = result.measurement.stamp
            if error is not None and math.isfinite(error):
                self.last_seen = now
                self.measurements += 1
                self.searching = False
            else:
                self.law.reset(now)
                self.settled_since = None
                search = self.search_output(result.measurement)
                self.searching = search is not None
                if search is not None:  # out of view in a known direction: go and look
                    self.last_seen = now
                    self.output(search)
                    self.feedback_message = f"searching: {result.measurement.reason}"
                    return Status.RUNNING
                # a frame without the target: stand still until it is seen again (or lost_timeout)
                self.feedback_message = f"not found: {result.measurement.reason or 'no detection'}"
                if now - self.last_seen > self.lost_timeout_s:
                    return self.fail(self._lost_message(now))
                return Status.RUNNING
        if self.searching and self.last_measurement is not None:
            # between frames: keep searching (a command lives one tick), until lost_timeout
            if now - self.last_seen > self.lost_timeout_s:
                return self.fail(self._lost_message(now))
            search = self.search_output(self.last_measurement)
            if search is not None:
                self.output(search)
                return Status.RUNNING
        if now - self.last_seen > self.lost_timeout_s:
            return self.fail(self._lost_message(now))
        u = self.law.update(error, stamp, now)
        if self.measurements and self.law.settled():
            if self.settled_since is None:
                self.settled_since = now
            if now - self.settled_since >= self.hold_s:
                self.ctx.emit(
                    self.aligned(
                        node=self.name,
                        error=_r(self.law.value),
                        lateral_offset_m=_r(
                            self.last_measurement.lateral_offset_m
                            if self.last_measurement
                            else None
                        ),
                        yaw_deg=_r(
                            math.degrees(self.last_measurement.yaw_rad)
                            if self.last_measurement and self.last_measurement.yaw_rad is not None
                            else None
                        ),
                        boundary_distance_m=_r(
                            self.last_measurement.boundary_distance_m
                            if self.last_measurement
                            else None
                        ),
                        duration_s=_r(self.elapsed()),
                    )
                )
                return self.succeed(
                    f"aligned: error {self.law.value:.3g} {self.unit} for {self.hold_s:g} s"
                )
            self.output(0.0 if self.spec.controller == "bangbang" else u)
        else:
            self.settled_since = None
            self.output(u)
        value = self.law.value
        self.feedback_message = (
            "waiting for a measurement" if value is None else f"error {value:.3g} {self.unit}"
        )
        return Status.RUNNING


def _r(value: float | None, digits: int = 4) -> float | None:
    return None if value is None else round(float(value), digits)
