"""Messages of the Due link (firmware/protocol/PROTOCOL.md) and their packet codec.

A packet is ``[version u8][type u8][body][crc16 big-endian]``, the CRC taken over
version, type and body; on the wire each packet is COBS-encoded and followed by
0x00. Body fields are little-endian; reals are IEEE-754 float32.
"""

from __future__ import annotations

import enum
import struct

import msgspec

from schemas.geometry import Quaternion, Vector3
from services.base_driver.core.errors import (
    ChecksumError,
    LengthError,
    UnknownMessageError,
    VersionError,
)
from services.base_driver.core.framing import cobs_encode, crc16_ccitt_false

PROTOCOL_VERSION = 1
MAX_PACKET_BYTES = 128
"""Longest decoded packet (header + body + CRC) either side accepts."""


class MessageType(enum.IntEnum):
    HELLO = 0x01
    WHEEL_COMMAND = 0x02
    BODY_COMMAND = 0x03
    PID_CONFIG = 0x04
    BASE_CONFIG = 0x05
    TELEMETRY = 0x80
    HELLO_REPLY = 0x81
    CONFIG_ACK = 0x82


class Flag(enum.IntFlag):
    """Bits of ``Telemetry.flags``."""

    WATCHDOG = 0x0001
    DMP_FAILED = 0x0002
    IMU_STALE = 0x0004
    PWM_SATURATED = 0x0008
    DEFAULT_CONFIG = 0x0010


class AckStatus(enum.IntEnum):
    ACCEPTED = 0
    REJECTED = 1


class _Message(msgspec.Struct, frozen=True, kw_only=True):
    pass


class Hello(_Message, frozen=True):
    """Host → firmware: asks for a HelloReply echoing ``nonce``."""

    nonce: int


class WheelCommand(_Message, frozen=True):
    """Host → firmware: wheel surface speeds, m/s, order FL, FR, RL, RR."""

    cmd_seq: int
    target_mps: tuple[float, float, float, float]


class BodyCommand(_Message, frozen=True):
    """Host → firmware: body twist in base_link; the firmware does the kinematics."""

    cmd_seq: int
    vx_mps: float
    vy_mps: float
    wz_rad_s: float


class PidConfig(_Message, frozen=True):
    """Host → firmware: wheel-speed PID gains (PWM counts per SI unit) and limits."""

    kp: float
    ki: float
    kd: float
    kff: float
    i_limit_pwm: float
    max_wheel_mps: float
    pwm_max: int


class BaseConfig(_Message, frozen=True):
    """Host → firmware: wheel geometry, encoder resolution and link timing."""

    wheel_diameter_m: float
    half_wheelbase_m: float
    half_track_m: float
    counts_per_rev: int
    telemetry_period_us: int
    watchdog_timeout_us: int


class HelloReply(_Message, frozen=True):
    """Firmware → host: versions and the firmware's active timing."""

    nonce: int
    protocol_version: int
    fw_major: int
    fw_minor: int
    fw_patch: int
    counts_per_rev: int
    telemetry_period_us: int
    control_period_us: int


class ConfigAck(_Message, frozen=True):
    """Firmware → host: a PidConfig or BaseConfig was accepted or rejected."""

    acked_type: int
    status: int


class Telemetry(_Message, frozen=True):
    """Firmware → host, every telemetry period: the wheels, the IMU, the link."""

    seq: int
    micros: int
    counts: tuple[int, int, int, int]
    speed_mps: tuple[float, float, float, float]
    target_mps: tuple[float, float, float, float]
    pwm: tuple[int, int, int, int]
    orientation: Quaternion
    gyro_rad_s: Vector3
    accel_mps2: Vector3
    control_period_us: int
    busy_us_max: int
    flags: int
    cmd_seq: int
    rx_bad: int
    tx_dropped: int
    dmp_status: int


Message = (
    Hello
    | WheelCommand
    | BodyCommand
    | PidConfig
    | BaseConfig
    | HelloReply
    | ConfigAck
    | Telemetry
)

_BODY = {
    MessageType.HELLO: struct.Struct("<I"),
    MessageType.WHEEL_COMMAND: struct.Struct("<H4f"),
    MessageType.BODY_COMMAND: struct.Struct("<H3f"),
    MessageType.PID_CONFIG: struct.Struct("<6fH"),
    MessageType.BASE_CONFIG: struct.Struct("<3f3I"),
    MessageType.TELEMETRY: struct.Struct("<II4i4f4f4h4f3f3f6HB"),
    MessageType.HELLO_REPLY: struct.Struct("<I4B3I"),
    MessageType.CONFIG_ACK: struct.Struct("<BB"),
}
_TYPES = {int(t): t for t in MessageType}
_TYPE_OF = {
    Hello: MessageType.HELLO,
    WheelCommand: MessageType.WHEEL_COMMAND,
    BodyCommand: MessageType.BODY_COMMAND,
    PidConfig: MessageType.PID_CONFIG,
    BaseConfig: MessageType.BASE_CONFIG,
    Telemetry: MessageType.TELEMETRY,
    HelloReply: MessageType.HELLO_REPLY,
    ConfigAck: MessageType.CONFIG_ACK,
}


def body_size(message_type: MessageType) -> int:
    """Bytes in the body of ``message_type`` (between type byte and CRC)."""
    return _BODY[message_type].size


def _fields(msg: Message) -> tuple:
    match msg:
        case Hello():
            return (msg.nonce,)
        case WheelCommand():
            return (msg.cmd_seq, *msg.target_mps)
        case BodyCommand():
            return (msg.cmd_seq, msg.vx_mps, msg.vy_mps, msg.wz_rad_s)
        case PidConfig():
            return (
                msg.kp,
                msg.ki,
                msg.kd,
                msg.kff,
                msg.i_limit_pwm,
                msg.max_wheel_mps,
                msg.pwm_max,
            )
        case BaseConfig():
            return (
                msg.wheel_diameter_m,
                msg.half_wheelbase_m,
                msg.half_track_m,
                msg.counts_per_rev,
                msg.telemetry_period_us,
                msg.watchdog_timeout_us,
            )
        case HelloReply():
            return (
                msg.nonce,
                msg.protocol_version,
                msg.fw_major,
                msg.fw_minor,
                msg.fw_patch,
                msg.counts_per_rev,
                msg.telemetry_period_us,
                msg.control_period_us,
            )
        case ConfigAck():
            return (msg.acked_type, msg.status)
        case Telemetry():
            q, g, a = msg.orientation, msg.gyro_rad_s, msg.accel_mps2
            return (
                msg.seq,
                msg.micros,
                *msg.counts,
                *msg.speed_mps,
                *msg.target_mps,
                *msg.pwm,
                q.w,
                q.x,
                q.y,
                q.z,
                g.x,
                g.y,
                g.z,
                a.x,
                a.y,
                a.z,
                msg.control_period_us,
                msg.busy_us_max,
                msg.flags,
                msg.cmd_seq,
                msg.rx_bad,
                msg.tx_dropped,
                msg.dmp_status,
            )
    raise TypeError(f"expected a protocol message, got {type(msg).__name__}")


def _telemetry(v: tuple) -> Telemetry:
    return Telemetry(
        seq=v[0],
        micros=v[1],
        counts=v[2:6],
        speed_mps=v[6:10],
        target_mps=v[10:14],
        pwm=v[14:18],
        # The Due sends w first; from here on it is a named field.
        orientation=Quaternion(w=v[18], x=v[19], y=v[20], z=v[21]),
        gyro_rad_s=Vector3(x=v[22], y=v[23], z=v[24]),
        accel_mps2=Vector3(x=v[25], y=v[26], z=v[27]),
        control_period_us=v[28],
        busy_us_max=v[29],
        flags=v[30],
        cmd_seq=v[31],
        rx_bad=v[32],
        tx_dropped=v[33],
        dmp_status=v[34],
    )


def _build(message_type: MessageType, v: tuple) -> Message:
    match message_type:
        case MessageType.TELEMETRY:
            return _telemetry(v)
        case MessageType.HELLO:
            return Hello(nonce=v[0])
        case MessageType.WHEEL_COMMAND:
            return WheelCommand(cmd_seq=v[0], target_mps=v[1:5])
        case MessageType.BODY_COMMAND:
            return BodyCommand(cmd_seq=v[0], vx_mps=v[1], vy_mps=v[2], wz_rad_s=v[3])
        case MessageType.PID_CONFIG:
            return PidConfig(
                kp=v[0],
                ki=v[1],
                kd=v[2],
                kff=v[3],
                i_limit_pwm=v[4],
                max_wheel_mps=v[5],
                pwm_max=v[6],
            )
        case MessageType.BASE_CONFIG:
            return BaseConfig(
                wheel_diameter_m=v[0],
                half_wheelbase_m=v[1],
                half_track_m=v[2],
                counts_per_rev=v[3],
                telemetry_period_us=v[4],
                watchdog_timeout_us=v[5],
            )
        case MessageType.HELLO_REPLY:
            return HelloReply(
                nonce=v[0],
                protocol_version=v[1],
                fw_major=v[2],
                fw_minor=v[3],
                fw_patch=v[4],
                counts_per_rev=v[5],
                telemetry_period_us=v[6],
                control_period_us=v[7],
            )
    return ConfigAck(acked_type=v[0], status=v[1])


def encode_packet(msg: Message) -> bytes:
    """The packet (before COBS) for ``msg``: header, body, CRC-16 big-endian."""
    message_type = _TYPE_OF[type(msg)]
    head = bytes((PROTOCOL_VERSION, message_type)) + _BODY[message_type].pack(
        *_fields(msg)
    )
    return head + crc16_ccitt_false(head).to_bytes(2, "big")


def encode_frame(msg: Message) -> bytes:
    """The bytes to write to the serial port for ``msg``: COBS(packet) + 0x00."""
    return cobs_encode(encode_packet(msg)) + b"\x00"


def decode_packet(packet: bytes) -> Message:
    """Check and decode one packet (COBS already removed).

    Raises
    ------
    LengthError
        Shorter than header + CRC, or a body size other than its type's.
    ChecksumError
        The CRC trailer does not match.
    VersionError
        The version byte is not ``PROTOCOL_VERSION``.
    UnknownMessageError
        The type byte is not a ``MessageType``.
    """
    n = len(packet)
    if n < 4:
        raise LengthError(f"packet of {n} bytes, expected at least 4 (header + CRC)")
    crc = int.from_bytes(packet[-2:], "big")
    expected = crc16_ccitt_false(packet[:-2])
    if crc != expected:
        raise ChecksumError(
            f"CRC 0x{crc:04X} in a {n}-byte packet, computed 0x{expected:04X}"
        )
    if packet[0] != PROTOCOL_VERSION:
        raise VersionError(
            f"protocol version {packet[0]}, expected {PROTOCOL_VERSION}",
            version=packet[0],
            message_type=packet[1],
        )
    message_type = _TYPES.get(packet[1])
    if message_type is None:
        raise UnknownMessageError(f"message type 0x{packet[1]:02X}")
    body = _BODY[message_type]
    if n - 4 != body.size:
        raise LengthError(
            f"{message_type.name} body of {n - 4} bytes, expected {body.size}"
        )
    return _build(message_type, body.unpack_from(packet, 2))
