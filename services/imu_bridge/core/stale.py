"""Staleness of a stream: no data for longer than a limit is reported, not fatal."""

from __future__ import annotations


class StaleWatch:
    """Tracks the last arrival; counts each transition into staleness once."""

    def __init__(self, stale_after_s: float) -> None:
        self._after_ns = stale_after_s * 1e9
        self._last_ns: int | None = None
        self._stale = True
        self.stale_events = 0

    def touch(self, now_ns: int) -> None:
        """Data arrived at ``now_ns``."""
        self._last_ns = now_ns
        self._stale = False

    def is_stale(self, now_ns: int) -> bool:
        """True before the first data and after ``stale_after_s`` without any."""
        if self._last_ns is None:
            return True
        stale = now_ns - self._last_ns > self._after_ns
        if stale and not self._stale:
            self.stale_events += 1
        self._stale = stale
        return stale

    def age_s(self, now_ns: int) -> float | None:
        """Seconds since the last data, ``None`` before any."""
        return None if self._last_ns is None else (now_ns - self._last_ns) * 1e-9
