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
