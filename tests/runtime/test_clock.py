"""Clocks: a settable clock wakes sleepers when it passes their time."""

from __future__ import annotations

import threading
import time

from mecanav.runtime import SettableClock, WallClock
from mecanav.runtime.clock import FollowedClock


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


def test_a_followed_clock_runs_on_between_messages_at_their_speed():
    clock = FollowedClock()
    clock.follow(1_000_000_000, speed=2.0)
    clock.follow(1_050_000_000, speed=2.0)  # 50 ms apart: the next one is due
    time.sleep(0.01)  # deliberate: wall time passes, the clock runs on with it
    ran = clock.now_ns() - 1_050_000_000
    assert 20_000_000 <= ran <= 50_000_000  # 10 ms of wall time at 2x
    time.sleep(0.1)  # deliberate: far past the next message, which never comes
    assert clock.now_ns() == 1_100_000_000  # a stalled simulator: stops there
    clock.follow(1_080_000_000, speed=2.0)  # behind what it showed: never back
    assert clock.now_ns() == 1_100_000_000


def test_a_followed_clock_wakes_a_timer_without_a_new_message():
    clock = FollowedClock()
    clock.follow(0, speed=1.0)
    clock.follow(50_000_000, speed=1.0)
    t0 = time.monotonic()
    assert clock.sleep_until(80_000_000, threading.Event())
    assert time.monotonic() - t0 < 0.2
    assert clock.now_ns() >= 80_000_000


def test_a_followed_clock_at_speed_zero_moves_only_with_messages():
    clock = FollowedClock()
    clock.follow(10, speed=0.0)
    clock.follow(20, speed=0.0)
    time.sleep(0.01)  # deliberate: wall time passes, the clock must not move
    assert clock.now_ns() == 20


def test_a_followed_clock_waits_for_two_messages_before_it_runs_on():
    clock = FollowedClock()
    clock.follow(5_000_000_000, speed=1.0)  # how far apart are they? not yet
    time.sleep(0.01)  # deliberate: wall time passes, the clock must not move
    assert clock.now_ns() == 5_000_000_000


def test_a_timer_due_past_the_next_message_waits_for_it_without_spinning():
    clock = FollowedClock()
    clock.follow(0, speed=1.0)
    clock.follow(50_000_000, speed=1.0)  # runs on to 100 ms at most
    stop = threading.Event()
    woke = []

    def timer() -> None:
        woke.append(clock.sleep_until(100_000_001, stop))  # 1 ns past the lead

    thread = threading.Thread(target=timer)
    cpu0 = time.process_time()
    thread.start()
    time.sleep(0.2)  # the simulator stalls: the timer must not be due
    assert woke == []
    # Waiting for the message, not polling the lead every 0.1 ms.
    assert time.process_time() - cpu0 < 0.01
    # The next message, where the time shown already stands, carries it on.
    clock.follow(100_000_000, speed=1.0)
    thread.join(1.0)
    assert woke == [True]
