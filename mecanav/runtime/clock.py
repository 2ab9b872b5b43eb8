"""Clocks: the wall clock, the simulator's clock, and a manual clock for tests.

Services act on the stamps of the data they receive; timers read a
``Clock`` so the whole stack can run faster than real time in simulation and
deterministically in tests.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    """What a timer needs: the time now and a way to wait for a later time."""

    def now_ns(self) -> int: ...

    def sleep_until(self, stamp_ns: int, stop: threading.Event) -> bool:
        """Block until ``now_ns() >= stamp_ns``; False if ``stop`` was set first."""
        ...


class WallClock:
    """Unix time from the operating system."""

    def now_ns(self) -> int:
        return time.time_ns()

    def sleep_until(self, stamp_ns: int, stop: threading.Event) -> bool:
        while True:
            remaining_s = (stamp_ns - time.time_ns()) / 1e9
            if remaining_s <= 0:
                return not stop.is_set()
            if stop.wait(remaining_s):
                return False


class SettableClock:
    """A clock that only moves when told: the simulator's (fed by ``clock``
    messages) or a test's.
    """

    def __init__(self, start_ns: int = 0) -> None:
        self._now_ns = start_ns
        self._changed = threading.Condition()
        self._epoch = 0

    def now_ns(self) -> int:
        return self._now_ns

    def set(self, stamp_ns: int) -> None:
        """Move to ``stamp_ns``; a clock never runs backwards."""
        with self._changed:
            if stamp_ns > self._now_ns:
                self._now_ns = stamp_ns
                self._changed.notify_all()

    def advance(self, dt_ns: int) -> None:
        self.set(self._now_ns + dt_ns)

    def reset(self, stamp_ns: int) -> None:
        """Jump to ``stamp_ns``, backwards too (a restarted simulator); sleepers
        wake up and see the new time.
        """
        with self._changed:
            self._now_ns = stamp_ns
            self._epoch += 1
            self._changed.notify_all()

    def sleep_until(self, stamp_ns: int, stop: threading.Event) -> bool:
        """Wait until ``stamp_ns`` or a ``reset``; False if ``stop`` came first."""
        with self._changed:
            epoch = self._epoch
            while self._now_ns < stamp_ns and self._epoch == epoch:
                if stop.is_set():
                    return False
                # Wake now and then to notice ``stop`` (set from another thread).
                self._changed.wait(0.05)
        return not stop.is_set()


class FollowedClock(SettableClock):
    """The simulator's clock as a follower sees it.

    ``clock`` messages set it (:meth:`follow`); between two it runs on at the
    messages' speed by the monotonic clock, so the simulator need not send
    its time at the rate of every timer that waits on it (each message costs
    every follower a wake-up). It never runs past the newest message by more
    than the last interval between two, where the next one is due (a stalled
    simulator stops time there), and never backwards. At speed 0 (as
    fast as possible) it moves only with the messages.
    """

    def __init__(self, start_ns: int = 0) -> None:
        super().__init__(start_ns)
        self._base_ns = start_ns
        self._base_mono = time.monotonic()
        self._speed = 0.0
        self._lead_ns = 0
        self._followed = False  # a message came since the start or a reset

    def follow(self, stamp_ns: int, speed: float) -> None:
        """A ``clock`` message: simulated time ``stamp_ns`` at ``speed``."""
        with self._changed:
            if self._followed and stamp_ns > self._base_ns:
                self._lead_ns = stamp_ns - self._base_ns
            self._followed = True
            self._base_ns = stamp_ns
            self._base_mono = time.monotonic()
            self._speed = speed
            self._now_ns = max(self._now_ns, stamp_ns)
            # Also when the time shown had already run up to this message's:
            # timers waiting for the next message must look again now.
            self._changed.notify_all()

    def reset(self, stamp_ns: int) -> None:
        with self._changed:
            self._base_ns = stamp_ns
            self._base_mono = time.monotonic()
            self._lead_ns = 0
            self._followed = False
        super().reset(stamp_ns)

    def now_ns(self) -> int:
        with self._changed:
            return self._carried_on()

    def _carried_on(self) -> int:
        """Now, the lock held: the newest message carried on at its speed."""
        if self._speed > 0.0:
            ran_ns = (time.monotonic() - self._base_mono) * self._speed * 1e9
            now = self._base_ns + min(int(ran_ns), self._lead_ns)
            if now > self._now_ns:
                self._now_ns = now
        return self._now_ns

    def sleep_until(self, stamp_ns: int, stop: threading.Event) -> bool:
        """Wait until ``stamp_ns`` or a ``reset``; False if ``stop`` came first."""
        with self._changed:
            epoch = self._epoch
            while self._epoch == epoch:
                left_ns = stamp_ns - self._carried_on()
                if left_ns <= 0 or stop.is_set():
                    break
                wait_s = 0.05  # for the next message, or to notice ``stop``
                if self._speed > 0.0 and stamp_ns <= self._base_ns + self._lead_ns:
                    # Due before the next message: the monotonic clock gets there.
                    wait_s = min(wait_s, max(left_ns / self._speed / 1e9, 1e-4))
                self._changed.wait(wait_s)
        return not stop.is_set()
