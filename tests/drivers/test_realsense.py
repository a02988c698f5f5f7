"""RealSense without a camera: synthetic frames through rs.software_device, recorded, played back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.drivers import realsense
from gh_bt.errors import DriverError
from tests.interrupts import CtrlCAtReturn

OK, REASON = realsense.available()
pytestmark = pytest.mark.skipif(not OK, reason=f"pyrealsense2 cannot be imported: {REASON}")


def synthetic_images(n: int, h: int = 480, w: int = 848) -> list[np.ndarray]:
    rows = np.arange(h, dtype=np.uint16)[:, None]
    cols = np.arange(w, dtype=np.uint16)[None, :]
    images = []
    for i in range(n):
        img = (500 + 4 * rows + cols // 8 + 10 * i).astype(np.uint16)
        img[:5, :] = 0  # invalid pixels stay 0
        images.append(img)
    return images


@pytest.fixture
def camera_model() -> CameraModel:
    k = Intrinsics(848, 480, 426.5, 426.0, 423.25, 239.75, "brown_conrady", (0.0,) * 5)
    return CameraModel(k, Mount(0.915, 0.0, 0.50, math.radians(30.0)), 0.001)


def test_record_and_play_back_depth_frames(tmp_path, camera_model):
    path = tmp_path / "synthetic.db3"
    images = synthetic_images(6)
    assert realsense.record_synthetic(path, images, camera_model, fps=30, serial="042") == 6
    with realsense.RealSenseCamera(
        recording=path, mount=camera_model.mount, real_time=False
    ) as cam:
        assert cam.serial == "042"
        assert cam.camera.intrinsics == camera_model.intrinsics
        assert cam.camera.depth_scale == pytest.approx(0.001)
        assert cam.camera.mount == camera_model.mount
        frames = []
        while (frame := cam.read(timeout_s=1.0)) is not None:
            frames.append(frame)
    assert len(frames) == 6
    for frame, image in zip(frames, images, strict=True):
        assert frame.depth.dtype == np.uint16 and frame.depth.shape == (480, 848)
        np.testing.assert_array_equal(frame.depth, image)
        assert frame.camera is frames[0].camera
    assert [f.seq for f in frames] == list(range(6))
    assert all(b.stamp >= a.stamp for a, b in zip(frames, frames[1:], strict=False))


def _read_interrupted_at(cam: realsense.RealSenseCamera, nth: int) -> tuple[object, int]:
    """``cam.read()`` with a Ctrl-C as the ``nth`` function called in it returns: the frame
    (or "interrupted") and how many returns the read had."""

    with CtrlCAtReturn(nth) as ctrl_c:
        try:
            frame: object = cam.read(timeout_s=1.0)
        except KeyboardInterrupt:
            frame = "interrupted"
    return frame, ctrl_c.returns


def test_a_ctrl_c_anywhere_in_read_leaves_playback_going(tmp_path, camera_model):
    """Playback's callback thread and read() share no lock a Ctrl-C can leave taken (a
    queue.Queue's did: the callback, and librealsense's close after it, then waited forever):
    after a Ctrl-C at each return in read(), the next reads get the frames that follow."""

    import threading

    path = tmp_path / "synthetic.db3"
    assert realsense.record_synthetic(path, synthetic_images(24), camera_model, fps=30) == 24
    out: dict[str, int] = {}

    def play() -> None:
        with realsense.RealSenseCamera(
            recording=path, mount=camera_model.mount, real_time=False
        ) as cam:
            got = interrupted = 0
            nth = 1
            while True:
                frame, returns = _read_interrupted_at(cam, nth)
                if frame is None:
                    break
                if frame == "interrupted":
                    interrupted += 1
                    nth += 1
                else:
                    got += 1
                    if returns < nth:  # a read without a Ctrl-C: the rest are plain reads
                        nth = 10**9
        out.update(got=got, interrupted=interrupted)

    player = threading.Thread(target=play, daemon=True)
    player.start()
    player.join(60.0)
    assert not player.is_alive(), "playback hung after a Ctrl-C in read()"
    assert out["interrupted"] >= 1  # a Ctrl-C did land in read()
    # an interrupted read loses at most the frame it was taking
    assert 24 - out["interrupted"] <= out["got"] <= 24


def test_wrong_image_shape_is_refused(tmp_path, camera_model):
    with pytest.raises(DriverError, match="shape"):
        realsense.record_synthetic(
            tmp_path / "bad.db3", [np.zeros((10, 10), np.uint16)], camera_model
        )


def test_missing_recording_is_a_driver_error(tmp_path):
    with pytest.raises(DriverError, match="not found"):
        realsense.RealSenseCamera(recording=tmp_path / "none.bag")
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(DriverError, match=r"\.bag or \.db3"):
        realsense.RealSenseCamera(recording=tmp_path / "x.txt")
