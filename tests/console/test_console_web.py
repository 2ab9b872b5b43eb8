"""The console's web server alone: frames out, page events in, slow pages resynced."""

from __future__ import annotations

import socket
from contextlib import ExitStack

import pytest
from websockets.sync.client import connect

from services.console.web import Joined, Left, Said, WebServer
from tests.conftest import wait_until

pytestmark = pytest.mark.slow


def events_until(server: WebServer, predicate, timeout_s: float = 10.0) -> list:
    seen: list = []

    def matched() -> bool:
        seen.extend(server.events())
        return predicate(seen)

    wait_until(
        "the page events to match",
        matched,
        timeout_s,
        poll_s=0.02,
        details=lambda: f"got {seen}",
    )
    return seen


def test_pages_join_speak_and_leave_in_order():
    with WebServer("127.0.0.1", 0) as server, ExitStack() as stack:
        ws = stack.enter_context(connect(f"ws://127.0.0.1:{server.port}/ws"))
        ws.send('{"op": "stop"}')
        server.send("to everyone")
        assert ws.recv(timeout=5) == "to everyone"
        stack.close()
        seen = events_until(server, lambda e: any(isinstance(x, Left) for x in e))
    (cid,) = {e.client for e in seen}
    assert seen == [Joined(cid), Said(cid, '{"op": "stop"}'), Left(cid)]


def test_a_frame_for_one_page_reaches_only_that_page():
    with WebServer("127.0.0.1", 0) as server, ExitStack() as stack:
        url = f"ws://127.0.0.1:{server.port}/ws"
        first = stack.enter_context(connect(url))
        second = stack.enter_context(connect(url))
        joined = events_until(server, lambda e: len(e) == 2)
        server.send("only you", client=joined[1].client)
        server.send("both")
        assert second.recv(timeout=5) == "only you"
        assert first.recv(timeout=5) == "both"


def test_a_page_that_does_not_read_is_flushed_and_announced_again():
    with WebServer("127.0.0.1", 0, client_queue=8) as server, ExitStack() as stack:
        stack.enter_context(connect(f"ws://127.0.0.1:{server.port}/ws"))
        (joined,) = events_until(server, lambda e: len(e) == 1)
        frame = bytes(1 << 20)
        for _ in range(64):  # far more than the socket buffers hold
            server.send(frame)
        seen = events_until(server, lambda e: Joined(joined.client) in e)
        assert Joined(joined.client) in seen


def test_a_port_in_use_says_so():
    with WebServer("127.0.0.1", 0) as first:
        with pytest.raises(ConnectionError, match="Is the port free"):
            with WebServer("127.0.0.1", first.port):
                pass


def _raw_request(port: int, path: str, host: str, origin: str | None = None) -> str:
    """The status line the server answers a request naming ``host`` with:
    what a browser sends for a page whose name resolves to 127.0.0.1."""
    lines = [f"GET {path} HTTP/1.1", f"Host: {host}"]
    if path == "/ws":
        lines += [
            "Upgrade: websocket",
            "Connection: Upgrade",
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
            "Sec-WebSocket-Version: 13",
        ]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        return sock.recv(4096).decode(errors="replace").split("\r\n", 1)[0]


def test_a_page_that_names_another_host_is_refused_dns_rebinding():
    with WebServer("127.0.0.1", 0, allowed_hosts=("robot-laptop",)) as server:
        port = server.port
        for host in (f"evil.example:{port}", "evil.example", f"127.0.0.2:{port}"):
            # Before, its Origin matched its Host and the WebSocket opened.
            origin = f"http://{host}"
            assert " 403 " in _raw_request(port, "/ws", host, origin), host
            assert " 403 " in _raw_request(port, "/", host), host
        for host in (
            f"127.0.0.1:{port}",
            f"localhost:{port}",
            f"LOCALHOST:{port}",
            f"[::1]:{port}",
            f"robot-laptop:{port}",
            socket.gethostname(),
        ):
            assert " 101 " in _raw_request(port, "/ws", host, f"http://{host}"), host
            assert " 200 " in _raw_request(port, "/", host), host
        # Its own name, but a page of another site: refused by its Origin.
        local = f"127.0.0.1:{port}"
        assert " 403 " in _raw_request(port, "/ws", local, "http://evil.example")
