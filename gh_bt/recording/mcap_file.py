"""The MCAP file sink: ROS 2 profile, ``ros2msg`` schemas, CDR messages, zstd chunks.

Written with ``mcap-ros2-support``'s writer (which encodes the message dicts to CDR) on top of
``mcap``'s; no ROS installation is needed. :meth:`McapFile.close` writes the summary and the
indexes, after which Foxglove, ``ros2 bag`` and rosbags open the file.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from gh_bt.recording.channels import CHANNEL_TYPES
from gh_bt.recording.schemas import MESSAGE_TYPES, schema_text
from gh_bt.topics import PERCEPTION_OVERLAY

__all__ = ["CHUNK_SIZE", "McapFile"]

#: bytes of messages per compressed chunk (a few depth frames)
CHUNK_SIZE = 4 * 1024 * 1024


class McapFile:
    """Writes messages to an MCAP file at ``path``.

    Args:
        path: the file (created or truncated).
        overlay: write ``/perception/overlay`` (the largest channel after the depth frames).

    Raises:
        OSError: the file cannot be created.
    """

    def __init__(self, path: str | Path, *, overlay: bool = True) -> None:
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        self.path = str(path)
        self.overlay = overlay
        self._fh = open(path, "wb")  # noqa: SIM115 (closed in close/abort)
        try:
            self._writer = Writer(self._fh, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            self._schemas = {
                t: self._writer.register_msgdef(t, schema_text(t)) for t in MESSAGE_TYPES
            }
        except BaseException:
            self._fh.close()
            raise

    @property
    def describe(self) -> str:
        return f"recording to {self.path}"

    def wants(self, topic: str) -> bool:
        """Every channel; the overlay only when asked for."""

        return self.overlay or topic != PERCEPTION_OVERLAY

    def write(self, topic: str, log_ns: int, msg: dict[str, Any]) -> None:
        """One message at ``log_ns`` (ns, robot clock)."""

        schema = self._schemas[CHANNEL_TYPES[topic]]
        self._writer.write_message(topic, schema, msg, log_time=log_ns, publish_time=log_ns)

    def close(self) -> None:
        """Write the last chunk, the summary and the indexes, and close the file."""

        try:
            self._writer.finish()
        finally:
            self._fh.close()

    def abort(self) -> None:
        """Close after a write failed (the summary too, if it still can be written)."""

        for step in (self._writer.finish, self._fh.close):
            with contextlib.suppress(Exception):  # the disk is full or gone: nothing to save
                step()
