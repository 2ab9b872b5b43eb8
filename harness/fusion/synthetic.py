"""A generated lab loop: a mecanum base round the seed's table, with its sensors.

The seed drove its robot round a lab table and back to the start (thesis
§4.3, Figure 4.5). This drives the 1.2 × 0.8 m table rectangle in laps that
alternate turning at the corners and strafing along the short sides (the
base keeps its heading), with trapezoidal speed profiles, and records what
the robot's sensors would report:

- wheel odometry (``odom0``) at ``odom_rate_hz``: body twist with per-run
  scale errors, slip that leaks strafing into yaw rate, and white noise; its
  pose is the dead reckoning of that twist (the wheel-only estimate);
- the phone IMU (``imu0``) at ``imu_rate_hz``, stamped between odometry
  samples: yaw with white noise in the phone's own heading frame (a fixed
  offset from the world), gyro z with a constant bias and noise, and
  accelerometer readings including gravity.

Everything random comes from the ``rng`` passed in.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from harness.fusion.evaluation import TruthPath
from mecanav.geometry import quat_from_rpy
from mecanav.se2 import wrap_angle
from services.fusion.core.measurements import ImuMeasurement, OdomMeasurement


class LoopSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The drive and its sensors' errors (1σ unless noted)."""

    length_m: float = 1.2
    width_m: float = 0.8
    laps: int = 3
    settle_s: float = 2.0
    speed_mps: float = 0.2
    accel_mps2: float = 0.5
    turn_rate_radps: float = 0.6
    turn_accel_radps2: float = 2.0
    sim_rate_hz: float = 200.0
    odom_rate_hz: float = 50.0
    imu_rate_hz: float = 50.0
    wheel_scale_x: float = 0.01
    wheel_scale_y: float = 0.03
    wheel_scale_yaw: float = 0.05
    slip_yaw_per_m: float = 0.08
    wheel_noise_mps: float = 0.01
    wheel_noise_radps: float = 0.02
    wheel_reported_mps: float = 0.02
    wheel_reported_radps: float = 0.05
    phone_yaw_offset_rad: float = 0.3
    phone_yaw_noise_rad: float = 0.01
    phone_gyro_bias_radps: float = 0.01
    phone_gyro_noise_radps: float = 0.02
    phone_accel_noise_mps2: float = 0.05


class Loop(msgspec.Struct, frozen=True, kw_only=True):
    """Truth and the messages recorded on it."""

    truth: TruthPath
    wheel_odom: list[OdomMeasurement]
    imu: list[ImuMeasurement]


def _profile(distance: float, peak: float, accel: float, dt: float) -> np.ndarray:
    """Speeds at ``dt`` steps covering ``distance`` with a trapezoid profile."""
    ramp_s = peak / accel
    if accel * ramp_s * ramp_s >= distance:
        ramp_s = math.sqrt(distance / accel)
        peak = accel * ramp_s
    cruise_s = (distance - accel * ramp_s * ramp_s) / peak
    total = 2 * ramp_s + cruise_s
    t = (np.arange(math.ceil(total / dt)) + 0.5) * dt
    speed = np.minimum.reduce(
        [np.full_like(t, peak), accel * t, accel * (total - t)]
    ).clip(min=0.0)
    return speed * (distance / (speed.sum() * dt))


def _commands(spec: LoopSpec, dt: float) -> np.ndarray:
    """Body twists (vx, vy, ω) per simulation step for the whole drive."""
    rows = [np.zeros((round(spec.settle_s / dt), 3))]

    def move(distance: float, axis: int, sign: float) -> None:
        s = _profile(distance, spec.speed_mps, spec.accel_mps2, dt)
        block = np.zeros((len(s), 3))
        block[:, axis] = sign * s
        rows.append(block)

    def turn() -> None:
        s = _profile(math.pi / 2, spec.turn_rate_radps, spec.turn_accel_radps2, dt)
        block = np.zeros((len(s), 3))
        block[:, 2] = s
        rows.append(block)

    for lap in range(spec.laps):
        if lap % 2 == 0:
            for side in (spec.length_m, spec.width_m) * 2:
                move(side, 0, 1.0)
                turn()
        else:
            move(spec.length_m, 0, 1.0)
            move(spec.width_m, 1, 1.0)
            move(spec.length_m, 0, -1.0)
            move(spec.width_m, 1, -1.0)
    rows.append(np.zeros((round(spec.settle_s / dt), 3)))
    return np.concatenate(rows)


def _step(x: float, y: float, yaw: float, twist: np.ndarray, dt: float):
    """Exact SE(2) step under a constant body twist; returns (x, y, yaw)."""
    vx, vy, w = (float(c) for c in twist)
    th = w * dt
    if abs(th) < 1e-9:
        dx, dy = vx * dt, vy * dt
    else:
        s, c = math.sin(th), math.cos(th)
        dx = (vx * s - vy * (1 - c)) / w
        dy = (vx * (1 - c) + vy * s) / w
    cy, sy = math.cos(yaw), math.sin(yaw)
    return x + cy * dx - sy * dy, y + sy * dx + cy * dy, wrap_angle(yaw + th)


def lab_loop(rng: np.random.Generator, spec: LoopSpec | None = None) -> Loop:
    """Drive the loop once and record truth, wheel odometry and phone IMU."""
    spec = spec or LoopSpec()
    dt = 1.0 / spec.sim_rate_hz
    commands = _commands(spec, dt)
    n = len(commands)
    stamps = (np.arange(n + 1) * dt * 1e9).astype(np.int64)
    pose = np.zeros((n + 1, 3))
    for k in range(n):
        pose[k + 1] = _step(*pose[k], commands[k], dt)
    truth = TruthPath(
        stamp_ns=stamps, x_m=pose[:, 0], y_m=pose[:, 1], yaw_rad=pose[:, 2]
    )

    scale = 1.0 + rng.normal(
        0.0, [spec.wheel_scale_x, spec.wheel_scale_y, spec.wheel_scale_yaw]
    )
    slip = rng.normal(0.0, spec.slip_yaw_per_m)
    odom_every = round(spec.sim_rate_hz / spec.odom_rate_hz)
    wheel_var = np.array(
        [spec.wheel_reported_mps**2, spec.wheel_reported_mps**2, 1e-6,
         1e-6, 1e-6, spec.wheel_reported_radps**2]
    )  # fmt: skip
    wheel: list[OdomMeasurement] = []
    dead = (0.0, 0.0, 0.0)
    for k in range(odom_every, n + 1, odom_every):
        true_twist = commands[k - odom_every : k].mean(axis=0)
        twist = true_twist * scale
        twist[2] += slip * abs(true_twist[1])
        twist += rng.normal(
            0.0, [spec.wheel_noise_mps, spec.wheel_noise_mps, spec.wheel_noise_radps]
        )
        dead = _step(*dead, twist, odom_every * dt)
        wheel.append(
            OdomMeasurement(
                sensor="odom0",
                stamp_ns=int(stamps[k]),
                pose=np.array([dead[0], dead[1], 0.0, 0.0, 0.0, dead[2]]),
                pose_covariance=np.diag([1e-3, 1e-3, 1e-6, 1e-6, 1e-6, 1e-3]),
                twist=np.array([twist[0], twist[1], 0.0, 0.0, 0.0, twist[2]]),
                twist_covariance=np.diag(wheel_var),
            )
        )

    imu_every = round(spec.sim_rate_hz / spec.imu_rate_hz)
    imu: list[ImuMeasurement] = []
    for k in range(imu_every // 2 + 1, n, imu_every):
        yaw = wrap_angle(
            pose[k, 2]
            + spec.phone_yaw_offset_rad
            + rng.normal(0.0, spec.phone_yaw_noise_rad)
        )
        gyro = (
            commands[k, 2]
            + spec.phone_gyro_bias_radps
            + rng.normal(0.0, spec.phone_gyro_noise_radps)
        )
        accel = np.array([0.0, 0.0, 9.80665]) + rng.normal(
            0.0, spec.phone_accel_noise_mps2, 3
        )
        imu.append(
            ImuMeasurement(
                sensor="imu0",
                stamp_ns=int(stamps[k]),
                orientation=quat_from_rpy(0.0, 0.0, yaw),
                orientation_covariance=np.diag(
                    [1e-4, 1e-4, spec.phone_yaw_noise_rad**2]
                ),
                angular_velocity=np.array([0.0, 0.0, gyro]),
                angular_velocity_covariance=np.diag(
                    [1e-4, 1e-4, spec.phone_gyro_noise_radps**2]
                ),
                linear_acceleration=accel,
                linear_acceleration_covariance=np.eye(3)
                * spec.phone_accel_noise_mps2**2,
            )
        )
    return Loop(truth=truth, wheel_odom=wheel, imu=imu)
