"""Replay: perception run again on every recorded depth frame, compared with what was recorded.

A recording holds each depth frame perception used (``/depth_image``), its intrinsics
(``/camera_info``), the camera mount (``base_link -> camera_depth_optical_frame`` on
``/tf_static``) and what perception measured then (``/diagnostics``: the ``gh_bt/perception``
status with the measurement's values, the ``gh_bt/tree`` status with the correction asked
for). :func:`replay` rebuilds the camera, measures every frame again for the same correction,
and compares: a frame differs when the rail is found in one and not the other, when the
boundary is found in one and not the other, or when the lateral offset or the boundary
distance differ by more than 0.1 mm or the yaw by more than 0.01 deg.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gh_bt import topics
from gh_bt.camera import CameraModel
from gh_bt.errors import InputError, Location
from gh_bt.recording.messages import camera_from_info, mount_from_transform, seconds

__all__ = ["LATERAL_TOL_M", "YAW_TOL_DEG", "FrameResult", "ReplaySummary", "replay"]

#: the largest differences that count as none
LATERAL_TOL_M = 1e-4
YAW_TOL_DEG = 0.01
BOUNDARY_TOL_M = 1e-4

_COMPARED = (
    ("lateral_offset_m", LATERAL_TOL_M),
    ("yaw_deg", YAW_TOL_DEG),
    ("boundary_distance_m", BOUNDARY_TOL_M),
)


@dataclass(frozen=True)
class FrameResult:
    """One frame: its stamp, the correction it was measured for, the recorded and the new
    measurement records (the keys of ``gh-bt perceive --json``), and whether they differ."""

    stamp: float
    correction: str | None
    recorded: dict[str, Any]
    replayed: dict[str, Any]
    differs: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "stamp": round(self.stamp, 6),
            "correction": self.correction,
            "recorded": self.recorded,
            "replayed": self.replayed,
            "differs": self.differs,
        }


@dataclass
class ReplaySummary:
    """The differences over all frames (``max_*`` over frames where both found the value)."""

    frames: int = 0
    differing_frames: int = 0
    rail_found_changes: int = 0
    boundary_found_changes: int = 0
    max_diff: dict[str, float] = field(default_factory=lambda: {k: 0.0 for k, _ in _COMPARED})
    unmatched_frames: int = 0  # depth frames without a recorded measurement (not compared)

    @property
    def ok(self) -> bool:
        """Nothing differs beyond 0.1 mm / 0.01 deg."""

        return self.differing_frames == 0

    def add(self, rec: dict[str, Any], new: dict[str, Any]) -> bool:
        """Count one frame's differences; True when it differs."""

        self.frames += 1
        differs = False
        if bool(rec.get("rail_found")) != bool(new.get("rail_found")):
            self.rail_found_changes += 1
            differs = True
        a, b = rec.get("boundary_distance_m"), new.get("boundary_distance_m")
        if (a is None) != (b is None):
            self.boundary_found_changes += 1
            differs = True
        for key, tol in _COMPARED:
            a, b = rec.get(key), new.get(key)
            if a is None or b is None:
                continue
            d = abs(float(a) - float(b))
            self.max_diff[key] = max(self.max_diff[key], d)
            differs = differs or d > tol
        self.differing_frames += differs
        return differs

    def to_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "differing_frames": self.differing_frames,
            "rail_found_changes": self.rail_found_changes,
            "boundary_found_changes": self.boundary_found_changes,
            "max_diff_lateral_mm": round(1e3 * self.max_diff["lateral_offset_m"], 4),
            "max_diff_yaw_deg": round(self.max_diff["yaw_deg"], 5),
            "max_diff_boundary_mm": round(1e3 * self.max_diff["boundary_distance_m"], 4),
            "unmatched_frames": self.unmatched_frames,
            "ok": self.ok,
        }


def _depth(img: Any, where: str) -> np.ndarray:
    """The pixels of a decoded ``sensor_msgs/Image`` as uint16 millimetres."""

    h, w = int(img.height), int(img.width)
    if img.encoding in ("16UC1", "mono16"):
        raw = np.frombuffer(bytes(img.data), ">u2" if img.is_bigendian else "<u2")
        return raw.reshape(h, int(img.step) // 2)[:, :w].astype(np.uint16)
    if img.encoding == "32FC1":
        raw = np.frombuffer(bytes(img.data), ">f4" if img.is_bigendian else "<f4")
        m = raw.reshape(h, int(img.step) // 4)[:, :w]
        mm = np.where(np.isfinite(m) & (m > 0), np.rint(m * 1000.0), 0)
        return np.clip(mm, 0, 65535).astype(np.uint16)
    raise InputError(f"{where}: depth image encoding {img.encoding!r} (expected 16UC1 or 32FC1)")


def _recorded(diag: Any) -> tuple[dict[str, Any], str | None] | None:
    """The recorded measurement record and correction of a decoded DiagnosticArray."""

    record: dict[str, Any] | None = None
    correction = None
    for status in diag.status:
        values = {kv.key: kv.value for kv in status.values}
        if status.name == topics.PERCEPTION_STATUS:
            record = {k: json.loads(v) for k, v in values.items()}
        elif status.name == topics.TREE_STATUS:
            correction = values.get("correction") or None
    return None if record is None else (record, correction)


def _messages(path: Path) -> Iterator[tuple[str, Any]]:
    """(topic, decoded message) of the channels replay reads, in log-time order."""

    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    wanted = [topics.TF_STATIC, topics.CAMERA_INFO, topics.DEPTH_IMAGE, topics.DIAGNOSTICS]
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, channel, _, decoded in reader.iter_decoded_messages(topics=wanted):
                yield channel.topic, decoded
    except FileNotFoundError:
        raise InputError("recording not found", Location(str(path))) from None
    except (McapError, OSError, ValueError, EOFError, KeyError) as exc:
        raise InputError(f"not a readable MCAP recording: {exc}", Location(str(path))) from None


def replay(
    path: str | Path, *, camera: CameraModel | None = None, geometry: Any = None
) -> Iterator[FrameResult | ReplaySummary]:
    """Measure every recorded depth frame again; yields a :class:`FrameResult` per frame that
    has a recorded measurement, then the :class:`ReplaySummary`.

    Args:
        path: the MCAP recording.
        camera: the camera file's model instead of the recorded intrinsics and mount.
        geometry: the site's rail (:class:`~gh_bt.geometry.RailGeometry`) for perception.

    Raises:
        InputError: the file is missing or not an MCAP recording, or it lacks what replay
            needs (depth frames, their measurements, the camera mount without ``camera``).
    """

    from gh_bt.messages import Correction, DepthFrame
    from gh_bt.perception.rail_perception import RailPerception
    from gh_bt.perception.report import measurement_record

    path = Path(path)
    where = str(path)
    summary = ReplaySummary()
    mount = None if camera is None else camera.mount
    info: Any = None
    frames: dict[int, tuple[float, np.ndarray, Any]] = {}
    diags: dict[int, tuple[dict[str, Any], str | None]] = {}
    perceptions: dict[Any, RailPerception] = {}
    seen_frames = 0

    def measure(key: int) -> FrameResult:
        stamp, depth, cam_info = frames.pop(key)
        rec, correction = diags.pop(key)
        if camera is not None:
            cam = CameraModel(camera.intrinsics, camera.mount, 0.001)  # the images are in mm
        else:
            assert mount is not None
            cam = camera_from_info(cam_info, mount)
        ident = (cam.intrinsics, cam.mount)
        if ident not in perceptions:
            perceptions[ident] = RailPerception(cam, geometry=geometry)
        if depth.shape != (cam.height, cam.width):
            raise InputError(
                f"{where}: depth frame {depth.shape[1]}x{depth.shape[0]} does not match the "
                f"camera's {cam.width}x{cam.height}"
            )
        want = None if correction is None else Correction(correction)
        t0 = time.perf_counter()
        m = perceptions[ident].measure(DepthFrame(depth, cam, stamp), want)
        new = measurement_record(m, time.perf_counter() - t0)
        return FrameResult(stamp, correction, rec, new, summary.add(rec, new))

    for topic, msg in _messages(path):
        if topic == topics.TF_STATIC and mount is None:
            for tr in msg.transforms:
                if tr.child_frame_id == topics.CAMERA_OPTICAL_FRAME:
                    mount = mount_from_transform(tr.transform)
        elif topic == topics.CAMERA_INFO:
            info = msg
        elif topic == topics.DEPTH_IMAGE:
            seen_frames += 1
            if info is None and camera is None:
                raise InputError(f"{where}: a depth frame before any /camera_info")
            key = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            frames[key] = (seconds(msg.header.stamp), _depth(msg, where), info)
        elif topic == topics.DIAGNOSTICS:
            found = _recorded(msg)
            if found is not None:
                diags[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = found
        ready = sorted(k for k in frames if k in diags)
        if ready and mount is None:
            raise InputError(
                f"{where}: no camera mount ({topics.BASE_LINK} -> {topics.CAMERA_OPTICAL_FRAME} "
                f"on {topics.TF_STATIC}); give the camera file with --camera"
            )
        for key in ready:
            yield measure(key)
    if seen_frames == 0:
        raise InputError(f"{where}: no depth frames on {topics.DEPTH_IMAGE}")
    if summary.frames == 0:
        raise InputError(
            f"{where}: no recorded measurements on {topics.DIAGNOSTICS} to compare with"
        )
    summary.unmatched_frames = len(frames)
    yield summary
