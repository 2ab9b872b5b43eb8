"""Revolution assembly: binning, frames, limits, crop, timing and lost data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.lidar.core import delta2a, ld06, rplidar
from services.lidar.core.assembler import Assembler, AssemblerParams, Scan, Sector
from services.lidar.core.block import SampleBlock
from services.lidar.core.errors import ScanConfigError

SPEED = 6.5
FRAME_NS = round(1e9 / SPEED / 16)


def delta_params(**overrides) -> AssemblerParams:
    """The Delta-2A's limits, re-binned to 360 beams unless ``bins`` says otherwise."""
    return AssemblerParams(
        range_min_m=0.13, range_max_m=8.0, **{"bins": 360, **overrides}
    )


def delta_block(k: int, ranges: np.ndarray, stamp_ns: int | None = None) -> SampleBlock:
    """Frame k of a turn (start angle k · 22.5°) via the real encoder and decoder."""
    raw = delta2a.encode_measurement(
        speed_rev_s=SPEED,
        start_angle_rad=2 * math.pi * (k % 16) / 16,
        ranges_m=ranges,
        qualities=np.full(ranges.shape[0], 100),
    )
    # Frame k's bytes arrive once its last sample is in: a frame after it began.
    stamp = (k + 1) * FRAME_NS if stamp_ns is None else stamp_ns
    (block,) = delta2a.to_blocks(delta2a.Delta2aDecoder().feed(raw, stamp))
    return block


def run(assembler: Assembler, blocks: list[SampleBlock]) -> list[Scan]:
    return [scan for block in blocks for scan in assembler.push(block)]


def turns(count: int, range_of_sample) -> list[SampleBlock]:
    """``count`` turns of 16 frames × 47 samples; range_of_sample(device_angle_rad)."""
    blocks = []
    for k in range(count * 16):
        angles = 2 * math.pi * (k % 16) / 16 + np.arange(47) * 2 * math.pi / (16 * 47)
        blocks.append(delta_block(k, range_of_sample(angles)))
    return blocks


def test_constant_range_turn_fills_every_bin_with_timing_from_speed() -> None:
    scans = run(Assembler(delta_params()), turns(2, lambda a: np.full(a.shape, 2.0)))
    (scan,) = scans  # the second turn is still open
    assert scan.ranges_m.dtype == np.float32 and scan.ranges_m.shape == (360,)
    np.testing.assert_array_equal(scan.ranges_m, np.float32(2.0))
    assert scan.intensities.dtype == np.float32
    assert scan.samples == 16 * 47
    assert scan.complete
    assert scan.angle_min_rad == 0.0
    assert scan.angle_increment_rad == pytest.approx(math.radians(1.0))
    assert scan.angle_max_rad == pytest.approx(math.radians(359.0))
    assert scan.scan_time_s == pytest.approx(1 / SPEED)
    # The Delta-2A turns clockwise: beam 1 (1°) is the revolution's last.
    assert scan.time_increment_s == pytest.approx(-1 / SPEED / 360)
    assert scan.stamp_ns == 0
    assert (scan.range_min_m, scan.range_max_m) == (0.13, 8.0)


def test_native_bins_keep_every_sample_at_its_own_angle_and_time() -> None:
    """752 samples a turn (16 frames × 47): 752 beams, beam k exactly the
    sample the clockwise head took at device angle 2π − k · 2π/752, measured
    (k · time_increment) mod scan_time after the stamp."""

    def range_of(device_rad: np.ndarray) -> np.ndarray:
        return 1.0 + device_rad / 4.0  # a different range for every sample

    (scan,) = run(Assembler(delta_params(bins=None)), turns(2, range_of))
    count = 16 * 47
    assert scan.ranges_m.shape == (count,) and scan.samples == count
    assert scan.angle_increment_rad == pytest.approx(2 * math.pi / count)
    k = np.arange(count)
    device = (2 * math.pi - k * scan.angle_increment_rad) % (2 * math.pi)
    # Ranges go over the wire in 0.25 mm units.
    np.testing.assert_allclose(scan.ranges_m, range_of(device), atol=2e-4)
    assert scan.time_increment_s == pytest.approx(-1 / SPEED / count)
    seconds = (k * scan.time_increment_s) % scan.scan_time_s
    np.testing.assert_allclose(seconds, device / (2 * math.pi) / SPEED, atol=1e-9)


def test_360_bins_move_samples_up_to_half_a_bin() -> None:
    (scan,) = run(Assembler(delta_params()), turns(2, lambda a: 1.0 + a / 4.0))
    k = np.arange(360)
    device = (2 * math.pi - np.radians(k)) % (2 * math.pi)
    # The nearest return in each bin is its lowest device angle: the error
    # is an angle, up to half a bin (0.5° here: 2.2 mm of range at 1/4 m/rad).
    off_rad = (scan.ranges_m - (1.0 + device / 4.0)) * 4.0
    assert np.abs(off_rad[1:]).max() <= math.radians(0.5) + 1e-3
    assert np.abs(off_rad[1:]).max() > math.radians(0.3)


def test_second_scan_is_stamped_with_its_first_frame() -> None:
    scans = run(Assembler(delta_params()), turns(3, lambda a: np.full(a.shape, 2.0)))
    assert [s.stamp_ns for s in scans] == [0, 16 * FRAME_NS]


def wall_at_90_deg(angles: np.ndarray) -> np.ndarray:
    return np.where(np.abs(angles - math.pi / 2) < math.radians(3), 1.0, 5.0)


def test_clockwise_device_angle_90_is_laser_angle_270() -> None:
    (scan,) = run(Assembler(delta_params()), turns(2, wall_at_90_deg))
    near = np.flatnonzero(scan.ranges_m < 2.0)
    assert near.min() >= 267 and near.max() <= 273
    assert scan.ranges_m[270] == pytest.approx(1.0)


def test_counter_clockwise_device_keeps_its_angles() -> None:
    (scan,) = run(Assembler(delta_params(clockwise=False)), turns(2, wall_at_90_deg))
    assert scan.ranges_m[90] == pytest.approx(1.0)
    assert scan.ranges_m[270] == pytest.approx(5.0)


def test_returns_outside_the_model_limits_and_min_range_become_inf() -> None:
    def ranges(angles: np.ndarray) -> np.ndarray:
        degrees = np.degrees(angles)
        return np.select(
            [degrees < 90, degrees < 180, degrees < 270], [0.1, 9.0, 0.4], default=3.0
        )

    (scan,) = run(Assembler(delta_params(min_range_m=0.5)), turns(2, ranges))
    # Laser angle = 360° − device angle: device 0-90° is laser 270-360°.
    assert np.isinf(scan.ranges_m[272:359]).all()
    assert np.isinf(scan.ranges_m[182:268]).all()
    assert np.isinf(scan.ranges_m[92:178]).all()
    assert np.allclose(scan.ranges_m[2:88], 3.0)


def test_crop_sector_is_masked_across_zero() -> None:
    crop = (Sector(start_rad=math.radians(350), end_rad=math.radians(10)),)
    (scan,) = run(
        Assembler(delta_params(crop=crop)), turns(2, lambda a: np.full(a.shape, 2.0))
    )
    inf = np.flatnonzero(np.isinf(scan.ranges_m))
    assert set(inf) == set(range(351, 360)) | set(range(0, 10))


def test_nearest_return_in_a_bin_wins() -> None:
    block = SampleBlock(
        angles_rad=np.radians([359.9, 0.0, 0.1, 0.2, 10.0, 359.9]),
        ranges_m=np.array([9.0, 3.0, 2.0, 4.0, 5.0, 9.0]),
        intensities=np.arange(6, dtype=np.float32),
        stamp_ns=0,
    )
    params = AssemblerParams(
        range_min_m=0.0,
        range_max_m=10.0,
        bins=360,
        clockwise=False,
        max_gap_rad=2 * math.pi,
    )
    assembler = Assembler(params)
    assembler.push(block)
    (scan,) = assembler.push(block)
    assert scan.ranges_m[0] == pytest.approx(2.0)
    assert scan.intensities[0] == 2.0
    assert scan.ranges_m[10] == pytest.approx(5.0)
    assert np.isinf(scan.ranges_m[5])


def test_missing_frame_makes_an_incomplete_revolution_that_is_dropped() -> None:
    blocks = turns(3, lambda a: np.full(a.shape, 2.0))
    del blocks[16 + 5]
    assembler = Assembler(delta_params())
    scans = run(assembler, blocks)
    assert len(scans) == 1
    assert assembler.stats.revolutions == 2
    assert assembler.stats.incomplete_revolutions == 1


def test_incomplete_revolution_is_published_flagged_when_asked() -> None:
    blocks = turns(2, lambda a: np.full(a.shape, 2.0))
    del blocks[3]
    (scan,) = run(Assembler(delta_params(publish_incomplete=True)), blocks)
    assert not scan.complete
    assert scan.samples == 15 * 47


def test_partial_first_turn_is_discarded() -> None:
    blocks = turns(2, lambda a: np.full(a.shape, 2.0))[5:]
    assembler = Assembler(delta_params())
    assert run(assembler, blocks) == []
    assert assembler.stats.revolutions == 0


def test_turn_lost_in_a_gap_counts_a_dropped_revolution() -> None:
    blocks = turns(4, lambda a: np.full(a.shape, 2.0))
    gap = blocks[:16] + blocks[32:]
    assembler = Assembler(delta_params())
    run(assembler, gap)
    assert assembler.stats.dropped_revolutions == 1


def test_rplidar_scan_time_comes_from_the_revolution_stamps() -> None:
    n = 400
    angles = np.linspace(0, 2 * math.pi, n, endpoint=False)
    raw = rplidar.encode_nodes(angles, np.full(n, 1.5), np.full(n, 40), angles == 0)
    assembler = Assembler(AssemblerParams(range_min_m=0.15, range_max_m=12.0))
    decoder = rplidar.RplidarDecoder(scanning=True)
    scans = []
    for turn in range(3):
        blocks = rplidar.to_blocks(decoder.feed(raw, turn * 200_000_000))
        scans += run(assembler, blocks)
    assert [s.scan_time_s for s in scans] == pytest.approx([0.2, 0.2])
    np.testing.assert_allclose(scans[0].ranges_m, 1.5, rtol=1e-6)


def test_ld06_revolution_starts_inside_the_packet_that_wraps() -> None:
    # 30 packets of 12 points at 1° spacing: 360 points per turn, 10 rev/s;
    # the first starts at 18°, so the first turn is partial and dropped.
    raws = [
        ld06.encode_packet(
            speed_rev_s=10.0,
            start_angle_rad=math.radians((12 * k + 18) % 360),
            end_angle_rad=math.radians((12 * k + 29) % 360),
            ranges_m=np.full(12, 1.0),
            intensities=np.full(12, 9),
        )
        for k in range(90)
    ]
    decoder = ld06.Ld06Decoder()
    assembler = Assembler(AssemblerParams(range_min_m=0.02, range_max_m=12.0))
    period_ns = int(1e9 / 10 / 30)
    scans = []
    for k, raw in enumerate(raws):
        scans += run(assembler, ld06.to_blocks(decoder.feed(raw, k * period_ns)))
    first, second = scans
    assert first.samples == 360 and first.complete
    # Packets 28 and 58 span 354°..5°; their point 6 is at 0°.
    assert first.stamp_ns == pytest.approx(28 * period_ns + 6 * period_ns / 12, abs=1e3)
    expected = 58 * period_ns + 6 * (period_ns // 12)
    assert second.stamp_ns == pytest.approx(expected, abs=period_ns // 12)


def test_callers_arrays_are_left_untouched() -> None:
    ranges = np.array([0.05, 2.0, 20.0, 3.0])
    block = SampleBlock(
        angles_rad=np.radians([0.0, 90.0, 180.0, 270.0]),
        ranges_m=ranges,
        intensities=np.zeros(4, dtype=np.float32),
        stamp_ns=0,
    )
    assembler = Assembler(
        AssemblerParams(range_min_m=0.13, range_max_m=8.0, publish_incomplete=True)
    )
    assembler.push(block)
    assembler.push(block)
    np.testing.assert_array_equal(ranges, [0.05, 2.0, 20.0, 3.0])


def test_zero_bins_is_refused_naming_the_value() -> None:
    with pytest.raises(ScanConfigError, match="bins >= 1, got 0"):
        Assembler(delta_params(bins=0))


@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(0, 20_000), max_size=40))
def test_any_chunking_of_the_bytes_gives_the_same_scans(cuts: list[int]) -> None:
    """Frames read together are merged into one block: that must not change a scan."""
    rng = np.random.default_rng(3)
    stream = b"".join(
        delta2a.encode_measurement(
            speed_rev_s=SPEED,
            start_angle_rad=2 * math.pi * (k % 16) / 16,
            ranges_m=rng.uniform(0.1, 9.0, 47),
            qualities=rng.integers(0, 256, 47),
        )
        for k in range(3 * 16 + 1)
    )
    points = sorted({c % (len(stream) + 1) for c in cuts})
    edges = [0, *points, len(stream)]

    def scans_of(chunks: list[bytes]) -> list[Scan]:
        decoder = delta2a.Delta2aDecoder()
        assembler = Assembler(delta_params())
        blocks = [b for c in chunks for b in delta2a.to_blocks(decoder.feed(c))]
        return run(assembler, blocks)

    whole = scans_of([stream])
    parts = scans_of([stream[a:b] for a, b in zip(edges, edges[1:], strict=False)])
    assert len(whole) == len(parts) == 3
    for one, other in zip(whole, parts, strict=True):
        np.testing.assert_array_equal(one.ranges_m, other.ranges_m)
        np.testing.assert_array_equal(one.intensities, other.intensities)
        assert one.samples == other.samples
