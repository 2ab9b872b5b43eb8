"""Write vectors.json: the byte strings both the C++ and the Python tests check.

Run from the repository root: ``PYTHONPATH=. python firmware/protocol/gen_vectors.py``.
COBS and CRC cases are the published ones (Wikipedia's COBS examples, the CRC
catalogue's check value); message frames come from the Python codec and are
checked independently by the C++ codec.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import msgspec

from services.base_driver.core.framing import cobs_encode, crc16_ccitt_false
from services.base_driver.core.protocol import (
    BaseConfig,
    BodyCommand,
    ConfigAck,
    Hello,
    HelloReply,
    PidConfig,
    Quaternion,
    Telemetry,
    Vector3,
    WheelCommand,
    encode_frame,
    encode_packet,
)

OUT = Path(__file__).with_name("vectors.json")

COBS_CASES = [
    ("", "01"),
    ("00", "0101"),
    ("0000", "010101"),
    ("00110000", "0102110101"),
    ("11220033", "0311220233"),
    ("11223344", "0511223344"),
    ("11000000", "0211010101"),
    (bytes(range(1, 255)).hex(), "ff" + bytes(range(1, 255)).hex() + "01"),
    ("00" + bytes(range(1, 255)).hex(), "01ff" + bytes(range(1, 255)).hex() + "01"),
    (bytes(range(1, 256)).hex(), "ff" + bytes(range(1, 255)).hex() + "02ff"),
    (
        bytes(range(2, 256)).hex() + "00",
        "ff" + bytes(range(2, 256)).hex() + "0101",
    ),
    (bytes(range(3, 256)).hex() + "0001", "fe" + bytes(range(3, 256)).hex() + "0201"),
]
COBS_INVALID = ["0511223344ff", "0311", "0211000a", "ff01"]

MESSAGES = [
    Hello(nonce=0x12345678),
    WheelCommand(cmd_seq=7, target_mps=(0.5, -0.25, 0.125, -1.0)),
    BodyCommand(cmd_seq=65535, vx_mps=0.5, vy_mps=-0.25, wz_rad_s=1.0),
    PidConfig(
        kp=300.0,
        ki=1000.0,
        kd=0.0,
        kff=200.0,
        i_limit_pwm=100.0,
        max_wheel_mps=1.25,
        pwm_max=255,
    ),
    BaseConfig(
        wheel_diameter_m=0.075,
        half_wheelbase_m=0.1,
        half_track_m=0.1,
        counts_per_rev=48960,
        telemetry_period_us=20000,
        watchdog_timeout_us=300000,
    ),
    HelloReply(
        nonce=0x12345678,
        protocol_version=1,
        fw_major=1,
        fw_minor=0,
        fw_patch=0,
        counts_per_rev=48960,
        telemetry_period_us=20000,
        control_period_us=10000,
    ),
    ConfigAck(acked_type=0x04, status=0),
    Telemetry(
        seq=1000,
        micros=4294967000,
        counts=(48960, -48960, 2147483647, -2147483648),
        speed_mps=(0.5, -0.5, 0.25, 0.0),
        target_mps=(0.5, -0.5, 0.25, 0.0),
        pwm=(102, -102, 51, 0),
        orientation=Quaternion(w=0.70709228515625, x=0.0, y=0.0, z=0.70709228515625),
        gyro_rad_s=Vector3(x=0.0, y=0.0, z=0.5),
        accel_mps2=Vector3(x=0.0, y=0.0, z=9.80665),
        control_period_us=10000,
        busy_us_max=130,
        flags=0x0005,
        cmd_seq=7,
        rx_bad=3,
        tx_dropped=0,
        dmp_status=0,
    ),
]


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _fields(msg) -> dict:
    raw = msgspec.to_builtins(msg)
    return json.loads(
        json.dumps(raw),
        parse_float=lambda s: _f32(float(s)),
    )


def _dmp(w: int, x: int, y: int, z: int, gyro, accel) -> dict:
    """A MotionApps 2.0 FIFO packet: int32 big-endian, the value in the high int16."""
    words = [w, x, y, z, *gyro, *accel]
    packet = b"".join(struct.pack(">hH", v, 0x1234) for v in words) + b"\x00\x00"
    return {
        "packet": packet.hex(),
        "quat_wxyz": [v / 16384 for v in (w, x, y, z)],
        "gyro_raw": list(gyro),
        "accel_raw": list(accel),
    }


def main() -> None:
    doc = {
        "about": "Shared protocol vectors; see PROTOCOL.md. Hex strings, fields "
        "as decoded (reals are the float32 values).",
        "crc16_ccitt_false": [
            {"data": b"123456789".hex(), "crc": 0x29B1},
            {"data": "", "crc": 0xFFFF},
            {"data": b"A".hex(), "crc": crc16_ccitt_false(b"A")},
        ],
        "cobs": [{"decoded": d, "encoded": e} for d, e in COBS_CASES],
        "cobs_invalid": COBS_INVALID,
        "messages": [
            {
                "name": type(m).__name__,
                "type": encode_packet(m)[1],
                "fields": _fields(m),
                "packet": encode_packet(m).hex(),
                "frame": encode_frame(m).hex(),
            }
            for m in MESSAGES
        ],
        "dmp": [
            _dmp(16384, 0, 0, 0, (0, 0, 0), (0, 0, 8192)),
            _dmp(11585, 0, 0, 11585, (0, 0, 1640), (-8192, 0, 8192)),
            _dmp(-16384, 8192, -8192, 4096, (-1640, 16400, -32768), (32767, -1, 0)),
        ],
    }
    for d, e in COBS_CASES:
        assert cobs_encode(bytes.fromhex(d)).hex() == e, d
    OUT.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
