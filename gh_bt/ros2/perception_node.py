"""``gh_bt_perception``: rail perception on every depth frame of a ROS 2 graph.

Subscribes to ``/depth_image`` (``sensor_msgs/Image``, ``16UC1`` mm or ``32FC1`` m) and
``/camera_info`` (``sensor_msgs/CameraInfo``), both on the sensor-data QoS profile, and answers
every depth frame with the outputs of :class:`~gh_bt.ros2.wire.MeasurementTopics`
(``/diagnostics``, ``/rail_pose``, ``/ground_boundary``), stamped with the frame's header stamp.

The intrinsics come from ``/camera_info`` (a warning, once, when they differ from the camera
file's; until the first one arrives, the camera file's); the mount comes from the camera file.
A frame that cannot be read (another encoding, another size than the camera's) is answered
with an ERROR status saying why. Every name is remappable with ``--ros-args -r from:=to``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from gh_bt.camera import CameraModel
from gh_bt.errors import ImageError
from gh_bt.geometry import RailGeometry
from gh_bt.messages import DepthFrame
from gh_bt.perception.rail_perception import RailPerception
from gh_bt.ros2.images import depth_from_image, intrinsics_difference, intrinsics_from_camera_info
from gh_bt.ros2.session import SENSOR_QOS, Session, stamp_s
from gh_bt.ros2.wire import MeasurementTopics
from gh_bt.topics import CAMERA_INFO, DEPTH_IMAGE

__all__ = ["NODE_NAME", "PerceptionNode"]

log = logging.getLogger(__name__)

NODE_NAME = "gh_bt_perception"


class PerceptionNode:
    """The perception node (see the module docstring).

    Args:
        session: the ROS 2 context to make the node in.
        camera: the camera file's model (the mount; the intrinsics until ``/camera_info``).
        geometry: the site's rail (default: perception's, the thesis's).

    Attributes:
        frames: depth frames answered so far.
    """

    def __init__(
        self, session: Session, camera: CameraModel, geometry: RailGeometry | None = None
    ) -> None:
        self.node: Node = session.node(NODE_NAME)
        self.file_camera = replace(camera, depth_scale=0.001)  # ROS depth images are mm
        self.geometry = geometry
        self.camera = self.file_camera
        self.perception = RailPerception(self.camera, geometry=geometry)
        self.pipe_height_m = self.perception.params.geometry.pipe_height_m
        self.topics = MeasurementTopics(self.node)
        self.frames = 0
        self._warned_info = False
        self._info_key: tuple[Any, ...] | None = None
        info = self.node.create_subscription(CameraInfo, CAMERA_INFO, self._on_info, SENSOR_QOS)
        depth = self.node.create_subscription(Image, DEPTH_IMAGE, self._on_depth, SENSOR_QOS)
        #: the topics subscribed to, after remapping
        self.info_topic: str = info.topic_name
        self.depth_topic: str = depth.topic_name

    def _on_info(self, msg: CameraInfo) -> None:
        key = (msg.width, msg.height, tuple(msg.k), tuple(msg.d), msg.distortion_model)
        if key == self._info_key:
            return
        self._info_key = key
        try:
            intr = intrinsics_from_camera_info(
                msg.width, msg.height, msg.k, msg.d, msg.distortion_model
            )
        except ImageError as exc:
            log.warning("%s: %s; keeping the camera file's intrinsics", CAMERA_INFO, exc)
            return
        diff = intrinsics_difference(intr, self.file_camera.intrinsics)
        if diff and not self._warned_info:
            self._warned_info = True
            self.node.get_logger().warning(
                f"{CAMERA_INFO} differs from the camera file ({diff}): using {CAMERA_INFO}"
            )
        if intr != self.camera.intrinsics:
            camera = CameraModel(intr, self.file_camera.mount, 0.001)
            self.perception = RailPerception(camera, geometry=self.geometry)
            self.camera = camera

    def _on_depth(self, msg: Image) -> None:
        stamp = msg.header.stamp
        self.frames += 1
        try:
            depth = depth_from_image(
                msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian, msg.data
            )
            cam = self.camera
            if depth.shape != (cam.height, cam.width):
                raise ImageError(
                    f"image is {depth.shape[1]}x{depth.shape[0]}, the camera is "
                    f"{cam.width}x{cam.height}"
                )
        except ImageError as exc:
            self.topics.publish_unreadable(stamp, f"{DEPTH_IMAGE}: {exc}")
            return
        frame = DepthFrame(depth, self.camera, stamp_s(stamp), self.frames)
        t0 = time.perf_counter()
        m = self.perception.measure(frame)
        self.topics.publish(stamp, m, time.perf_counter() - t0, self.pipe_height_m)
