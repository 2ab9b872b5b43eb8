"""The firmware host library in lock-step with a motor model, via the Python codec.

Skips only if ``firmware/build/libmecanav_fw.so`` is not built
(``make -C firmware lib``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav import firmware_host as fwlib
from services.base_driver.core.kinematics import MecanumKinematics
from services.base_driver.core.odometry import WheelOdometry
from services.base_driver.core.params import OdometryParams
from services.base_driver.core.protocol import (
    BodyCommand,
    Flag,
    Hello,
    HelloReply,
    Telemetry,
    WheelCommand,
    encode_frame,
)
from services.base_driver.core.stream import StreamDecoder

pytestmark = pytest.mark.needs_firmware

MPC = math.pi * 0.075 / 48_960
KIN = MecanumKinematics(0.1, 0.1)


class Rig:
    """Firmware + four first-order motors (τ 80 ms, 1.257 m/s at PWM 255, 10 % weak)."""

    def __init__(self) -> None:
        self.fw = fwlib.HostFirmware()
        self.v = np.zeros(4)
        self.x = np.zeros(4)
        self.pwm = np.zeros(4)
        self.now_us = 0
        self.decoder = StreamDecoder()
        self.msgs: list = []
        self.gain = 320 / 60 * math.pi * 0.075 / 255 * 0.9

    def send(self, msg) -> None:
        self.fw.feed_rx(encode_frame(msg))

    def run(self, ms: int, dmp: bytes | None = None) -> None:
        for _ in range(ms):
            h = 1e-3 / 10
            for _ in range(10):
                self.v += h * (self.gain * self.pwm - self.v) / 0.08
                self.x += h * self.v
            self.now_us += 1000
            counts = [int(c) for c in np.floor(self.x / MPC)]
            self.pwm = np.array(self.fw.step(self.now_us, counts, dmp), dtype=float)
            self.msgs += self.decoder.feed(self.fw.take_tx())

    def telemetry(self) -> list[Telemetry]:
        return [m for m in self.msgs if isinstance(m, Telemetry)]


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.fw.close()


def test_hello_is_answered_with_protocol_version_1(rig: Rig) -> None:
    rig.send(Hello(nonce=42))
    rig.run(1)
    reply = next(m for m in rig.msgs if isinstance(m, HelloReply))
    assert (reply.nonce, reply.protocol_version, reply.counts_per_rev) == (42, 1, 48960)


def test_body_command_drives_wheels_to_the_inverse_kinematics(rig: Rig) -> None:
    cmd = BodyCommand(cmd_seq=1, vx_mps=0.2, vy_mps=0.1, wz_rad_s=0.5)
    for _ in range(5):
        rig.send(cmd)
        rig.run(100)
    want = KIN.inverse(np.array([0.2, 0.1, 0.5]))
    last = rig.telemetry()[-1]
    np.testing.assert_allclose(last.target_mps, want, atol=1e-6)
    np.testing.assert_allclose(rig.v, want, atol=0.01)
    assert not last.flags & Flag.WATCHDOG
    assert rig.decoder.stats().packets_lost == 0


def test_watchdog_zeroes_pwm_300ms_after_the_last_command(rig: Rig) -> None:
    rig.send(WheelCommand(cmd_seq=1, target_mps=(0.5, 0.5, 0.5, 0.5)))
    rig.run(299)
    assert np.all(rig.pwm > 0)
    rig.run(2)
    assert np.all(rig.pwm == 0)
    rig.run(20)
    assert rig.telemetry()[-1].flags & Flag.WATCHDOG


def test_telemetry_counts_give_wheel_odometry_of_a_straight_metre(rig: Rig) -> None:
    odo = WheelOdometry(OdometryParams(heading_source="encoders"), KIN, MPC)
    for _ in range(45):  # 4.5 s at 0.25 m/s, re-sent at 10 Hz
        rig.send(BodyCommand(cmd_seq=2, vx_mps=0.25, vy_mps=0.0, wz_rad_s=0.0))
        rig.run(100)
    telemetry = rig.telemetry()
    for t in telemetry:
        est = odo.update(t.counts, t.micros * 1000)
    first, last = telemetry[0].counts, telemetry[-1].counts
    travelled = float(np.mean(np.subtract(last, first))) * MPC
    assert travelled > 1.0
    assert est.x_m == pytest.approx(travelled, abs=1e-4)
    assert abs(est.y_m) < 1e-3


def test_dmp_packets_come_back_as_si_orientation(rig: Rig) -> None:
    yaw = math.radians(40.0)
    quat = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    packet = fwlib.dmp_packet(quat, (0.0, 0.0, 0.5), (0.0, 0.0, 9.80665))
    rig.run(40, packet)
    t = rig.telemetry()[-1]
    assert t.orientation.yaw == pytest.approx(yaw, abs=2e-4)
    assert t.gyro_rad_s.z == pytest.approx(0.5, abs=2e-3)
    assert t.accel_mps2.z == pytest.approx(9.80665, abs=2e-3)
    assert not t.flags & (Flag.IMU_STALE | Flag.DMP_FAILED)


def test_failed_dmp_is_flagged(rig: Rig) -> None:
    rig.fw.set_dmp_status(1)
    rig.run(40)
    t = rig.telemetry()[-1]
    assert t.flags & Flag.DMP_FAILED
    assert t.dmp_status == 1


def test_dmp_packet_builder_matches_the_vector_layout(vectors: dict) -> None:
    case = vectors["dmp"][1]
    built = fwlib.dmp_packet(case["quat_wxyz"], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    want = bytes.fromhex(case["packet"])
    for offset in (0, 4, 8, 12):  # high int16 of each quaternion word
        assert built[offset : offset + 2] == want[offset : offset + 2]
    assert len(built) == fwlib.DMP_PACKET_BYTES
