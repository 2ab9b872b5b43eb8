"""Firmware in the loop: the host library stepped by the simulation behind a pty.

The test plays base_driver's part with its own protocol module: opens the
pty with pyserial, says Hello, commands wheel speeds, and watches the
telemetry and the simulated robot. Time is the simulation's: the loop runs
as fast as it can, the firmware's watchdog counts simulated microseconds.
"""

from __future__ import annotations

import numpy as np
import pytest
import serial

from mecanav.se2 import Pose2
from services.base_driver.core.protocol import (
    Flag,
    Hello,
    HelloReply,
    Telemetry,
    WheelCommand,
    encode_frame,
)
from services.base_driver.core.stream import StreamDecoder
from services.sim.config import SimConfig, SlipConfig
from services.sim.core import Simulation
from services.sim.firmware import FirmwareLoop, wrap_int32
from tests.sim.conftest import open_world

needs_library = pytest.mark.needs_firmware


def test_counts_wrap_as_the_dues_int32_counters():
    counts = np.array([0, 2**31 - 1, 2**31, -(2**31) - 1], dtype=np.int64)
    assert wrap_int32(counts) == [0, 2**31 - 1, -(2**31), 2**31 - 1]


class Bench:
    """A Simulation with its firmware loop, and a serial port on the pty."""

    def __init__(self, tmp_path) -> None:
        cfg = SimConfig(slip=SlipConfig(mean=0.0, std=0.0))
        self.sim = Simulation(open_world(), Pose2(), cfg)
        self.loop = FirmwareLoop(tmp_path / "base")
        self.port = serial.Serial(str(tmp_path / "base"), 115200, timeout=0)
        self.decoder = StreamDecoder()
        self.pwm = np.zeros(4)
        self.received: list = []

    def run(self, seconds: float, send: bytes = b"") -> None:
        if send:
            self.port.write(send)
            self.port.flush()
        for _ in range(round(seconds / self.sim.dt_s)):
            out = self.sim.step(self.pwm)
            dmp = None if out.mpu is None else self.sim.mpu.dmp_packet(out.mpu)
            self.pwm = self.loop.step(out.stamp_ns, out.encoder_counts, dmp)
            self.received += self.decoder.feed(self.port.read(65536))

    def telemetry(self) -> list[Telemetry]:
        return [m for m in self.received if isinstance(m, Telemetry)]

    def close(self) -> None:
        self.port.close()
        self.loop.close()


@pytest.fixture
def bench(tmp_path):
    b = Bench(tmp_path)
    yield b
    b.close()


@needs_library
def test_the_firmware_answers_hello_and_streams_telemetry_at_50_hz(bench):
    bench.run(1.0, encode_frame(Hello(nonce=7)))
    replies = [m for m in bench.received if isinstance(m, HelloReply)]
    assert [r.nonce for r in replies] == [7]
    telemetry = bench.telemetry()
    assert 49 <= len(telemetry) <= 51
    micros = np.diff([t.micros for t in telemetry])
    assert np.all(micros == 20_000)  # simulated time, whatever the wall clock did
    assert telemetry[-1].flags & Flag.WATCHDOG  # no command yet: motors held


@needs_library
def test_commanded_wheel_speeds_move_the_robot_and_the_watchdog_stops_it(bench):
    """0.3 m/s on every wheel for 1 s, re-sent every 50 ms, then silence: the
    watchdog stops the motors 300 ms of simulated time after the last command."""
    bench.run(0.1, encode_frame(Hello(nonce=1)))
    command = encode_frame(WheelCommand(cmd_seq=1, target_mps=(0.3, 0.3, 0.3, 0.3)))
    for _ in range(20):
        bench.run(0.05, command)
    x_moving = bench.sim.pose.x
    assert bench.sim.twist.vx == pytest.approx(0.3, abs=0.02)
    assert 0.2 < x_moving < 0.3  # ~0.3 m/s for 1 s, less the spin-up
    assert bench.sim.pose.y == pytest.approx(0.0, abs=1e-6)
    bench.run(0.25)
    assert bench.sim.twist.vx == pytest.approx(0.3, abs=0.02)  # not yet
    bench.run(0.3)
    assert abs(bench.sim.twist.vx) < 0.01
    assert bench.telemetry()[-1].flags & Flag.WATCHDOG
    counts = bench.telemetry()[-1].counts
    assert counts == tuple(wrap_int32(bench.sim.base.encoder_counts()))


@needs_library
def test_the_same_seed_and_bytes_give_the_same_run_with_the_firmware(tmp_path):
    """Lock-step: what the firmware does depends only on simulated time, so
    the same commands at the same steps give bitwise-equal runs."""
    command = encode_frame(WheelCommand(cmd_seq=1, target_mps=(0.2, -0.1, 0.3, 0.0)))
    runs = []
    for i in range(2):
        (tmp_path / str(i)).mkdir()
        b = Bench(tmp_path / str(i))
        try:
            b.run(0.1, encode_frame(Hello(nonce=1)))
            for _ in range(10):
                b.run(0.05, command)
            runs.append((b.sim.pose, b.sim.base.encoder_counts().tolist()))
        finally:
            b.close()
    assert runs[0] == runs[1]
    assert runs[0][0].yaw != 0.0
