"""The bundled simulator as a ROS 2 robot: ``gh-bt ros2 sim``.

:class:`SimBridge` runs a :class:`gh_bt.sim.SimRobot` (the embedded simulator's dynamics,
sensors, events and faults) as a node ``gh_bt_sim`` paced at ``real_time_factor`` times real
time, in steps of 10 ms of simulated time. After every step it publishes:

* ``/clock`` (``rosgraph_msgs/Clock``): the simulated time, for nodes with ``use_sim_time``;
* ``/front_range`` (``sensor_msgs/Range``, m, +inf for no return) and ``/on_rail``
  (``std_msgs/Bool``) at each new sample of the LiDAR (100 Hz) and the proximity sensor (50 Hz);
* ``/camera_info`` at the camera rate, and ``/depth_image`` (``16UC1`` mm) at the camera rate
  but only while someone subscribes (rendering is what costs: the simulated clock waits for it);
* ``/ground_truth/pose`` (``geometry_msgs/PoseStamped``, frame ``world``) at 50 Hz.

It obeys ``/velocity_command`` (``geometry_msgs/Twist``, robot frame) and ``/wheel_set``
(``std_msgs/String``, ``inner`` or ``outer``) as the embedded simulator obeys
:meth:`SimRobot.command` and :meth:`SimRobot.set_wheel_set`; a wheel-set change that arrives
while the robot still rolls stops it first and is made once it is at rest (velocity commands
until then are held at zero). Its drive watchdog stops the robot when commands stop arriving.

The bridge needs both a simulated robot and rclpy, so it sits above the robot kinds and
:mod:`gh_bt.robots` (``gh-bt ros2 sim`` builds the robot there from the same options as
``gh-bt run``) rather than in either of them.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from typing import IO, Any

from geometry_msgs.msg import PoseStamped, Twist
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Range
from std_msgs.msg import Bool, String

from gh_bt.errors import GhBtError
from gh_bt.messages import WheelSet
from gh_bt.ros2.session import (
    CLOCK_QOS,
    COMMAND_QOS,
    SENSOR_QOS,
    STATUS_QOS,
    Session,
    interrupts_kept,
    stamp_msg,
)
from gh_bt.ros2.wire import camera_info_msg, image_msg, quaternion_z, range_msg, velocity_of
from gh_bt.topics import (
    BASE_LINK,
    CAMERA_INFO,
    CAMERA_OPTICAL_FRAME,
    CLOCK,
    DEPTH_IMAGE,
    FRONT_RANGE,
    GROUND_TRUTH_POSE,
    ON_RAIL,
    VELOCITY_COMMAND,
    WHEEL_SET,
    WORLD,
)

__all__ = ["NODE_NAME", "STEP_S", "SimBridge", "format_event"]

log = logging.getLogger(__name__)

NODE_NAME = "gh_bt_sim"
#: simulated time per step (s): /clock resolution and command sampling
STEP_S = 0.01
#: the TF-03's range limits (m) and beam (rad), as /front_range says them
LIDAR_LIMITS = (0.1, 180.0, math.radians(0.5))
_TRUTH_EVERY = 2  # steps between /ground_truth/pose messages (50 Hz)
_BEHIND_S = 0.25  # wall seconds behind schedule after which pacing starts afresh


def format_event(e: Any) -> str:
    """One line for a simulator event (:class:`gh_bt.sim.SimEvent`)."""

    text = f"t={e.t:8.2f} s  {e.kind:<16} rail {e.rail_index + 1}"
    if e.kind in ("rail_entry", "derailment", "rail_exit"):
        text += (
            f"  lateral {1000 * e.lateral_error_m:+.1f} mm  yaw "
            f"{math.degrees(e.yaw_error_rad):+.2f} deg"
        )
    return text


class SimBridge:
    """The simulator as a ROS 2 robot (see the module docstring).

    Args:
        session: the ROS 2 context.
        robot: the simulated robot (its ``camera_fps`` is the camera rate).
        real_time_factor: simulated seconds per wall second (> 0).
        events: where to write a line per simulator event as it happens (None: nowhere).
    """

    def __init__(
        self,
        session: Session,
        robot: Any,
        real_time_factor: float = 1.0,
        *,
        events: IO[str] | None = None,
    ) -> None:
        if not (math.isfinite(real_time_factor) and real_time_factor > 0):
            raise ValueError(f"real_time_factor must be > 0, got {real_time_factor}")
        self.session = session
        self.robot = robot
        self.rtf = float(real_time_factor)
        self.events_out = events
        node = self.node = session.node(NODE_NAME)
        self.pub_clock = node.create_publisher(Clock, CLOCK, CLOCK_QOS)
        self.pub_depth = node.create_publisher(Image, DEPTH_IMAGE, SENSOR_QOS)
        self.pub_info = node.create_publisher(CameraInfo, CAMERA_INFO, SENSOR_QOS)
        self.pub_range = node.create_publisher(Range, FRONT_RANGE, SENSOR_QOS)
        self.pub_on_rail = node.create_publisher(Bool, ON_RAIL, SENSOR_QOS)
        self.pub_truth = node.create_publisher(PoseStamped, GROUND_TRUTH_POSE, STATUS_QOS)
        node.create_subscription(Twist, VELOCITY_COMMAND, self._on_velocity, COMMAND_QOS)
        node.create_subscription(String, WHEEL_SET, self._on_wheel_set, COMMAND_QOS)
        self.pending_wheels: WheelSet | None = None
        self.refused = 0
        self.steps = 0
        self.frames = 0
        self._range_stamp = -math.inf
        self._rail_stamp = -math.inf
        self._camera_slot = -1
        self._frame_seq = -1
        self._events_seen = 0
        self._warm_up()

    def _warm_up(self) -> None:
        """Render one frame before the clock starts: the first builds the renderer, which takes
        seconds, and ``/clock`` would stand still that long in the middle of a run."""

        robot = self.robot
        robot.clock.sleep_until(robot.clock.now() + 1.0 / robot.camera_fps)
        robot.read(depth=True)

    # -- commands ------------------------------------------------------------------------
    def _on_velocity(self, msg: Twist) -> None:
        if self.pending_wheels is not None:
            self.robot.stop()  # a wheel-set change is under way: at rest until it is made
            return
        try:
            self.robot.command(velocity_of(msg))
        except GhBtError as exc:  # the robot stops itself
            self.refused += 1
            if self.refused == 1 or self.refused % 100 == 0:
                self.node.get_logger().warning(
                    f"{VELOCITY_COMMAND} refused ({self.refused}): {exc}"
                )

    def _on_wheel_set(self, msg: String) -> None:
        try:
            wanted = WheelSet(msg.data.strip().lower())
        except ValueError:
            self.node.get_logger().warning(
                f"{WHEEL_SET}: {msg.data!r} is not a wheel set (inner or outer)"
            )
            return
        self.robot.stop()
        self.pending_wheels = None if wanted is self.robot.wheel_set else wanted
        self._apply_wheels()

    def _apply_wheels(self) -> None:
        wanted = self.pending_wheels
        if wanted is None:
            return
        try:
            self.robot.set_wheel_set(wanted)
        except GhBtError:
            return  # still rolling: again after the next step
        self.pending_wheels = None

    # -- the loop ------------------------------------------------------------------------
    def run(self, keep_going: Callable[[], bool] = lambda: True) -> None:
        """Step and publish, paced at the real-time factor, until ``keep_going()`` is false,
        the context shuts down, or Ctrl-C (KeyboardInterrupt propagates)."""

        with interrupts_kept():  # a Ctrl-C that rclpy's conversions swallowed, as one
            self._run(keep_going)

    def _run(self, keep_going: Callable[[], bool]) -> None:
        clock = self.robot.clock
        t0 = clock.now()
        wall0 = time.perf_counter()
        self._publish(t0)
        while self.session.ok and keep_going():
            t_next = clock.now() + STEP_S
            due = wall0 + (t_next - t0) / self.rtf
            while True:
                remaining = due - time.perf_counter()
                if remaining <= 0.0:
                    break
                self.session.spin_once(remaining)
            if -remaining > _BEHIND_S:  # rendering or a busy machine: no sprint to catch up
                t0, wall0 = clock.now(), time.perf_counter() - STEP_S / self.rtf
            self.session.spin_once(0.0)
            clock.sleep_until(t_next)
            self.steps += 1
            self._apply_wheels()
            self._publish(t_next)

    def _publish(self, t: float) -> None:
        robot = self.robot
        self.pub_clock.publish(Clock(clock=stamp_msg(t)))
        snap = robot.read(depth=False)
        if snap.front_range_stamp != self._range_stamp and math.isfinite(snap.front_range_stamp):
            self._range_stamp = snap.front_range_stamp
            lo, hi, fov = LIDAR_LIMITS
            self.pub_range.publish(
                range_msg(
                    snap.front_range_m, stamp_msg(snap.front_range_stamp), BASE_LINK, lo, hi, fov
                )
            )
        if snap.on_rail_stamp != self._rail_stamp and snap.on_rail is not None:
            self._rail_stamp = snap.on_rail_stamp
            self.pub_on_rail.publish(Bool(data=bool(snap.on_rail)))
        slot = math.floor(t * robot.camera_fps + 1e-9) - 1
        if slot >= 0 and slot != self._camera_slot:
            self._camera_slot = slot
            stamp = stamp_msg(slot / robot.camera_fps)
            self.pub_info.publish(camera_info_msg(robot.camera, stamp, CAMERA_OPTICAL_FRAME))
            if self.pub_depth.get_subscription_count() > 0:
                frame = robot.read(depth=True).depth
                if frame is not None and frame.seq != self._frame_seq:
                    self._frame_seq = frame.seq
                    self.frames += 1
                    self.pub_depth.publish(
                        image_msg(frame.depth, stamp_msg(frame.stamp), CAMERA_OPTICAL_FRAME)
                    )
        if self.steps % _TRUTH_EVERY == 0:
            pose = robot.truth.pose
            msg = PoseStamped()
            msg.header.stamp = stamp_msg(t)
            msg.header.frame_id = WORLD
            msg.pose.position.x, msg.pose.position.y = float(pose.x), float(pose.y)
            o = msg.pose.orientation
            o.x, o.y, o.z, o.w = quaternion_z(float(pose.yaw))
            self.pub_truth.publish(msg)
        events = robot.truth.events
        if len(events) > self._events_seen:
            for e in events[self._events_seen :]:
                if self.events_out is not None:
                    self.events_out.write(format_event(e) + "\n")
                    self.events_out.flush()
            self._events_seen = len(events)

    # -- the end -------------------------------------------------------------------------
    def summary_lines(self) -> list[str]:
        """The run's events, then the counts as ``gh-bt run`` prints them (``simulator
        truth: {...}``)."""

        lines = [format_event(e) for e in self.robot.truth.events]
        t = self.robot.clock.now()
        lines.append(
            f"{t:.2f} s simulated in {self.steps} steps, {self.frames} depth frames rendered, "
            f"{self.refused} commands refused"
        )
        lines.append("simulator truth: " + json.dumps(self.robot.truth.summary()))
        return lines
