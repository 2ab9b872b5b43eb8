"""Clocks: a settable clock wakes sleepers when it passes their time."""

from __future__ import annotations

import threading

from mecanav.runtime import SettableClock, WallClock


def test_settable_clock_wakes_a_sleeper_when_set_past_its_time():
    clock = SettableClock(start_ns=0)
    stop = threading.Event()
    woke = threading.Event()

    def sleeper():
        if clock.sleep_until(1_000, stop):
            woke.set()

    thread = threading.Thread(target=sleeper)
    thread.start()
    clock.set(500)
    assert not woke.wait(0.1)
    clock.set(1_000)
    assert woke.wait(2.0)
    thread.join(2.0)


def test_settable_clock_never_runs_backwards():
    clock = SettableClock(start_ns=100)
    clock.set(50)
    assert clock.now_ns() == 100
    clock.advance(10)
    assert clock.now_ns() == 110


def test_a_stopped_sleep_returns_false():
    stop = threading.Event()
    stop.set()
    assert SettableClock().sleep_until(10, stop) is False
    assert WallClock().sleep_until(WallClock().now_ns() + 10**10, stop) is False
