"""``gh_bt_perception``: every frame of a published sequence answered as ``gh-bt perceive``
answers its PNG, stamped with the frame's stamp; the names remapped the ROS way."""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np
import pytest

from tests.ros2.conftest import Inbox, eventually, needs_rclpy, same_measurement

pytestmark = needs_rclpy

REALSENSE_DEPTH = "/camera/camera/depth/image_rect_raw"
REALSENSE_INFO = "/camera/camera/depth/camera_info"


def _float_image(depth: np.ndarray, stamp: Any) -> Any:
    """The same frame as a 32FC1 image in metres (NaN where invalid)."""

    from sensor_msgs.msg import Image

    z = depth.astype(np.float32) / np.float32(1000.0)
    z[depth == 0] = np.nan
    msg = Image(encoding="32FC1", height=depth.shape[0], width=depth.shape[1])
    msg.header.stamp = stamp
    msg.header.frame_id = "camera_depth_optical_frame"
    msg.step = depth.shape[1] * 4
    msg.data = z.astype("<f4").tobytes()
    return msg


def _answers(inbox: Inbox) -> dict[tuple[int, int], Any]:
    out = {}
    for arr in inbox.snapshot():
        out[(arr.header.stamp.sec, arr.header.stamp.nanosec)] = arr
    return out


def _send_until_answered(pub: Any, msg: Any, inbox: Inbox, timeout_s: float = 20.0) -> Any:
    """Publish ``msg`` (best effort) until the answer with its stamp arrives."""

    key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pub.publish(msg)
        resend = time.monotonic() + 1.5
        while time.monotonic() < resend:
            answer = _answers(inbox).get(key)
            if answer is not None:
                return answer
            time.sleep(0.01)
    pytest.fail(f"no /diagnostics answer for the frame stamped {key}")


def _values(arr: Any) -> dict[str, Any]:
    (status,) = arr.status
    assert status.name == "gh_bt/perception"
    return {kv.key: json.loads(kv.value) for kv in status.values}


def test_every_frame_is_answered_with_perceives_values(session, scene):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PointStamped, PoseStamped
    from sensor_msgs.msg import CameraInfo, Image

    from gh_bt.camera import CameraModel
    from gh_bt.perception.report import MEASUREMENT_KEYS
    from gh_bt.ros2.perception_node import PerceptionNode
    from gh_bt.ros2.session import SENSOR_QOS, STATUS_QOS, stamp_msg
    from gh_bt.ros2.wire import camera_info_msg, image_msg

    camera = CameraModel.load(scene["camera_file"])
    perception = PerceptionNode(session, camera)
    test = session.node("test_frames")
    diagnostics, poses, points = Inbox(), Inbox(), Inbox()
    test.create_subscription(DiagnosticArray, "/diagnostics", diagnostics, STATUS_QOS)
    test.create_subscription(PoseStamped, "/rail_pose", poses, STATUS_QOS)
    test.create_subscription(PointStamped, "/ground_boundary", points, STATUS_QOS)
    pub = test.create_publisher(Image, "/depth_image", SENSOR_QOS)
    info = test.create_publisher(CameraInfo, "/camera_info", SENSOR_QOS)
    session.spin_in_background()
    eventually(lambda: pub.get_subscription_count() and info.get_subscription_count(), 10, "match")

    def info_taken() -> bool:
        info.publish(camera_info_msg(camera, stamp_msg(0.0), "camera_depth_optical_frame"))
        time.sleep(0.05)
        return perception._info_key is not None

    eventually(info_taken, 10, "the camera info to be taken")
    stamps = []
    for i, depth in enumerate(scene["frames"]):
        stamp = stamp_msg(1000.0 + 0.1 * i)
        stamps.append(stamp)
        frame = "camera_depth_optical_frame"
        msg = _float_image(depth, stamp) if i == 1 else image_msg(depth, stamp, frame)
        _send_until_answered(pub, msg, diagnostics)
    answers = _answers(diagnostics)
    assert len(answers) == len(scene["frames"])
    found = 0
    for stamp, want in zip(stamps, scene["expected"], strict=True):
        arr = answers[(stamp.sec, stamp.nanosec)]
        values = _values(arr)
        assert list(values) == list(MEASUREMENT_KEYS)
        same_measurement(values, want)
        (status,) = arr.status
        level = DiagnosticStatus.OK if want["rail_found"] else DiagnosticStatus.WARN
        assert status.level == level
        found += bool(want["rail_found"])
    assert 0 < found < len(stamps)  # both kinds are in the sequence
    eventually(lambda: len(poses.snapshot()) >= found, 5, "the rail poses")
    by_stamp = {(p.header.stamp.sec, p.header.stamp.nanosec): p for p in poses.snapshot()}
    for stamp, want in zip(stamps, scene["expected"], strict=True):
        pose = by_stamp.get((stamp.sec, stamp.nanosec))
        assert (pose is not None) == want["rail_found"]
        if pose is None:
            continue
        assert pose.header.frame_id == "base_link"
        assert pose.pose.position.x == 0.0
        assert pose.pose.position.y == pytest.approx(want["lateral_offset_m"], abs=1e-5)
        assert pose.pose.position.z == pytest.approx(0.10)  # the thesis's pipe centres
        q = pose.pose.orientation
        yaw = math.degrees(2.0 * math.atan2(q.z, q.w))
        assert yaw == pytest.approx(want["yaw_deg"], abs=1e-3)
    with_edge = [w for w in scene["expected"] if w["boundary_distance_m"] is not None]
    eventually(lambda: len(points.snapshot()) >= len(with_edge), 5, "the ground boundaries")
    for p in points.snapshot():
        assert p.header.frame_id == "base_link"
        i = stamps.index(p.header.stamp)
        assert p.point.x == pytest.approx(scene["expected"][i]["boundary_distance_m"], abs=1e-4)


def test_ros2_perceive_answers_on_realsense_names_when_remapped(gh_bt, session, scene):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import CameraInfo, Image

    from gh_bt.ros2.session import SENSOR_QOS, STATUS_QOS, stamp_msg
    from gh_bt.ros2.wire import camera_info_msg, image_msg

    node = gh_bt(
        "perceive",
        "ros2",
        "perceive",
        "--camera",
        scene["camera_file"],
        "--ros-args",
        "-r",
        f"/depth_image:={REALSENSE_DEPTH}",
        "-r",
        f"/camera_info:={REALSENSE_INFO}",
        "-r",
        "/diagnostics:=/perception/diagnostics",
    )
    test = session.node("test_remap")
    answers = Inbox()
    test.create_subscription(DiagnosticArray, "/perception/diagnostics", answers, STATUS_QOS)
    pub = test.create_publisher(Image, REALSENSE_DEPTH, SENSOR_QOS)
    info = test.create_publisher(CameraInfo, REALSENSE_INFO, SENSOR_QOS)
    session.spin_in_background()
    eventually(lambda: pub.get_subscription_count() and info.get_subscription_count(), 30, "match")
    assert test.count_subscribers("/depth_image") == 0
    assert test.count_publishers("/diagnostics") == 0
    info.publish(camera_info_msg(scene["camera"], stamp_msg(0.0), "camera_depth_optical_frame"))
    stamp = stamp_msg(5.0)
    msg = image_msg(scene["frames"][0], stamp, "camera_depth_optical_frame")
    same_measurement(_values(_send_until_answered(pub, msg, answers)), scene["expected"][0])
    node.interrupt()
    assert node.wait(15) == 0, node.output()
    assert "frames answered" in node.err_path.read_text()


def test_the_site_geometry_and_the_camera_info_are_used(session, scene, tmp_path):
    from dataclasses import replace

    from sensor_msgs.msg import CameraInfo

    from gh_bt.camera import CameraModel
    from gh_bt.geometry import load_rail_geometry
    from gh_bt.ros2.perception_node import PerceptionNode
    from gh_bt.ros2.session import SENSOR_QOS, stamp_msg
    from gh_bt.ros2.wire import camera_info_msg

    site = tmp_path / "site.yaml"
    site.write_text("gauge_m: 0.60\npipe_diameter_m: 0.045\npipe_height_m: 0.12\n")
    geometry = load_rail_geometry(site)
    camera = CameraModel.load(scene["camera_file"])
    node = PerceptionNode(session, camera, geometry)
    assert node.perception.params.geometry == geometry and node.pipe_height_m == 0.12
    test = session.node("test_info")
    info = test.create_publisher(CameraInfo, "/camera_info", SENSOR_QOS)
    session.spin_in_background()
    eventually(lambda: info.get_subscription_count(), 10, "match")
    other = replace(camera.intrinsics, fx=camera.intrinsics.fx + 3.0)
    msg = camera_info_msg(replace(camera, intrinsics=other), stamp_msg(0.0), "camera")

    def taken() -> bool:
        info.publish(msg)
        time.sleep(0.05)
        return node.camera.intrinsics == other

    eventually(taken, 10, "the camera info's intrinsics")
    assert node._warned_info  # once: the camera file says otherwise
    assert node.perception.camera.intrinsics == other
    assert node.perception.params.geometry == geometry
    assert node.camera.mount == camera.mount
