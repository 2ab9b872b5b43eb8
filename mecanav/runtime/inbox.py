"""The node's input queue: Zenoh callbacks put, the node's loop takes.

Bounded, so a slow loop cannot eat the Pi's memory. When it is full, the
oldest event *of the key with the most events queued* is dropped: a flood on
one key (10× its rate, or messages too big to keep up with) loses its own
samples, not another key's, nor a service call. Drops are counted per key
(``dropped_by_key``, in every service's status via ``Node.counters``) and
logged at most once a second.

A timer tick does not queue behind samples: the node keeps at most one tick
pending (``Node._tick``), and it comes out first, so a loop fed faster than
it can work still runs its control step on time and the flood is what backs
up and is dropped.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque

from mecanav.runtime.events import Tick

log = logging.getLogger(__name__)


def _key(event: object) -> str:
    """What a flood is counted by: a sample's or call's key, else the type."""
    key = getattr(event, "key", None)
    return key if isinstance(key, str) else type(event).__name__


class Inbox:
    def __init__(self, maxlen: int) -> None:
        self._events: deque = deque()
        self._queued: Counter[str] = Counter()
        self._tick: Tick | None = None
        self._maxlen = maxlen
        self._ready = threading.Condition()
        self._closed = False
        self.dropped_by_key: Counter[str] = Counter()
        self._last_warning = 0.0

    @property
    def dropped(self) -> int:
        """Events dropped since the start, all keys together."""
        return sum(self.dropped_by_key.values())

    def put(self, event: object) -> None:
        with self._ready:
            if self._closed:
                return
            if isinstance(event, Tick):
                self._tick = event
                self._ready.notify()
                return
            key = _key(event)
            if len(self._events) >= self._maxlen:
                self._drop_one(key)
            self._events.append(event)
            self._queued[key] += 1
            self._ready.notify()

    def _drop_one(self, arriving: str) -> None:
        """Make room: drop the oldest event of the key queued most (counting
        the arriving one)."""
        counts = self._queued.copy()
        counts[arriving] += 1
        victim = max(counts, key=counts.__getitem__)
        if not self._queued[victim]:  # the arriving key is new: oldest overall
            victim = _key(self._events[0])
        for i, event in enumerate(self._events):
            if _key(event) == victim:
                del self._events[i]
                break
        self._queued[victim] -= 1
        if not self._queued[victim]:
            del self._queued[victim]
        self.dropped_by_key[victim] += 1
        now = time.monotonic()
        if now - self._last_warning > 1.0:
            self._last_warning = now
            log.warning(
                "input queue full (%d): dropped the oldest event on %s "
                "(%d dropped there so far); the loop is too slow for its inputs",
                self._maxlen,
                victim,
                self.dropped_by_key[victim],
            )

    def get(self, timeout_s: float | None = None) -> object | None:
        """The next event (a pending tick first), or None when closed or
        after ``timeout_s``."""
        with self._ready:
            if not self._events and self._tick is None and not self._closed:
                self._ready.wait(timeout_s)
            if self._tick is not None:
                tick, self._tick = self._tick, None
                return tick
            if self._events:
                event = self._events.popleft()
                key = _key(event)
                self._queued[key] -= 1
                if not self._queued[key]:
                    del self._queued[key]
                return event
            return None

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        return len(self._events) + (self._tick is not None)
