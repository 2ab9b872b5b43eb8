"""Typed phone samples (phone axes, SI units) and the Imu-like output sample."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class SensorKind(StrEnum):
    ACCELEROMETER = "accelerometer"
    GYROSCOPE = "gyroscope"
    ROTATION_VECTOR = "rotation_vector"


@dataclass(frozen=True, slots=True)
class VectorSample:
    """An accelerometer (m/s², gravity included) or gyroscope (rad/s) reading.

    ``xyz`` is in the phone's axes (Android: x right, y up the screen, z out of
    the screen). ``phone_ns`` is the phone's clock, ``receive_ns`` the robot's
    clock when the message arrived.
    """

    kind: SensorKind
    phone_ns: int
    receive_ns: int
    xyz: np.ndarray


@dataclass(frozen=True, slots=True)
class RotationSample:
    """The rotation vector as a unit quaternion (x, y, z, w): phone axes in the world.

    Android's world frame is east-north-up.
    """

    phone_ns: int
    receive_ns: int
    quat_xyzw: np.ndarray
    kind: SensorKind = SensorKind.ROTATION_VECTOR


PhoneSample = VectorSample | RotationSample


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One combined reading in ``base_link``, stamped in robot time (ns).

    Covariances are 3 × 3 about ``base_link``'s axes (orientation: about the
    world's). A missing part has NaN values and a covariance whose [0, 0] is
    −1, the sensor_msgs/Imu convention for "not provided".
    """

    stamp_ns: int
    orientation_xyzw: np.ndarray
    orientation_covariance: np.ndarray
    angular_velocity: np.ndarray
    angular_velocity_covariance: np.ndarray
    linear_acceleration: np.ndarray
    linear_acceleration_covariance: np.ndarray


def rotation_vector_quaternion(values: list[float] | tuple[float, ...]) -> np.ndarray:
    """Android's ``[x·sin(θ/2), y·sin(θ/2), z·sin(θ/2)(, cos(θ/2), accuracy)]`` → xyzw.

    With only three values the scalar part is recovered as √(1 − |v|²).
    """
    x, y, z = (float(v) for v in values[:3])
    if len(values) >= 4:
        w = float(values[3])
    else:
        n = math.hypot(x, y, z)
        w = math.sqrt(max(0.0, 1.0 - n * n))
    # hypot scales, so huge (finite) components still normalise to a unit.
    norm = math.hypot(x, y, z, w)
    if not 0.0 < norm < math.inf:
        return np.array([0.0, 0.0, 0.0, 1.0])
    return np.array([x / norm, y / norm, z / norm, w / norm])


def finite_number(value: object) -> bool:
    """A JSON number (not a bool) that is a finite float, however large an int."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False
