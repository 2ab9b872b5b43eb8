"""LD06: CRC-8 (poly 0x4D), a hand-built packet, angle interpolation, robustness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from services.lidar.core import ld06
from services.lidar.core.ld06 import Ld06Decoder, crc8, encode_packet


def crc8_bitwise(data: bytes) -> int:
    """The docs/devices.md definition bit by bit: poly 0x4D, MSB first, init 0."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x4D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def test_crc8_of_single_bytes_by_hand() -> None:
    # 0x01 shifts to 0x80 after 7 steps and folds in the polynomial on the 8th.
    assert crc8(b"\x01") == 0x4D
    # 0x02 reaches 0x4D on the 7th step and shifts once more.
    assert crc8(b"\x02") == 0x9A
    assert crc8(b"\x03") == 0x4D ^ 0x9A
    assert crc8(b"\x00") == 0


def test_crc8_table_agrees_with_the_bitwise_definition() -> None:
    data = bytes(np.random.default_rng(0).integers(0, 256, 300, dtype=np.uint8))
    assert crc8(data) == crc8_bitwise(data)
    assert list(ld06.CRC8_TABLE[:8]) == [0x00, 0x4D, 0x9A, 0xD7, 0x79, 0x34, 0xE3, 0xAE]


def hand_packet() -> bytes:
    """Speed 3600 °/s, start 350.00°, end 4.30° (wraps), 12 points, stamp 1234 ms."""
    body = bytearray(b"\x54\x2c")
    body += (3600).to_bytes(2, "little")
    body += (35000).to_bytes(2, "little")
    for i in range(12):
        body += (100 * (i + 1)).to_bytes(2, "little") + bytes([200 + i])
    body += (430).to_bytes(2, "little")
    body += (1234).to_bytes(2, "little")
    return bytes(body) + bytes([crc8_bitwise(bytes(body))])


def test_hand_built_packet_decodes_with_wrapping_angles() -> None:
    raw = hand_packet()
    assert len(raw) == 47
    (packet,) = Ld06Decoder().feed(raw)
    assert packet.speed_rev_s == pytest.approx(10.0)
    assert packet.device_stamp_s == pytest.approx(1.234)
    np.testing.assert_allclose(packet.ranges_m, 0.1 * np.arange(1, 13))
    assert packet.intensities.tolist() == list(range(200, 212))
    # (430 − 35000 + 36000) mod 36000 = 1430 centidegrees over 11 gaps = 1.30°.
    expected_deg = np.mod(350.0 + 1.3 * np.arange(12), 360.0)
    np.testing.assert_allclose(packet.angles_rad, np.radians(expected_deg), atol=1e-12)
    assert packet.angles_rad[-1] == pytest.approx(math.radians(4.3))


def test_packet_with_bad_crc_is_counted_and_skipped() -> None:
    bad = bytearray(hand_packet())
    bad[10] ^= 1
    decoder = Ld06Decoder()
    assert decoder.feed(bytes(bad) + hand_packet())[0].device_stamp_s == 1.234
    assert decoder.stats.checksum_failures == 1
    assert decoder.stats.frames == 1


def test_encoder_matches_the_hand_built_packet() -> None:
    raw = encode_packet(
        speed_rev_s=10.0,
        start_angle_rad=math.radians(350.0),
        end_angle_rad=math.radians(4.3),
        ranges_m=0.1 * np.arange(1, 13),
        intensities=np.arange(200, 212),
        device_stamp_s=1.234,
    )
    assert raw == hand_packet()


def _split(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]


def _packets(rng: np.random.Generator, count: int) -> list[bytes]:
    return [
        encode_packet(
            speed_rev_s=10.0,
            start_angle_rad=math.radians(15.0 * k),
            end_angle_rad=math.radians(15.0 * k + 13.2),
            ranges_m=rng.uniform(0.02, 12.0, 12),
            intensities=rng.integers(0, 256, 12),
            device_stamp_s=k * 0.01,
        )
        for k in range(count)
    ]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    garbage=st.lists(st.binary(max_size=30), min_size=6, max_size=6),
    cuts=st.lists(st.integers(0, 1000), max_size=30),
)
# Found by a CI-like run: the first 18 bytes of a packet, then the packet,
# make a false header whose CRC-8 matches; it spans 95°, which no packet does.
@example(seed=664551, garbage=[b""] * 6, cuts=[])
def test_random_chunking_and_garbage_never_lose_a_valid_packet(
    seed: int, garbage: list[bytes], cuts: list[int]
) -> None:
    valid = _packets(np.random.default_rng(seed), 5)
    stream = garbage[0] + valid[0][: seed % 47]
    for packet, junk in zip(valid, garbage[1:], strict=True):
        stream += packet + junk
    decoder = Ld06Decoder()
    got = [
        p.device_stamp_s
        for c in _split(stream + b"\x00" * 47, cuts)
        for p in decoder.feed(c)
    ]
    it = iter(got)
    assert all(any(abs(s - k * 0.01) < 1e-9 for s in it) for k in range(5))


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=400), cuts=st.lists(st.integers(0, 400), max_size=20))
def test_arbitrary_bytes_never_raise(data: bytes, cuts: list[int]) -> None:
    decoder = Ld06Decoder()
    for chunk in _split(b"\x54\x2c" + data, cuts):
        decoder.feed(chunk)
    assert decoder.stats.bytes_in == len(data) + 2
