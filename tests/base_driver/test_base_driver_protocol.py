"""Protocol codec against the vectors the C++ tests also check (firmware/protocol)."""

from __future__ import annotations

import msgspec
import pytest

from services.base_driver.core import (
    ChecksumError,
    FramingError,
    LengthError,
    UnknownMessageError,
    VersionError,
)
from services.base_driver.core.framing import (
    cobs_decode,
    cobs_encode,
    crc16_ccitt_false,
)
from services.base_driver.core.protocol import (
    Hello,
    MessageType,
    Telemetry,
    body_size,
    decode_packet,
    encode_frame,
    encode_packet,
)


def test_crc16_check_value_is_0x29b1() -> None:
    """CRC catalogue: CRC-16/CCITT-FALSE of b"123456789" is 0x29B1."""
    assert crc16_ccitt_false(b"123456789") == 0x29B1


def test_crc16_matches_vectors(vectors: dict) -> None:
    for case in vectors["crc16_ccitt_false"]:
        assert crc16_ccitt_false(bytes.fromhex(case["data"])) == case["crc"]


def test_cobs_matches_vectors_both_ways(vectors: dict) -> None:
    for case in vectors["cobs"]:
        decoded, encoded = (
            bytes.fromhex(case["decoded"]),
            bytes.fromhex(case["encoded"]),
        )
        assert cobs_encode(decoded) == encoded
        assert 0 not in encoded
        assert cobs_decode(encoded) == decoded


@pytest.mark.parametrize("index", range(4))
def test_cobs_rejects_invalid_frames(vectors: dict, index: int) -> None:
    with pytest.raises(FramingError, match="COBS"):
        cobs_decode(bytes.fromhex(vectors["cobs_invalid"][index]))


def test_every_vector_message_decodes_to_its_fields(vectors: dict) -> None:
    assert len(vectors["messages"]) == 8
    for case in vectors["messages"]:
        msg = decode_packet(bytes.fromhex(case["packet"]))
        assert type(msg).__name__ == case["name"]
        assert msg == msgspec.convert(case["fields"], type(msg))
        assert msgspec.json.decode(msgspec.json.encode(msg)) == case["fields"]


def test_every_vector_message_encodes_to_its_bytes(vectors: dict) -> None:
    for case in vectors["messages"]:
        msg = decode_packet(bytes.fromhex(case["packet"]))
        assert encode_packet(msg).hex() == case["packet"]
        assert encode_frame(msg).hex() == case["frame"]
        assert (
            len(bytes.fromhex(case["packet"]))
            == body_size(MessageType(case["type"])) + 4
        )


def test_hello_worked_example_from_protocol_md() -> None:
    frame = encode_frame(Hello(nonce=0x12345678))
    assert frame == bytes.fromhex("09010178563412311b00")


def _recrc(packet: bytes) -> bytes:
    body = packet[:-2]
    return body + crc16_ccitt_false(body).to_bytes(2, "big")


def test_decode_names_each_kind_of_bad_packet(vectors: dict) -> None:
    good = bytes.fromhex(vectors["messages"][0]["packet"])
    with pytest.raises(ChecksumError, match="CRC"):
        decode_packet(good[:2] + bytes([good[2] ^ 1]) + good[3:])
    with pytest.raises(LengthError, match="at least 4"):
        decode_packet(good[:3])
    with pytest.raises(VersionError, match="expected 1"):
        decode_packet(_recrc(b"\x02" + good[1:]))
    with pytest.raises(UnknownMessageError, match="0x7F"):
        decode_packet(_recrc(good[:1] + b"\x7f" + good[2:]))
    with pytest.raises(LengthError, match="HELLO body of 5 bytes, expected 4"):
        decode_packet(_recrc(good[:2] + b"\xaa" + good[2:]))


def test_telemetry_is_117_body_bytes_and_fits_the_link_budget() -> None:
    """121-byte packet + COBS + delimiter at 50 Hz is well under 115200 baud."""
    assert body_size(MessageType.TELEMETRY) == 117
    wire_bytes_per_s = (117 + 4 + 2 + 1) * 50
    assert wire_bytes_per_s * 10 < 115_200 * 0.6


def test_telemetry_round_trips(vectors: dict) -> None:
    case = next(m for m in vectors["messages"] if m["name"] == "Telemetry")
    msg = msgspec.convert(case["fields"], Telemetry)
    assert decode_packet(encode_packet(msg)) == msg
