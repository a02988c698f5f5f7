"""A CAN bus that two processes share: a small socketcand-protocol server on 127.0.0.1.

python-can's ``virtual`` buses live in one process, and this machine has neither socketcan
(``vcan``) nor a multicast route limited to loopback, so a test that kills the gh-bt process
needs another shared medium. python-can has a client for `socketcand
<https://github.com/linux-can/socketcand>`_ (``interface="socketcand"``); this bridge speaks the
part of its text protocol that client uses, and forwards every frame a client sends to every
other client, like a bus:

* on connect the server says ``< hi >``; the client sends ``< open CHANNEL >`` and
  ``< rawmode >``, each answered ``< ok >``;
* a client sends ``< send ID DLC B0 B1 ... >`` (hex); the others receive
  ``< frame ID SECONDS.USEC DATAHEX >`` (a 3-digit id is standard, 8 digits extended).

It listens on 127.0.0.1 only, on a free port (``bridge.port``). A client that disconnects (or
whose process is killed) simply leaves the bus.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time

__all__ = ["CanBridge"]


class _Client:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.raw = False
        self.lock = threading.Lock()

    def send(self, text: str) -> None:
        with self.lock:
            self.sock.sendall(text.encode("ascii"))


class CanBridge:
    """A socketcand-protocol CAN bus server on 127.0.0.1 (see the module docstring)."""

    def __init__(self) -> None:
        self._server = socket.create_server(("127.0.0.1", 0))
        self.port: int = self._server.getsockname()[1]
        self._clients: list[_Client] = []
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self.frames = 0
        self._accept = threading.Thread(target=self._accept_loop, name="can-bridge", daemon=True)
        self._accept.start()

    def _accept_loop(self) -> None:
        while not self._closed.is_set():
            try:
                sock, _ = self._server.accept()
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock)
            threading.Thread(target=self._serve, args=(client,), daemon=True).start()

    def _serve(self, client: _Client) -> None:
        buffer = ""
        try:
            client.send("< hi >")
            while not self._closed.is_set():
                data = client.sock.recv(4096)
                if not data:
                    break
                buffer += data.decode("ascii")
                while ">" in buffer:
                    message, buffer = buffer.split(">", 1)
                    self._handle(client, message.strip().lstrip("<").split())
        except OSError:
            pass
        finally:
            with self._lock:
                if client in self._clients:
                    self._clients.remove(client)
            client.sock.close()

    def _handle(self, client: _Client, words: list[str]) -> None:
        if not words:
            return
        if words[0] == "open":
            client.send("< ok >")
        elif words[0] == "rawmode":
            client.send("< ok >")
            client.raw = True
            with self._lock:
                self._clients.append(client)
        elif words[0] == "send" and client.raw:
            can_id, dlc = int(words[1], 16), int(words[2], 16)
            data = bytes(int(b, 16) for b in words[3 : 3 + dlc])
            width = 8 if len(words[1]) > 3 else 3
            stamp = time.time()
            frame = f"< frame {can_id:0{width}X} {stamp:.6f} {data.hex().upper()} >"
            self.frames += 1
            with self._lock:
                others = [c for c in self._clients if c is not client]
            for other in others:
                with contextlib.suppress(OSError):
                    other.send(frame)

    def close(self) -> None:
        self._closed.set()
        self._server.close()
        with self._lock:
            clients, self._clients = self._clients, []
        for c in clients:
            with contextlib.suppress(OSError):
                c.sock.shutdown(socket.SHUT_RDWR)
            c.sock.close()
