"""The simulated devices' ends of the wire: a lidar pseudo-terminal, phone UDP, pacing.

Errors::

    OSError     -- a pseudo-terminal or socket the system refused (as raised)
"""

from __future__ import annotations

import errno
import logging
import os
import socket
import termios
import time
import tty
from pathlib import Path

log = logging.getLogger(__name__)


class SerialPty:
    """A pseudo-terminal standing in for a USB serial device.

    The driver opens ``link`` (a symlink to the pty's slave) with pyserial as if
    it were ``/dev/ttyUSB0``; bytes written here come out there. With nobody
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


class Pacer:
    """Holds simulated time to ``speed`` × wall time, and says when it cannot."""

    def __init__(self, speed: float, lag_warning_s: float) -> None:
        self.speed = speed
        self.lag_warning_s = lag_warning_s
        self._start_wall = time.monotonic()
        self._warned_at = -1e9

    def delay_s(self, sim_s: float) -> float:
        """Wall seconds to wait before simulating past ``sim_s`` (0 when late)."""
        now = time.monotonic()
        lag = now - (self._start_wall + sim_s / self.speed)
        if lag > self.lag_warning_s and now - self._warned_at > 10.0:
            self._warned_at = now
            log.warning(
                "the simulation cannot keep up with %.1fx real time: %.2f s behind",
                self.speed,
                lag,
            )
        return max(0.0, -lag)
