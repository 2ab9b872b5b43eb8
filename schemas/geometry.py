"""Geometry building blocks: vectors, quaternions, poses, twists and transforms.

These are parts of messages, not messages themselves (no tag, no stamp),
except ``TransformStamped``, ``PoseStamped``, ``PoseWithCovarianceStamped``
and ``TwistStamped``. Positions in metres, angles in radians, quaternions
(x, y, z, w) unit length. Covariances are row-major 6 × 6 over
(x, y, z, roll, pitch, yaw), empty when unknown.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from schemas.message import Stamped


class Vector3(msgspec.Struct, frozen=True, kw_only=True):
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


class Quaternion(msgspec.Struct, frozen=True, kw_only=True):
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0

    @classmethod
    def from_yaw(cls, yaw: float) -> Quaternion:
        """The rotation by ``yaw`` radians about +z."""
        return cls(z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))

    @property
    def yaw(self) -> float:
        """Heading about +z (ZYX Euler yaw), radians in (-pi, pi]; the same
        for any non-zero multiple of the quaternion (both arguments scale
        with its squared norm, which is 1 for a unit quaternion)."""
        return math.atan2(
            2.0 * (self.w * self.z + self.x * self.y),
            self.w * self.w + self.x * self.x - self.y * self.y - self.z * self.z,
        )


class Pose2D(msgspec.Struct, frozen=True, kw_only=True):
    """A planar pose: metres and radians."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


class Pose(msgspec.Struct, frozen=True, kw_only=True):
    position: Vector3 = Vector3()
    orientation: Quaternion = Quaternion()

    @classmethod
    def planar(cls, x: float, y: float, yaw: float) -> Pose:
        return cls(position=Vector3(x=x, y=y), orientation=Quaternion.from_yaw(yaw))

    def to_2d(self) -> Pose2D:
        return Pose2D(x=self.position.x, y=self.position.y, yaw=self.orientation.yaw)


class Twist(msgspec.Struct, frozen=True, kw_only=True):
    """Linear (m/s) and angular (rad/s) velocity, in the message's child frame."""

    linear: Vector3 = Vector3()
    angular: Vector3 = Vector3()


def covariance_matrix(values: tuple[float, ...], size: int = 6) -> np.ndarray:
    """A ``size`` × ``size`` array of a row-major covariance; zeros when unknown."""
    if not values:
        return np.zeros((size, size))
    if len(values) != size * size:
        raise ValueError(f"expected {size * size} covariance values, got {len(values)}")
    return np.asarray(values, dtype=float).reshape(size, size)


class PoseWithCovariance(msgspec.Struct, frozen=True, kw_only=True):
    pose: Pose = Pose()
    covariance: tuple[float, ...] = ()

    @property
    def covariance_matrix(self) -> np.ndarray:
        return covariance_matrix(self.covariance)


class TwistWithCovariance(msgspec.Struct, frozen=True, kw_only=True):
    twist: Twist = Twist()
    covariance: tuple[float, ...] = ()

    @property
    def covariance_matrix(self) -> np.ndarray:
        return covariance_matrix(self.covariance)


class TransformStamped(Stamped, frozen=True, kw_only=True):
    """The pose of ``child_frame_id`` in ``frame_id`` (the parent) at ``stamp_ns``."""

    child_frame_id: str = ""
    translation: Vector3 = Vector3()
    rotation: Quaternion = Quaternion()


class PoseStamped(Stamped, frozen=True, kw_only=True):
    pose: Pose = Pose()


class PoseWithCovarianceStamped(Stamped, frozen=True, kw_only=True):
    pose: PoseWithCovariance = PoseWithCovariance()


class TwistStamped(Stamped, frozen=True, kw_only=True):
    """A velocity command or measurement; ``cmd_vel`` is one in ``base_link``."""

    twist: Twist = Twist()


class TwistWithCovarianceStamped(Stamped, frozen=True, kw_only=True):
    """A velocity measurement with its uncertainty (a fusion ``twistN`` input)."""

    twist: TwistWithCovariance = TwistWithCovariance()
