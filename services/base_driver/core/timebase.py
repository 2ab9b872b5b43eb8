"""The Due's wrapping 32-bit microsecond clock, unwrapped into monotonic nanoseconds."""

from __future__ import annotations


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
    ``h = f + c + d``: ``c`` the offset between the two clocks, ``d ≥ 0`` the
    delay (serial transfer, a busy host). The smallest ``h − f`` seen is the
    best bound on ``c`` (the packet that came fastest); it is allowed to grow
    by ``drift_per_s`` seconds per second so a crystal running slow relative
    to the host cannot pin it (the Due's is ±50 ppm). The stamp is ``f`` plus
    that bound: readings delayed in a burst keep their own spacing instead of
    sharing one arrival time.
    """

    def __init__(self, drift_per_s: float = 1e-4) -> None:
        self._drift_per_s = drift_per_s
        self._offset_ns: int | None = None
        self._last_firmware_ns = 0

    def stamp(self, firmware_ns: int, host_ns: int) -> int:
        """Host time at which the reading at ``firmware_ns`` was taken."""
        seen = host_ns - firmware_ns
        if self._offset_ns is None or firmware_ns < self._last_firmware_ns:
            self._offset_ns = seen
        else:
            elapsed_ns = firmware_ns - self._last_firmware_ns
            self._offset_ns = min(
                seen, self._offset_ns + round(elapsed_ns * self._drift_per_s)
            )
        self._last_firmware_ns = firmware_ns
        return firmware_ns + self._offset_ns
