"""Depth frames from recorded bags, read with ``rosbags`` (no ROS installation, no rclpy).

:func:`open_depth_bag` opens a rosbag2 directory, a single ``.db3`` (SQLite) or ``.mcap`` file,
or a ROS 1 ``.bag``, picks the depth topic and yields one :class:`BagFrame` per message:
``sensor_msgs/Image`` (16UC1 mm, 32FC1 m) or ``sensor_msgs/CompressedImage`` as
image_transport's ``compressedDepth`` plugin writes it (:mod:`gh_bt.ros2.images`).

The topic is the one given, else the bag's only depth image topic (an Image whose first message
has a depth encoding, or a compressedDepth CompressedImage), else realsense2_camera's
(:data:`gh_bt.topics.REALSENSE_DEPTH_IMAGE`). More than one candidate without a topic, a bag
that is missing, truncated or unreadable, and a topic of another type are each refused with a
:class:`BagError` that names the bag (the CLI prints it on one line and exits 2).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gh_bt.errors import ImageError, InputError, Location
from gh_bt.ros2 import require_rosbags
from gh_bt.ros2.images import depth_from_compressed, depth_from_image
from gh_bt.topics import REALSENSE_DEPTH_IMAGE

__all__ = ["IMAGE_TYPES", "BagError", "BagFrame", "DepthBag", "open_depth_bag"]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
#: the message types a depth topic may have
IMAGE_TYPES = (IMAGE, COMPRESSED)
_DEPTH_ENCODINGS = ("16UC1", "32FC1", "mono16")


class BagError(InputError):
    """A bag that cannot be read, or holds no usable depth topic."""


@dataclass(frozen=True)
class BagFrame:
    """One recorded depth frame: uint16 millimetres (0 = invalid), its header stamp (s), the
    topic and the message's index on it (0-based)."""

    topic: str
    stamp: float
    depth: np.ndarray
    index: int


class DepthBag:
    """An open bag and its depth topic; iterate for the frames, ``close()`` when done (or use
    it as a context manager). Build it with :func:`open_depth_bag`."""

    def __init__(self, path: Path, reader: Any, topic: str, connections: list[Any]) -> None:
        self.path = path
        self.topic = topic
        self._reader = reader
        self._connections = connections

    def __enter__(self) -> DepthBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        with contextlib.suppress(Exception):  # closing a broken bag must not hide its error
            self._reader.close()

    def __iter__(self) -> Iterator[BagFrame]:
        where = Location(str(self.path))
        index = -1
        try:
            for conn, _, raw in self._reader.messages(connections=self._connections):
                index += 1
                msg = self._reader.deserialize(raw, conn.msgtype)
                depth = _depth(msg, conn.msgtype)
                yield BagFrame(self.topic, _stamp(msg), depth, index)
        except ImageError as exc:
            raise BagError(
                f"message {index} on {self.topic}: {exc.message}", where, hint=exc.hint
            ) from None
        except BagError:
            raise
        except Exception as exc:  # rosbags raises many kinds for damaged data
            raise BagError(
                f"cannot read message {index + 1} on {self.topic}: {_why(exc)}",
                where,
                hint="is the bag truncated?",
            ) from None


def open_depth_bag(path: str | Path, topic: str | None = None) -> DepthBag:
    """Open ``path`` and choose its depth topic (see the module docstring)."""

    require_rosbags("gh-bt perceive --bag")
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    where = Location(str(p))
    if not p.exists():
        raise BagError("bag not found", where)
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        raise BagError(
            "directory has no metadata.yaml: not a rosbag2 bag",
            where,
            hint="give the bag directory, its .db3 or .mcap file, or a ROS 1 .bag",
        )
    if p.is_file() and p.suffix not in (".bag", ".db3", ".mcap"):
        raise BagError(
            f"unknown bag file type {p.suffix!r}", where, hint="expected .db3, .mcap or .bag"
        )
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as exc:  # rosbags raises many kinds for damaged data
        raise BagError(
            f"cannot open the bag: {_why(exc)}", where, hint="is it truncated?"
        ) from None
    try:
        chosen = _choose_topic(reader, topic, where)
        conns = [c for c in reader.connections if c.topic == chosen]
        if conns[0].msgtype not in IMAGE_TYPES:
            raise BagError(
                f"topic {chosen} holds {conns[0].msgtype}, not a depth image",
                where,
                hint=f"expected {IMAGE} (16UC1, 32FC1) or {COMPRESSED} (compressedDepth)",
            )
        return DepthBag(p, reader, chosen, conns)
    except BaseException:
        DepthBag(p, reader, "", []).close()
        raise


def _choose_topic(reader: Any, topic: str | None, where: Location) -> str:
    topics = {c.topic: c.msgtype for c in reader.connections}
    listing = ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "none"
    if topic is not None:
        if topic not in topics:
            raise BagError(f"topic {topic} is not in the bag; its topics: {listing}", where)
        return topic
    found = [t for t, m in sorted(topics.items()) if m in IMAGE_TYPES and _is_depth(reader, t)]
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise BagError(
            f"the bag has {len(found)} depth image topics: {', '.join(found)}",
            where,
            hint="choose one with --topic",
        )
    if REALSENSE_DEPTH_IMAGE in topics:
        return REALSENSE_DEPTH_IMAGE
    raise BagError(
        f"no depth image topic in the bag; its topics: {listing}",
        where,
        hint="give the topic with --topic",
    )


def _is_depth(reader: Any, topic: str) -> bool:
    """Whether the first message of ``topic`` is a depth image (an unreadable one counts, so
    that its error is reported when the frames are read)."""

    conns = [c for c in reader.connections if c.topic == topic]
    try:
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype == IMAGE:
                return str(msg.encoding) in _DEPTH_ENCODINGS
            return "compressedDepth" in str(msg.format) or topic.endswith("compressedDepth")
    except Exception:  # noqa: BLE001 - the read of the frames reports it
        return True
    return False


def _depth(msg: Any, msgtype: str) -> np.ndarray:
    if msgtype == IMAGE:
        return depth_from_image(
            msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian, _bytes(msg.data)
        )
    return depth_from_compressed(msg.format, _bytes(msg.data))


def _bytes(data: Any) -> bytes:
    return data.tobytes() if isinstance(data, np.ndarray) else bytes(data)


def _stamp(msg: Any) -> float:
    s = msg.header.stamp
    return float(s.sec) + float(s.nanosec) * 1e-9


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
