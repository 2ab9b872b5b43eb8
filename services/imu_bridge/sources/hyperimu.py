"""HyperIMU sources: a UDP or TCP server the phone sends CSV lines to."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Sequence

from ..core import MessageError, PhoneSample
from ..core.hyperimu import LineSplitter, parse_line
from .base import NowNs, SourceStats

log = logging.getLogger(__name__)


class _Lines:
    """Turns lines into sample batches, counting bad ones."""

    def __init__(self, order: Sequence[str], stats: SourceStats) -> None:
        self._order = tuple(order)
        self._stats = stats

    def batches(self, lines: list[str], receive_ns: int) -> list[list[PhoneSample]]:
        out = []
        for line in lines:
            try:
                samples = parse_line(line, self._order, receive_ns)
            except MessageError as exc:
                self._stats.bad_messages += 1
                self._stats.last_error = str(exc)
                continue
            self._stats.messages += 1
            out.append(samples)
        return out


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, queue: asyncio.Queue[tuple[bytes, int]], now_ns: NowNs) -> None:
        self._queue = queue
        self._now_ns = now_ns

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self._queue.put_nowait((data, self._now_ns()))


class HyperImuUdpSource:
    """Listens on UDP; each datagram holds whole lines (its end ends a line)."""

    def __init__(
        self,
        host: str,
        port: int,
        order: Sequence[str],
        *,
        now_ns: NowNs,
        max_line_bytes: int = 1024,
    ) -> None:
        self._address = (host, port)
        self._now_ns = now_ns
        self._max_line_bytes = max_line_bytes
        self.stats = SourceStats()
        self._lines = _Lines(order, self.stats)

    async def batches(self) -> AsyncIterator[list[PhoneSample]]:
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[tuple[bytes, int]] = asyncio.Queue()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(queue, self._now_ns), local_addr=self._address
        )
        self.stats.connects += 1
        try:
            while True:
                data, receive_ns = await queue.get()
                lines = LineSplitter(self._max_line_bytes).feed(data + b"\n")
                for batch in self._lines.batches(lines, receive_ns):
                    yield batch
        finally:
            transport.close()


class HyperImuTcpSource:
    """Listens on TCP; the phone may connect, drop and reconnect at will."""

    def __init__(
        self,
        host: str,
        port: int,
        order: Sequence[str],
        *,
        now_ns: NowNs,
        max_line_bytes: int = 1024,
    ) -> None:
        self._address = (host, port)
        self._now_ns = now_ns
        self._max_line_bytes = max_line_bytes
        self.stats = SourceStats()
        self._lines = _Lines(order, self.stats)

    async def batches(self) -> AsyncIterator[list[PhoneSample]]:
        queue: asyncio.Queue[list[PhoneSample]] = asyncio.Queue()

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
            self.stats.connects += 1
            log.info("HyperIMU connected from %s", writer.get_extra_info("peername"))
            splitter = LineSplitter(self._max_line_bytes)
            try:
                while data := await reader.read(4096):
                    lines = splitter.feed(data)
                    for batch in self._lines.batches(lines, self._now_ns()):
                        queue.put_nowait(batch)
            except OSError as exc:
                self.stats.last_error = f"{type(exc).__name__}: {exc}"
            finally:
                self.stats.disconnects += 1
                writer.close()

        server = await asyncio.start_server(serve, *self._address)
        try:
            while True:
                yield await queue.get()
        finally:
            server.close()
