"""What the executive node publishes about its run: an observer of the tick.

:class:`ExecutiveTopics` hangs off the executive's tick (``observers=``) and publishes on the
robot's node (``gh_bt_executive``):

* for every frame the executive measures, what ``gh-bt ros2 perceive`` publishes for a frame
  (``/diagnostics`` status ``gh_bt/perception``, ``/rail_pose``, ``/ground_boundary``;
  :class:`~gh_bt.ros2.wire.MeasurementTopics`), stamped with the frame's header stamp;
* a ``gh_bt/tree`` status in ``/diagnostics``: level OK while the tree runs or has succeeded,
  WARN while the governor changes the command, ERROR once the run failed; its
  message the running behaviour and its feedback; its values ``status``, ``behaviour``,
  ``feedback``, ``rail`` (``2/4``, ``-`` before the first), ``last_event`` (the last mission
  event as JSON), ``command`` (the velocity sent) and ``governor`` (why it intervened). It is
  published at every status change, event or change of the governor's reasons, and at least
  once per second of robot time;
* the tree as text on ``/gh_bt/tree`` (``std_msgs/String``, transient-local, so a late
  subscriber gets the newest) at every status change.

To put the perception step's own time into ``latency_ms``, it wraps the executive's perception
in a timer at the start of the run (the measurements are the perception's own).
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import py_trees
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import String

from gh_bt.executive.observer import Tick, TickObserver
from gh_bt.geometry import THESIS_RAIL_GEOMETRY
from gh_bt.messages import Correction, DepthFrame, RailMeasurement
from gh_bt.ros2.session import LATCHED_QOS, stamp_msg
from gh_bt.ros2.wire import MeasurementTopics
from gh_bt.topics import TREE, TREE_STATUS

__all__ = ["STATUS_PERIOD_S", "ExecutiveTopics", "TimedPerception"]

#: the longest time (s, robot clock) between two gh_bt/tree statuses
STATUS_PERIOD_S = 1.0


class TimedPerception:
    """A perception that keeps the duration of its last ``measure`` (``last_latency_s``)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.reads_pixels = bool(getattr(inner, "reads_pixels", True))
        self.last_latency_s = 0.0

    def measure(self, frame: DepthFrame, want: Correction | None = None) -> RailMeasurement:
        t0 = time.perf_counter()
        try:
            return self.inner.measure(frame, want)
        finally:
            self.last_latency_s = time.perf_counter() - t0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class ExecutiveTopics(TickObserver):
    """Publishes the run on the robot's node (see the module docstring).

    Args:
        robot: the :class:`~gh_bt.ros2.robot.Ros2Robot` being driven.
    """

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        node = robot.node
        self.measurements = MeasurementTopics(node)
        self.tree = node.create_publisher(String, TREE, LATCHED_QOS)
        self.timer: TimedPerception | None = None
        self.pipe_height_m = THESIS_RAIL_GEOMETRY.pipe_height_m
        self.last_event: dict[str, Any] | None = None
        self._next_status = -math.inf
        self._last_reasons: tuple[str, ...] = ()

    def on_start(self, ex: Any) -> None:
        perception = ex.corrector.perception
        self.timer = perception if isinstance(perception, TimedPerception) else None
        if self.timer is None:
            self.timer = ex.corrector.perception = TimedPerception(perception)
        params = getattr(self.timer.inner, "params", None)
        geometry = getattr(params, "geometry", None)
        if geometry is not None:
            self.pipe_height_m = float(geometry.pipe_height_m)
        self._publish_tree(ex)
        self._publish_status(ex, ex.clock.now(), ())

    def on_tick(self, ex: Any, tick: Tick) -> None:
        if tick.correction is not None:
            _, m = tick.correction
            stamp = self.robot.header_stamp(tick.snapshot.depth) or stamp_msg(m.stamp)
            latency = self.timer.last_latency_s if self.timer is not None else 0.0
            self.measurements.publish(stamp, m, latency, self.pipe_height_m)
        if tick.status_changes:
            self._publish_tree(ex)
        changed = tick.reasons != self._last_reasons
        self._last_reasons = tick.reasons
        if tick.status_changes or changed or tick.t >= self._next_status:
            self._publish_status(ex, tick.t, tick.reasons)

    def on_event(self, ex: Any, event: Any) -> None:
        to_dict = getattr(event, "to_dict", None)
        self.last_event = to_dict() if callable(to_dict) else {"event": str(event)}
        self._publish_status(ex, ex.clock.now(), ())

    def on_end(self, ex: Any, summary: Any) -> None:
        self._publish_tree(ex)
        level = DiagnosticStatus.OK if summary.ok else DiagnosticStatus.ERROR
        message = f"{summary.status}: {summary.reason}"
        self._send(ex.clock.now(), level, message, self._values(ex, summary.status, ()))

    # -- helpers -----------------------------------------------------------------------------
    def _publish_tree(self, ex: Any) -> None:
        text = py_trees.display.unicode_tree(ex.root, show_status=True)
        self.tree.publish(String(data=text))

    def _values(self, ex: Any, status: str, reasons: tuple[str, ...]) -> dict[str, str]:
        tip = ex.root.tip()
        rail = (
            "-" if ex.current_rail is None else f"{ex.current_rail + 1}/{ex.mission.layout.rails}"
        )
        v = ex.last_command
        return {
            "status": status,
            "behaviour": tip.name if tip is not None else "-",
            "feedback": tip.feedback_message if tip is not None else "",
            "rail": rail,
            "last_event": json.dumps(self.last_event),
            "command": json.dumps({"vx": v.vx, "vy": v.vy, "wz": v.wz}),
            "governor": "; ".join(reasons),
        }

    def _publish_status(self, ex: Any, t: float, reasons: tuple[str, ...]) -> None:
        self._next_status = t + STATUS_PERIOD_S
        status = ex.root.status.value
        if status == "FAILURE":
            level = DiagnosticStatus.ERROR
        elif reasons:
            level = DiagnosticStatus.WARN
        else:
            level = DiagnosticStatus.OK
        values = self._values(ex, status, reasons)
        message = f"{values['behaviour']}: {values['feedback']}".strip().rstrip(":")
        self._send(t, level, message, values)

    def _send(self, t: float, level: bytes, message: str, values: dict[str, str]) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = stamp_msg(t)
        st = DiagnosticStatus(level=level, name=TREE_STATUS, message=message, hardware_id="")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.measurements.diagnostics.publish(arr)
