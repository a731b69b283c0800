"""The live view's public port: one port for every Foxglove-protocol client, old or new.

foxglove-sdk serves its WebSocket protocol under the subprotocol ``foxglove.sdk.v1`` only,
and answers HTTP 400 to a client that offers the protocol's older name,
``foxglove.websocket.v1`` (Lichtblick, older Foxglove Studio builds, foxglove_bridge's
clients). The messages are the same, so the front takes each connection's opening
handshake, picks the subprotocol the client offered (the new name first), opens the
connection to the SDK's server on loopback under the new name, hands the client the SDK's
answer under the name it chose, and from then on carries the bytes both ways untouched. A
request that is not a WebSocket upgrade, or that offers neither name, gets an answer
saying what to do instead of a bare 400.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import threading

log = logging.getLogger("zccm.view")

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")  # the first is the SDK's
HEAD_LIMIT = 16384  # bytes of an opening handshake
HANDSHAKE_TIMEOUT = 10.0  # s a client has to send its handshake
CHUNK = 65536


class HandshakeError(Exception):
    """A request the front answers itself: its status line and text."""

    def __init__(self, status: str, text: str) -> None:
        super().__init__(text)
        self.status = status


def read_head(connection: socket.socket) -> bytes:
    """The request or response head, through its blank line (what follows stays unread
    only if the peer sent nothing more before the answer, as handshakes do)."""
    head = b""
    while b"\r\n\r\n" not in head:
        if len(head) > HEAD_LIMIT:
            raise HandshakeError("431 Request Header Fields Too Large",
                                 f"the handshake is over {HEAD_LIMIT} bytes")
        chunk = connection.recv(4096)
        if not chunk:
            raise HandshakeError("400 Bad Request", "the connection closed in its handshake")
        head += chunk
    return head


def headers_of(head: bytes) -> tuple[str, list[tuple[str, str]], bytes]:
    """(start line, header fields in order, bytes after the head)."""
    text, _, rest = head.partition(b"\r\n\r\n")
    lines = text.decode("latin-1").split("\r\n")
    fields = []
    for line in lines[1:]:
        name, _, value = line.partition(":")
        fields.append((name.strip(), value.strip()))
    return lines[0], fields, rest


def offered(fields: list[tuple[str, str]]) -> list[str]:
    return [p.strip() for name, value in fields if name.lower() == "sec-websocket-protocol"
            for p in value.split(",") if p.strip()]


def choose(fields: list[tuple[str, str]]) -> str:
    """The subprotocol to answer with, or why the request is not one the view serves."""
    upgrade = {value.lower() for name, value in fields if name.lower() == "upgrade"}
    if "websocket" not in upgrade:
        raise HandshakeError("426 Upgrade Required",
                             "this is the zccm live view, a Foxglove WebSocket server: open "
                             "it in Foxglove (Open connection > Foxglove WebSocket, this "
                             "address as ws://...)")
    wanted = offered(fields)
    for name in SUBPROTOCOLS:
        if name in wanted:
            return name
    raise HandshakeError("400 Bad Request",
                         f"a Foxglove WebSocket client offers {' or '.join(SUBPROTOCOLS)}; "
                         f"this one offered {', '.join(wanted) or 'no subprotocol'}")


def rewritten(start: str, fields: list[tuple[str, str]], subprotocol: str) -> bytes:
    """The head again, with one Sec-WebSocket-Protocol field naming ``subprotocol``."""
    kept = [(n, v) for n, v in fields if n.lower() != "sec-websocket-protocol"]
    lines = [start, *(f"{n}: {v}" for n, v in kept), f"Sec-WebSocket-Protocol: {subprotocol}"]
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1")


def refusal(error: HandshakeError) -> bytes:
    body = (str(error) + "\n").encode()
    return (f"HTTP/1.1 {error.status}\r\nContent-Type: text/plain; charset=utf-8\r\n"
            f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n").encode() + body


class Front:
    """Listens on ``host``:``port`` and carries each client to the SDK's server on
    loopback ``upstream``, under the subprotocol that client offered."""

    def __init__(self, host: str, port: int, upstream: int) -> None:
        self.upstream = upstream
        self.listener = socket.create_server((host, port))
        self.port = int(self.listener.getsockname()[1])
        self.stopped = threading.Event()
        self.connections: set[socket.socket] = set()
        self.lock = threading.Lock()
        self.accepting = threading.Thread(target=self._accept, daemon=True,
                                          name="zccm-view-front")
        self.accepting.start()

    def _accept(self) -> None:
        while not self.stopped.is_set():
            try:
                client, _ = self.listener.accept()
            except OSError:
                return  # closed
            threading.Thread(target=self._serve, args=(client,), daemon=True,
                             name="zccm-view-client").start()

    def _serve(self, client: socket.socket) -> None:
        upstream: socket.socket | None = None
        try:
            client.settimeout(HANDSHAKE_TIMEOUT)
            start, fields, early = headers_of(read_head(client))
            subprotocol = choose(fields)
            upstream = socket.create_connection(("127.0.0.1", self.upstream), timeout=10)
            upstream.sendall(rewritten(start, fields, SUBPROTOCOLS[0]) + early)
            status, answer, after = headers_of(read_head(upstream))
            if " 101 " in f"{status} ":
                client.sendall(rewritten(status, answer, subprotocol) + after)
            else:  # the SDK's own refusal, as it gave it
                client.sendall(rewritten(status, answer, SUBPROTOCOLS[0]) + after)
        except HandshakeError as error:
            with contextlib.suppress(OSError):
                client.sendall(refusal(error))
            _close(client, upstream)
            return
        except OSError as exc:
            log.debug("view: a client's handshake failed: %s", exc)
            _close(client, upstream)
            return
        client.settimeout(None)
        upstream.settimeout(None)
        with self.lock:
            self.connections |= {client, upstream}
        threading.Thread(target=self._carry, args=(upstream, client), daemon=True,
                         name="zccm-view-down").start()
        self._carry(client, upstream)

    def _carry(self, source: socket.socket, target: socket.socket) -> None:
        """Bytes from ``source`` to ``target`` until either side closes; then both go."""
        try:
            while chunk := source.recv(CHUNK):
                target.sendall(chunk)
        except OSError:
            pass
        with self.lock:
            self.connections -= {source, target}
        _close(source, target)

    def close(self) -> None:
        self.stopped.set()
        self.listener.close()
        with self.lock:
            open_ones = list(self.connections)
            self.connections.clear()
        _close(*open_ones)


def _close(*sockets: socket.socket | None) -> None:
    for each in sockets:
        if each is None:
            continue
        with contextlib.suppress(OSError):
            each.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            each.close()
