"""The thesis's three corrections as behaviours: Y (align_y), Yaw (align_yaw), X (approach_edge).

Each one asks for its correction (``/correction_request``), reads the executive's answer
(``/correction_result``), drives its law (:mod:`gh_bt.behaviours.laws`: PID + Kalman or the
thesis's bang-bang, as the mission configures) and succeeds once the robot has been aligned and
settled for ``hold_s``.

Terminate contract (all three): on SUCCESS, FAILURE or halt the robot is told to stop (zero
``/velocity_command``) and the correction request is withdrawn.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any

from py_trees.common import Status

from gh_bt.behaviours.base import (
    CAMERA_INFO,
    Action,
    MissionContext,
)
from gh_bt.behaviours.laws import LawSpec, error_gain, make_law
from gh_bt.behaviours.schema import DEG, Param, register, seconds, speed
from gh_bt.estimation.sensitivity import cx_error_px, vx_error_px
from gh_bt.messages import Correction, RailMeasurement
from gh_bt.perception.boundary import EDGE_NOT_IN_VIEW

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


def _common(timeout: float) -> tuple[Param, ...]:
    return (
        CONTROLLER,
        HOLD,
        LOST,
        seconds("timeout_s", timeout, "fail when not aligned within this time"),
        Param(
            "frame_rate_hz", "number", unit="Hz", min=0.0, exclusive_min=True, max=200.0,
            inherit="perception_rate_hz", description="depth frames per second to measure while it runs",
        ),
    )  # fmt: skip


class CorrectionAction(Action):
    """Shared logic of the three corrections (see the module docstring).

    * initialise: requests the correction, resets the law (filter and PID).
    * update: on each new result for this correction: law update -> command; success after
      ``hold_s`` settled; FAILURE when no usable measurement came for ``lost_timeout_s`` or on
      ``timeout_s``.
    * terminate: zero velocity, request withdrawn (the :class:`Action` contract).
    """

    correction = Correction.Y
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
            ctx.params.slow_factor,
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
                    f"aligned_{self.correction.value}",
                    node=self.name,
                    error=_r(self.law.value),
                    lateral_offset_m=_r(
                        self.last_measurement.lateral_offset_m if self.last_measurement else None
                    ),
                    yaw_deg=_r(
                        math.degrees(self.last_measurement.yaw_rad)
                        if self.last_measurement and self.last_measurement.yaw_rad is not None
                        else None
                    ),
                    boundary_distance_m=_r(
                        self.last_measurement.boundary_distance_m if self.last_measurement else None
                    ),
                    duration_s=_r(self.elapsed()),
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


@register(
    "align_y",
    "action",
    "Y-correction: move sideways on the mecanum wheels until the rail pair is centred (|CXerror| < T).",
    params=(
        speed("speed_m_s", "speed_y_m_s", "largest sideways speed (the thesis's speed_y)"),
        Param(
            "tolerance_px",
            "number",
            unit="px",
            min=0.0,
            exclusive_min=True,
            inherit="y_tolerance_px",
            description="T: aligned when |CXerror| < T",
        ),
        *_common(40.0),
    ),
    needs=("depth",),
    thesis="Fig. 2-22 step 1; eq. 2.8-2.9",
)
class AlignY(CorrectionAction):
    """Y-correction (thesis step 1): drive vy from CXerror until the rail is centred.

    With the bang-bang law the error is the thesis's CXerror. With the PID it is the offset the
    robot will have when its front rail wheels reach the pipe ends, from perception's lateral
    offset and yaw (:meth:`entry_offset_m`), in the same px: a slightly turned robot then still
    meets the rail centred.
    SUCCESS: |error| < tolerance (and, with the PID, a low error rate) for ``hold_s``.
    FAILURE: rail lost for ``lost_timeout_s``, or ``timeout_s``.
    Terminate: zero velocity, request withdrawn.
    """

    correction = Correction.Y

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_m_s: float,
        tolerance_px: float,
        **common: Any,
    ):
        accel = ctx.description.limits.accel_m_s2
        super().__init__(name, ctx, speed=speed_m_s, tolerance=tolerance_px, accel=accel, **common)
        self.front_axle_x_m = ctx.description.inner.wheelbase_m / 2.0
        self.cx_gain = error_gain(Correction.Y, ctx.description)
        self.centre_offset_px = 0.0

    def start(self) -> None:
        super().start()
        self.centre_offset_px = square_cx_offset_px(self.believed_camera())

    def error_of(self, m: RailMeasurement) -> float | None:
        if not m.rail_found:
            return None
        if self.spec.controller == "bangbang" or m.lateral_offset_m is None or m.yaw_rad is None:
            if m.cx_error_px is None:
                return None
            # the thesis's CXerror at the reference row, less what a centred, square robot
            # sees (0.5 px for a camera looking straight ahead; more for a calibrated mount)
            return m.cx_error_px - self.centre_offset_px
        return self.cx_gain * self.entry_offset_m(m)

    def entry_offset_m(self, m: RailMeasurement) -> float:
        """The rail centreline's offset from the robot origin (m, +left) at the moment the front
        rail-wheel axle reaches the pipe ends, if the robot drove straight ahead from here.

        CXerror is the offset at the reference row, about 1.8 m ahead; a robot turned by
        ``yaw`` meets the pipes ``(reach - 1.8 m) * tan(yaw)`` away from that, with ``reach`` =
        aisle edge distance - front axle x (about 0.9 m). The PID lines up on this prediction
        instead (in CXerror px, ``cx_gain`` px/m, so the same tuned gains apply).
        """

        edge = m.boundary_distance_m
        if edge is None or not math.isfinite(edge):
            edge = self.ctx.params.edge_distance_m
        return entry_offset_m(m, min(edge - self.front_axle_x_m, 3.0))

    def output(self, u: float) -> None:
        self.drive(vy=u)


@register(
    "align_yaw",
    "action",
    "Yaw-correction: rotate on the mecanum wheels until the rails' vanishing point is centred (|VXerror| < T).",
    params=(
        Param(
            "speed_deg_s",
            "number",
            unit="deg/s",
            min=0.0,
            exclusive_min=True,
            max=90.0,
            inherit="speed_yaw_deg_s",
            si_scale=DEG,
            description="largest yaw rate (the thesis's speed_yaw)",
        ),
        Param(
            "tolerance_px",
            "number",
            unit="px",
            min=0.0,
            exclusive_min=True,
            inherit="yaw_tolerance_px",
            description="T: square when |VXerror| < T",
        ),
        *_common(40.0),
    ),
    needs=("depth",),
    thesis="Fig. 2-22 step 6; Fig. 2-14",
)
class AlignYaw(CorrectionAction):
    """Yaw-correction (thesis step 6): drive wz from VXerror until square to the rail.

    The error is VXerror less what a square robot sees (:func:`square_vx_offset_px`, from the
    camera the robot believes in: 0.5 px for the thesis's camera, more for a calibrated one
    whose mount is turned), so the robot, not just the camera, ends square.

    SUCCESS: |VXerror| < tolerance (and low rate with the PID) for ``hold_s``.
    FAILURE: vanishing point lost for ``lost_timeout_s``, or ``timeout_s``.
    Terminate: zero velocity, request withdrawn.
    """

    correction = Correction.YAW

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        speed_deg_s: float,
        tolerance_px: float,
        **common: Any,
    ):
        # speed_deg_s arrives in rad/s: the schema scales it (si_scale)
        accel = ctx.description.limits.yaw_accel_rad_s2
        super().__init__(
            name, ctx, speed=speed_deg_s, tolerance=tolerance_px, accel=accel, **common
        )
        self.square_offset_px = 0.0

    def start(self) -> None:
        super().start()
        self.square_offset_px = square_vx_offset_px(self.believed_camera())

    def error_of(self, m: RailMeasurement) -> float | None:
        if not m.rail_found or m.vx_error_px is None:
            return None
        return m.vx_error_px - self.square_offset_px

    def output(self, u: float) -> None:
        self.drive(wz=u)


def entry_offset_m(m: RailMeasurement, reach_m: float) -> float:
    """The rail centreline's offset from the robot origin (m, +left) after the robot drives
    ``reach_m`` straight ahead (its front rail wheels then at the pipe ends): perception's
    lateral offset plus ``reach * tan(yaw)``. ``m`` must have ``lateral_offset_m`` and
    ``yaw_rad``; a negative reach counts as 0."""

    assert m.lateral_offset_m is not None and m.yaw_rad is not None
    return m.lateral_offset_m + max(reach_m, 0.0) * math.tan(m.yaw_rad)


def square_cx_offset_px(camera: Any) -> float:
    """CXerror (width / 2 - CX, px) that a robot centred on the rail and square to it sees
    through ``camera`` (:func:`gh_bt.estimation.sensitivity.cx_error_px` at offset 0): about 0
    for a camera mounted on the centreline looking straight ahead (width / 2 - ppx); a
    calibrated mount's yaw or lateral offset moves it."""

    return cx_error_px(camera, 0.0)


def square_vx_offset_px(camera: Any) -> float:
    """VXerror (width / 2 - VX, px) that a robot square to the rails sees
    (:func:`gh_bt.estimation.sensitivity.vx_error_px` at yaw 0): the vanishing point then lies
    at the image column of the robot's forward direction. About 0 for a camera looking straight
    ahead (width / 2 - ppx); ``fx tan(yaw) / cos(pitch)`` for a mount turned by ``yaw`` (a
    calibrated camera), so align_yaw squares the robot, not the camera."""

    return vx_error_px(camera, 0.0)


@register(
    "approach_edge",
    "action",
    "X-correction: drive along x on the mecanum wheels until the ground boundary is target_m ahead.",
    params=(
        Param(
            "target_m",
            "number",
            unit="m",
            min=0.0,
            exclusive_min=True,
            max=10.0,
            inherit="edge_distance_m",
            description="wanted distance from the robot origin to the aisle edge ahead",
        ),
        Param(
            "speed_m_s",
            "number",
            unit="m/s",
            min=0.0,
            exclusive_min=True,
            optional=True,
            derived="x_speed_m_s, else slow_factor x speed_x_m_s",
            description="largest speed (the thesis's 0.1 x speed_x)",
        ),
        Param(
            "tolerance_m",
            "number",
            unit="m",
            min=0.0,
            exclusive_min=True,
            inherit="x_tolerance_m",
            description="stop when |distance - target| < tolerance",
        ),
        Param(
            "expect",
            "choice",
            "none",
            choices=("none", "after_escape"),
            description="where the edge should be at the start: after_escape = under the proximity sensor (the pipe ends), then moved by the distance driven; readings farther than gate_m from that are ignored",
        ),
        Param(
            "gate_m",
            "number",
            0.25,
            unit="m",
            min=0.0,
            exclusive_min=True,
            description="largest difference between a reading and the expected edge distance",
        ),
        *_common(60.0),
    ),
    needs=("depth",),
    thesis="Fig. 2-22 step 5; Fig. 2-18",
)
class ApproachEdge(CorrectionAction):
    """X-correction (thesis step 5): drive vx until the aisle edge is ``target_m`` ahead.

    Error = boundary distance - target (m): positive means the edge is too far ahead, so the robot
    moves forward; after a rail escape it is negative and the robot backs up, as in the thesis.
    While perception says the edge is below the view (nearer than the nearest floor the camera
    sees, as right after a rail escape), it backs up at ``speed_m_s`` until it sees it. With
    ``expect: after_escape`` it knows roughly where the edge is: under the proximity sensor
    when the correction starts (the escape ended there), then moved by the distance driven
    (dead reckoned from the commands); a reading more than ``gate_m`` from that (a gap in the
    crop that looks like open floor) is ignored, and it keeps backing up while the edge should
    still be nearer than that reading.
    SUCCESS: |error| < tolerance (and low rate with the PID) for ``hold_s``.
    FAILURE: boundary lost for ``lost_timeout_s``, or ``timeout_s``.
    Terminate: zero velocity, request withdrawn.
    """

    correction = Correction.X

    unit = "m"

    def __init__(
        self,
        name: str,
        ctx: MissionContext,
        *,
        target_m: float,
        speed_m_s: float | None,
        tolerance_m: float,
        expect: str = "none",
        gate_m: float = 0.25,
        **common: Any,
    ):
        if speed_m_s is None:
            speed_m_s = ctx.params.x_speed
        self.target_m = target_m
        self.expect = expect
        self.gate_m = gate_m
        self.start_edge_m = ctx.description.proximity.mount.x
        self.driven_m = 0.0
        self.implausible = False
        self._u = 0.0
        self._u_t: float | None = None
        self.prior = False
        self._used: float | None = None
        accel = ctx.description.limits.accel_m_s2
        super().__init__(name, ctx, speed=speed_m_s, tolerance=tolerance_m, accel=accel, **common)

    def start(self) -> None:
        super().start()
        self.driven_m = 0.0
        self.implausible = False
        self._u = 0.0
        self._u_t = self.started
        # The prior holds right after a rail escape only, not on a retry (the robot has moved
        # since): each escape is used once.
        self.prior = False
        escaped = self.ctx.marks.get("rail_escaped")
        if self.expect == "after_escape" and escaped is not None and escaped != self._used:
            self.prior = True
            self._used = escaped

    def expected_edge_m(self) -> float | None:
        """Where the edge should be now (m ahead of the robot origin), None without a prior."""

        if not self.prior:
            return None
        return self.start_edge_m - self.driven_m

    def error_of(self, m: RailMeasurement) -> float | None:
        self.implausible = False
        if m.boundary_distance_m is None:
            return None
        expected = self.expected_edge_m()
        if expected is not None and abs(m.boundary_distance_m - expected) > self.gate_m:
            self.implausible = m.boundary_distance_m > expected
            return None
        return m.boundary_distance_m - self.target_m

    def search_output(self, m: RailMeasurement) -> float | None:
        # The edge below the view is nearer than the nearest floor seen (or a reading says it is
        # farther than it can be): back up at the X-correction's speed until it comes into view
        # (bounded by timeout_s).
        if EDGE_NOT_IN_VIEW in m.reason or self.implausible:
            return -self.spec.speed
        return None

    def output(self, u: float) -> None:
        now = self.now()
        if self._u_t is not None:
            self.driven_m += self._u * max(0.0, now - self._u_t)
        self._u, self._u_t = u, now
        self.drive(vx=u)
