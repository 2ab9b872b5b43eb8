"""Inertial sensors: the MPU6050's DMP output and a phone's Android sensors.

Quaternions are (x, y, z, w), as everywhere (:mod:`mecanav.geometry`); the
DMP packet alone puts w first, as the MPU6050 does. Specific force follows the sensor
convention: a sensor at rest, level, reads +9.81 m/s² on its z axis.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from mecanav.geometry import (
    quat_from_rotvec,
    quat_from_rpy,
    quat_multiply,
    quat_to_matrix,
    yaw_of,
)
from mecanav.robot import Mount

from ..config import MpuConfig, PhoneConfig

GRAVITY_M_S2 = 9.80665


def _turn(yaw: float) -> np.ndarray:
    """The quaternion of a turn by ``yaw`` about z."""
    return quat_from_rpy(0.0, 0.0, yaw)


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One inertial sample in the sensor's axes.

    ``orientation`` is (x, y, z, w); ``gyro_rad_s`` and ``accel_m_s2`` are (3,)
    arrays (accelerometer includes gravity).
    """

    stamp_ns: int
    orientation: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray


@dataclass(frozen=True, slots=True)
class Motion:
    """The robot's true planar motion at one instant (world frame)."""

    yaw: float
    wz_rad_s: float
    ax_m_s2: float
    ay_m_s2: float


def _specific_force(
    motion: Motion, sensor_in_world: np.ndarray, noise: np.ndarray
) -> np.ndarray:
    f_world = np.array([motion.ax_m_s2, motion.ay_m_s2, GRAVITY_M_S2])
    return quat_to_matrix(sensor_in_world).T @ f_world + noise


class Mpu6050:
    """The MPU6050 with its DMP: yaw relative to power-on, slow drift, gyro bias.

    The DMP fuses gyro and accelerometer, so roll and pitch are absolute and
    yaw starts at 0 and drifts at a rate drawn once per run.
    """

    def __init__(
        self,
        cfg: MpuConfig,
        mount: Mount,
        start_yaw: float,
        rng: np.random.Generator,
    ) -> None:
        self.cfg = cfg
        self.rng = rng
        self.mount_q = quat_from_rpy(mount.roll, mount.pitch, mount.yaw)
        self._mount_rt = quat_to_matrix(self.mount_q).T
        mount_yaw = yaw_of(self.mount_q)
        # Yaw is reported in a frame whose x axis was the sensor's heading at power-on.
        self._reference_yaw = -(start_yaw + mount_yaw)
        self.drift_rate_rad_s = float(rng.normal(0.0, cfg.yaw_drift_std_rad_s))
        self.gyro_bias_rad_s = rng.normal(0.0, cfg.gyro_bias_std_rad_s, 3)

    def sample(self, stamp_ns: int, t_s: float, motion: Motion) -> ImuSample:
        """The DMP's output at time ``t_s`` (seconds since power-on)."""
        cfg = self.cfg
        noise = self.rng.standard_normal(7)
        true_q = quat_multiply(_turn(motion.yaw), self.mount_q)
        error = self.drift_rate_rad_s * t_s + cfg.yaw_noise_rad * noise[0]
        dmp_q = quat_multiply(_turn(self._reference_yaw + error), true_q)
        gyro = (
            self._mount_rt[:, 2] * motion.wz_rad_s
            + self.gyro_bias_rad_s
            + cfg.gyro_noise_rad_s * noise[1:4]
        )
        accel = _specific_force(motion, true_q, cfg.accel_noise_m_s2 * noise[4:7])
        return ImuSample(
            stamp_ns=stamp_ns, orientation=dmp_q, gyro_rad_s=gyro, accel_m_s2=accel
        )

    def dmp_packet(self, sample: ImuSample) -> bytes:
        """The 42-byte MotionApps 2.0 FIFO packet of a sample (big-endian int32s).

        Quaternion w, x, y, z at bytes 0-15 (high int16 / 16384 = unit), gyro at
        16-27 and accel at 28-39 (high int16: ``gyro_lsb_per_dps``, +1 g =
        ``accel_lsb_per_g``), bytes 40-41 zero (``docs/devices.md``).
        """
        cfg = self.cfg

        def high(v: float) -> int:
            return max(-32768, min(32767, round(v))) << 16

        x, y, z, w = sample.orientation
        quat = [high(c * 16384.0) for c in (w, x, y, z)]
        gyro = [high(math.degrees(g) * cfg.gyro_lsb_per_dps) for g in sample.gyro_rad_s]
        accel = [
            high(a / GRAVITY_M_S2 * cfg.accel_lsb_per_g) for a in sample.accel_m_s2
        ]
        return struct.pack(">10i2x", *quat, *gyro, *accel)


class Phone:
    """A phone strapped to the robot: rotation vector, gyroscope, accelerometer.

    The rotation vector is the phone's orientation in an east-north-up world
    frame (Android ``TYPE_ROTATION_VECTOR``): the map frame turned by
    ``heading_offset_rad``, with small angular noise.
    """

    def __init__(self, cfg: PhoneConfig, mount: Mount, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.mount_q = quat_from_rpy(mount.roll, mount.pitch, mount.yaw)
        self._mount_rt = quat_to_matrix(self.mount_q).T
        self._offset_q = _turn(cfg.heading_offset_rad)
        self.gyro_bias_rad_s = rng.normal(0.0, cfg.gyro_bias_std_rad_s, 3)

    def sample(self, stamp_ns: int, motion: Motion) -> ImuSample:
        """The phone's three sensors at one instant."""
        cfg = self.cfg
        noise = self.rng.standard_normal(9)
        map_q = quat_multiply(_turn(motion.yaw), self.mount_q)
        jitter = quat_from_rotvec(cfg.rotation_noise_rad * noise[0:3])
        gyro = (
            self._mount_rt[:, 2] * motion.wz_rad_s
            + self.gyro_bias_rad_s
            + cfg.gyro_noise_rad_s * noise[3:6]
        )
        accel = _specific_force(motion, map_q, cfg.accel_noise_m_s2 * noise[6:9])
        return ImuSample(
            stamp_ns=stamp_ns,
            orientation=quat_multiply(jitter, quat_multiply(self._offset_q, map_q)),
            gyro_rad_s=gyro,
            accel_m_s2=accel,
        )
