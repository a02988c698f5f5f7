"""Intel RealSense D435i depth camera through pyrealsense2 (optional extra ``realsense``).

:class:`RealSenseCamera` gives :class:`gh_bt.messages.DepthFrame` objects, the same type the
simulator renders, either from a live camera (848x480 z16, the recommended D435 depth mode,
intrinsics and depth scale read from the device) or from a recording played back without a
camera (``.bag`` from the RealSense Viewer or ``rs-record``, ``.db3`` from SDK 2.59+).

:func:`record_synthetic` pushes depth images (the simulator's, or saved ones) through
``rs.software_device`` into ``rs.recorder``; the recording plays back like a camera's, which
is how the camera-free path is tested and how a perception bench gets a recording with known
content.

pyrealsense2 needs ``libusb-1.0`` at import time even for playback (Debian: ``apt-get install
libusb-1.0-0``); :func:`available` says why it cannot be imported.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType

import numpy as np

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.drivers.reader import put_keeping_newest
from gh_bt.errors import DriverError
from gh_bt.messages import DepthFrame

RECORDING_SUFFIXES = (".bag", ".db3")
#: depth frames playback keeps for read() (the newest, in real time; else playback waits)
_KEPT_FRAMES = 4


def available() -> tuple[bool, str]:
    """(True, "") when pyrealsense2 imports, else (False, the reason)."""

    try:
        import pyrealsense2  # noqa: F401
    except ImportError as exc:
        reason = str(exc)
        if "libusb" in reason:
            reason += " (install the system library: apt-get install libusb-1.0-0)"
        elif "No module named" in reason:
            reason += " (pip install 'gh-bt[realsense]')"
        return False, reason
    return True, ""


def _rs() -> ModuleType:
    ok, reason = available()
    if not ok:
        raise DriverError(f"RealSense support unavailable: {reason}")
    import pyrealsense2 as rs

    return rs


def intrinsics_from_rs(i: object) -> Intrinsics:
    """gh-bt :class:`Intrinsics` from an ``rs.intrinsics``."""

    model = str(i.model).split(".")[-1]  # type: ignore[attr-defined]
    return Intrinsics(
        int(i.width),  # type: ignore[attr-defined]
        int(i.height),  # type: ignore[attr-defined]
        float(i.fx),  # type: ignore[attr-defined]
        float(i.fy),  # type: ignore[attr-defined]
        float(i.ppx),  # type: ignore[attr-defined]
        float(i.ppy),  # type: ignore[attr-defined]
        model,
        tuple(float(c) for c in i.coeffs),  # type: ignore[attr-defined]
    )


def intrinsics_to_rs(k: Intrinsics) -> object:
    rs = _rs()
    i = rs.intrinsics()
    i.width, i.height = k.width, k.height
    i.fx, i.fy, i.ppx, i.ppy = k.fx, k.fy, k.ppx, k.ppy
    i.model = getattr(rs.distortion, k.model)
    i.coeffs = list(k.coeffs)
    return i


class RealSenseCamera:
    """A live D435i or a recording, read frame by frame as :class:`DepthFrame`.

    Args:
        serial: the camera's serial number (None: the first camera found).
        recording: a ``.bag``/``.db3`` file to play back instead of a live camera.
        width, height, fps: the live depth mode (848x480 at 30 fps by default).
        mount: where the camera sits on the robot (from the robot description).
        clock: the executive's clock (s), for frame stamps.
        real_time: playback at the recorded speed (True) or as fast as frames are read.
    """

    def __init__(
        self,
        *,
        serial: str | None = None,
        recording: str | Path | None = None,
        width: int = 848,
        height: int = 480,
        fps: int = 30,
        mount: Mount | None = None,
        clock: Callable[[], float] = time.monotonic,
        real_time: bool = True,
    ) -> None:
        rs = _rs()
        self._rs = rs
        self.clock = clock
        self.seq = 0
        self.real_time = real_time
        self.pipeline = None
        self._sensor = None
        self._closing = threading.Event()
        # frames from playback's callback thread, at most _KEPT_FRAMES: a SimpleQueue takes no
        # Python-level lock, which a Ctrl-C in read() could leave taken and the callback (and
        # with it librealsense's close) waiting forever, as a queue.Queue's could
        self._frames: queue.SimpleQueue[object] = queue.SimpleQueue()
        if recording is not None:
            device, stream, scale = self._open_recording(Path(recording))
        else:
            self.source = f"camera {serial or '(first found)'}"
            self.pipeline = rs.pipeline()
            config = rs.config()
            if serial:
                config.enable_device(serial)
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
            try:
                profile = self.pipeline.start(config)
            except RuntimeError as exc:
                raise DriverError(f"RealSense {self.source}: {exc}") from None
            device = profile.get_device()
            stream = profile.get_stream(rs.stream.depth).as_video_stream_profile()
            scale = float(device.first_depth_sensor().get_depth_scale())
        self.serial = (
            device.get_info(rs.camera_info.serial_number)
            if device.supports(rs.camera_info.serial_number)
            else ""
        )
        self.fps = stream.fps()
        self.camera = CameraModel(
            intrinsics_from_rs(stream.get_intrinsics()), mount or Mount(), round(scale, 9)
        )

    def _open_recording(self, path: Path) -> tuple[object, object, float]:
        """Play a recording through its depth sensor (the pipeline can lose the first frame)."""

        rs = self._rs
        if not path.is_file():
            raise DriverError(f"camera recording {path} not found")
        if path.suffix not in RECORDING_SUFFIXES:
            raise DriverError(f"camera recording {path}: expected a .bag or .db3 file")
        self.source = f"recording {path}"
        try:
            device = rs.context().load_device(str(path))
        except RuntimeError as exc:
            raise DriverError(f"camera recording {path}: {exc}") from None
        self._playback = device.as_playback()
        self._playback.set_real_time(self.real_time)
        for sensor in device.query_sensors():
            depth = [p for p in sensor.get_stream_profiles() if p.stream_type() == rs.stream.depth]
            if depth:
                break
        else:
            raise DriverError(f"camera recording {path} has no depth stream")
        stream = depth[0].as_video_stream_profile()
        scale = float(sensor.as_depth_sensor().get_depth_scale())
        sensor.open(depth[0])
        sensor.start(self._on_frame)
        self._sensor = sensor
        return device, stream, scale

    def _on_frame(self, frame: object) -> None:
        """Playback callback: blocks when not in real time (no frame lost), else keeps newest."""

        frame.keep()  # type: ignore[attr-defined]
        if self.real_time:
            if not self._closing.is_set():
                put_keeping_newest(self._frames, frame, _KEPT_FRAMES)
            return
        while not self._closing.is_set():
            if self._frames.qsize() < _KEPT_FRAMES:
                self._frames.put(frame)
                return
            time.sleep(0.002)  # until read() takes one

    def read(self, timeout_s: float = 1.0) -> DepthFrame | None:
        """The next depth frame, or None when none came within ``timeout_s`` (or playback ended).

        ``stamp`` is the capture time on ``clock``: for frames stamped in the host's global time
        the transport delay is subtracted; otherwise it is the arrival time.
        """

        if self.pipeline is not None:
            ok, frames = self.pipeline.try_wait_for_frames(int(timeout_s * 1000))
            depth = frames.get_depth_frame() if ok else None
        else:
            try:
                depth = self._frames.get(timeout=timeout_s).as_depth_frame()  # type: ignore[attr-defined]
            except queue.Empty:
                depth = None
        if not depth:
            return None
        now = self.clock()
        stamp = now
        if depth.get_frame_timestamp_domain() == self._rs.timestamp_domain.global_time:
            stamp = now - max(0.0, time.time() - depth.get_timestamp() / 1000.0)
        image = np.asanyarray(depth.get_data()).copy()
        self.seq += 1
        return DepthFrame(image, self.camera, stamp, depth.get_frame_number())

    def close(self) -> None:
        self._closing.set()
        if self.pipeline is not None:
            with contextlib.suppress(RuntimeError):
                self.pipeline.stop()
            self.pipeline = None
        if self._sensor is not None:
            with contextlib.suppress(RuntimeError):
                self._sensor.stop()
                self._sensor.close()
            self._sensor = None

    def __enter__(self) -> RealSenseCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def record_synthetic(
    path: str | Path,
    images: Iterable[np.ndarray],
    camera: CameraModel,
    fps: int = 30,
    serial: str = "000000000000",
) -> int:
    """Write depth images (uint16 (H, W) in ``camera.depth_scale`` units) to a recording.

    The images go through ``rs.software_device`` and ``rs.recorder`` exactly as a camera's
    frames do; SDK 2.59+ writes ``.db3`` (older SDKs ``.bag``). Returns the number of frames.
    """

    rs = _rs()
    k = camera.intrinsics
    device = rs.software_device()
    device.register_info(rs.camera_info.name, "gh-bt synthetic D435i")
    device.register_info(rs.camera_info.serial_number, serial)
    sensor = device.add_sensor("Stereo Module")
    vs = rs.video_stream()
    vs.type, vs.index, vs.uid = rs.stream.depth, 0, 0
    vs.width, vs.height, vs.fps, vs.bpp = k.width, k.height, fps, 2
    vs.fmt = rs.format.z16
    vs.intrinsics = intrinsics_to_rs(k)
    profile = sensor.add_video_stream(vs)
    sensor.add_read_only_option(rs.option.depth_units, float(camera.depth_scale))
    try:
        recorder = rs.recorder(str(path), device)
    except RuntimeError as exc:
        raise DriverError(f"cannot record to {path}: {exc}") from None
    rec_sensor = recorder.query_sensors()[0]
    queue = rs.frame_queue(4)
    rec_sensor.open(profile)
    rec_sensor.start(queue)
    n = 0
    try:
        for n, image in enumerate(images, 1):
            img = np.ascontiguousarray(image, dtype=np.uint16)
            if img.shape != (k.height, k.width):
                raise DriverError(f"frame {n}: shape {img.shape}, expected {(k.height, k.width)}")
            frame = rs.software_video_frame()
            frame.pixels = img
            frame.stride, frame.bpp = k.width * 2, 2
            frame.timestamp = (n - 1) * 1000.0 / fps
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.frame_number = n - 1
            frame.profile = profile.as_video_stream_profile()
            sensor.on_video_frame(frame)
            queue.wait_for_frame(2000)
    finally:
        rec_sensor.stop()
        rec_sensor.close()
        del rec_sensor, recorder
    return n
