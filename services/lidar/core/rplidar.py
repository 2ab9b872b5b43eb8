"""Slamtec RPLIDAR A1/A2: request builders and an incremental response decoder."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .block import SampleBlock
from .errors import ResponseError
from .stream import ByteBuffer, DecoderStats, SkipTracker

SYNC = 0xA5
DESCRIPTOR_SYNC = b"\xa5\x5a"
DESCRIPTOR_SIZE = 7
NODE_SIZE = 5
DEFAULT_MOTOR_PWM = 660


class Command(IntEnum):
    STOP = 0x25
    RESET = 0x40
    SCAN = 0x20
    FORCE_SCAN = 0x21
    GET_INFO = 0x50
    GET_HEALTH = 0x52
    EXPRESS_SCAN = 0x82
    SET_MOTOR_PWM = 0xF0


class ResponseType(IntEnum):
    SCAN = 0x81
    INFO = 0x04
    HEALTH = 0x06


class SendMode(IntEnum):
    SINGLE = 0
    MULTIPLE = 1


class HealthStatus(IntEnum):
    GOOD = 0
    WARNING = 1
    ERROR = 2


def request(command: int, payload: bytes = b"") -> bytes:
    """``A5 cmd`` or, with a payload, ``A5 cmd|0x80 size payload xor`` (xor of all)."""
    if not payload:
        return bytes([SYNC, command])
    if len(payload) > 255:
        raise ResponseError(
            f"RPLIDAR request payload: expected at most 255 bytes, got {len(payload)}"
        )
    body = bytes([SYNC, command | 0x80, len(payload)]) + payload
    xor = 0
    for byte in body:
        xor ^= byte
    return body + bytes([xor])


def stop() -> bytes:
    return request(Command.STOP)


def reset() -> bytes:
    return request(Command.RESET)


def scan() -> bytes:
    return request(Command.SCAN)


def force_scan() -> bytes:
    return request(Command.FORCE_SCAN)


def get_info() -> bytes:
    return request(Command.GET_INFO)


def get_health() -> bytes:
    return request(Command.GET_HEALTH)


def set_motor_pwm(pwm: int = DEFAULT_MOTOR_PWM) -> bytes:
    """A2's motor speed command (u16 little-endian PWM); the A1 uses DTR instead."""
    return request(Command.SET_MOTOR_PWM, (pwm & 0xFFFF).to_bytes(2, "little"))


@dataclass(frozen=True, slots=True)
class Descriptor:
    """``A5 5A`` + u32 LE (low 30 bits size, top 2 bits send mode) + type."""

    size: int
    mode: int
    type: int
    stamp_ns: int = 0


def parse_descriptor(raw: bytes, stamp_ns: int = 0) -> Descriptor:
    """Parse one 7-byte response descriptor; ``ResponseError`` if it is not one."""
    if len(raw) != DESCRIPTOR_SIZE or raw[:2] != DESCRIPTOR_SYNC:
        raise ResponseError(
            f"RPLIDAR descriptor: expected 7 bytes starting A5 5A, got {raw.hex(' ')}"
        )
    word = int.from_bytes(raw[2:6], "little")
    return Descriptor(
        size=word & 0x3FFFFFFF, mode=word >> 30, type=raw[6], stamp_ns=stamp_ns
    )


@dataclass(frozen=True, slots=True)
class Info:
    model: int
    firmware_major: int
    firmware_minor: int
    hardware: int
    serial: str


def parse_info(payload: bytes) -> Info:
    """GET_INFO's 20-byte reply: model, firmware minor, major, hardware, serial."""
    if len(payload) != 20:
        raise ResponseError(
            f"RPLIDAR info: expected 20 payload bytes, got {len(payload)}"
        )
    return Info(
        model=payload[0],
        firmware_minor=payload[1],
        firmware_major=payload[2],
        hardware=payload[3],
        serial=payload[4:20].hex().upper(),
    )


@dataclass(frozen=True, slots=True)
class Health:
    status: HealthStatus | int
    error_code: int


def parse_health(payload: bytes) -> Health:
    """GET_HEALTH's 3-byte reply: status (0 good, 1 warning, 2 error), u16 LE code."""
    if len(payload) != 3:
        raise ResponseError(
            f"RPLIDAR health: expected 3 payload bytes, got {len(payload)}"
        )
    status = payload[0]
    return Health(
        status=HealthStatus(status) if status in (0, 1, 2) else status,
        error_code=int.from_bytes(payload[1:3], "little"),
    )


@dataclass(frozen=True, slots=True)
class Nodes:
    """A run of standard scan nodes, SI units; ``ranges_m`` is ``inf`` where 0 was sent.

    ``new_revolution`` marks nodes whose S bit was set.
    """

    stamp_ns: int
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    qualities: np.ndarray
    new_revolution: np.ndarray


RplidarFrame = Descriptor | Info | Health | Nodes

_NODE_DTYPE = np.dtype([("b0", "u1"), ("angle", "<u2"), ("distance", "<u2")])


def parse_nodes(raw: bytes, stamp_ns: int = 0) -> Nodes:
    """Parse whole 5-byte nodes (check them first with ``node_valid``)."""
    nodes = np.frombuffer(raw, dtype=_NODE_DTYPE, count=len(raw) // NODE_SIZE)
    distance = nodes["distance"]
    ranges_m = distance * (0.25e-3)
    ranges_m[distance == 0] = np.inf
    return Nodes(
        stamp_ns=stamp_ns,
        angles_rad=(nodes["angle"] >> 1) * (math.radians(1.0) / 64.0),
        ranges_m=ranges_m,
        qualities=(nodes["b0"] >> 2).astype(np.uint8),
        new_revolution=(nodes["b0"] & 1).astype(bool),
    )


def node_valid(raw: bytes | bytearray) -> np.ndarray:
    """Per whole node: the S / !S bits differ and the angle's check bit is 1."""
    nodes = np.frombuffer(raw, dtype=np.uint8).reshape(-1, NODE_SIZE)
    b0 = nodes[:, 0]
    return (((b0 ^ (b0 >> 1)) & 1) == 1) & ((nodes[:, 1] & 1) == 1)


class RplidarDecoder:
    """Turns any chunking of the RPLIDAR reply stream into frames; never raises.

    It waits for a response descriptor, then reads a single reply (info,
    health) or an unending run of scan nodes. Nodes have no header: a node
    failing its S / !S or check bit costs one skipped byte, and ``A5 5A`` in
    its place starts a new response. ``scanning=True`` starts in scan mode for
    a device that was already streaming when the port was opened.
    """

    def __init__(self, byte_period_ns: float = 0.0, *, scanning: bool = False) -> None:
        self.stats = DecoderStats()
        self._buf = ByteBuffer(byte_period_ns)
        self._skips = SkipTracker(self.stats)
        self._response: Descriptor | None = (
            Descriptor(size=NODE_SIZE, mode=SendMode.MULTIPLE, type=ResponseType.SCAN)
            if scanning
            else None
        )

    def feed(self, data: bytes, stamp_ns: int = 0) -> list[RplidarFrame]:
        """Add bytes read at host time ``stamp_ns``; return the frames they complete."""
        self.stats.bytes_in += len(data)
        self._buf.append(data, stamp_ns)
        frames: list[RplidarFrame] = []
        pos = 0
        while True:
            before = self._response
            if self._response is None:
                step = self._seek_descriptor(pos, frames)
            elif self._response.type == ResponseType.SCAN:
                step = self._read_nodes(pos, frames)
            else:
                step = self._read_single(pos, frames)
            if step == pos and self._response is before:
                break
            pos = step
        self._buf.consume(pos)
        return frames

    def _seek_descriptor(self, pos: int, frames: list[RplidarFrame]) -> int:
        buf = self._buf.data
        head = buf.find(DESCRIPTOR_SYNC, pos)
        if head < 0:
            keep = 1 if buf.endswith(b"\xa5") else 0
            self._skips.skip(len(buf) - pos - keep)
            return max(pos, len(buf) - keep)
        self._skips.skip(head - pos)
        if len(buf) - head < DESCRIPTOR_SIZE:
            return head
        descriptor = parse_descriptor(
            bytes(buf[head : head + DESCRIPTOR_SIZE]), self._buf.stamp_at(head)
        )
        self._skips.locked()
        self.stats.frames += 1
        frames.append(descriptor)
        known = descriptor.type in (ResponseType.INFO, ResponseType.HEALTH) or (
            descriptor.type == ResponseType.SCAN and descriptor.size == NODE_SIZE
        )
        if known:
            self._response = descriptor
        else:
            self.stats.ignored_frames += 1
        return head + DESCRIPTOR_SIZE

    def _read_single(self, pos: int, frames: list[RplidarFrame]) -> int:
        response = self._response
        assert response is not None
        buf = self._buf.data
        if len(buf) - pos < response.size:
            return pos
        payload = bytes(buf[pos : pos + response.size])
        self._response = None
        try:
            reply: Info | Health = (
                parse_info(payload)
                if response.type == ResponseType.INFO
                else parse_health(payload)
            )
        except ResponseError:
            self.stats.ignored_frames += 1
            return pos + response.size
        self._skips.locked()
        self.stats.frames += 1
        frames.append(reply)
        return pos + response.size

    def _read_nodes(self, pos: int, frames: list[RplidarFrame]) -> int:
        buf = self._buf.data
        whole = (len(buf) - pos) // NODE_SIZE
        if whole == 0:
            return pos
        raw = bytes(buf[pos : pos + whole * NODE_SIZE])
        valid = node_valid(raw)
        bad = np.flatnonzero(~valid)
        good = int(bad[0]) if bad.size else whole
        if good:
            self._skips.locked()
            self.stats.frames += good
            frames.append(parse_nodes(raw[: good * NODE_SIZE], self._buf.stamp_at(pos)))
        pos += good * NODE_SIZE
        if good < whole:
            if buf[pos : pos + 2] == DESCRIPTOR_SYNC:
                self._response = None
            else:
                self._skips.skip(1)
                pos += 1
        return pos


def to_blocks(frames: list[RplidarFrame]) -> list[SampleBlock]:
    """The scan nodes as sample blocks (the RPLIDAR reports no speed)."""
    return [
        SampleBlock(
            angles_rad=f.angles_rad,
            ranges_m=f.ranges_m,
            intensities=f.qualities.astype(np.float32),
            stamp_ns=f.stamp_ns,
        )
        for f in frames
        if isinstance(f, Nodes)
    ]


def encode_nodes(
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    qualities: np.ndarray,
    new_revolution: np.ndarray,
) -> bytes:
    """Build standard scan nodes (inverse of ``parse_nodes``, for sim and tests)."""
    angle_q6 = np.rint(np.degrees(np.asarray(angles_rad)) * 64.0).astype(np.int64)
    dist = np.asarray(ranges_m, dtype=np.float64) * 4000.0
    dist = np.where(np.isfinite(dist), np.clip(np.rint(dist), 0, 0xFFFF), 0)
    start = np.asarray(new_revolution, dtype=np.uint8)
    nodes = np.empty(angle_q6.shape[0], dtype=_NODE_DTYPE)
    nodes["b0"] = (
        (np.asarray(qualities, dtype=np.uint8) & 0x3F) << 2 | ((1 - start) << 1) | start
    )
    nodes["angle"] = ((angle_q6 % (360 * 64)) << 1 | 1).astype(np.uint16)
    nodes["distance"] = dist.astype(np.uint16)
    return nodes.tobytes()
