"""The robot of a ROS 2 graph: :class:`Ros2Robot` implements :class:`gh_bt.robot.Robot` over
the thesis's topics, as the node ``gh_bt_executive``.

It reads ``/on_rail`` (``std_msgs/Bool``), ``/front_range`` (``sensor_msgs/Range``, m),
``/camera_info`` and, while the executive wants depth frames, ``/depth_image``
(``sensor_msgs/Image``, ``16UC1`` mm or ``32FC1`` m), all on the sensor-data QoS profile; it
writes ``/velocity_command`` (``geometry_msgs/Twist``, robot frame) and ``/wheel_set``
(``std_msgs/String``, ``inner`` or ``outer``), reliable.

Time is the node's clock (:class:`NodeClock`): the wall clock, or ``/clock`` with
``--ros-args -p use_sim_time:=true``. Sensor ages come from header stamps (``std_msgs/Bool``
has none: its age is from its arrival). The depth topic is subscribed to only while the
executive asks for frames (and for :data:`DEPTH_HOLD_S` after), so a simulator renders only
then. Callbacks run in a background thread; the executive's loop runs in the main thread.

Safety: ``stop()`` publishes a zero Twist and never raises; ``close()`` publishes one more and
waits (up to 1 s) until every subscriber has it. A clock that stops (``/clock`` silent for
:data:`CLOCK_TIMEOUT_S` of wall time: the simulator died) raises :class:`ClockStalled` from the
executive's sleep, which ends the run (and stops the robot). A needed topic that goes silent
ages on the clock, and the governor zeroes the command.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections import OrderedDict
from typing import Any

from geometry_msgs.msg import Twist
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from sensor_msgs.msg import CameraInfo, Image, Range
from std_msgs.msg import Bool, String

from gh_bt.camera import CameraModel, Intrinsics
from gh_bt.description import RobotDescription
from gh_bt.errors import ImageError
from gh_bt.messages import ZERO_VELOCITY, BodyVelocity, DepthFrame, SensorSnapshot, WheelSet
from gh_bt.ros2 import Ros2Error
from gh_bt.ros2.images import depth_from_image, intrinsics_difference, intrinsics_from_camera_info
from gh_bt.ros2.session import COMMAND_QOS, SENSOR_QOS, Session, interrupts_kept, stamp_s
from gh_bt.ros2.wire import twist_msg
from gh_bt.topics import CAMERA_INFO, DEPTH_IMAGE, FRONT_RANGE, ON_RAIL, VELOCITY_COMMAND, WHEEL_SET

__all__ = [
    "CLOCK_TIMEOUT_S",
    "DEPTH_HOLD_S",
    "NODE_NAME",
    "STARTUP_TIMEOUT_S",
    "ClockStalled",
    "NodeClock",
    "Ros2Robot",
]

log = logging.getLogger(__name__)

NODE_NAME = "gh_bt_executive"
#: wall seconds without /clock moving (with use_sim_time) after which the run ends (a
#: simulator's clock waits while it renders: a long frame on a busy machine is no stop)
CLOCK_TIMEOUT_S = 5.0
#: wall seconds to wait at the start for every input topic and the clock
STARTUP_TIMEOUT_S = 15.0
#: seconds (robot clock) the depth subscription is kept after the last frame was asked for
DEPTH_HOLD_S = 2.0
_STAMPS_KEPT = 16


class ClockStalled(Ros2Error):
    """The node's clock (``/clock``) stopped moving."""


class NodeClock:
    """A :class:`gh_bt.clock.Clock` on a node's ROS clock (seconds; see the module docstring).

    ``sleep_until`` wakes at every ``/clock`` update (a jump callback) with simulated time, and
    raises :class:`ClockStalled` when it does not move for ``stall_timeout_s`` of wall time.
    """

    def __init__(self, node: Any, session: Session, stall_timeout_s: float = CLOCK_TIMEOUT_S):
        self._clock = node.get_clock()
        self._session = session
        self.stall_timeout_s = float(stall_timeout_s)
        # the wake-up: held while nobody woke the sleeper; the jump callback releases it. A
        # plain lock, not a Condition: a Ctrl-C inside a Condition's Python-level __enter__
        # could leave its lock taken, and the spinning thread's next jump waiting for it
        # forever. A lock that a Ctrl-C leaves taken is just a wake-up not yet given.
        self._moved = threading.Lock()
        self._moved.acquire()
        threshold = JumpThreshold(
            min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=True
        )
        self._jump = self._clock.create_jump_callback(threshold, post_callback=self._on_jump)

    def _on_jump(self, _jump: Any) -> None:
        with contextlib.suppress(RuntimeError):  # already released: a wake-up is pending
            self._moved.release()

    @property
    def sim_time(self) -> bool:
        """The clock follows ``/clock`` (``use_sim_time``)."""

        return bool(self._clock.ros_time_is_active)

    def now(self) -> float:
        return self._clock.now().nanoseconds * 1e-9

    def sleep_until(self, t: float) -> None:
        last, moved_at = self.now(), time.monotonic()
        while True:
            now = self.now()
            if now >= t:
                return
            if not self._session.ok:
                raise Ros2Error("the ROS 2 context was shut down")
            if now > last:
                last, moved_at = now, time.monotonic()
            if self.sim_time:
                if time.monotonic() - moved_at > self.stall_timeout_s:
                    raise ClockStalled(
                        f"the clock stopped: no /clock for {self.stall_timeout_s:g} s "
                        f"(at {now:.2f} s); is the simulator still running?"
                    )
                self._moved.acquire(timeout=0.05)  # until the clock moves (taken again)
            else:
                time.sleep(min(t - now, 0.05))

    def close(self) -> None:
        self._jump.unregister()


class Ros2Robot:
    """The robot behind a ROS 2 graph (see the module docstring).

    Args:
        session: the ROS 2 context (closed by :meth:`close`).
        description: the robot (limits, mounts); its camera gives the mount.
        startup_timeout_s: wall seconds to wait for every input (raises :class:`Ros2Error`);
            the node's parameter ``startup_timeout_s`` overrides it.
        clock_timeout_s: see :class:`NodeClock`; the parameter ``clock_timeout_s`` overrides it.
    """

    def __init__(
        self,
        session: Session,
        description: RobotDescription,
        *,
        startup_timeout_s: float = STARTUP_TIMEOUT_S,
        clock_timeout_s: float = CLOCK_TIMEOUT_S,
    ) -> None:
        self.session = session
        self.description = description
        self.node = session.node(NODE_NAME)
        startup_timeout_s = self._parameter("startup_timeout_s", startup_timeout_s)
        clock_timeout_s = self._parameter("clock_timeout_s", clock_timeout_s)
        self.clock = NodeClock(self.node, session, clock_timeout_s)
        self.wheel_set = WheelSet.OUTER
        self.camera: CameraModel = description.camera
        self._lock = threading.Lock()
        self._on_rail: tuple[bool, float] | None = None
        self._range: tuple[float | None, float] | None = None
        self._intrinsics: Intrinsics | None = None
        self._frame: DepthFrame | None = None
        self._seq = 0
        self._stamps: OrderedDict[int, Any] = OrderedDict()
        self._depth_sub: Any = None
        self._depth_until = -math.inf
        self._bad_frames = 0
        self._closed = False
        node = self.node
        self.pub_velocity = node.create_publisher(Twist, VELOCITY_COMMAND, COMMAND_QOS)
        self.pub_wheels = node.create_publisher(String, WHEEL_SET, COMMAND_QOS)
        self._subs = {
            ON_RAIL: node.create_subscription(Bool, ON_RAIL, self._on_bool, SENSOR_QOS),
            FRONT_RANGE: node.create_subscription(Range, FRONT_RANGE, self._on_range, SENSOR_QOS),
            CAMERA_INFO: node.create_subscription(
                CameraInfo, CAMERA_INFO, self._on_info, SENSOR_QOS
            ),
        }
        session.spin_in_background()
        try:
            self._wait_for_inputs(startup_timeout_s)
        except BaseException:
            self.close()
            raise

    def _parameter(self, name: str, default: float) -> float:
        """A positive number of seconds from the node's parameter ``name`` (``-p name:=S``)."""

        from rcl_interfaces.msg import ParameterDescriptor

        any_type = ParameterDescriptor(dynamic_typing=True)  # 30 and 30.0 alike
        value = self.node.declare_parameter(name, float(default), any_type).value
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not (ok and math.isfinite(value) and value > 0):
            raise Ros2Error(f"parameter {name} must be a positive number of seconds, got {value!r}")
        return float(value)

    # -- callbacks (the spinning thread) ---------------------------------------------------
    def _on_bool(self, msg: Bool) -> None:
        with self._lock:
            self._on_rail = (bool(msg.data), self.clock.now())

    def _on_range(self, msg: Range) -> None:
        r = float(msg.range)
        valid = math.isfinite(r) and msg.min_range <= r <= msg.max_range
        with self._lock:
            self._range = (r if valid else None, stamp_s(msg.header.stamp))

    def _on_info(self, msg: CameraInfo) -> None:
        try:
            intr = intrinsics_from_camera_info(
                msg.width, msg.height, msg.k, msg.d, msg.distortion_model
            )
        except ImageError as exc:
            log.warning("%s: %s", CAMERA_INFO, exc)
            return
        with self._lock:
            self._intrinsics = intr

    def _on_depth(self, msg: Image) -> None:
        try:
            depth = depth_from_image(
                msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian, msg.data
            )
        except ImageError as exc:
            self._bad_frames += 1
            if self._bad_frames == 1 or self._bad_frames % 100 == 0:
                log.warning("%s: %s (%d frames so far)", DEPTH_IMAGE, exc, self._bad_frames)
            return
        with self._lock:
            self._seq += 1
            self._stamps[self._seq] = msg.header.stamp
            while len(self._stamps) > _STAMPS_KEPT:
                self._stamps.popitem(last=False)
            self._frame = DepthFrame(depth, self.camera, stamp_s(msg.header.stamp), self._seq)

    # -- start -----------------------------------------------------------------------------
    def _missing(self) -> list[str]:
        out = []
        if self.clock.sim_time and self.clock.now() <= 0.0:
            out.append("/clock")
        for name, value in (
            (ON_RAIL, self._on_rail),
            (FRONT_RANGE, self._range),
            (CAMERA_INFO, self._intrinsics),
        ):
            if value is None:
                out.append(self._subs[name].topic_name)
        return out

    def _wait_for_inputs(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while (missing := self._missing()) and time.monotonic() < deadline:
            time.sleep(0.02)
        if missing:
            raise Ros2Error(
                f"no messages on {', '.join(missing)} after {timeout_s:g} s: is the robot's "
                "driver (or gh-bt ros2 sim) running with the same ROS_DOMAIN_ID? (rename "
                "topics with --ros-args -r FROM:=TO)"
            )
        assert self._intrinsics is not None
        diff = intrinsics_difference(self._intrinsics, self.description.camera.intrinsics)
        if diff:
            log.warning("%s differs from the robot's camera file (%s): using it", CAMERA_INFO, diff)
        self.camera = CameraModel(self._intrinsics, self.description.camera.mount, 0.001)

    # -- the Robot interface ---------------------------------------------------------------
    def read(self, depth: bool = False) -> SensorSnapshot:
        now = self.clock.now()
        if depth:
            self._depth_until = now + DEPTH_HOLD_S
            if self._depth_sub is None:
                self._depth_sub = self.node.create_subscription(
                    Image, DEPTH_IMAGE, self._on_depth, SENSOR_QOS
                )
        elif self._depth_sub is not None and now > self._depth_until:
            self._drop_depth()
        with self._lock:
            on_rail = self._on_rail
            rng = self._range
            frame = self._frame if depth else None
        return SensorSnapshot(
            stamp=now,
            depth=frame,
            on_rail=None if on_rail is None else on_rail[0],
            on_rail_stamp=-math.inf if on_rail is None else on_rail[1],
            front_range_m=None if rng is None else rng[0],
            front_range_stamp=-math.inf if rng is None else rng[1],
            wheel_set=self.wheel_set,
        )

    def header_stamp(self, frame: DepthFrame | None) -> Any:
        """The header stamp (``builtin_interfaces/Time``) a recent frame came with."""

        if frame is None:
            return None
        with self._lock:
            return self._stamps.get(frame.seq)

    def command(self, velocity: BodyVelocity) -> None:
        """Publish ``velocity`` on ``/velocity_command``; raises :class:`Ros2Error` once the
        context is gone."""

        if not self.session.ok:
            raise Ros2Error("the ROS 2 context was shut down")
        with interrupts_kept():
            self.pub_velocity.publish(twist_msg(velocity))

    def set_wheel_set(self, wheel_set: WheelSet) -> None:
        """Stop (a zero Twist), then publish the wheel set; the robot changes once at rest."""

        if wheel_set is self.wheel_set:
            return
        self.stop()
        if not self.session.ok:
            raise Ros2Error("the ROS 2 context was shut down")
        with interrupts_kept():
            self.pub_wheels.publish(String(data=wheel_set.value))
        self.wheel_set = wheel_set

    def stop(self) -> None:
        try:
            if self.session.ok:
                self.pub_velocity.publish(twist_msg(ZERO_VELOCITY))
        except Exception:  # noqa: BLE001 - stop never raises
            log.exception("publishing the zero velocity failed")

    def close(self) -> None:
        """Stop, wait until the zero velocity is delivered, and shut the node down."""

        if self._closed:
            return
        self._closed = True
        self.stop()
        try:
            if self.session.ok and not self.pub_velocity.wait_for_all_acked(Duration(seconds=1.0)):
                log.warning("the zero velocity was not acknowledged by every subscriber in 1 s")
        except Exception:  # noqa: BLE001
            log.debug("waiting for the zero velocity's delivery failed", exc_info=True)
        self.session.close()  # stops the spinning thread, then destroys the node
        with contextlib.suppress(Exception):  # the clock may be gone with the node
            self.clock.close()

    def _drop_depth(self) -> None:
        sub, self._depth_sub = self._depth_sub, None
        if sub is not None:
            node = self.node

            def destroy() -> None:
                try:
                    node.destroy_subscription(sub)
                except Exception:  # noqa: BLE001 - the node may be going down already
                    log.debug("dropping the depth subscription failed", exc_info=True)

            self.session.call_between_spins(destroy)
        with self._lock:
            self._frame = None
