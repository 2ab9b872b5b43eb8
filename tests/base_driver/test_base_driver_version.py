"""A firmware of another protocol version is refused with a clear status.

The "version 2 firmware" is crafted: real version-1 packets from the codec with
byte 0 set to 2 and the CRC recomputed (PROTOCOL.md: byte 0 is the version in
every version). The later "reflash" is the real firmware host library.
"""

from __future__ import annotations

import msgspec
import pytest

from mecanav import firmware_host as fwlib
from mecanav.robot import RobotDescription
from schemas import Twist, TwistStamped, Vector3, WheelState
from services.base_driver.config import BaseDriverConfig
from services.base_driver.core import protocol as wire
from services.base_driver.core.framing import cobs_encode, crc16_ccitt_false
from services.base_driver.core.stream import ForeignPacket, StreamDecoder
from services.base_driver.driver import BaseDriver, Outputs

TELEMETRY = wire.Telemetry(
    seq=0,
    micros=0,
    counts=(0, 0, 0, 0),
    speed_mps=(0.0,) * 4,
    target_mps=(0.0,) * 4,
    pwm=(0, 0, 0, 0),
    orientation=wire.Quaternion(),
    gyro_rad_s=wire.Vector3(),
    accel_mps2=wire.Vector3(),
    control_period_us=10_000,
    busy_us_max=0,
    flags=0,
    cmd_seq=0,
    rx_bad=0,
    tx_dropped=0,
    dmp_status=0,
)
FORWARD = TwistStamped(twist=Twist(linear=Vector3(x=0.3)))


def as_version(msg, version: int) -> bytes:
    """``msg`` framed as a firmware of protocol ``version`` would send it."""
    packet = bytearray(wire.encode_packet(msg))
    packet[0] = version
    body = bytes(packet[:-2])
    return cobs_encode(body + crc16_ccitt_false(body).to_bytes(2, "big")) + b"\x00"


class RecordingPort:
    """Keeps what the driver writes; optionally forwards it to a firmware."""

    def __init__(self) -> None:
        self.is_open = False
        self.broken = False
        self.opens = 0
        self.written = bytearray()
        self.fw: fwlib.HostFirmware | None = None

    def open(self) -> bool:
        self.is_open = True
        self.opens += 1
        return True

    def write(self, data: bytes) -> bool:
        self.written += data
        if self.fw is not None:
            self.fw.feed_rx(data)
        return True

    def close(self) -> None:
        self.is_open = False

    def sent_types(self) -> set[type]:
        return {type(m) for m in StreamDecoder().feed(bytes(self.written))}


class Rig:
    def __init__(self) -> None:
        self.state: list[WheelState] = []
        self.odom: list = []
        self.now_ns = 0
        self.driver = BaseDriver(
            BaseDriverConfig(),
            RobotDescription(),
            Outputs(odom=self.odom.append, imu=lambda m: None, state=self.state.append),
            lambda: self.now_ns,
        )
        self.port = RecordingPort()
        self.driver.attach(self.port)

    def tick(self) -> None:
        """A 20 Hz tick with a fresh cmd_vel: the driver would send it if it could."""
        self.now_ns += 50_000_000
        self.driver.on_cmd_vel(FORWARD, self.now_ns)
        self.driver.tick(self.now_ns)


def test_stream_decoder_reports_a_good_packet_of_another_version() -> None:
    dec = StreamDecoder()
    out = dec.feed(as_version(TELEMETRY, 2))
    assert out == [ForeignPacket(version=2, message_type=0x80)]
    assert dec.stats().version_errors == 1
    assert dec.stats().frames_ok == 0


def test_version_2_telemetry_is_refused_with_a_clear_status() -> None:
    rig = Rig()
    rig.tick()  # opens the port, says hello
    for seq in range(5):
        rig.driver.on_bytes(as_version(msgspec.structs.replace(TELEMETRY, seq=seq), 2))
        rig.tick()
    s = rig.state[-1]
    assert s.link == "handshaking"
    assert s.firmware_version == "incompatible: protocol 2 (base_driver speaks 1)"
    assert "protocol version 2" in rig.driver.problem
    assert s.stats.bad_frames == 5
    assert rig.odom == []  # its telemetry never becomes odometry
    # Only HELLOs went out: no config, no commands to a firmware we cannot read.
    assert rig.port.sent_types() == {wire.Hello}


def test_a_hello_reply_naming_another_version_is_refused_at_once() -> None:
    rig = Rig()
    rig.tick()
    reply = wire.HelloReply(
        nonce=1,
        protocol_version=3,
        fw_major=3,
        fw_minor=0,
        fw_patch=0,
        counts_per_rev=48_960,
        telemetry_period_us=20_000,
        control_period_us=10_000,
    )
    rig.driver.on_bytes(wire.encode_frame(reply))
    rig.tick()
    assert rig.state[-1].link == "handshaking"
    assert "protocol version 3" in rig.driver.problem
    assert wire.BodyCommand not in rig.port.sent_types()


def test_one_stray_foreign_packet_in_good_traffic_is_only_counted() -> None:
    rig = Rig()
    rig.tick()
    rig.driver.on_bytes(as_version(TELEMETRY, 2))
    rig.driver.on_bytes(wire.encode_frame(TELEMETRY))
    rig.driver.on_bytes(as_version(TELEMETRY, 2))
    assert rig.driver.problem == ""


@pytest.mark.needs_firmware
def test_reflashing_a_matching_firmware_lifts_the_refusal() -> None:
    rig = Rig()
    rig.tick()
    for _ in range(3):
        rig.driver.on_bytes(as_version(TELEMETRY, 2))
    assert rig.driver.problem
    with fwlib.HostFirmware() as fw:
        rig.port.fw = fw
        for step in range(1, 2000):  # 2 s of 1 ms main-loop passes
            fw.step(step * 1000, (0, 0, 0, 0))
            rig.driver.on_bytes(fw.take_tx())
            if step % 50 == 0:
                rig.tick()
    assert rig.driver.problem == ""
    assert rig.state[-1].link == "connected"
    assert rig.state[-1].firmware_version == "1.1.0 (protocol 1)"
    assert {wire.BodyCommand, wire.PidConfig} <= rig.port.sent_types()
