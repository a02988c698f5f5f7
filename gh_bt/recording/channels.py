"""The recorded channels, and the translation of ticks and events into their messages.

The tick thread captures what it must (:class:`StartItem`, :class:`TickItem`,
:class:`EventItem`: references to the tick's frozen records plus the few values that change
later); the writer thread turns them into ROS 2 messages with :class:`Translator`, so that
building messages, drawing the overlay and integrating odometry cost the tick nothing.

Every message is stamped with the robot clock: header stamps carry the time a reading was
taken (a depth frame's capture time), log times the tick that used it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gh_bt import topics
from gh_bt.camera import CameraModel
from gh_bt.executive.observer import Tick
from gh_bt.recording import messages as rm
from gh_bt.recording.tree_text import TreeShape

__all__ = [
    "CHANNELS",
    "CHANNEL_TYPES",
    "ChannelSpec",
    "EventItem",
    "Item",
    "Out",
    "StartItem",
    "TickItem",
    "Translator",
]


@dataclass(frozen=True)
class ChannelSpec:
    """One recorded channel: topic, ROS 2 message type and what it holds."""

    topic: str
    type: str
    holds: str
    latched: bool = False  # a late live viewer is sent the last message on subscribing


CHANNELS: tuple[ChannelSpec, ...] = (
    ChannelSpec(topics.DEPTH_IMAGE, "sensor_msgs/msg/Image", "every depth frame perception used (16UC1, mm)"),
    ChannelSpec(topics.CAMERA_INFO, "sensor_msgs/msg/CameraInfo", "the intrinsics of every depth frame", True),
    ChannelSpec(topics.FRONT_RANGE, "sensor_msgs/msg/Range", "each new front LiDAR reading (m; NaN: none valid)"),
    ChannelSpec(topics.ON_RAIL, "std_msgs/msg/Bool", "each new proximity reading (steel under it)"),
    ChannelSpec(topics.VELOCITY_COMMAND, "geometry_msgs/msg/Twist", "the command the tree asked for, every tick"),
    ChannelSpec(topics.GOVERNED_COMMAND, "geometry_msgs/msg/Twist", "the command sent to the wheels, every tick"),
    ChannelSpec(topics.WHEEL_SET, "std_msgs/msg/String", "each wheel-set request sent to the robot"),
    ChannelSpec(topics.RAIL_POSE, "geometry_msgs/msg/PoseStamped", "the rail measured in a frame (base_link)"),
    ChannelSpec(topics.GROUND_BOUNDARY, "geometry_msgs/msg/PointStamped", "the aisle edge measured in a frame (base_link)"),
    ChannelSpec(topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "per frame: the measurement and the tree's state"),
    ChannelSpec(topics.TF, "tf2_msgs/msg/TFMessage", "odom -> base_link every tick; world -> base_link_true in the simulator"),
    ChannelSpec(topics.TF_STATIC, "tf2_msgs/msg/TFMessage", "base_link -> camera_depth_optical_frame; world -> odom in the simulator", True),
    ChannelSpec(topics.TREE, "std_msgs/msg/String", "the tree as text at each status change", True),
    ChannelSpec(topics.TREE_EVENTS, "std_msgs/msg/String", "one JSON object per mission event"),
    ChannelSpec(topics.TREE_GOVERNOR, "std_msgs/msg/String", "one JSON object per governor intervention"),
    ChannelSpec(topics.PERCEPTION_OVERLAY, "sensor_msgs/msg/Image", "the depth frame with what perception found drawn (rgb8)"),
)  # fmt: skip
CHANNEL_TYPES: dict[str, str] = {c.topic: c.type for c in CHANNELS}

Pose = tuple[float, float, float]
#: one message to write: topic, log time (s, robot clock), message
Out = tuple[str, float, rm.Msg]


@dataclass(frozen=True, slots=True)
class StartItem:
    """The run starts: the camera (for the static transforms) and the tree's first state."""

    t: float
    camera: CameraModel
    true_pose: Pose | None
    tree: tuple[tuple[str, str], ...]


@dataclass(frozen=True, slots=True)
class TickItem:
    """One tick: the executive's record plus what changes after it.

    ``tree`` is captured on status changes only; ``running`` and ``rail`` (the running
    behaviour and the rail) and ``latency_s`` (perception's time) on ticks that measured.
    """

    tick: Tick
    true_pose: Pose | None
    tree: tuple[tuple[str, str], ...] | None = None
    running: str = ""
    rail: int | None = None
    latency_s: float | None = None


@dataclass(frozen=True, slots=True)
class EventItem:
    """A mission event, handed out after its tick (or at the end of the run)."""

    t: float
    event: Any


Item = StartItem | TickItem | EventItem


def _json(record: dict[str, Any]) -> str:
    def default(v: Any) -> Any:
        if hasattr(v, "value"):
            return v.value
        return str(v)

    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return json.dumps({k: clean(v) for k, v in record.items()}, default=default)


def _depth_mm(frame: Any) -> np.ndarray:
    """The frame's pixels in millimetres (as they are for z16 cameras, rounded otherwise)."""

    scale = frame.camera.depth_scale
    if abs(scale - 0.001) < 1e-12:
        return frame.depth
    return np.clip(np.rint(frame.depth * (scale * 1000.0)), 0, 65535).astype(np.uint16)


class Translator:
    """Turns captured items into messages (writer thread; keeps the odometry and the last event).

    Args:
        shape: the tree's shape (for ``/gh_bt/tree``).
        params: the perception's parameters (pipe height for ``/rail_pose``, the overlay), or
            None for the defaults.
        wants: whether some sink wants a topic now; nothing is built for a topic none wants
            (the live view with nobody watching costs next to nothing).
    """

    def __init__(self, shape: TreeShape, params: Any | None, wants: Callable[[str], bool]) -> None:
        from gh_bt.perception.params import PerceptionParams

        self.shape = shape
        self.params = params if params is not None else PerceptionParams()
        self.wants = wants
        self.last_event = ""
        self._odom: list[float] = [0.0, 0.0, 0.0]
        self._last: tuple[float, Any] | None = None  # (t, sent) of the previous tick
        self._range_stamp = -math.inf
        self._rail_stamp = -math.inf

    def translate(self, item: Item) -> list[Out]:
        """The messages of one captured item, in order."""

        if isinstance(item, TickItem):
            return self._tick(item)
        if isinstance(item, EventItem):
            self.last_event = str(getattr(item.event, "kind", "")) or type(item.event).__name__
            if not self.wants(topics.TREE_EVENTS):
                return []
            record = {"type": "event", **item.event.to_dict()}
            return [(topics.TREE_EVENTS, item.t, rm.string_msg(_json(record)))]
        return self._start(item)

    def _start(self, item: StartItem) -> list[Out]:
        t, mount = item.t, item.camera.mount
        static = [rm.mount_transform(mount, t, topics.BASE_LINK, topics.CAMERA_OPTICAL_FRAME)]
        if item.true_pose is not None:  # odometry starts where the robot truly stands
            x, y, yaw = item.true_pose
            static.append(
                rm.transform(topics.WORLD, topics.ODOM, t, (x, y, 0.0), rm.yaw_quaternion(yaw))
            )
        self._last = None
        return [
            (topics.TF_STATIC, t, rm.tf_message(static)),
            (topics.TREE, t, rm.string_msg(self.shape.text(item.tree))),
        ]

    def _odometry(self, t: float, sent: Any) -> rm.Msg:
        """odom -> base_link: the sent commands integrated (what the robot believes it did);
        integrated on every tick, whoever wants it."""

        o = self._odom
        if self._last is not None:
            t0, v = self._last
            dt = max(0.0, t - t0)
            c, s = math.cos(o[2]), math.sin(o[2])
            o[0] += (c * v.vx - s * v.vy) * dt
            o[1] += (s * v.vx + c * v.vy) * dt
            o[2] = math.atan2(math.sin(o[2] + v.wz * dt), math.cos(o[2] + v.wz * dt))
        self._last = (t, sent)
        return rm.transform(
            topics.ODOM, topics.BASE_LINK, t, (o[0], o[1], 0.0), rm.yaw_quaternion(o[2])
        )

    def _tick(self, item: TickItem) -> list[Out]:
        tick, w = item.tick, self.wants
        t, snap = tick.t, tick.snapshot
        out: list[Out] = []
        stamp = snap.front_range_stamp
        if math.isfinite(stamp) and stamp != self._range_stamp:
            self._range_stamp = stamp
            if w(topics.FRONT_RANGE):
                msg = rm.range_msg(snap.front_range_m, stamp, topics.BASE_LINK)
                out.append((topics.FRONT_RANGE, t, msg))
        stamp = snap.on_rail_stamp
        if math.isfinite(stamp) and stamp != self._rail_stamp and snap.on_rail is not None:
            self._rail_stamp = stamp
            if w(topics.ON_RAIL):
                out.append((topics.ON_RAIL, t, rm.bool_msg(snap.on_rail)))
        if tick.wheels is not None and w(topics.WHEEL_SET):
            out.append((topics.WHEEL_SET, t, rm.string_msg(tick.wheels.to_set.value)))
        if tick.correction is not None and snap.depth is not None:
            out += self._frame(item, snap.depth)
        if tick.requested is not None and w(topics.VELOCITY_COMMAND):
            out.append((topics.VELOCITY_COMMAND, t, rm.twist(tick.requested)))
        if w(topics.GOVERNED_COMMAND):
            out.append((topics.GOVERNED_COMMAND, t, rm.twist(tick.sent)))
        odom = self._odometry(t, tick.sent)
        if w(topics.TF):
            transforms = [odom]
            if item.true_pose is not None:
                x, y, yaw = item.true_pose
                q = rm.yaw_quaternion(yaw)
                transforms.append(
                    rm.transform(topics.WORLD, topics.BASE_LINK_TRUE, t, (x, y, 0.0), q)
                )
            out.append((topics.TF, t, rm.tf_message(transforms)))
        if item.tree is not None and w(topics.TREE):
            out.append((topics.TREE, t, rm.string_msg(self.shape.text(item.tree))))
        if tick.reasons and w(topics.TREE_GOVERNOR):
            record = {"t": round(t, 4), "type": "governor", "reasons": list(tick.reasons)}
            out.append((topics.TREE_GOVERNOR, t, rm.string_msg(_json(record))))
        return out

    def _frame(self, item: TickItem, frame: Any) -> list[Out]:
        """The messages of a measured frame: image, intrinsics, diagnostics, poses, overlay."""

        from gh_bt.perception.report import measurement_record

        assert item.tick.correction is not None
        want, m = item.tick.correction
        t, stamp, cam, w = item.tick.t, frame.stamp, frame.camera, self.wants
        optical = topics.CAMERA_OPTICAL_FRAME
        out: list[Out] = []
        if w(topics.CAMERA_INFO):
            out.append((topics.CAMERA_INFO, t, rm.camera_info(cam, stamp, optical)))
        if w(topics.DEPTH_IMAGE):
            out.append((topics.DEPTH_IMAGE, t, rm.image(_depth_mm(frame), stamp, optical)))
        if not any(w(c) for c in (topics.DIAGNOSTICS, topics.RAIL_POSE, topics.GROUND_BOUNDARY)):
            return self._overlay(out, item, frame)
        record = measurement_record(m, item.latency_s or 0.0)
        if item.latency_s is None:
            record["latency_ms"] = None
        level = rm.OK if m.rail_found else rm.WARN
        perception = rm.diagnostic_status(level, topics.PERCEPTION_STATUS, m.reason, record)
        rail = "-" if item.rail is None else str(item.rail + 1)
        state = {
            "correction": want.value,
            "running": item.running,
            "rail": rail,
            "last_event": self.last_event,
        }
        tree = rm.diagnostic_status(rm.OK, topics.TREE_STATUS, item.running, state)
        out.append((topics.DIAGNOSTICS, t, rm.diagnostic_array(stamp, [perception, tree])))
        if m.rail_found and m.lateral_offset_m is not None and m.yaw_rad is not None:
            xyz = (0.0, m.lateral_offset_m, self.params.pipe_height_m)
            out.append(
                (topics.RAIL_POSE, t, rm.pose_stamped(stamp, topics.BASE_LINK, xyz, m.yaw_rad))
            )
        if m.boundary_distance_m is not None:
            xyz = (m.boundary_distance_m, 0.0, 0.0)
            out.append((topics.GROUND_BOUNDARY, t, rm.point_stamped(stamp, topics.BASE_LINK, xyz)))
        return self._overlay(out, item, frame)

    def _overlay(self, out: list[Out], item: TickItem, frame: Any) -> list[Out]:
        """``/perception/overlay`` appended when wanted (drawn as ``gh-bt perceive`` draws)."""

        if item.tick.correction is None or not self.wants(topics.PERCEPTION_OVERLAY):
            return out
        import cv2

        from gh_bt.perception.overlay import draw_measurement

        m = item.tick.correction[1]
        bgr = draw_measurement(frame.depth, frame.camera, m, self.params)
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)  # contiguous, unlike a [..., ::-1] view
        out.append(
            (
                topics.PERCEPTION_OVERLAY,
                item.tick.t,
                rm.image(rgb, frame.stamp, topics.CAMERA_OPTICAL_FRAME),
            )
        )
        return out
