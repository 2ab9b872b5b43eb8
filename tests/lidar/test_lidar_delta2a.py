"""Delta-2A decoder: the worked examples of ``docs/devices.md``, stream robustness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.lidar.core import delta2a
from services.lidar.core.delta2a import (
    Delta2aDecoder,
    MeasurementFrame,
    SpeedErrorFrame,
    crc16_modbus,
    encode_measurement,
    encode_speed_error,
)

# The 22 bytes docs/devices.md lists of the vendor's example frame.
WORKED_HEAD = bytes.fromhex(
    "AA 00 9A 01 61 AD 00 92 82 00 87 69 78 00 00 00 46 21 3A 54 23 78"
)
SPEED_FRAME = bytes.fromhex("AA 00 09 00 61 AE 00 01 69 02 2C")


def worked_example_frame() -> bytes:
    """The vendor frame of docs/devices.md: the bytes listed, 44 more samples,
    sum 0x35BC.

    The 44 unlisted samples are (q 80, 0x23A0) with the last low byte raised so
    the byte sum of [0, L) is the listed checksum 0x35BC.
    """
    samples = bytearray(bytes([80, 0x23, 0xA0]) * 44)
    samples[-1] += 0x35BC - sum(WORKED_HEAD) - sum(samples)
    return WORKED_HEAD + bytes(samples) + bytes.fromhex("35 BC")


def test_worked_example_frame_decodes_to_the_listed_fields() -> None:
    raw = worked_example_frame()
    assert len(raw) == 156
    (frame,) = Delta2aDecoder().feed(raw)
    assert isinstance(frame, MeasurementFrame)
    assert frame.checksum == "sum"
    assert frame.speed_rev_s == pytest.approx(6.5)
    assert frame.offset_angle_rad == pytest.approx(math.radians(1.35))
    assert frame.start_angle_rad == pytest.approx(math.radians(270.0))
    assert frame.ranges_m.shape == (47,)
    assert frame.ranges_m[0] == np.inf
    assert frame.ranges_m[1] == pytest.approx(2.1265)
    assert frame.ranges_m[2] == pytest.approx(2.2700)
    assert frame.qualities[:3].tolist() == [0, 70, 84]


def test_worked_example_sample_angles_step_by_a_sixteenth_turn_over_n() -> None:
    (frame,) = Delta2aDecoder().feed(worked_example_frame())
    step = math.radians(360.0 / (16 * 47))
    expected = math.radians(270.0) + step * np.arange(47)
    np.testing.assert_allclose(frame.angles_rad, expected)


def test_speed_error_frame_reports_5_25_rev_s() -> None:
    (frame,) = Delta2aDecoder().feed(SPEED_FRAME)
    assert isinstance(frame, SpeedErrorFrame)
    assert frame.speed_rev_s == pytest.approx(5.25)
    assert frame.checksum == "sum"


def test_crc16_modbus_matches_the_catalogue_check_value() -> None:
    """CRC RevEng catalogue, CRC-16/MODBUS: check("123456789") = 0x4B37."""
    assert crc16_modbus(b"123456789") == 0x4B37


def test_frame_with_crc16_checksum_is_accepted() -> None:
    raw = encode_speed_error(5.25, checksum="crc16")
    assert raw[:-2] == SPEED_FRAME[:-2]
    assert int.from_bytes(raw[-2:], "big") == crc16_modbus(SPEED_FRAME[:-2])
    (frame,) = Delta2aDecoder().feed(raw)
    assert frame.checksum == "crc16"


def test_frame_with_byte_swapped_crc16_is_accepted() -> None:
    crc = crc16_modbus(SPEED_FRAME[:-2])
    raw = SPEED_FRAME[:-2] + crc.to_bytes(2, "little")
    assert len(Delta2aDecoder().feed(raw)) == 1


def test_corrupted_frame_is_counted_and_the_next_one_still_decodes() -> None:
    bad = bytearray(worked_example_frame())
    bad[40] ^= 0xFF
    decoder = Delta2aDecoder()
    frames = decoder.feed(bytes(bad) + SPEED_FRAME)
    assert [type(f) for f in frames] == [SpeedErrorFrame]
    assert decoder.stats.checksum_failures == 1
    assert decoder.stats.resyncs == 1


def test_other_commands_are_counted_as_ignored() -> None:
    health = delta2a._encode(0xAB, b"\x00", 0, "sum")
    decoder = Delta2aDecoder()
    assert decoder.feed(health + SPEED_FRAME)[0].speed_rev_s == pytest.approx(5.25)
    assert decoder.stats.ignored_frames == 1
    assert decoder.stats.bad_bytes == 0


def test_encoder_and_decoder_round_trip_units() -> None:
    ranges = np.array([0.13, 1.0, np.inf, 7.99975])
    raw = encode_measurement(
        speed_rev_s=7.0,
        start_angle_rad=math.radians(22.5),
        ranges_m=ranges,
        qualities=np.array([1, 2, 3, 4]),
    )
    (frame,) = Delta2aDecoder().feed(raw)
    np.testing.assert_allclose(frame.ranges_m, ranges)
    assert frame.start_angle_rad == pytest.approx(math.radians(22.5))
    assert frame.speed_rev_s == pytest.approx(7.0)


def test_frame_is_stamped_with_the_arrival_of_its_header_byte() -> None:
    """Bytes of a chunk spread evenly over n byte periods before its read stamp."""
    byte_ns = 1000.0
    decoder = Delta2aDecoder(byte_period_ns=byte_ns)
    decoder.feed(b"\x00" * 100, stamp_ns=1_000_000)
    (frame,) = decoder.feed(b"\x00" * 9 + SPEED_FRAME, stamp_ns=2_000_000)
    # The second chunk is 20 bytes read at 2 ms; its 10th byte is the header.
    assert frame.stamp_ns == 2_000_000 - 20_000 + 10_000


def test_a_block_starts_a_frame_sweep_before_its_frame_arrived() -> None:
    """The head sends a frame after its last sample: at 6.5 rev/s the first
    of its samples was measured 1/16 turn (9.6 ms) before the header came."""
    raw = delta2a.encode_measurement(
        speed_rev_s=6.5,
        start_angle_rad=0.0,
        ranges_m=np.full(47, 2.0),
        qualities=np.full(47, 100),
    )
    (block,) = delta2a.to_blocks(Delta2aDecoder().feed(raw, stamp_ns=50_000_000))
    assert block.stamp_ns == 50_000_000 - round(1e9 / (16 * 6.5))


def _frames(rng: np.random.Generator, count: int) -> list[bytes]:
    return [
        encode_measurement(
            speed_rev_s=6.5,
            start_angle_rad=2 * math.pi * (k % 16) / 16,
            ranges_m=rng.uniform(0.1, 9.0, 47),
            qualities=rng.integers(0, 256, 47),
            checksum="sum" if k % 3 else "crc16",
        )
        for k in range(count)
    ]


def _key(frame: MeasurementFrame) -> tuple[float, bytes]:
    return (round(frame.start_angle_rad, 6), frame.ranges_m.tobytes())


def _is_subsequence(needles: list, haystack: list) -> bool:
    it = iter(haystack)
    return all(any(n == h for h in it) for n in needles)


def _split(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]


IDLE = b"\x00" * (delta2a.MAX_LENGTH + 2)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    garbage=st.lists(st.binary(max_size=40), min_size=6, max_size=6),
    cuts=st.lists(st.integers(0, 10_000), max_size=30),
)
def test_random_chunking_and_garbage_never_lose_a_valid_frame(
    seed: int, garbage: list[bytes], cuts: list[int]
) -> None:
    valid = _frames(np.random.default_rng(seed), 5)
    truncated = valid[0][: seed % len(valid[0])]
    stream = garbage[0] + truncated
    for frame, junk in zip(valid, garbage[1:], strict=True):
        stream += frame + junk
    decoder = Delta2aDecoder()
    out = []
    for chunk in _split(stream + IDLE, cuts):
        out += decoder.feed(chunk)
    expected = [_key(f) for f in delta2a.Delta2aDecoder().feed(b"".join(valid))]
    got = [_key(f) for f in out if isinstance(f, MeasurementFrame)]
    assert len(expected) == 5
    assert _is_subsequence(expected, got)


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=600), cuts=st.lists(st.integers(0, 600), max_size=20))
def test_arbitrary_bytes_never_raise_and_every_byte_is_accounted(
    data: bytes, cuts: list[int]
) -> None:
    decoder = Delta2aDecoder()
    for chunk in _split(data, cuts):
        decoder.feed(chunk)
    assert decoder.stats.bytes_in == len(data)
    assert decoder.stats.bad_bytes <= len(data)


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(0, 3000), max_size=40))
def test_any_chunking_gives_the_same_frames_as_one_read(cuts: list[int]) -> None:
    stream = b"".join(_frames(np.random.default_rng(7), 12)) + SPEED_FRAME
    whole = [repr(f) for f in Delta2aDecoder().feed(stream)]
    decoder = Delta2aDecoder()
    parts = [repr(f) for c in _split(stream, cuts) for f in decoder.feed(c)]
    assert parts == whole
    assert decoder.stats.bad_bytes == 0
