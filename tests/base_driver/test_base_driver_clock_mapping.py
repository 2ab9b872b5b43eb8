"""Telemetry stamps: when the firmware took a reading, not when it was read."""

from services.base_driver.core.timebase import ClockMapping

MS = 1_000_000


def test_a_burst_read_late_keeps_the_firmwares_spacing():
    """Readings every 20 ms of firmware time; the host reads the first two at
    once (5 ms late), then stalls and reads the next three together 70 ms
    late. The fastest delivery fixes the offset (1000 ms − 0 + 5 ms)."""
    mapping = ClockMapping(drift_per_s=0.0)
    host = [1005, 1025, 1110, 1110, 1110]
    stamps = [mapping.stamp(k * 20 * MS, h * MS) for k, h in enumerate(host)]
    assert stamps == [1005 * MS, 1025 * MS, 1045 * MS, 1065 * MS, 1085 * MS]


def test_a_faster_delivery_lowers_the_offset_and_drift_lets_it_rise():
    mapping = ClockMapping(drift_per_s=1e-3)
    assert mapping.stamp(0, 10 * MS) == 10 * MS
    # Came faster: 4 ms of delay fewer than the first.
    assert mapping.stamp(100 * MS, 106 * MS) == 106 * MS
    # Slower ever after: the bound creeps up by 1 ms per second of firmware time.
    assert mapping.stamp(1100 * MS, 1200 * MS) == 1100 * MS + 7 * MS
