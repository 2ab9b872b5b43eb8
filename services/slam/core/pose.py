"""SE(2) poses: a small value type and vectorised compose / inverse / between."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose: position in metres, heading in radians (any frame)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=np.float64)

    @staticmethod
    def from_array(xyyaw: np.ndarray) -> Pose2D:
        return Pose2D(float(xyyaw[0]), float(xyyaw[1]), float(xyyaw[2]))


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle_rad) + math.pi) % (2.0 * math.pi) - math.pi


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a ⊕ b`` for ``(..., 3)`` arrays of ``x, y, yaw``: b expressed in a's frame."""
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
    """``a⁻¹`` for ``(..., 3)`` arrays of ``x, y, yaw``."""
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
    """``a⁻¹ ⊕ b``: pose b expressed in the frame of pose a."""
    return compose(inverse(a), b)


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map ``(N, 2)`` points from the frame of ``pose`` into its parent frame."""
    c = math.cos(pose[2])
    s = math.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    return points @ rot.T + np.asarray(pose[:2])
