"""Sensor messages: laser scans and inertial samples."""

from __future__ import annotations

from typing import ClassVar, Self

import numpy as np

from schemas.arrays import FLOAT32, pack, view
from schemas.geometry import Quaternion, Vector3, covariance_matrix
from schemas.message import Stamped


class LaserScan(Stamped, frozen=True, kw_only=True):
    """One lidar revolution, as ROS ``sensor_msgs/LaserScan``.

    ``ranges`` and ``intensities`` are float32 arrays as bytes (``inf`` = no
    return); read them as numpy views with ``ranges_m`` and
    ``intensities_array``. Angles in radians in the laser frame, counter-
    clockwise; ``stamp_ns`` is the time of the first sample. Beam k was
    measured ``(k · time_increment) mod scan_time`` after it: a head turning
    clockwise (angles falling in time) has a negative ``time_increment``,
    beam 0 first and beam 1 last (ROS's rule, k · time_increment, where
    ``scan_time`` is 0).
    """

    angle_min: float = 0.0
    angle_max: float = 0.0
    angle_increment: float = 0.0
    time_increment: float = 0.0
    scan_time: float = 0.0
    range_min: float = 0.0
    range_max: float = 0.0
    ranges: bytes = b""
    intensities: bytes = b""

    array_fields: ClassVar[dict[str, tuple[np.dtype, int]]] = {
        "ranges": (FLOAT32, 1),
        "intensities": (FLOAT32, 1),
    }

    def __post_init__(self) -> None:
        # Runs on decode too: a scan whose arrays do not fit is malformed.
        if len(self.ranges) % FLOAT32.itemsize:
            raise ValueError(f"ranges hold {len(self.ranges)} bytes, not float32s")
        if self.intensities and len(self.intensities) != len(self.ranges):
            raise ValueError(
                f"{len(self.intensities)} bytes of intensities for "
                f"{len(self.ranges)} bytes of ranges"
            )

    @classmethod
    def from_arrays(
        cls,
        ranges_m: np.ndarray,
        intensities: np.ndarray | None = None,
        **fields,
    ) -> Self:
        """A scan whose byte fields hold ``ranges_m`` (and ``intensities``)."""
        return cls(
            ranges=pack(ranges_m, FLOAT32),
            intensities=b"" if intensities is None else pack(intensities, FLOAT32),
            **fields,
        )

    @property
    def ranges_m(self) -> np.ndarray:
        return view(self.ranges, FLOAT32)

    @property
    def intensities_array(self) -> np.ndarray:
        return view(self.intensities, FLOAT32)

    @property
    def angles_rad(self) -> np.ndarray:
        """The angle of every beam, computed from min and increment."""
        return self.angle_min + self.angle_increment * np.arange(
            len(self.ranges) // FLOAT32.itemsize
        )


class Imu(Stamped, frozen=True, kw_only=True):
    """An inertial sample, as ROS ``sensor_msgs/Imu``.

    Orientation of ``frame_id`` in a gravity-aligned frame; angular velocity
    in rad/s and linear acceleration in m/s² (gravity included) in
    ``frame_id``. Covariances are row-major 3 × 3; empty = unknown, and an
    orientation covariance starting with -1 means "no orientation", as in ROS.
    """

    orientation: Quaternion = Quaternion()
    orientation_covariance: tuple[float, ...] = ()
    angular_velocity: Vector3 = Vector3()
    angular_velocity_covariance: tuple[float, ...] = ()
    linear_acceleration: Vector3 = Vector3()
    linear_acceleration_covariance: tuple[float, ...] = ()

    @property
    def has_orientation(self) -> bool:
        return not (self.orientation_covariance and self.orientation_covariance[0] < 0)

    def covariances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orientation, angular-velocity and acceleration covariances as 3 × 3."""
        return (
            covariance_matrix(self.orientation_covariance, 3),
            covariance_matrix(self.angular_velocity_covariance, 3),
            covariance_matrix(self.linear_acceleration_covariance, 3),
        )
