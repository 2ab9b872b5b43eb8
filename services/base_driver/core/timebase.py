"""The Due's wrapping 32-bit microsecond clock, unwrapped into monotonic nanoseconds."""

from __future__ import annotations

import statistics
from collections import deque


class MicrosUnwrapper:
    """Turns successive ``micros()`` readings (wrap every 71.6 min) into ns.

    Readings must arrive more often than every 35 min (half the wrap); a
    reading that goes backwards by less than that is taken as a firmware reset
    and restarts the count from the new reading without going backwards.
    """

    def __init__(self) -> None:
        self._last: int | None = None
        self._total_us = 0
        self.resets = 0

    def update(self, micros: int) -> int:
        """Monotonic firmware time in ns for this reading."""
        last = self._last
        self._last = micros
        if last is None:
            self._total_us = micros
            return micros * 1000
        step = (micros - last) & 0xFFFFFFFF
        if step >= 0x80000000:
            # Backwards: the firmware restarted; carry on from where we were.
            self.resets += 1
            step = 0
        self._total_us += step
        return self._total_us * 1000


class ClockMapping:
    """Firmware time → host time: the stamp a reading was taken at, not read at.

    A telemetry packet taken at firmware time ``f`` is read at host time
    ``h = f + c + e``: ``c`` the offset between the clocks, ``e`` the error of
    this reading — a delay (serial transfer, a busy host: packets come in
    bursts) or, for a host clock that follows the simulator's, a lag of that
    clock (it reads early). The stamp is ``f`` plus the median of ``h − f``
    over the last ``window`` readings: readings keep the firmware's spacing
    instead of sharing one arrival time, and neither a burst nor one
    lagging clock reading moves the offset; the window follows a crystal
    that drifts against the host (the Due's is ±50 ppm).
    """

    def __init__(self, window: int = 50) -> None:
        self._seen: deque[int] = deque(maxlen=window)

    def stamp(self, firmware_ns: int, host_ns: int) -> int:
        """Host time at which the reading at ``firmware_ns`` was taken."""
        self._seen.append(host_ns - firmware_ns)
        return firmware_ns + round(statistics.median(self._seen))
