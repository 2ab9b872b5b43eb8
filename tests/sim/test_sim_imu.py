"""MPU6050 DMP and phone samples, their wire formats, and run determinism."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest

from mecanav.geometry import yaw_of
from mecanav.robot import PhoneMount, RobotDescription
from mecanav.se2 import Pose2
from services.sim.config import MpuConfig, PhoneConfig, SimConfig
from services.sim.core import (
    Box,
    MovingBox,
    Simulation,
    hyperimu_line,
    sensorserver_messages,
)
from tests.sim.conftest import open_world

GRAVITY = 9.80665


# The phone's axes on base_link's: these tests check the sensor model itself.
ALIGNED = RobotDescription(phone=PhoneMount(preset="rpy", z=0.2))


def _collect(sim: Simulation, pwm, seconds: float):
    mpu, phone = [], []
    out = None
    for _ in range(round(seconds / sim.dt_s)):
        out = sim.step(np.asarray(pwm, dtype=float))
        if out.mpu is not None:
            mpu.append(out.mpu)
        if out.phone is not None:
            phone.append(out.phone)
    return out, mpu, phone


def test_level_robot_at_rest_reads_gravity_and_bias_only():
    sim = Simulation(open_world(), Pose2(yaw=1.0), SimConfig(seed=1))
    _, mpu, phone = _collect(sim, np.zeros(4), 1.0)
    assert len(mpu) == 100 and len(phone) == 50
    accel = np.mean([s.accel_m_s2 for s in mpu], axis=0)
    np.testing.assert_allclose(accel, [0.0, 0.0, GRAVITY], atol=0.02)
    gyro = np.mean([s.gyro_rad_s for s in mpu], axis=0)
    np.testing.assert_allclose(gyro, sim.mpu.gyro_bias_rad_s, atol=5e-4)
    # The DMP's yaw starts at 0 whatever the robot's heading; the phone's is
    # absolute, turned by its mount (the default "flat" preset: yaw −90°).
    assert yaw_of(mpu[0].orientation) == pytest.approx(0.0, abs=0.01)
    assert yaw_of(phone[-1].orientation) == pytest.approx(1.0 - math.pi / 2, abs=0.02)


def test_dmp_yaw_tracks_the_turn_plus_its_drift():
    cfg = SimConfig(mpu=MpuConfig(yaw_drift_std_rad_s=1e-3, yaw_noise_rad=0.0))
    sim = Simulation(open_world(), Pose2(), cfg, robot=ALIGNED)
    out, mpu, phone = _collect(sim, [-120.0, 120.0, -120.0, 120.0], 3.0)
    true_turn = out.pose.yaw
    drift = sim.mpu.drift_rate_rad_s * out.stamp_ns * 1e-9
    got = yaw_of(mpu[-1].orientation)
    assert math.remainder(got - true_turn - drift, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-9
    )
    assert math.remainder(yaw_of(phone[-1].orientation) - true_turn, 2 * math.pi) == (
        pytest.approx(0.0, abs=0.03)
    )


def test_phone_gravity_is_in_phone_axes_for_its_mounting():
    # Phone pitched by -90° about y: R = Ry(-90°) puts its x axis straight up,
    # so at rest the accelerometer reads +g on x (f_phone = Rᵀ · (0, 0, g)).
    robot = RobotDescription(phone=PhoneMount(preset="rpy", z=0.2, pitch=-math.pi / 2))
    cfg = SimConfig(phone=PhoneConfig(accel_noise_m_s2=0.0, gyro_bias_std_rad_s=0.0))
    sim = Simulation(open_world(), Pose2(), cfg, robot=robot)
    _, _, phone = _collect(sim, np.zeros(4), 0.1)
    np.testing.assert_allclose(phone[-1].accel_m_s2, [GRAVITY, 0.0, 0.0], atol=1e-9)


def test_dmp_packet_carries_the_quaternion_and_one_g_as_8192():
    cfg = SimConfig(mpu=MpuConfig(accel_noise_m_s2=0.0))
    sim = Simulation(open_world(), Pose2(), cfg)
    _, mpu, _ = _collect(sim, np.zeros(4), 0.05)
    packet = sim.mpu.dmp_packet(mpu[-1])
    assert len(packet) == 42
    fields = struct.unpack(">10i", packet[:40])
    w, x, y, z = ((f >> 16) / 16384.0 for f in fields[:4])  # w first on the wire
    np.testing.assert_allclose([x, y, z, w], mpu[-1].orientation, atol=1 / 16384)
    assert fields[9] >> 16 == 8192  # accel z, +1 g


def test_hyperimu_line_has_timestamp_then_three_values_per_sensor():
    sim = Simulation(open_world(), Pose2(yaw=0.5), SimConfig(), robot=ALIGNED)
    _, _, phone = _collect(sim, np.zeros(4), 0.05)
    line = hyperimu_line(
        phone[-1],
        ("accelerometer", "gyroscope", "rotation_vector"),
        unix_ms=1_700_000_000_123,
    )
    assert line.endswith(b"\r\n")
    fields = line.decode().strip().split(",")
    assert len(fields) == 1 + 9 and fields[0] == "1700000000123"
    values = [float(v) for v in fields[1:]]
    assert values[2] == pytest.approx(GRAVITY, abs=0.3)
    # Rotation vector x, y, z = axis · sin(θ/2): a 0.5 rad turn about z.
    assert values[8] == pytest.approx(math.sin(0.25), abs=0.01)


def test_sensorserver_messages_are_android_json():
    sim = Simulation(open_world(), Pose2(), SimConfig(), robot=ALIGNED)
    _, _, phone = _collect(sim, np.zeros(4), 0.05)
    msgs = [json.loads(m) for m in sensorserver_messages(phone[-1], timestamp_ns=42)]
    assert [m["type"] for m in msgs] == [
        "android.sensor.accelerometer",
        "android.sensor.gyroscope",
        "android.sensor.rotation_vector",
    ]
    assert all(m["timestamp"] == 42 and isinstance(m["accuracy"], int) for m in msgs)
    assert len(msgs[2]["values"]) == 5 and msgs[2]["values"][3] > 0.99
    single = json.loads(
        sensorserver_messages(phone[-1], timestamp_ns=1, multi=False)[0]
    )
    assert "type" not in single


def _trace(seed: int) -> list:
    world = open_world(
        wall_x_m=4.0,
        boxes=[Box(x=1.0, y=2.0, length_m=0.5, width_m=0.5)],
        moving=[
            MovingBox(
                waypoints=((2.0, -3.0), (2.0, 3.0)),
                length_m=0.3,
                width_m=0.3,
                speed_m_s=1,
            )
        ],
    )
    sim = Simulation(world, Pose2(), SimConfig(seed=seed))
    rng = np.random.default_rng(99)
    trace = []
    pwm = np.zeros(4)
    for i in range(300):
        if i % 50 == 0:
            pwm = rng.integers(-255, 256, 4).astype(float)
        out = sim.step(pwm)
        trace.append((out.pose, out.encoder_counts.tobytes()))
        trace += [f.data for f in out.lidar_frames]
        for s in (out.mpu, out.phone):
            if s is not None:
                trace.append(np.concatenate([s.orientation, s.gyro_rad_s]).tobytes())
    return trace


def test_the_same_seed_gives_the_same_run_bitwise():
    assert _trace(7) == _trace(7)
    assert _trace(7) != _trace(8)
