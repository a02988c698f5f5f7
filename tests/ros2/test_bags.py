"""``gh-bt perceive --bag``: bags written by rosbags in every storage (rosbag2 SQLite and MCAP,
directories and single files, ROS 1), raw and compressedDepth images, the topic chosen as
documented, and one located error line for a bag that is missing, truncated or of the wrong
type. Needs rosbags only (no ROS 2 context)."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from gh_bt.cli import main
from tests.ros2.conftest import same_measurement

rosbags = pytest.importorskip(
    "rosbags", reason="rosbags is not installed: pip install 'gh-bt[ros2]'"
)

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

REALSENSE = "/camera/camera/depth/image_rect_raw"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
STRING = "std_msgs/msg/String"


def _image(
    ts: Any, depth: np.ndarray, t: float, encoding: str = "16UC1", ros1: bool = False
) -> Any:
    types = ts.types
    if encoding == "32FC1":
        z = depth.astype(np.float32) / np.float32(1000.0)
        z[depth == 0] = np.nan
        data, step = z.astype("<f4").tobytes(), depth.shape[1] * 4
    elif encoding == "rgb8":
        data, step = np.zeros((*depth.shape, 3), np.uint8).tobytes(), depth.shape[1] * 3
    else:
        data, step = depth.astype("<u2").tobytes(), depth.shape[1] * 2
    return types[IMAGE](
        header=_header(ts, t, ros1),
        height=depth.shape[0],
        width=depth.shape[1],
        encoding=encoding,
        is_bigendian=0,
        step=step,
        data=np.frombuffer(data, np.uint8),
    )


def _header(ts: Any, t: float, ros1: bool) -> Any:
    ns = round(t * 1e9)
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
    kw = {"seq": 0} if ros1 else {}
    return ts.types["std_msgs/msg/Header"](stamp=stamp, frame_id="camera_depth_optical_frame", **kw)


def _compressed(ts: Any, depth: np.ndarray, t: float, ros1: bool = False) -> Any:
    ok, png = cv2.imencode(".png", depth)
    assert ok
    data = struct.pack("<iff", 0, 0.0, 0.0) + png.tobytes()
    return ts.types[COMPRESSED](
        header=_header(ts, t, ros1),
        format="16UC1; compressedDepth png",
        data=np.frombuffer(data, np.uint8),
    )


def _write2(path: Path, storage: Any, topics: dict[str, list[tuple[str, Any]]]) -> None:
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=storage) as w:
        for topic, msgs in topics.items():
            conn = w.add_connection(topic, msgs[0][0], typestore=ts)
            for i, (msgtype, msg) in enumerate(msgs):
                w.write(conn, 10**9 * (i + 1), ts.serialize_cdr(msg, msgtype))


def _perceive(capsys: Any, *args: str) -> tuple[int, list[dict[str, Any]], str]:
    rc = main(["perceive", *args])
    out, err = capsys.readouterr()
    return rc, [json.loads(line) for line in out.splitlines() if line.startswith("{")], err


def _check(records: list[dict[str, Any]], scene: dict[str, Any], topic: str, n: int = 3) -> None:
    assert len(records) == n
    for i, rec in enumerate(records):
        assert rec["topic"] == topic
        assert rec["stamp"] == pytest.approx(100.0 + 0.1 * i)
        same_measurement(rec, scene["expected"][i])


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory, scene: dict[str, Any]) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bags")
    ts = get_typestore(Stores.ROS2_JAZZY)
    frames = scene["frames"][:3]
    out: dict[str, Path] = {}
    # SQLite: realsense2_camera's depth topic beside a colour image and text (chosen by itself)
    out["sqlite3"] = root / "sqlite3_bag"
    _write2(
        out["sqlite3"],
        StoragePlugin.SQLITE3,
        {
            REALSENSE: [(IMAGE, _image(ts, d, 100.0 + 0.1 * i)) for i, d in enumerate(frames)],
            "/camera/camera/color/image_raw": [(IMAGE, _image(ts, frames[0], 100.0, "rgb8"))],
            "/chatter": [(STRING, ts.types[STRING](data="hello"))],
        },
    )
    # MCAP: 32FC1 metres on the thesis's topic
    out["mcap"] = root / "mcap_bag"
    _write2(
        out["mcap"],
        StoragePlugin.MCAP,
        {
            "/depth_image": [
                (IMAGE, _image(ts, d, 100.0 + 0.1 * i, "32FC1")) for i, d in enumerate(frames)
            ]
        },
    )
    # two depth topics: no default
    out["two"] = root / "two_bag"
    _write2(
        out["two"],
        StoragePlugin.MCAP,
        {
            "/a/depth": [(IMAGE, _image(ts, frames[0], 100.0))],
            "/b/depth": [(IMAGE, _image(ts, frames[1], 100.0))],
        },
    )
    # ROS 1: compressedDepth as image_transport writes it
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    out["ros1"] = root / "depth.bag"
    topic = REALSENSE + "/compressedDepth"
    with Writer1(out["ros1"]) as w:
        conn = w.add_connection(topic, COMPRESSED, typestore=ts1)
        for i, d in enumerate(frames):
            msg = _compressed(ts1, d, 100.0 + 0.1 * i, ros1=True)
            w.write(conn, 10**9 * (i + 1), ts1.serialize_ros1(msg, COMPRESSED))
    return out


@pytest.mark.parametrize("kind", ["sqlite3", "mcap", "ros1"])
def test_every_frame_of_a_bag_is_measured_like_its_png(capsys, scene, bags, kind):
    topic = {"sqlite3": REALSENSE, "mcap": "/depth_image", "ros1": REALSENSE + "/compressedDepth"}
    rc, records, err = _perceive(
        capsys, "--bag", str(bags[kind]), "--camera", scene["camera_file"], "--json"
    )
    assert rc == 0, err
    _check(records, scene, topic[kind])


@pytest.mark.parametrize(("kind", "suffix"), [("sqlite3", ".db3"), ("mcap", ".mcap")])
def test_a_single_storage_file_is_read_too(capsys, scene, bags, kind, suffix):
    (single,) = bags[kind].glob(f"*{suffix}")
    rc, records, err = _perceive(
        capsys, "--bag", str(single), "--camera", scene["camera_file"], "--json"
    )
    assert rc == 0, err
    _check(records, scene, REALSENSE if kind == "sqlite3" else "/depth_image")


def test_the_table_names_each_frame_by_its_stamp(capsys, scene, bags):
    assert main(["perceive", "--bag", str(bags["mcap"]), "--camera", scene["camera_file"]]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("stamp_s") and lines[1].startswith("100.000000")
    assert len(lines) == 4


def _one_error(capsys: Any, args: list[str], *needles: str) -> str:
    assert main(["perceive", *args]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_bad_bags_get_one_located_line(capsys, scene, bags, tmp_path):
    cam = ["--camera", scene["camera_file"]]
    missing = str(tmp_path / "nothing.mcap")
    _one_error(capsys, ["--bag", missing, *cam], missing, "bag not found")
    (mcap,) = bags["mcap"].glob("*.mcap")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    _one_error(capsys, ["--bag", str(cut), *cam], str(cut), "truncated")
    (db3,) = bags["sqlite3"].glob("*.db3")
    cut_db = tmp_path / "cut.db3"
    cut_db.write_bytes(db3.read_bytes()[:4096])
    _one_error(capsys, ["--bag", str(cut_db), *cam], str(cut_db))
    cut_bag = tmp_path / "cut.bag"
    cut_bag.write_bytes(bags["ros1"].read_bytes()[:3000])
    _one_error(capsys, ["--bag", str(cut_bag), *cam], str(cut_bag))
    sqlite = str(bags["sqlite3"])
    _one_error(
        capsys,
        ["--bag", sqlite, "--topic", "/chatter", *cam],
        sqlite,
        "/chatter holds std_msgs/msg/String, not a depth image",
    )
    _one_error(capsys, ["--bag", sqlite, "--topic", "/nope", *cam], "/nope is not in the bag")
    _one_error(
        capsys, ["--bag", str(bags["two"]), *cam], "2 depth image topics", "/a/depth, /b/depth"
    )
    colour = "/camera/camera/color/image_raw"
    _one_error(capsys, ["--bag", sqlite, "--topic", colour, *cam], "rgb8", "not a depth encoding")
    _one_error(capsys, ["--bag", sqlite, scene["pngs"][0], *cam], "not both")


def test_two_depth_topics_are_fine_with_a_topic(capsys, scene, bags):
    rc, records, err = _perceive(
        capsys,
        "--bag",
        str(bags["two"]),
        "--topic",
        "/b/depth",
        "--camera",
        scene["camera_file"],
        "--json",
    )
    assert rc == 0, err
    assert len(records) == 1 and records[0]["topic"] == "/b/depth"
    same_measurement(records[0], scene["expected"][1])
