"""The serial port to the Due: found by USB id, read on a thread, reopened on unplug."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import serial
from serial.tools import list_ports

from services.base_driver.config import SerialConfig

log = logging.getLogger(__name__)


def find_port(cfg: SerialConfig) -> str | None:
    """``cfg.port`` if set, else the first USB serial device with a matching id."""
    if cfg.port:
        return cfg.port
    for info in list_ports.comports():
        if info.vid == cfg.usb_vid and info.pid in cfg.usb_pids:
            return info.device
    return None


class SerialLink:
    """One serial connection at a time; ``on_bytes`` gets every chunk read.

    Never raises on I/O failure: a failed open returns False, a failed read or
    write marks the link ``broken`` and the owner closes and reopens it.
    """

    def __init__(self, cfg: SerialConfig, on_bytes: Callable[[bytes], None]) -> None:
        self._cfg = cfg
        self._on_bytes = on_bytes
        self._port: serial.Serial | None = None
        self._reader: threading.Thread | None = None
        self._stop = threading.Event()
        self._last_error = ""
        self.broken = False
        self.opens = 0
        self.device = ""

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> bool:
        """Find and open the port and start reading; False (logged once) if not."""
        device = find_port(self._cfg)
        if device is None:
            self._note(
                f"no serial port given and no USB device {self._cfg.usb_vid:04x}:"
                f"{'/'.join(f'{p:04x}' for p in self._cfg.usb_pids)} present"
            )
            return False
        try:
            port = serial.Serial(
                device, self._cfg.baud, timeout=0.05, write_timeout=0.2
            )
        except (serial.SerialException, OSError) as err:
            self._note(f"cannot open {device}: {err}")
            return False
        self._port, self.device, self.broken = port, device, False
        self._last_error = ""
        self.opens += 1
        self._stop.clear()
        self._reader = threading.Thread(
            target=self._read_loop, args=(port,), name="base_driver-serial", daemon=True
        )
        self._reader.start()
        log.info("opened %s at %d baud", device, self._cfg.baud)
        return True

    def write(self, data: bytes) -> bool:
        """Send ``data``; False (and ``broken``) if the port failed."""
        port = self._port
        if port is None:
            return False
        try:
            port.write(data)
        except (serial.SerialException, OSError) as err:
            self._fail(f"write to {self.device} failed: {err}")
            return False
        return True

    def close(self) -> None:
        """Stop reading and close the port (idempotent)."""
        self._stop.set()
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError) as err:
                log.debug("closing %s: %s", self.device, err)
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=1.0)
        self._reader = None

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read_loop(self, port: serial.Serial) -> None:
        while not self._stop.is_set():
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError, TypeError) as err:
                # TypeError: pyserial reading a port closed under it.
                if not self._stop.is_set():
                    self._fail(f"read from {self.device} failed: {err}")
                return
            if data:
                self._on_bytes(data)

    def _fail(self, why: str) -> None:
        if not self.broken:
            log.warning("%s; will reconnect", why)
        self.broken = True

    def _note(self, why: str) -> None:
        if why != self._last_error:
            log.warning("%s; retrying every %.1f s", why, self._cfg.reconnect_s)
            self._last_error = why
