"""The message layer: schemas as rosbag2 writes them, cameras and mounts there and back, the
tree's text."""

from __future__ import annotations

import math
import re
import types

import numpy as np
import py_trees
import pytest

from gh_bt.camera import CameraModel, Intrinsics, Mount
from gh_bt.errors import InputError
from gh_bt.recording import messages as rm
from gh_bt.recording.schemas import MESSAGE_TYPES, schema_text
from gh_bt.recording.tree_text import TreeShape


def _ns(d: object) -> object:
    """A dict message as the decoders give it (attributes, nested)."""

    if isinstance(d, dict):
        return types.SimpleNamespace(**{k: _ns(v) for k, v in d.items()})
    return d


@pytest.mark.parametrize("name", MESSAGE_TYPES)
def test_schemas_are_those_rosbag2_writes(name: str) -> None:
    typesys = pytest.importorskip("rosbags.typesys")
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    text, _ = store.generate_msgdef(name, ros_version=2)
    assert schema_text(name).strip() == text.strip()


@pytest.mark.parametrize("name", MESSAGE_TYPES)
def test_every_schema_encodes(name: str) -> None:
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    enc = serialize_dynamic(name, schema_text(name))[name]
    dec = generate_dynamic(name, schema_text(name))[name]
    assert dec(enc({})) is not None


@pytest.mark.parametrize(
    "model, coeffs",
    [
        ("brown_conrady", (0.1, -0.05, 0.001, 0.002, 0.01)),
        ("none", (0.0,) * 5),
        ("inverse_brown_conrady", (0.02, 0.0, 0.0, 0.0, 0.0)),
        ("kannala_brandt4", (0.1, 0.01, 0.001, 0.0001, 0.0)),
    ],
)
def test_camera_info_and_mount_give_the_camera_back(model: str, coeffs: tuple) -> None:
    mount = Mount(x=0.9, y=-0.05, z=0.48, pitch=math.radians(31), yaw=math.radians(-2), roll=0.01)
    cam = CameraModel(Intrinsics(640, 480, 380.5, 381.0, 319.2, 241.7, model, coeffs), mount)
    info = rm.camera_info(cam, 12.5, "cam")
    assert len(info["k"]) == 9 and len(info["p"]) == 12
    tr = rm.mount_transform(mount, 0.0, "base_link", "cam")
    back_mount = rm.mount_from_transform(_ns(tr["transform"]))
    for f in ("x", "y", "z", "pitch", "yaw", "roll"):
        assert getattr(back_mount, f) == pytest.approx(getattr(mount, f), abs=1e-12)
    back = rm.camera_from_info(_ns(info), back_mount)
    assert back.intrinsics == cam.intrinsics
    np.testing.assert_allclose(back.mount.rotation, mount.rotation, atol=1e-12)


def test_an_unknown_distortion_model_is_refused() -> None:
    info = _ns(rm.camera_info(CameraModel(), 0.0, "cam"))
    info.distortion_model = "fisheye_9"
    with pytest.raises(InputError, match="fisheye_9"):
        rm.camera_from_info(info, Mount())


def test_quaternions_and_times() -> None:
    for r in (np.eye(3), Mount().rotation, np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])):
        np.testing.assert_allclose(
            rm.matrix_from_quaternion(rm.quaternion_from_matrix(r)), r, atol=1e-12
        )
    q = rm.yaw_quaternion(math.pi / 2)
    assert q["z"] == pytest.approx(math.sqrt(0.5)) and q["w"] == pytest.approx(math.sqrt(0.5))
    assert rm.ros_time(1.25) == {"sec": 1, "nanosec": 250_000_000}
    assert rm.ros_time(-0.25) == {"sec": -1, "nanosec": 750_000_000}
    assert rm.seconds(rm.ros_time(-0.25)) == pytest.approx(-0.25)


def test_images_carry_their_pixels() -> None:
    depth = np.arange(12, dtype=np.uint16).reshape(3, 4)
    msg = rm.image(depth, 0.0, "cam")
    assert (msg["encoding"], msg["step"]) == ("16UC1", 8)
    assert np.array_equal(np.frombuffer(msg["data"], "<u2").reshape(3, 4), depth)
    rgb = np.zeros((2, 2, 3), np.uint8)
    assert rm.image(rgb, 0.0, "cam")["encoding"] == "rgb8"


def test_range_without_a_reading_is_nan() -> None:
    assert math.isnan(rm.range_msg(None, 0.0, "base_link")["range"])


def test_the_tree_text_is_drawn_as_py_trees_draws_it() -> None:
    root = py_trees.composites.Sequence("root", memory=True)
    sel = py_trees.composites.Selector("choose", memory=False)
    sel.add_children([py_trees.behaviours.Failure("no"), py_trees.behaviours.Success("yes")])
    par = py_trees.composites.Parallel(
        "both", policy=py_trees.common.ParallelPolicy.SuccessOnAll(), children=[]
    )
    par.add_children([py_trees.behaviours.Running("run")])
    root.add_children(
        [sel, py_trees.decorators.Inverter("not", py_trees.behaviours.Failure("f")), par]
    )
    root.tick_once()
    shape = TreeShape(root)
    ours = shape.text(shape.capture())
    theirs = re.sub(r"\x1b\[[0-9;]*m", "", py_trees.display.unicode_tree(root, show_status=True))
    assert ours.splitlines() == theirs.splitlines()
    assert "[*]" in ours and "[✓]" in ours and "[✕]" in ours
