"""The live view: a Foxglove WebSocket server (``foxglove-sdk``) on the recorded channels.

Every channel of :data:`~gh_bt.recording.channels.CHANNELS` is advertised with its ``ros2msg``
schema and CDR encoding, the same bytes an MCAP recording holds, so the Foxglove app shows a
live run and a recording with one layout (docs/foxglove-layout.json). A message is encoded
only while some client subscribes to its channel: with nobody watching the server costs the
run next to nothing. A client that subscribes late to ``/tf_static``, ``/camera_info`` or
``/gh_bt/tree`` is sent their last message.
"""

from __future__ import annotations

import threading
from typing import Any

from gh_bt.errors import ConfigError, GhBtError, Location
from gh_bt.recording.channels import CHANNELS
from gh_bt.recording.schemas import schema_text

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "FoxgloveServer", "parse_address"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (e.g. ``8765``, ``0.0.0.0:8765``) as (host, port); host 127.0.0.1.

    Raises:
        ConfigError: not a port number in 0..65535 (0: any free port).
    """

    host, sep, port = text.rpartition(":")
    host = host.strip("[]") if sep else DEFAULT_HOST
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not host or not 0 <= number <= 65535:
        raise ConfigError(
            f"--foxglove wants [HOST:]PORT with a port 0..65535, got {text!r}",
            Location("<command line>"),
        )
    return host, number


class _Listener:
    """Asks for the latched channels' last message when a client subscribes to one."""

    def __init__(self, server: FoxgloveServer) -> None:
        self.server = server

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.server.resend(channel.topic)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None


class FoxgloveServer:
    """A Foxglove WebSocket server carrying the recorded channels (a recorder sink).

    Args:
        host, port: where to listen (port 0: any free port; :attr:`port` says which).

    Raises:
        GhBtError: the server cannot listen there (the port is taken, the host unknown).
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
        import foxglove
        from mcap_ros2._dynamic import serialize_dynamic

        self._ctx = foxglove.Context()
        self._channels: dict[str, Any] = {}
        self._encoders: dict[str, Any] = {}
        self._latched = {c.topic for c in CHANNELS if c.latched}
        self._last: dict[str, tuple[int, dict[str, Any]]] = {}
        self._lock = threading.Lock()
        self._resend: set[str] = set()
        for spec in CHANNELS:
            text = schema_text(spec.type)
            schema = foxglove.Schema(name=spec.type, encoding="ros2msg", data=text.encode())
            self._channels[spec.topic] = foxglove.Channel(
                spec.topic, schema=schema, message_encoding="cdr", context=self._ctx
            )
            self._encoders[spec.topic] = serialize_dynamic(spec.type, text)[spec.type]
        try:
            self._server = foxglove.start_server(
                name="gh-bt",
                host=host,
                port=port,
                context=self._ctx,
                server_listener=_Listener(self),
            )
        except Exception as exc:  # the SDK raises its own error types for a bind failure
            for ch in self._channels.values():
                ch.close()
            raise GhBtError(f"--foxglove: cannot listen on {host}:{port}: {exc}") from None
        self.host = host
        self.port = int(self._server.port)

    @property
    def describe(self) -> str:
        return f"live view on ws://{self.host}:{self.port}"

    def resend(self, topic: str) -> None:
        """Send ``topic``'s last message again with the next write (a client just subscribed)."""

        if topic in self._latched:
            with self._lock:
                self._resend.add(topic)

    def wants(self, topic: str) -> bool:
        """Whether a client subscribes to ``topic`` (latched topics are always kept)."""

        return topic in self._latched or self._channels[topic].has_sinks()

    def write(self, topic: str, log_ns: int, msg: dict[str, Any]) -> None:
        """Send one message to the clients that subscribe to ``topic``."""

        if self._resend:
            with self._lock:
                again, self._resend = self._resend, set()
            for name in again:
                if name in self._last:
                    ns, last = self._last[name]
                    self._channels[name].log(self._encoders[name](last), log_time=ns)
        if topic in self._latched:
            self._last[topic] = (log_ns, msg)
        channel = self._channels[topic]
        if channel.has_sinks():
            channel.log(self._encoders[topic](msg), log_time=log_ns)

    def close(self) -> None:
        """Stop the server (clients see it go away)."""

        try:
            self._server.stop()
        finally:
            for ch in self._channels.values():
                ch.close()

    abort = close
