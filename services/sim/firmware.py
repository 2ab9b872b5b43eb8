"""Firmware in the loop: the Due's firmware core stepped in lock-step with the sim.

The host build of the firmware (``libmecanav_fw.so``, wrapped by
:class:`mecanav.firmware_host.HostFirmware`) runs one main-loop pass at the
end of every simulation step, at the step's simulated time: it gets the
encoder counts the wheels have reached and the MPU6050's DMP packet when one
is due, and returns the PWM the motors hold over the next step. Its serial
bytes travel over a pseudo-terminal that ``base_driver`` opens as it would
``/dev/ttyACM0``. With the default 10 ms step, one pass per step is the
firmware's own control period (PID every 10 ms, telemetry every 20 ms).

Errors::

    LibraryNotBuilt (FileNotFoundError)  -- the host library is not built
    OSError                              -- a pty the system refused (as raised)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mecanav.firmware_host import HostFirmware

from .wire import SerialPty

INT32_SPAN = 1 << 32
INT32_HALF = 1 << 31


def wrap_int32(counts: np.ndarray) -> list[int]:
    """Cumulative int64 counts as the Due's wrapping int32 counters."""
    wrapped = (np.asarray(counts, dtype=np.int64) + INT32_HALF) % INT32_SPAN
    return (wrapped - INT32_HALF).tolist()


class FirmwareLoop:
    """The firmware core behind a pseudo-terminal at ``link``.

    ``step(now_ns, counts, dmp_packet)`` reads what the driver wrote since
    the last pass, runs one pass and sends what the firmware queued; it
    returns the four PWMs (float array, order 1..4).
    """

    def __init__(
        self, link: Path | str, library: Path | None = None, dmp_status: int = 0
    ) -> None:
        self.firmware = HostFirmware(library)
        self.firmware.set_dmp_status(dmp_status)
        try:
            self.pty = SerialPty(link)
        except OSError:
            self.firmware.close()
            raise
        self.bytes_in = 0

    @property
    def slave_name(self) -> str:
        return self.pty.slave_name

    def step(
        self, now_ns: int, counts: np.ndarray, dmp_packet: bytes | None
    ) -> np.ndarray:
        """One firmware pass at ``now_ns`` of simulated time; the PWM to hold next."""
        received = self.pty.read()
        if received:
            self.bytes_in += len(received)
            self.firmware.feed_rx(received)
        pwm = self.firmware.step(now_ns // 1000, wrap_int32(counts), dmp_packet)
        sent = self.firmware.take_tx()
        if sent:
            self.pty.write(sent)
        return np.array(pwm, dtype=float)

    def close(self) -> None:
        self.pty.close()
        self.firmware.close()

    def __enter__(self) -> FirmwareLoop:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
