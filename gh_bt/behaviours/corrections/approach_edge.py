"""``approach_edge``, the thesis's X-correction: drive along x until the aisle edge (the
ground boundary) is ``target_m`` ahead, backing up while it is below the view."""

from __future__ import annotations

from typing import Any

from gh_bt.behaviours.base import MissionContext
from gh_bt.behaviours.corrections.base import CorrectionAction, common_params
from gh_bt.behaviours.events import AlignedX
from gh_bt.behaviours.schema import Param, metres, register
from gh_bt.messages import Correction, RailMeasurement

__all__ = ["ApproachEdge"]


@register(
    "approach_edge",
    "action",
    "X-correction: drive along x on the mecanum wheels until the ground boundary is target_m ahead.",
    params=(
        metres(
            "target_m",
            None,
            "wanted distance from the robot origin to the aisle edge ahead",
            max=10.0,
            inherit="edge_distance_m",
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
        metres(
            "tolerance_m",
            None,
            "stop when |distance - target| < tolerance",
            inherit="x_tolerance_m",
        ),
        Param(
            "expect",
            "choice",
            "none",
            choices=("none", "after_escape"),
            description="where the edge should be at the start: after_escape = under the proximity sensor (the pipe ends), then moved by the distance driven; readings farther than gate_m from that are ignored",
        ),
        metres(
            "gate_m", 0.25, "largest difference between a reading and the expected edge distance"
        ),
        *common_params(60.0),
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
    aligned = AlignedX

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
        escaped = self.ctx.marks.rail_escaped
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
        if m.edge_not_in_view or self.implausible:
            return -self.spec.speed
        return None

    def output(self, u: float) -> None:
        now = self.now()
        if self._u_t is not None:
            self.driven_m += self._u * max(0.0, now - self._u_t)
        self._u, self._u_t = u, now
        self.drive(vx=u)
