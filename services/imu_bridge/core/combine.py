"""Combines accelerometer, gyroscope and rotation-vector samples into one Imu."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mounting import Mounting
from .samples import ImuSample, PhoneSample, RotationSample, SensorKind, VectorSample


@dataclass(frozen=True, slots=True)
class CombineParams:
    """Variances (diagonal) per part and how old a held part may be.

    Defaults are the seed's android_sensors_driver fixed covariances
    (``docs/devices.md``): orientation 0.001 rad², angular velocity 0.0025
    (rad/s)², linear acceleration 0.01 (m/s²)².
    """

    orientation_variance: float = 0.001
    angular_velocity_variance: float = 0.0025
    linear_acceleration_variance: float = 0.01
    max_age_s: float = 0.5
    rate_sensor: SensorKind = SensorKind.GYROSCOPE


def _missing_covariance() -> np.ndarray:
    c = np.zeros((3, 3))
    c[0, 0] = -1.0
    return c


class Combiner:
    """Emits one ``ImuSample`` in base_link per sample of the rate sensor (the gyro).

    The latest sample of each other sensor is held; one older than
    ``max_age_s`` at the rate sensor's stamp counts as missing.
    """

    def __init__(self, mounting: Mounting, params: CombineParams | None = None) -> None:
        self.params = params or CombineParams()
        self.mounting = mounting
        p = self.params
        self._cov = {
            SensorKind.ROTATION_VECTOR: np.eye(3) * p.orientation_variance,
            SensorKind.GYROSCOPE: mounting.covariance(
                np.eye(3) * p.angular_velocity_variance
            ),
            SensorKind.ACCELEROMETER: mounting.covariance(
                np.eye(3) * p.linear_acceleration_variance
            ),
        }
        self._latest: dict[SensorKind, tuple[int, np.ndarray]] = {}

    def push(self, sample: PhoneSample, robot_ns: int) -> ImuSample | None:
        """Add a sample stamped ``robot_ns``; an Imu if it is the rate sensor's."""
        if isinstance(sample, RotationSample):
            value = self.mounting.orientation(sample.quat_xyzw)
        elif isinstance(sample, VectorSample):
            value = self.mounting.vector(sample.xyz)
        self._latest[sample.kind] = (robot_ns, value)
        if sample.kind != self.params.rate_sensor:
            return None
        orientation, c_orientation = self._held(SensorKind.ROTATION_VECTOR, robot_ns)
        gyro, c_gyro = self._held(SensorKind.GYROSCOPE, robot_ns)
        accel, c_accel = self._held(SensorKind.ACCELEROMETER, robot_ns)
        return ImuSample(
            stamp_ns=robot_ns,
            orientation_xyzw=orientation
            if orientation is not None
            else np.full(4, np.nan),
            orientation_covariance=c_orientation,
            angular_velocity=gyro if gyro is not None else np.full(3, np.nan),
            angular_velocity_covariance=c_gyro,
            linear_acceleration=accel if accel is not None else np.full(3, np.nan),
            linear_acceleration_covariance=c_accel,
        )

    def _held(
        self, kind: SensorKind, stamp_ns: int
    ) -> tuple[np.ndarray | None, np.ndarray]:
        held = self._latest.get(kind)
        if held is None or stamp_ns - held[0] > self.params.max_age_s * 1e9:
            return None, _missing_covariance()
        return held[1].copy(), self._cov[kind].copy()
