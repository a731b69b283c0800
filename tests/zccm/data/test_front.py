"""The live view's front: the subprotocol each client offered, or why it is not served."""

from __future__ import annotations

import socket
import threading

import pytest

from zccm.data.front import Front, HandshakeError, choose, headers_of

UPGRADE = [("Upgrade", "websocket"), ("Connection", "Upgrade")]


def test_the_newer_name_is_chosen_and_the_older_accepted() -> None:
    both = [*UPGRADE, ("Sec-WebSocket-Protocol", "foxglove.websocket.v1, foxglove.sdk.v1")]
    assert choose(both) == "foxglove.sdk.v1"
    assert choose([*UPGRADE, ("sec-websocket-protocol", "foxglove.websocket.v1")]) == \
        "foxglove.websocket.v1"
    with pytest.raises(HandshakeError, match=r"offers foxglove\.sdk\.v1 or "
                                             r"foxglove\.websocket\.v1; this one offered chat"):
        choose([*UPGRADE, ("Sec-WebSocket-Protocol", "chat")])
    with pytest.raises(HandshakeError, match="open it in Foxglove"):
        choose([("Host", "x")])


def test_a_client_gets_the_upstreams_answer_under_the_name_it_offered() -> None:
    upstream = socket.create_server(("127.0.0.1", 0))
    seen: list[bytes] = []

    def serve() -> None:  # stands in for the SDK: answers 101 under its own name, then data
        connection, _ = upstream.accept()
        seen.append(connection.recv(4096))
        connection.sendall(b"HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n"
                           b"Sec-WebSocket-Accept: abc\r\n"
                           b"Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\nFRAME")
        connection.sendall(connection.recv(4096).upper())
        connection.close()

    threading.Thread(target=serve, daemon=True).start()
    front = Front("127.0.0.1", 0, upstream=upstream.getsockname()[1])
    try:
        with socket.create_connection(("127.0.0.1", front.port), timeout=5) as client:
            client.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                           b"Connection: Upgrade\r\nSec-WebSocket-Key: k\r\n"
                           b"Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n")
            answer = b""
            while b"FRAME" not in answer:
                answer += client.recv(4096)
            status, fields, rest = headers_of(answer)
            assert status == "HTTP/1.1 101 Switching Protocols" and rest == b"FRAME"
            assert ("Sec-WebSocket-Protocol", "foxglove.websocket.v1") in fields
            assert ("Sec-WebSocket-Accept", "abc") in fields  # the key's answer, untouched
            client.sendall(b"bytes")
            assert client.recv(4096) == b"BYTES"  # carried both ways
        _, asked, _ = headers_of(seen[0])
        assert ("Sec-WebSocket-Protocol", "foxglove.sdk.v1") in asked
        assert ("Sec-WebSocket-Key", "k") in asked
    finally:
        front.close()
        upstream.close()
