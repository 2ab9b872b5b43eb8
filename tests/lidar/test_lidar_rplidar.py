"""RPLIDAR: requests, descriptors, the worked node of ``docs/devices.md``, decoding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.lidar.core import rplidar
from services.lidar.core.errors import ResponseError
from services.lidar.core.rplidar import (
    Descriptor,
    Health,
    HealthStatus,
    Info,
    Nodes,
    RplidarDecoder,
)

SCAN_DESCRIPTOR = bytes.fromhex("A5 5A 05 00 00 40 81")
WORKED_NODE = bytes.fromhex("BD 01 2D A0 0F")


def test_worked_node_is_a_new_revolution_at_90_deg_and_1_m() -> None:
    assert rplidar.node_valid(WORKED_NODE).tolist() == [True]
    nodes = rplidar.parse_nodes(WORKED_NODE)
    assert nodes.new_revolution.tolist() == [True]
    assert nodes.qualities.tolist() == [47]
    assert nodes.angles_rad[0] == pytest.approx(math.pi / 2)
    assert nodes.ranges_m[0] == pytest.approx(1.0)


def test_node_with_equal_start_bits_or_clear_check_bit_is_invalid() -> None:
    both_start_bits = bytes([0xBF]) + WORKED_NODE[1:]
    no_check_bit = WORKED_NODE[:1] + bytes([0x00]) + WORKED_NODE[2:]
    assert rplidar.node_valid(both_start_bits + no_check_bit).tolist() == [False] * 2


def test_requests_without_payload_are_two_bytes() -> None:
    assert rplidar.stop() == b"\xa5\x25"
    assert rplidar.reset() == b"\xa5\x40"
    assert rplidar.scan() == b"\xa5\x20"
    assert rplidar.force_scan() == b"\xa5\x21"
    assert rplidar.get_info() == b"\xa5\x50"
    assert rplidar.get_health() == b"\xa5\x52"


def test_motor_pwm_request_carries_size_payload_and_xor_checksum() -> None:
    # 660 = 0x0294 little-endian; xor A5 ^ F0 ^ 02 ^ 94 ^ 02 = 0xC1.
    assert rplidar.set_motor_pwm(660) == bytes.fromhex("A5 F0 02 94 02 C1")


def test_request_sets_the_payload_bit_on_plain_commands() -> None:
    raw = rplidar.request(0x20, b"\x01")
    assert raw[:3] == bytes([0xA5, 0xA0, 0x01])
    assert raw[-1] == 0xA5 ^ 0xA0 ^ 0x01 ^ 0x01


def test_scan_descriptor_is_multiple_mode_five_byte_scan() -> None:
    d = rplidar.parse_descriptor(SCAN_DESCRIPTOR)
    assert (d.size, d.mode, d.type) == (5, rplidar.SendMode.MULTIPLE, 0x81)


def test_parse_descriptor_rejects_wrong_sync_naming_the_bytes() -> None:
    with pytest.raises(ResponseError, match="a5 5b"):
        rplidar.parse_descriptor(bytes.fromhex("A5 5B 05 00 00 40 81"))


def test_info_and_health_replies_decode_through_the_stream() -> None:
    info_payload = bytes([0x18, 0x1D, 0x01, 0x07]) + bytes(range(16))
    stream = (
        bytes.fromhex("A5 5A 14 00 00 00 04")
        + info_payload
        + bytes.fromhex("A5 5A 03 00 00 00 06")
        + bytes([1, 0x34, 0x12])
    )
    frames = RplidarDecoder().feed(stream)
    assert [type(f) for f in frames] == [Descriptor, Info, Descriptor, Health]
    info, health = frames[1], frames[3]
    assert (info.model, info.firmware_major, info.firmware_minor) == (0x18, 1, 0x1D)
    assert info.hardware == 7
    assert info.serial == bytes(range(16)).hex().upper()
    assert health == Health(status=HealthStatus.WARNING, error_code=0x1234)


def _scan_stream(rng: np.random.Generator, count: int) -> bytes:
    angles = np.linspace(0, 2 * math.pi, count, endpoint=False)
    return rplidar.encode_nodes(
        angles,
        rng.uniform(0.2, 10.0, count),
        rng.integers(0, 64, count),
        np.arange(count) == 0,
    )


def test_scan_after_garbage_decodes_every_node() -> None:
    nodes = _scan_stream(np.random.default_rng(0), 50)
    decoder = RplidarDecoder()
    frames = decoder.feed(b"\x13\x37\xa5" + SCAN_DESCRIPTOR + nodes)
    got = [f for f in frames if isinstance(f, Nodes)]
    assert sum(len(f.angles_rad) for f in got) == 50
    assert decoder.stats.bad_bytes == 3


def test_new_descriptor_inside_a_scan_switches_response() -> None:
    nodes = _scan_stream(np.random.default_rng(1), 10)
    health = bytes.fromhex("A5 5A 03 00 00 00 06 00 00 00")
    frames = RplidarDecoder().feed(SCAN_DESCRIPTOR + nodes + health)
    assert isinstance(frames[-1], Health)
    assert frames[-1].status == HealthStatus.GOOD


def test_decoder_in_scanning_mode_needs_no_descriptor() -> None:
    frames = RplidarDecoder(scanning=True).feed(WORKED_NODE)
    assert isinstance(frames[0], Nodes)


def _split(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]


def _node_bytes(frames: list) -> bytes:
    return b"".join(
        rplidar.encode_nodes(f.angles_rad, f.ranges_m, f.qualities, f.new_revolution)
        for f in frames
        if isinstance(f, Nodes)
    )


@settings(max_examples=50, deadline=None)
@given(
    garbage=st.binary(max_size=50),
    cuts=st.lists(st.integers(0, 2000), max_size=30),
)
def test_random_chunking_and_leading_garbage_keep_every_node(
    garbage: bytes, cuts: list[int]
) -> None:
    """Nodes carry no header, so garbage is only survivable before the descriptor."""
    nodes = _scan_stream(np.random.default_rng(2), 100)
    while b"\xa5\x5a" in garbage:
        garbage = garbage.replace(b"\xa5\x5a", b"")
    stream = garbage + SCAN_DESCRIPTOR + nodes
    decoder = RplidarDecoder()
    frames = [f for c in _split(stream, cuts) for f in decoder.feed(c)]
    assert _node_bytes(frames) == nodes


@settings(max_examples=100, deadline=None)
@given(
    data=st.binary(max_size=400),
    cuts=st.lists(st.integers(0, 400), max_size=20),
    scanning=st.booleans(),
)
def test_arbitrary_bytes_never_raise(
    data: bytes, cuts: list[int], scanning: bool
) -> None:
    decoder = RplidarDecoder(scanning=scanning)
    for chunk in _split(SCAN_DESCRIPTOR[: len(data) % 8] + data, cuts):
        decoder.feed(chunk)
    assert decoder.stats.bad_bytes <= decoder.stats.bytes_in
