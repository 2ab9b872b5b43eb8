"""3irobotix Delta-2A: incremental decoder of its UART frames (``docs/devices.md``)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .block import SampleBlock
from .stream import ByteBuffer, DecoderStats, SkipTracker

HEADER = 0xAA
FRAME_TYPE = 0x61
CMD_MEASUREMENT = 0xAD
CMD_SPEED_ERROR = 0xAE
FRAMES_PER_REVOLUTION = 16
MIN_LENGTH = 6
MAX_LENGTH = 250
_PARAMS_OFFSET = 8
_SAMPLES_OFFSET = 13
_SAMPLE_DTYPE = np.dtype([("quality", "u1"), ("distance", ">u2")])
_SPEED_UNIT_REV_S = 0.05
_ANGLE_UNIT_RAD = math.radians(0.01)
_DISTANCE_UNIT_M = 0.25e-3

Checksum = Literal["sum", "crc16"]


def _crc16_modbus_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
        table.append(crc)
    return table


_CRC16_TABLE = _crc16_modbus_table()


def crc16_modbus(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/MODBUS (reflected poly 0xA001, init 0xFFFF); check value 0x4B37."""
    crc = 0xFFFF
    table = _CRC16_TABLE
    for byte in data:
        crc = (crc >> 8) ^ table[(crc ^ byte) & 0xFF]
    return crc


def checksum_sum(data: bytes | bytearray | memoryview) -> int:
    """The 16-bit wrapping byte sum the vendor's example frames carry."""
    return sum(data) & 0xFFFF


@dataclass(frozen=True, slots=True)
class MeasurementFrame:
    """One 0xAD frame: 1/16 of a revolution, units converted to SI.

    ``angles_rad`` follow the vendor rule: sample i at start + i · 2π / (16 N).
    ``ranges_m`` is ``inf`` where the distance field is 0 (no return).
    """

    stamp_ns: int
    speed_rev_s: float
    offset_angle_rad: float
    start_angle_rad: float
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    qualities: np.ndarray
    checksum: Checksum


@dataclass(frozen=True, slots=True)
class SpeedErrorFrame:
    """One 0xAE frame: the motor is not at its set speed yet."""

    stamp_ns: int
    speed_rev_s: float
    checksum: Checksum


Delta2aFrame = MeasurementFrame | SpeedErrorFrame


class Delta2aDecoder:
    """Turns any chunking of the Delta-2A byte stream into frames; never raises.

    A candidate header (``AA 00 L``) is decided once its ``L + 2`` bytes are in:
    a frame whose checksum matches neither the byte sum nor CRC-16/MODBUS (as
    sent, or byte-swapped) costs one skipped byte, so a valid frame hidden
    behind a false header is still found.
    """

    def __init__(self, byte_period_ns: float = 0.0) -> None:
        self.stats = DecoderStats()
        self._buf = ByteBuffer(byte_period_ns)
        self._skips = SkipTracker(self.stats)

    def feed(self, data: bytes, stamp_ns: int = 0) -> list[Delta2aFrame]:
        """Add bytes read at host time ``stamp_ns``; return the frames they complete."""
        self.stats.bytes_in += len(data)
        self._buf.append(data, stamp_ns)
        buf = self._buf.data
        n = len(buf)
        pos = 0
        found: list[_Checked] = []
        while pos < n:
            head = buf.find(HEADER, pos)
            if head < 0:
                self._skips.skip(n - pos)
                pos = n
                break
            self._skips.skip(head - pos)
            pos = head
            if n - pos < 3:
                break
            length = (buf[pos + 1] << 8) | buf[pos + 2]
            if not MIN_LENGTH <= length <= MAX_LENGTH:
                self._skips.skip(1)
                pos += 1
                continue
            if n - pos < length + 2:
                break
            raw = bytes(buf[pos : pos + length + 2])
            checked = self._check(raw, length, self._buf.stamp_at(pos))
            if checked is None:
                self._skips.skip(1)
                pos += 1
                continue
            self._skips.locked()
            pos += length + 2
            if checked.raw[5] in (CMD_MEASUREMENT, CMD_SPEED_ERROR):
                self.stats.frames += 1
                found.append(checked)
            else:
                self.stats.ignored_frames += 1
        self._buf.consume(pos)
        return _frames(found) if found else []

    def _check(self, raw: bytes, length: int, stamp_ns: int) -> _Checked | None:
        """The frame if its checksum and layout hold (any command), else ``None``."""
        sent = (raw[length] << 8) | raw[length + 1]
        body = raw[:length]
        checksum: Checksum
        if checksum_sum(body) == sent:
            checksum = "sum"
        else:
            crc = crc16_modbus(body)
            if crc != sent and ((crc & 0xFF) << 8 | crc >> 8) != sent:
                self.stats.checksum_failures += 1
                return None
            checksum = "crc16"
        params = (raw[6] << 8) | raw[7]
        if raw[4] != FRAME_TYPE or params != length - _PARAMS_OFFSET:
            return None
        command = raw[5]
        if command == CMD_MEASUREMENT and (params < 5 or (params - 5) % 3):
            return None
        if command == CMD_SPEED_ERROR and params != 1:
            return None
        return _Checked(raw=raw, stamp_ns=stamp_ns, checksum=checksum)


@dataclass(frozen=True, slots=True)
class _Checked:
    raw: bytes
    stamp_ns: int
    checksum: Checksum


def _frames(found: list[_Checked]) -> list[Delta2aFrame]:
    """Decode checked frames; the samples of all of them in one numpy pass."""
    measured = [f for f in found if f.raw[5] == CMD_MEASUREMENT]
    samples = np.frombuffer(
        b"".join(f.raw[_SAMPLES_OFFSET:-2] for f in measured), dtype=_SAMPLE_DTYPE
    )
    distance = samples["distance"]
    ranges_m = distance * _DISTANCE_UNIT_M
    ranges_m[distance == 0] = np.inf
    qualities = samples["quality"].copy()
    frames: list[Delta2aFrame] = []
    end = 0
    for f in found:
        raw = f.raw
        speed_rev_s = raw[8] * _SPEED_UNIT_REV_S
        if raw[5] != CMD_MEASUREMENT:
            frames.append(
                SpeedErrorFrame(
                    stamp_ns=f.stamp_ns, speed_rev_s=speed_rev_s, checksum=f.checksum
                )
            )
            continue
        count = (len(raw) - _SAMPLES_OFFSET - 2) // 3
        begin, end = end, end + count
        start_rad = ((raw[11] << 8) | raw[12]) * _ANGLE_UNIT_RAD
        frames.append(
            MeasurementFrame(
                stamp_ns=f.stamp_ns,
                speed_rev_s=speed_rev_s,
                offset_angle_rad=int.from_bytes(raw[9:11], "big", signed=True)
                * _ANGLE_UNIT_RAD,
                start_angle_rad=start_rad,
                angles_rad=start_rad + _sample_offsets_rad(count),
                ranges_m=ranges_m[begin:end],
                qualities=qualities[begin:end],
                checksum=f.checksum,
            )
        )
    return frames


@functools.cache
def _sample_offsets_rad(count: int) -> np.ndarray:
    """Sample i's angle after the frame's start: i · 2π / (16 N) (read-only)."""
    offsets = np.arange(count) * (
        2.0 * math.pi / (FRAMES_PER_REVOLUTION * max(count, 1))
    )
    offsets.flags.writeable = False
    return offsets


def to_blocks(frames: list[Delta2aFrame]) -> list[SampleBlock]:
    """The measurement frames as one sample block (speed frames carry no samples).

    Frames from one read are merged so the assembler works once per read. The
    head sends a frame once it has measured its last sample, so the block's
    stamp, its first sample's time, is the first frame's arrival less a
    frame's sweep (1/16 of a turn at the reported speed: 9 ms at 7 rev/s).
    """
    measured = [f for f in frames if isinstance(f, MeasurementFrame)]
    if not measured:
        return []
    first = measured[0]
    sweep_ns = (
        round(1e9 / (FRAMES_PER_REVOLUTION * first.speed_rev_s))
        if first.speed_rev_s > 0
        else 0
    )
    return [
        SampleBlock(
            angles_rad=np.concatenate([f.angles_rad for f in measured]),
            ranges_m=np.concatenate([f.ranges_m for f in measured]),
            intensities=np.concatenate([f.qualities for f in measured]).astype(
                np.float32
            ),
            stamp_ns=first.stamp_ns - sweep_ns,
            speed_rev_s=sum(f.speed_rev_s for f in measured) / len(measured),
        )
    ]


def encode_measurement(
    *,
    speed_rev_s: float,
    start_angle_rad: float,
    ranges_m: np.ndarray,
    qualities: np.ndarray,
    offset_angle_rad: float = 0.0,
    protocol: int = 0,
    checksum: Checksum = "sum",
) -> bytes:
    """Build one 0xAD frame (the simulator's and the tests' inverse of the decoder).

    Ranges that are not finite or round to 0 are sent as 0 (no return).
    """
    dist = np.asarray(ranges_m, dtype=np.float64) / _DISTANCE_UNIT_M
    dist = np.where(np.isfinite(dist), np.clip(np.rint(dist), 0, 0xFFFF), 0)
    samples = np.empty(dist.shape[0], dtype=_SAMPLE_DTYPE)
    samples["quality"] = np.asarray(qualities, dtype=np.uint8)
    samples["distance"] = dist.astype(np.uint16)
    params = (
        bytes([round(speed_rev_s / _SPEED_UNIT_REV_S) & 0xFF])
        + round(offset_angle_rad / _ANGLE_UNIT_RAD).to_bytes(2, "big", signed=True)
        + (round(start_angle_rad / _ANGLE_UNIT_RAD) % 36000).to_bytes(2, "big")
        + samples.tobytes()
    )
    return _encode(CMD_MEASUREMENT, params, protocol, checksum)


def encode_speed_error(
    speed_rev_s: float, *, protocol: int = 0, checksum: Checksum = "sum"
) -> bytes:
    """Build one 0xAE frame."""
    params = bytes([round(speed_rev_s / _SPEED_UNIT_REV_S) & 0xFF])
    return _encode(CMD_SPEED_ERROR, params, protocol, checksum)


def _encode(command: int, params: bytes, protocol: int, checksum: Checksum) -> bytes:
    length = _PARAMS_OFFSET + len(params)
    body = (
        bytes([HEADER])
        + length.to_bytes(2, "big")
        + bytes([protocol, FRAME_TYPE, command])
        + len(params).to_bytes(2, "big")
        + params
    )
    value = checksum_sum(body) if checksum == "sum" else crc16_modbus(body)
    return body + value.to_bytes(2, "big")
