"""The page and its WebSockets, served on their own asyncio loop in a thread.

The node's thread and the web thread meet in two places only: frames go out
through ``send`` (``loop.call_soon_threadsafe`` into each client's queue) and
what the browsers say comes back through ``on_event`` (the node's ``post``, so
a command reaches the node's loop as soon as it arrives) or, without one,
through ``events`` (a thread-safe queue).
A client too slow for its frames is flushed and announced again as joined,
so the node sends it a fresh snapshot instead of an ever longer backlog.
"""

from __future__ import annotations

import asyncio
import http
import itertools
import logging
import mimetypes
import queue
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"


@dataclass(frozen=True)
class Joined:
    """A page connected (or must be sent everything again)."""

    client: int


@dataclass(frozen=True)
class Left:
    client: int


@dataclass(frozen=True)
class Said:
    """A page sent a text frame."""

    client: int
    text: str


ClientEvent = Joined | Left | Said


class WebServer:
    """Serves ``static_dir`` over HTTP and live frames over ``/ws``.

    Parameters
    ----------
    host, port:
        Where to listen (port 0: any free port, see ``port`` once started).
    allowed_hosts:
        Host names (or addresses) requests may name beside ``host``,
        ``localhost``, ``127.0.0.1``, ``[::1]`` and this machine's name;
        any other ``Host`` header is refused (DNS rebinding: a page of
        another site whose name resolves to this address).
    client_queue:
        Frames queued per client before it counts as too slow.
    on_event:
        Called (on the web thread) with each ``ClientEvent``; by default they
        wait in a queue for ``events``.
    """

    def __init__(
        self,
        host: str,
        port: int,
        static_dir: Path = STATIC,
        client_queue: int = 64,
        on_event: Callable[[ClientEvent], None] | None = None,
        allowed_hosts: tuple[str, ...] = (),
    ) -> None:
        self.host = host
        self.port = port
        self.allowed_hosts = frozenset(
            name.lower()
            for name in (
                host, "localhost", "127.0.0.1", "[::1]", socket.gethostname(),
                *allowed_hosts,
            )
        )  # fmt: skip
        self._static_dir = static_dir
        self._client_queue = client_queue
        self._events: queue.Queue[ClientEvent] = queue.Queue()
        self._emit = on_event or self._events.put
        self._clients: dict[int, asyncio.Queue] = {}
        self._ids = itertools.count(1)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: Server | None = None
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._main, name="web", daemon=True)

    # -- lifetime (node thread) ---------------------------------------------

    def __enter__(self) -> WebServer:
        self._thread.start()
        self._ready.wait()
        if self._failure is not None:
            raise ConnectionError(
                f"cannot serve the console on {self.host}:{self.port}: "
                f"{self._failure}. Is the port free?"
            ) from self._failure
        return self

    def __exit__(self, *exc_info) -> None:
        if self._loop is not None and self._server is not None:
            self._loop.call_soon_threadsafe(self._server.close)
        self._thread.join(timeout=5)

    def _main(self) -> None:
        try:
            asyncio.run(self._serve())
        except OSError as err:
            self._failure = err
            self._ready.set()

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        async with serve(
            self._connection,
            self.host,
            self.port,
            process_request=self._http,
            compression=None,  # grids come deflated; live frames are small
            max_size=2**16,
        ) as server:
            self._server = server
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await server.wait_closed()

    # -- what the node calls ------------------------------------------------

    def send(self, frame: bytes | str, client: int | None = None) -> None:
        """Queue ``frame`` for ``client`` (None: every client); thread-safe."""
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._fanout, frame, client)

    def events(self) -> list[ClientEvent]:
        """What the pages said since the last call, in order; thread-safe
        (empty when the server was given ``on_event``)."""
        events = []
        while True:
            try:
                events.append(self._events.get_nowait())
            except queue.Empty:
                return events

    @property
    def clients(self) -> int:
        return len(self._clients)

    # -- the web loop -------------------------------------------------------

    def _fanout(self, frame: bytes | str, client: int | None) -> None:
        targets = self._clients if client is None else {client: None}
        for cid in targets:
            outbox = self._clients.get(cid)
            if outbox is None:
                continue
            if outbox.full():
                while not outbox.empty():
                    outbox.get_nowait()
                log.warning("client %d is too slow: sending it a fresh snapshot", cid)
                self._emit(Joined(cid))
                continue
            outbox.put_nowait(frame)

    async def _connection(self, ws: ServerConnection) -> None:
        if ws.request is None or ws.request.path != "/ws":
            await ws.close(1008, "the live feed is at /ws")
            return
        cid = next(self._ids)
        outbox: asyncio.Queue = asyncio.Queue(self._client_queue)
        self._clients[cid] = outbox
        self._emit(Joined(cid))
        log.info("page %d connected from %s", cid, ws.remote_address)
        sender = asyncio.create_task(self._pump(ws, outbox))
        try:
            async for message in ws:
                if isinstance(message, str):
                    self._emit(Said(cid, message))
        except ConnectionClosed:
            pass
        finally:
            sender.cancel()
            del self._clients[cid]
            self._emit(Left(cid))
            log.info("page %d disconnected", cid)

    async def _pump(self, ws: ServerConnection, outbox: asyncio.Queue) -> None:
        try:
            while True:
                await ws.send(await outbox.get())
        except ConnectionClosed:
            pass

    def _check_host(self, ws: ServerConnection, request: Request) -> Response | None:
        """Refuse a request that names another host: a page of another site
        whose name was made to resolve to this address (DNS rebinding) sends
        its own name, and its Origin matches it."""
        host = request.headers.get("Host", "")
        name = urlsplit(f"//{host}").hostname or ""
        bracketed = f"[{name}]" if ":" in name else name
        if bracketed in self.allowed_hosts:
            return None
        log.warning(
            "refused a request for host %r (allowed: %s; add it to [console] "
            "allowed_hosts)",
            host,
            ", ".join(sorted(self.allowed_hosts)),
        )
        return ws.respond(
            http.HTTPStatus.FORBIDDEN,
            f"this console does not answer to {host!r}; "
            "add the name to [console] allowed_hosts\n",
        )

    def _check_origin(self, ws: ServerConnection, request: Request) -> Response | None:
        """Refuse a WebSocket opened by a page of another site: any web page
        the operator visits could otherwise drive the robot through
        localhost (cross-site WebSocket hijacking). Clients that are not
        browsers send no Origin and are let in.
        """
        origin = request.headers.get("Origin")
        if origin is None:
            return None
        host = request.headers.get("Host", "")
        if urlsplit(origin).netloc == host:
            return None
        log.warning("refused a WebSocket from %s (this is %s)", origin, host)
        return ws.respond(
            http.HTTPStatus.FORBIDDEN, "the console takes its own page only\n"
        )

    def _http(self, ws: ServerConnection, request: Request) -> Response | None:
        """Static files for plain GETs; None lets ``/ws`` upgrade. Every
        request must name an allowed host; ``/ws`` must come from its page."""
        refused = self._check_host(ws, request)
        if refused is not None:
            return refused
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            return self._check_origin(ws, request)
        name = "index.html" if path == "/" else path.lstrip("/")
        file = (self._static_dir / name).resolve()
        if file.parent != self._static_dir.resolve() or not file.is_file():
            return ws.respond(http.HTTPStatus.NOT_FOUND, f"no {path} here\n")
        body = file.read_bytes()
        content_type = mimetypes.guess_type(file.name)[0] or "application/octet-stream"
        headers = Headers(
            {
                "Content-Type": f"{content_type}; charset=utf-8",
                "Content-Length": str(len(body)),
                "Cache-Control": "no-cache",
                "Connection": "close",
            }
        )
        return Response(http.HTTPStatus.OK.value, "OK", headers, body)
