"""BaseDriver in one thread against the firmware host library: handshake, config,
commands, odometry and state — deterministic, no Zenoh, no serial port.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav import firmware_host as fwlib
from mecanav.robot import RobotDescription
from schemas import Imu, Odometry, Twist, TwistStamped, Vector3, WheelState
from services.base_driver.config import BaseDriverConfig
from services.base_driver.driver import BaseDriver, Outputs

pytestmark = pytest.mark.needs_firmware

MPC = math.pi * 0.075 / 48_960


class FirmwarePort:
    """The driver's port wired straight to the firmware's byte buffers."""

    def __init__(self, fw) -> None:
        self.fw = fw
        self.is_open = False
        self.broken = False
        self.opens = 0

    def open(self) -> bool:
        self.is_open = True
        self.opens += 1
        return True

    def write(self, data: bytes) -> bool:
        self.fw.feed_rx(data)
        return True

    def close(self) -> None:
        self.is_open = False


class DriverRig:
    """Driver + firmware + ideal wheels (speed = target one control period later)."""

    def __init__(self) -> None:
        self.fw = fwlib.HostFirmware()
        self.odom: list[Odometry] = []
        self.imu: list[Imu] = []
        self.state: list[WheelState] = []
        self.now_ns = 0
        self.driver = BaseDriver(
            BaseDriverConfig(),
            RobotDescription(),
            Outputs(
                odom=self.odom.append, imu=self.imu.append, state=self.state.append
            ),
            lambda: self.now_ns,
        )
        self.port = FirmwarePort(self.fw)
        self.driver.attach(self.port)
        self.x = np.zeros(4)
        self.v = np.zeros(4)

    def run(self, seconds: float, cmd: TwistStamped | None = None) -> None:
        """1 ms firmware steps; the driver ticks at 20 Hz and reads every step."""
        for _ in range(round(seconds * 1000)):
            self.now_ns += 1_000_000
            if self.now_ns % 50_000_000 == 0:
                if cmd is not None:
                    self.driver.on_cmd_vel(cmd, self.now_ns)
                self.driver.tick(self.now_ns)
            self.x += self.v * 1e-3
            counts = [int(c) for c in np.floor(self.x / MPC)]
            self.fw.step(self.now_ns // 1000, counts)
            self.v = np.array(self.fw_targets())
            self.driver.on_bytes(self.fw.take_tx())

    def fw_targets(self) -> list[float]:
        last = self.state[-1] if self.state else None
        return list(last.targets_mps) if last else [0.0] * 4

    def close(self) -> None:
        self.fw.close()


@pytest.fixture
def rig():
    b = DriverRig()
    yield b
    b.close()


def _cmd(vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> TwistStamped:
    return TwistStamped(twist=Twist(linear=Vector3(x=vx, y=vy), angular=Vector3(z=wz)))


def test_handshake_connects_and_the_firmware_accepts_the_config(rig: DriverRig) -> None:
    rig.run(0.5)
    s = rig.state[-1]
    assert s.link == "connected"
    assert s.firmware_version == "1.1.0 (protocol 1)"
    assert not s.firmware_flags & 0x0010  # DEFAULT_CONFIG cleared: config accepted
    assert s.stats.crc_errors == 0


def test_cmd_vel_is_clamped_and_reaches_the_wheels(rig: DriverRig) -> None:
    rig.run(0.5)
    rig.run(1.0, _cmd(vx=2.0))  # beyond the 0.7 m/s limit
    np.testing.assert_allclose(rig.state[-1].targets_mps, [0.7] * 4, atol=1e-6)
    assert not rig.state[-1].watchdog_tripped


def test_odometry_and_imu_are_published_per_telemetry_packet(rig: DriverRig) -> None:
    rig.run(0.5)
    n_odom = len(rig.odom)
    rig.run(1.0, _cmd(vy=0.2))
    assert len(rig.odom) - n_odom == pytest.approx(50, abs=1)
    last = rig.odom[-1]
    assert last.frame_id == "odom" and last.child_frame_id == "base_link"
    assert last.twist.twist.linear.y == pytest.approx(0.2, abs=0.01)
    assert len(last.pose.covariance) == 36
    assert rig.imu == []  # no DMP packets: IMU_STALE, nothing published
    assert not rig.state[-1].imu_ok


def test_reset_puts_the_odometry_where_asked(rig: DriverRig) -> None:
    rig.run(0.5)
    rig.run(1.0, _cmd(vx=0.3))
    rig.run(1.0)  # stopped by the cmd_vel timeout
    rig.driver.reset_odometry(2.0, -1.0, 0.5)
    rig.run(0.1)
    pose = rig.odom[-1].pose.pose.to_2d()
    assert (pose.x, pose.y) == pytest.approx((2.0, -1.0), abs=0.01)
    assert pose.yaw == pytest.approx(0.5, abs=1e-6)


def test_no_cmd_vel_for_half_a_second_commands_zero(rig: DriverRig) -> None:
    rig.run(0.5)
    rig.run(0.5, _cmd(vx=0.3))
    rig.run(0.6)  # cmd_vel stopped: after 0.5 s the driver sends zero itself
    assert rig.state[-1].targets_mps == (0.0, 0.0, 0.0, 0.0)
    assert not rig.state[-1].watchdog_tripped


def test_telemetry_read_in_bursts_keeps_the_firmwares_sample_times(
    rig: DriverRig,
) -> None:
    """The port is read only every 60 ms (a busy Pi), so three 50 Hz packets
    arrive together: each is stamped when the firmware sampled it (its
    ``micros()`` mapped onto our clock), 20 ms apart, not all at the burst's
    arrival."""
    rig.run(0.5)
    first = len(rig.odom)
    for step in range(1, 1201):
        rig.now_ns += 1_000_000
        if rig.now_ns % 50_000_000 == 0:
            rig.driver.tick(rig.now_ns)
        rig.fw.step(rig.now_ns // 1000, [0, 0, 0, 0])
        if step % 60 == 0:
            rig.driver.on_bytes(rig.fw.take_tx())
    stamps = np.array([m.stamp_ns for m in rig.odom[first:]])
    assert len(stamps) == pytest.approx(60, abs=1)
    steps_ms = np.diff(stamps[len(stamps) // 2 :]) / 1e6
    np.testing.assert_allclose(steps_ms, 20.0, atol=1.0)
