"""The node's input queue: Zenoh callbacks put, the node's loop takes.

Bounded, so a slow loop cannot eat the Pi's memory: when full, the oldest
event is dropped and counted (and logged, at most once a second).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque

log = logging.getLogger(__name__)


class Inbox:
    def __init__(self, maxlen: int) -> None:
        self._events: deque = deque()
        self._maxlen = maxlen
        self._ready = threading.Condition()
        self._closed = False
        self.dropped = 0
        self._last_warning = 0.0

    def put(self, event: object) -> None:
        with self._ready:
            if self._closed:
                return
            if len(self._events) >= self._maxlen:
                self._events.popleft()
                self.dropped += 1
                now = time.monotonic()
                if now - self._last_warning > 1.0:
                    self._last_warning = now
                    log.warning(
                        "input queue full (%d): dropped the oldest event "
                        "(%d dropped so far); the loop is too slow for its inputs",
                        self._maxlen,
                        self.dropped,
                    )
            self._events.append(event)
            self._ready.notify()

    def get(self, timeout_s: float | None = None) -> object | None:
        """The next event, or None when closed or after ``timeout_s``."""
        with self._ready:
            if not self._events and not self._closed:
                self._ready.wait(timeout_s)
            if self._events:
                return self._events.popleft()
            return None

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        return len(self._events)
