"""gh-bt's values as ROS 2 messages, and the outputs every measured frame gets.

:class:`MeasurementTopics` publishes one measurement the way both the perception node and the
executive node do, stamped with its frame's header stamp:

* ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``): one status ``gh_bt/perception``,
  level OK when the rail was found, WARN when not (ERROR for a frame that could not be read),
  ``message`` perception's reason (empty when everything was found), ``values`` the keys of ``gh-bt perceive --json``
  (:data:`gh_bt.perception.report.MEASUREMENT_KEYS`) as JSON texts (``null`` where not found);
* ``/rail_pose`` (``geometry_msgs/PoseStamped``, ``base_link``) when the rail was found:
  position (0, lateral offset, pipe-centre height), orientation the rail's yaw about z;
* ``/ground_boundary`` (``geometry_msgs/PointStamped``, ``base_link``) when the aisle edge was
  found: (boundary distance, 0, 0).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, Twist
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, Range

from gh_bt.camera import CameraModel
from gh_bt.messages import BodyVelocity, RailMeasurement
from gh_bt.perception.report import MEASUREMENT_KEYS, measurement_record
from gh_bt.ros2.images import depth_to_image_fields
from gh_bt.ros2.session import STATUS_QOS
from gh_bt.topics import BASE_LINK, DIAGNOSTICS, GROUND_BOUNDARY, PERCEPTION_STATUS, RAIL_POSE

__all__ = [
    "MeasurementTopics",
    "camera_info_msg",
    "diagnostic_values",
    "image_msg",
    "quaternion_z",
    "range_msg",
    "twist_msg",
    "velocity_of",
]

#: distortion model names written into CameraInfo (ROS's names where ROS has one)
_ROS_MODEL = {"none": "plumb_bob", "brown_conrady": "plumb_bob", "kannala_brandt4": "equidistant"}


def diagnostic_values(record: dict[str, Any]) -> list[KeyValue]:
    """The measurement record as ``KeyValue`` s: each value as JSON text (``null``, ``true``)."""

    return [KeyValue(key=k, value=json.dumps(record.get(k))) for k in MEASUREMENT_KEYS]


def quaternion_z(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` (rad) about z."""

    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


class MeasurementTopics:
    """The three outputs of a measured frame (see the module docstring) on ``node``."""

    def __init__(self, node: Node, *, hardware_id: str = "") -> None:
        self.node = node
        self.hardware_id = hardware_id
        self.diagnostics = node.create_publisher(DiagnosticArray, DIAGNOSTICS, STATUS_QOS)
        self.rail_pose = node.create_publisher(PoseStamped, RAIL_POSE, STATUS_QOS)
        self.boundary = node.create_publisher(PointStamped, GROUND_BOUNDARY, STATUS_QOS)

    def publish(
        self, stamp: Any, m: RailMeasurement, latency_s: float, pipe_height_m: float
    ) -> dict[str, Any]:
        """Publish measurement ``m`` of the frame stamped ``stamp``; returns its record."""

        record = measurement_record(m, latency_s)
        level = DiagnosticStatus.OK if m.rail_found else DiagnosticStatus.WARN
        self._status(stamp, level, m.reason, record)
        if m.rail_found and m.lateral_offset_m is not None and m.yaw_rad is not None:
            pose = PoseStamped()
            pose.header.stamp = stamp
            pose.header.frame_id = BASE_LINK
            pose.pose.position.y = float(m.lateral_offset_m)
            pose.pose.position.z = float(pipe_height_m)
            q = quaternion_z(float(m.yaw_rad))
            o = pose.pose.orientation
            o.x, o.y, o.z, o.w = q
            self.rail_pose.publish(pose)
        if m.boundary_distance_m is not None:
            pt = PointStamped()
            pt.header.stamp = stamp
            pt.header.frame_id = BASE_LINK
            pt.point.x = float(m.boundary_distance_m)
            self.boundary.publish(pt)
        return record

    def publish_unreadable(self, stamp: Any, why: str) -> None:
        """A frame that could not be measured: level ERROR, ``why`` as the message."""

        self._status(stamp, DiagnosticStatus.ERROR, why, {"rail_found": False})

    def _status(self, stamp: Any, level: bytes, message: str, record: dict[str, Any]) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = stamp
        status = DiagnosticStatus(
            level=level, name=PERCEPTION_STATUS, message=message, hardware_id=self.hardware_id
        )
        status.values = diagnostic_values(record)
        arr.status = [status]
        self.diagnostics.publish(arr)


def image_msg(depth: np.ndarray, stamp: Any, frame_id: str) -> Image:
    """A ``16UC1`` Image of a uint16 millimetre array."""

    encoding, step, data = depth_to_image_fields(depth)
    msg = Image(encoding=encoding, height=int(depth.shape[0]), width=int(depth.shape[1]))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.is_bigendian = 0
    msg.step = step
    msg.data = data
    return msg


def camera_info_msg(camera: CameraModel, stamp: Any, frame_id: str) -> CameraInfo:
    """The ``CameraInfo`` of a camera's intrinsics (K, D, P; R the identity)."""

    k = camera.intrinsics
    msg = CameraInfo(width=k.width, height=k.height)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.distortion_model = _ROS_MODEL.get(k.model, k.model)
    coeffs = list(k.coeffs[:4]) if k.model == "kannala_brandt4" else list(k.coeffs)
    msg.d = [float(c) for c in coeffs]
    msg.k = [k.fx, 0.0, k.ppx, 0.0, k.fy, k.ppy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [k.fx, 0.0, k.ppx, 0.0, 0.0, k.fy, k.ppy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def range_msg(
    range_m: float | None, stamp: Any, frame_id: str, min_m: float, max_m: float, fov_rad: float
) -> Range:
    """A ``sensor_msgs/Range`` (infrared: a laser); no valid range is +inf (REP 117)."""

    msg = Range(radiation_type=Range.INFRARED, field_of_view=float(fov_rad))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.min_range = float(min_m)
    msg.max_range = float(max_m)
    msg.range = math.inf if range_m is None else float(range_m)
    return msg


def twist_msg(v: BodyVelocity) -> Twist:
    """The ``Twist`` of a body velocity (robot frame: vx, vy, wz)."""

    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = float(v.vx), float(v.vy), float(v.wz)
    return msg


def velocity_of(msg: Twist) -> BodyVelocity:
    """The body velocity of a ``Twist`` (the components a planar robot has)."""

    return BodyVelocity(float(msg.linear.x), float(msg.linear.y), float(msg.angular.z))
