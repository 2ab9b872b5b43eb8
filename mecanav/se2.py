"""Planar geometry shared by every service: angles, poses, twists (numpy only).

A pose ``(x, y, yaw)`` maps points of its own frame into its parent's:
``p_parent = R(yaw) · p + (x, y)``. ``a ⊕ b`` is ``b`` (given in ``a``'s
frame) made absolute; ``between(a, b) = a⁻¹ ⊕ b`` is ``b`` seen from ``a``.
The array functions take ``(..., 3)`` arrays of ``x, y, yaw``, so one call
works on a pose, on every particle of a cloud or on a whole trajectory.
Angles come out in [-π, π).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np

TAU = 2.0 * math.pi


@overload
def wrap_angle(angle_rad: float) -> float: ...
@overload
def wrap_angle(angle_rad: np.ndarray) -> np.ndarray: ...
def wrap_angle(angle_rad):
    """``angle_rad`` (a number or an array of them) wrapped into [-π, π)."""
    if isinstance(angle_rad, float | int):
        return (angle_rad + math.pi) % TAU - math.pi
    return (np.asarray(angle_rad, dtype=np.float64) + math.pi) % TAU - math.pi


@dataclass(frozen=True, slots=True)
class Pose2:
    """A planar pose: metres and radians, in the frame its owner names."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def compose(self, other: Pose2) -> Pose2:
        """``self ⊕ other``: ``other``, given in this pose's frame, made absolute."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.yaw + other.yaw),
        )

    def inverse(self) -> Pose2:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(
            -c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.yaw)
        )

    def between(self, other: Pose2) -> Pose2:
        """``self⁻¹ ⊕ other``: ``other`` seen from this pose."""
        return self.inverse().compose(other)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=np.float64)

    @staticmethod
    def from_array(xyyaw: np.ndarray) -> Pose2:
        return Pose2(float(xyyaw[0]), float(xyyaw[1]), float(xyyaw[2]))


@dataclass(frozen=True, slots=True)
class Twist2:
    """A body-frame velocity: vx forward, vy left (m/s), wz counter-clockwise
    (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a ⊕ b`` for ``(..., 3)`` arrays (either may be a single pose)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = np.cos(a[..., 2])
    s = np.sin(a[..., 2])
    return np.stack(
        [
            a[..., 0] + c * b[..., 0] - s * b[..., 1],
            a[..., 1] + s * b[..., 0] + c * b[..., 1],
            wrap_angle(a[..., 2] + b[..., 2]),
        ],
        axis=-1,
    )


def inverse(a: np.ndarray) -> np.ndarray:
    """``a⁻¹`` for ``(..., 3)`` arrays."""
    a = np.asarray(a, dtype=np.float64)
    c = np.cos(a[..., 2])
    s = np.sin(a[..., 2])
    return np.stack(
        [
            -c * a[..., 0] - s * a[..., 1],
            s * a[..., 0] - c * a[..., 1],
            wrap_angle(-a[..., 2]),
        ],
        axis=-1,
    )


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a⁻¹ ⊕ b``: pose ``b`` expressed in the frame of pose ``a``."""
    return compose(inverse(a), b)


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map ``(N, 2)`` points from the frame of ``pose`` into its parent frame."""
    c = math.cos(pose[2])
    s = math.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    return points @ rot.T + np.asarray(pose[:2])


def integrate(pose: Pose2, twist: Twist2, dt_s: float) -> Pose2:
    """Move ``pose`` by the body twist held for ``dt_s``: the exact SE(2)
    exponential.

    With θ = wz·dt the body displacement is V(θ)·(vx, vy)·dt where
    V = [[sin θ/θ, −(1−cos θ)/θ], [(1−cos θ)/θ, sin θ/θ]] (Lynch & Park,
    *Modern Robotics*, §3.3.3), then rotated by the start heading.
    """
    theta = twist.wz * dt_s
    if abs(theta) < 1e-9:
        a, b = 1.0 - theta * theta / 6.0, theta / 2.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta
    lx = (a * twist.vx - b * twist.vy) * dt_s
    ly = (b * twist.vx + a * twist.vy) * dt_s
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return Pose2(
        pose.x + c * lx - s * ly, pose.y + s * lx + c * ly, wrap_angle(pose.yaw + theta)
    )
