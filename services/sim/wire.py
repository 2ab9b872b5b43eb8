"""The simulated devices' ends of the wire: lidar pty, phone UDP or WebSocket, pacing.

Errors::

    OSError     -- a pseudo-terminal or socket the system refused (as raised)
"""

from __future__ import annotations

import errno
import json
import logging
import os
import socket
import termios
import threading
import time
import tty
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import parse_qs, urlsplit

from .core import ImuSample, sensorserver_messages
from .core.phone import ANDROID_TYPES

if TYPE_CHECKING:
    from websockets.sync.server import ServerConnection

log = logging.getLogger(__name__)


class SerialPty:
    """A pseudo-terminal standing in for a USB serial device.

    The driver opens ``link`` (a symlink to the pty's slave) with pyserial as if
    it were ``/dev/ttyUSB0``; bytes written here come out there, and what it
    writes is returned by :meth:`read`. With nobody
    reading, the kernel buffer fills and further bytes are dropped, as a
    device streaming into a closed port loses them.
    """

    def __init__(self, link: Path | str) -> None:
        self.link = Path(link)
        self.master_fd, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd, termios.TCSANOW)
        os.set_blocking(self.master_fd, False)
        self.slave_name = os.ttyname(self._slave_fd)
        self.link.parent.mkdir(parents=True, exist_ok=True)
        if self.link.is_symlink() or self.link.exists():
            self.link.unlink()
        self.link.symlink_to(self.slave_name)
        self.dropped_bytes = 0

    def read(self) -> bytes:
        """Everything the port's user has written since the last call."""
        chunks = []
        while True:
            try:
                chunk = os.read(self.master_fd, 4096)
            except OSError as err:
                if err.errno not in (errno.EAGAIN, errno.EIO):
                    raise
                break
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        """Send ``data`` to whoever has the port open; drop what does not fit."""
        try:
            sent = os.write(self.master_fd, data)
        except OSError as err:
            if err.errno not in (errno.EAGAIN, errno.EIO):
                raise
            sent = 0
        self.dropped_bytes += len(data) - sent

    def close(self) -> None:
        if self.link.is_symlink() and os.readlink(self.link) == self.slave_name:
            self.link.unlink()
        os.close(self.master_fd)
        os.close(self._slave_fd)

    def __enter__(self) -> SerialPty:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class UdpSender:
    """Datagrams to one address, as a phone app streaming to the robot."""

    def __init__(self, host: str, port: int) -> None:
        self.address = (host, port)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, data: bytes) -> None:
        try:
            self._sock.sendto(data, self.address)
        except ConnectionRefusedError:
            # Nobody listening yet (loopback reports it): a phone would not know.
            pass

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> UdpSender:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class SensorServerPhone:
    """A phone running Sensor Server: a WebSocket server the bridge connects to.

    Endpoints as the app's: ``/sensor/connect?type=<android type>`` (one
    sensor, messages without ``type``) and ``/sensors/connect?types=[...]``
    (several, each message with its ``type``). Needs ``websockets``.
    """

    def __init__(self, host: str, port: int) -> None:
        from websockets.sync.server import serve

        self._clients: dict[ServerConnection, tuple[frozenset[str], bool]] = {}
        self._lock = threading.Lock()
        self._server = serve(self._handle, host, port, compression=None)
        self.port = self._server.socket.getsockname()[1]
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def _handle(self, connection: ServerConnection) -> None:
        request = connection.request
        assert request is not None  # the handler runs after the handshake
        url = urlsplit(request.path)
        query = parse_qs(url.query)
        try:
            if url.path == "/sensor/connect":
                wanted, multi = frozenset(query["type"]), False
            elif url.path == "/sensors/connect":
                wanted, multi = frozenset(json.loads(query["types"][0])), True
            else:
                raise KeyError(url.path)
        except (KeyError, IndexError, ValueError, TypeError):
            log.warning("sensor server: refused %s", request.path)
            connection.close(code=1008, reason="unknown endpoint or sensor list")
            return
        with self._lock:
            self._clients[connection] = (wanted, multi)
        try:
            for _ in connection:
                pass  # the app ignores what clients send
        finally:
            with self._lock:
                self._clients.pop(connection, None)

    def send(self, sample: ImuSample, timestamp_ns: int) -> None:
        """Send the sample's three sensors to every client that asked for them."""
        from websockets.exceptions import ConnectionClosed

        with self._lock:
            clients = list(self._clients.items())
        if not clients:
            return
        encoded = {
            multi: dict(
                zip(
                    ANDROID_TYPES.values(),
                    sensorserver_messages(
                        sample, timestamp_ns=timestamp_ns, multi=multi
                    ),
                    strict=True,
                )
            )
            for multi in {m for _, (_, m) in clients}
        }
        for connection, (wanted, multi) in clients:
            try:
                for android_type, message in encoded[multi].items():
                    if android_type in wanted:
                        connection.send(message.decode("utf-8"))
            except ConnectionClosed:
                with self._lock:
                    self._clients.pop(connection, None)

    def close(self) -> None:
        self._server.shutdown()
        self._thread.join(5.0)

    def __enter__(self) -> SensorServerPhone:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class Pacer:
    """Holds simulated time to ``speed`` × wall time, and says when it cannot.

    ``speed`` 0 runs as fast as the machine can (no waits, no warnings).
    """

    def __init__(self, speed: float, lag_warning_s: float) -> None:
        self.speed = speed
        self.lag_warning_s = lag_warning_s
        self._start_wall = time.monotonic()
        self._warned_at = -1e9

    def delay_s(self, sim_s: float) -> float:
        """Wall seconds to wait before simulating past ``sim_s`` (0 when late)."""
        if self.speed == 0:
            return 0.0
        now = time.monotonic()
        lag = now - (self._start_wall + sim_s / self.speed)
        if lag > self.lag_warning_s and now - self._warned_at > 10.0:
            self._warned_at = now
            log.warning(
                "the simulation cannot keep up with %.1fx real time: %.2f s behind, "
                "running at %.1fx",
                self.speed,
                lag,
                self.achieved(sim_s),
            )
        return max(0.0, -lag)

    def achieved(self, sim_s: float) -> float:
        """Simulated seconds per wall second since the start."""
        wall = time.monotonic() - self._start_wall
        return sim_s / wall if wall > 0 else 0.0
