"""Measurements in, state out: the small structs the fusion core trades in.

They are core-local (a node converts the wire schemas into them) and carry
numpy arrays; the core never modifies an array it is given. ``sensor`` names
the input section the measurement belongs to, robot_localization style:
``"odom0"`` is the first ``[[fusion.odom]]`` entry, ``"imu1"`` the second
``[[fusion.imu]]``. Frames: poses in the world frame (``odom``), twists and
IMU vectors in ``base_link`` (the node applies sensor mounts before this).
"""

from __future__ import annotations

import msgspec
import numpy as np


class OdomMeasurement(msgspec.Struct, frozen=True, kw_only=True):
    """nav_msgs/Odometry.

    ``pose`` (6,): x, y, z [m], roll, pitch, yaw [rad]; ``twist`` (6,): vx,
    vy, vz [m/s], vroll, vpitch, vyaw [rad/s]; covariances (6, 6) in the
    same order and units squared.
    """

    sensor: str
    stamp_ns: int
    pose: np.ndarray
    pose_covariance: np.ndarray
    twist: np.ndarray
    twist_covariance: np.ndarray


class ImuMeasurement(msgspec.Struct, frozen=True, kw_only=True):
    """sensor_msgs/Imu.

    ``orientation`` (4,): unit quaternion (x, y, z, w) of base_link in the
    world frame, or ``None`` when the IMU reports none (the ROS convention
    ``orientation_covariance[0] == -1`` means the same); its covariance
    (3, 3) is over roll, pitch, yaw [rad²]. ``angular_velocity`` (3,)
    [rad/s] and ``linear_acceleration`` (3,) [m/s², gravity included as a
    real accelerometer reports it] with their (3, 3) covariances.
    """

    sensor: str
    stamp_ns: int
    orientation: np.ndarray | None
    orientation_covariance: np.ndarray
    angular_velocity: np.ndarray
    angular_velocity_covariance: np.ndarray
    linear_acceleration: np.ndarray
    linear_acceleration_covariance: np.ndarray


class TwistMeasurement(msgspec.Struct, frozen=True, kw_only=True):
    """geometry_msgs/TwistWithCovarianceStamped: ``twist`` (6,), (6, 6)."""

    sensor: str
    stamp_ns: int
    twist: np.ndarray
    twist_covariance: np.ndarray


class PoseMeasurement(msgspec.Struct, frozen=True, kw_only=True):
    """geometry_msgs/PoseWithCovarianceStamped: ``pose`` (6,), (6, 6)."""

    sensor: str
    stamp_ns: int
    pose: np.ndarray
    pose_covariance: np.ndarray


Measurement = OdomMeasurement | ImuMeasurement | TwistMeasurement | PoseMeasurement


class SetPose(msgspec.Struct, frozen=True, kw_only=True):
    """robot_localization's ``set_pose``: restart the filter at this pose.

    ``pose`` (6,) and ``covariance`` (6, 6) as in :class:`PoseMeasurement`.
    """

    stamp_ns: int
    pose: np.ndarray
    covariance: np.ndarray


class FilterState(msgspec.Struct, frozen=True, kw_only=True):
    """The estimate at ``stamp_ns``: nav_msgs/Odometry plus acceleration.

    ``position`` (3,) [m] and ``orientation`` (4,) quaternion (x, y, z, w)
    — also as ``orientation_rpy`` (3,) [rad] — in the world frame;
    ``linear_velocity`` (3,) [m/s], ``angular_velocity`` (3,) [rad/s] and
    ``linear_acceleration`` (3,) [m/s²] in base_link. ``state`` (15,) and
    ``covariance`` (15, 15) are the whole robot_localization vector;
    ``pose_covariance`` and ``twist_covariance`` (6, 6) its blocks.
    Before the first measurement ``initialized`` is false and the state is
    the configured initial estimate.
    """

    stamp_ns: int
    initialized: bool
    position: np.ndarray
    orientation: np.ndarray
    orientation_rpy: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    pose_covariance: np.ndarray
    twist_covariance: np.ndarray
    state: np.ndarray
    covariance: np.ndarray


class SensorStatus(msgspec.Struct, frozen=True, kw_only=True):
    """Diagnostics of one input, robot_localization's per-topic diagnostics.

    Counts of messages: ``received``; ``out_of_order`` (not newer than the
    input's previous message, ignored); ``dropped`` (pushed out of a full
    queue); ``too_old`` (older than the saved history, not applied);
    ``replayed`` (late but inside the history: applied by rewinding and
    replaying). Counts of measurement parts — an odometry message has a
    pose and a twist part, an IMU message orientation, angular velocity and
    acceleration parts: ``applied``; ``outliers`` (refused by the
    Mahalanobis gate); ``invalid`` (NaN/inf values or a covariance that
    cannot be used). ``timed_out`` is true when nothing came for longer
    than the input's own ``sensor_timeout``, else the filter's; ``rate_hz``
    is over the last ``queue_size`` messages.
    """

    sensor: str
    key: str
    last_stamp_ns: int | None
    rate_hz: float
    timed_out: bool
    received: int
    applied: int
    outliers: int
    invalid: int
    out_of_order: int
    too_old: int
    dropped: int
    replayed: int
