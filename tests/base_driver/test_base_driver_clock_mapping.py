"""Telemetry stamps: when the firmware took a reading, not when it was read."""

from services.base_driver.core.timebase import ClockMapping

MS = 1_000_000


def test_a_burst_read_late_keeps_the_firmwares_spacing():
    """Readings every 20 ms of firmware time, normally read 5 ms after they
    were taken (host = firmware + 1000 ms + 5 ms); the host stalls and reads
    readings 5-7 together 60 ms late. The median offset stays 1005 ms, so
    the burst keeps its own 20 ms spacing."""
    mapping = ClockMapping(window=9)
    host = [1005 + 20 * k for k in range(5)] + [1145, 1145, 1145, 1165]
    stamps = [mapping.stamp(k * 20 * MS, h * MS) for k, h in enumerate(host)]
    assert stamps == [(1005 + 20 * k) * MS for k in range(9)]


def test_one_lagging_host_reading_does_not_move_the_offset():
    """A host clock following the simulator can read early (its clock
    message came late): 300 ms early once, then on time again."""
    mapping = ClockMapping(window=5)
    host = [10, 30, 50, 70 - 300, 90, 110]
    stamps = [mapping.stamp(k * 20 * MS, h * MS) for k, h in enumerate(host)]
    assert stamps == [(10 + 20 * k) * MS for k in range(6)]


def test_the_offset_follows_a_drifting_clock_within_the_window():
    """The host gains 1 ms per reading on the firmware: after a window of
    readings the offset is the window's median, half a window behind."""
    mapping = ClockMapping(window=5)
    for k in range(20):
        stamp = mapping.stamp(k * 20 * MS, (k * 21 + 100) * MS)
    assert stamp == (19 * 20 + 100 + 17) * MS
