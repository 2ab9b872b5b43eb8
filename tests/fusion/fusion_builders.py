"""Builders for fusion test inputs: config vectors and core measurements."""

import numpy as np

from mecanav.geometry import quat_from_rpy
from services.fusion.core import ImuMeasurement, OdomMeasurement, PoseMeasurement

NAMES = [
    "x", "y", "z", "roll", "pitch", "yaw",
    "vx", "vy", "vz", "vroll", "vpitch", "vyaw",
    "ax", "ay", "az",
]  # fmt: skip


def vector(*names: str) -> list[bool]:
    """A robot_localization config vector with ``names`` set true."""
    unknown = set(names) - set(NAMES)
    assert not unknown, unknown
    return [n in names for n in NAMES]


def odom(stamp_s, pose=(0.0,) * 6, twist=(0.0,) * 6, var=1e-2, sensor="odom0"):
    return OdomMeasurement(
        sensor=sensor,
        stamp_ns=round(stamp_s * 1e9),
        pose=np.array(pose, dtype=float),
        pose_covariance=np.eye(6) * var,
        twist=np.array(twist, dtype=float),
        twist_covariance=np.eye(6) * var,
    )


def pose(stamp_s, values, var=1e-2, sensor="pose0"):
    return PoseMeasurement(
        sensor=sensor,
        stamp_ns=round(stamp_s * 1e9),
        pose=np.array(values, dtype=float),
        pose_covariance=np.eye(6) * var,
    )


def imu(
    stamp_s,
    rpy=(0.0, 0.0, 0.0),
    gyro=(0.0, 0.0, 0.0),
    accel=(0.0, 0.0, 9.80665),
    var=1e-4,
    sensor="imu0",
):
    return ImuMeasurement(
        sensor=sensor,
        stamp_ns=round(stamp_s * 1e9),
        orientation=quat_from_rpy(*rpy),
        orientation_covariance=np.eye(3) * var,
        angular_velocity=np.array(gyro, dtype=float),
        angular_velocity_covariance=np.eye(3) * var,
        linear_acceleration=np.array(accel, dtype=float),
        linear_acceleration_covariance=np.eye(3) * var,
    )
