"""``gh-bt run --foxglove``: a plain WebSocket client sees the server, its channels and data."""

from __future__ import annotations

import asyncio
import json
import signal
import socket
import struct
import subprocess
import sys
import time

import pytest

from gh_bt import topics
from gh_bt.errors import ConfigError
from gh_bt.recording.channels import CHANNELS
from gh_bt.recording.live import parse_address

from .conftest import REPO, gh_bt

websockets = pytest.importorskip("websockets")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _watch(port: int, proc: subprocess.Popen[str]) -> tuple[dict, dict, list[bytes]]:
    deadline = time.monotonic() + 90
    while True:
        try:
            ws = await websockets.connect(
                f"ws://127.0.0.1:{port}",
                subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                max_size=None,
            )
            break
        except OSError:
            assert proc.poll() is None, "gh-bt ended before a client could connect"
            assert time.monotonic() < deadline, "the server did not come up"
            await asyncio.sleep(0.05)
    async with ws:
        info: dict = {}
        channels: dict[str, dict] = {}
        while not info or len(channels) < len(CHANNELS):
            msg = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if msg["op"] == "serverInfo":
                info = msg
            elif msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        governed = channels[topics.GOVERNED_COMMAND]
        request = {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": governed["id"]}]}
        await ws.send(json.dumps(request))
        data: list[bytes] = []
        while len(data) < 3:
            msg = await asyncio.wait_for(ws.recv(), 30)
            if isinstance(msg, bytes):
                data.append(msg)
    return info, channels, data


def test_a_websocket_client_sees_the_channels_and_the_commands() -> None:
    from mcap_ros2._dynamic import generate_dynamic

    port = _free_port()
    cmd = [sys.executable, "-m", "gh_bt", "run", "missions/thesis.yaml", "--json",
           "--foxglove", f"127.0.0.1:{port}"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        info, channels, data = asyncio.run(_watch(port, proc))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert info["name"] == "gh-bt"
    assert set(channels) == {c.topic for c in CHANNELS}
    for spec in CHANNELS:
        ch = channels[spec.topic]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == (
            "cdr",
            spec.type,
            "ros2msg",
        )
    governed = channels[topics.GOVERNED_COMMAND]
    decode = generate_dynamic(governed["schemaName"], governed["schema"])[governed["schemaName"]]
    stamps = []
    for frame in data:
        opcode, subscription, log_time = struct.unpack_from("<BIQ", frame)
        assert (opcode, subscription) == (1, 7)  # message data on our subscription
        twist = decode(frame[13:])
        assert twist.linear.z == 0.0 and twist.angular.x == 0.0
        stamps.append(log_time)
    assert stamps == sorted(stamps)  # robot clock, tick by tick


@pytest.mark.parametrize(
    "text, expected",
    [("8765", ("127.0.0.1", 8765)), ("0.0.0.0:9000", ("0.0.0.0", 9000)), ("[::1]:0", ("::1", 0))],
)
def test_addresses(text: str, expected: tuple[str, int]) -> None:
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["http", "host:", "70000", ":8765"])
def test_a_bad_address_is_refused(text: str) -> None:
    with pytest.raises(ConfigError, match="--foxglove wants"):
        parse_address(text)


def test_a_bad_address_exits_2_before_anything_moves() -> None:
    done = gh_bt("run", "missions/single_rail.yaml", "--foxglove", "nowhere:port")
    assert done.returncode == 2
    assert done.stderr.strip().startswith("gh-bt: error: <command line>: --foxglove wants")


def test_a_taken_port_is_a_clear_error() -> None:
    from gh_bt.errors import GhBtError
    from gh_bt.recording.live import FoxgloveServer

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(GhBtError, match=f"cannot listen on 127.0.0.1:{port}"):
            FoxgloveServer("127.0.0.1", port)
