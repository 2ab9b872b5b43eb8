"""LDROBOT LD06 / LD19: CRC-8 and an incremental decoder of its 47-byte packets."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .block import SampleBlock
from .stream import ByteBuffer, DecoderStats, SkipTracker

HEADER = b"\x54\x2c"
PACKET_SIZE = 47
POINTS = 12
CRC_POLY = 0x4D
_POINT_DTYPE = np.dtype([("distance", "<u2"), ("intensity", "u1")])
_CENTIDEG = 36000
_CENTIDEG_RAD = math.radians(0.01)


def _crc8_table(poly: int) -> bytes:
    table = bytearray()
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return bytes(table)


CRC8_TABLE = _crc8_table(CRC_POLY)


def crc8(data: bytes | bytearray | memoryview) -> int:
    """CRC-8: poly 0x4D, MSB first, init 0, no reflection, no final xor (by table)."""
    crc = 0
    table = CRC8_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc


@dataclass(frozen=True, slots=True)
class Packet:
    """One 47-byte packet, SI units; ``ranges_m`` is ``inf`` where 0 mm was sent.

    Point angles interpolate start → end over the 11 gaps, across 360° if
    the packet wraps; ``device_stamp_s`` is the sensor's wrapping ms clock.
    """

    stamp_ns: int
    speed_rev_s: float
    start_angle_rad: float
    end_angle_rad: float
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    intensities: np.ndarray
    device_stamp_s: float


class Ld06Decoder:
    """Turns any chunking of the LD06 byte stream into packets; never raises.

    A candidate ``54 2C`` is decided once 47 bytes are in; a CRC failure (or
    angles no packet has, see :func:`_plausible`) costs one skipped byte so a
    packet behind a false header is still found.
    """

    def __init__(self, byte_period_ns: float = 0.0) -> None:
        self.stats = DecoderStats()
        self._buf = ByteBuffer(byte_period_ns)
        self._skips = SkipTracker(self.stats)

    def feed(self, data: bytes, stamp_ns: int = 0) -> list[Packet]:
        """Add bytes read at host time ``stamp_ns``; return the packets completed."""
        self.stats.bytes_in += len(data)
        self._buf.append(data, stamp_ns)
        buf = self._buf.data
        n = len(buf)
        pos = 0
        packets: list[Packet] = []
        while pos < n:
            head = buf.find(HEADER, pos)
            if head < 0:
                keep = 1 if buf[-1] == HEADER[0] else 0
                self._skips.skip(n - pos - keep)
                pos = max(pos, n - keep)
                break
            self._skips.skip(head - pos)
            pos = head
            if n - pos < PACKET_SIZE:
                break
            raw = bytes(buf[pos : pos + PACKET_SIZE])
            if crc8(raw[:-1]) != raw[-1] or not _plausible(raw):
                self.stats.checksum_failures += 1
                self._skips.skip(1)
                pos += 1
                continue
            self._skips.locked()
            self.stats.frames += 1
            packets.append(parse_packet(raw, self._buf.stamp_at(pos)))
            pos += PACKET_SIZE
        self._buf.consume(pos)
        return packets


# Twelve points span ~9° at 10 rev/s (4500 points/s) and ~13° at 15 rev/s.
_MAX_SPAN_CENTIDEG = 3000


def _plausible(raw: bytes) -> bool:
    """Angles below 360° and twelve points within 30°: a CRC-8 lets one false
    header in 256 through, and one that swallows the start of the packet
    behind it would lose that packet."""
    start = int.from_bytes(raw[4:6], "little")
    end = int.from_bytes(raw[42:44], "little")
    span = (end - start + _CENTIDEG) % _CENTIDEG
    return start < _CENTIDEG and end < _CENTIDEG and span <= _MAX_SPAN_CENTIDEG


def parse_packet(raw: bytes, stamp_ns: int = 0) -> Packet:
    """Fields of one CRC-checked 47-byte packet."""
    speed_deg_s = int.from_bytes(raw[2:4], "little")
    start = int.from_bytes(raw[4:6], "little") % _CENTIDEG
    end = int.from_bytes(raw[42:44], "little") % _CENTIDEG
    points = np.frombuffer(raw, dtype=_POINT_DTYPE, count=POINTS, offset=6)
    step = ((end - start + _CENTIDEG) % _CENTIDEG) / (POINTS - 1)
    angles = np.mod(start + step * np.arange(POINTS), _CENTIDEG) * _CENTIDEG_RAD
    distance = points["distance"]
    ranges_m = distance * 1e-3
    ranges_m[distance == 0] = np.inf
    return Packet(
        stamp_ns=stamp_ns,
        speed_rev_s=speed_deg_s / 360.0,
        start_angle_rad=start * _CENTIDEG_RAD,
        end_angle_rad=end * _CENTIDEG_RAD,
        angles_rad=angles,
        ranges_m=ranges_m,
        intensities=points["intensity"].astype(np.float32),
        device_stamp_s=int.from_bytes(raw[44:46], "little") * 1e-3,
    )


def to_blocks(packets: list[Packet]) -> list[SampleBlock]:
    return [
        SampleBlock(
            angles_rad=p.angles_rad,
            ranges_m=p.ranges_m,
            intensities=p.intensities,
            stamp_ns=p.stamp_ns,
            speed_rev_s=p.speed_rev_s,
        )
        for p in packets
    ]


def encode_packet(
    *,
    speed_rev_s: float,
    start_angle_rad: float,
    end_angle_rad: float,
    ranges_m: np.ndarray,
    intensities: np.ndarray,
    device_stamp_s: float = 0.0,
) -> bytes:
    """Build one packet with its CRC (inverse of the parser, for sim and tests)."""
    dist = np.asarray(ranges_m, dtype=np.float64) * 1e3
    dist = np.where(np.isfinite(dist), np.clip(np.rint(dist), 0, 0xFFFF), 0)
    points = np.empty(POINTS, dtype=_POINT_DTYPE)
    points["distance"] = dist.astype(np.uint16)
    points["intensity"] = np.asarray(intensities, dtype=np.uint8)
    body = (
        HEADER
        + round(speed_rev_s * 360.0).to_bytes(2, "little")
        + (round(math.degrees(start_angle_rad) * 100) % _CENTIDEG).to_bytes(2, "little")
        + points.tobytes()
        + (round(math.degrees(end_angle_rad) * 100) % _CENTIDEG).to_bytes(2, "little")
        + (round(device_stamp_s * 1e3) % 0x10000).to_bytes(2, "little")
    )
    return body + bytes([crc8(body)])
