"""Planar poses: a small value type and the SE(2) maths on arrays of particles."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True, slots=True)
class Pose2:
    """A pose in the plane: metres and radians, in the frame the caller names."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def compose(self, other: Pose2) -> Pose2:
        """``self ⊕ other``: ``other`` expressed in ``self``'s frame, made absolute."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(
            x=self.x + c * other.x - s * other.y,
            y=self.y + s * other.x + c * other.y,
            yaw=float(wrap_angle(self.yaw + other.yaw)),
        )

    def inverse(self) -> Pose2:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(
            x=-c * self.x - s * self.y,
            y=s * self.x - c * self.y,
            yaw=float(wrap_angle(-self.yaw)),
        )

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw])

    @classmethod
    def from_array(cls, a: np.ndarray) -> Pose2:
        return cls(x=float(a[0]), y=float(a[1]), yaw=float(a[2]))


def compose_many(poses: np.ndarray, local: Pose2) -> np.ndarray:
    """Each row of ``poses`` (N×3) ⊕ ``local``: e.g. particles to laser poses."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + c * local.x - s * local.y
    out[:, 1] = poses[:, 1] + s * local.x + c * local.y
    out[:, 2] = wrap_angle(poses[:, 2] + local.yaw)
    return out
