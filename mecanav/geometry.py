"""Rigid-transform maths shared by the runtime and the cores (numpy only).

A ``Transform`` maps points of a child frame into its parent:
``p_parent = R(q) · p_child + t``. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Transforms are composed per lookup, per beam knot and per message: these
# work on Python floats, as numpy's per-call overhead on 3- and 4-vectors
# (np.cross above all) cost 160 µs a composition.


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = np.asarray(a, dtype=float).tolist()
    bx, by, bz, bw = np.asarray(b, dtype=float).tolist()
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate the vector ``v`` by the unit quaternion ``q``.

    v' = v + w·t + u × t with t = 2 u × v (u, w: the vector and scalar parts),
    which is v + 2 u × (u × v + w v) expanded.
    """
    x, y, z, w = np.asarray(q, dtype=float).tolist()
    vx, vy, vz = np.asarray(v, dtype=float).tolist()
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.array(
        [
            vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx),
        ]
    )


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(x, y, z, w) of the ZYX Euler rotation yaw · pitch · roll."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def yaw_of(q: np.ndarray) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def slerp(a: np.ndarray, b: np.ndarray, f: float) -> np.ndarray:
    """Spherical interpolation from ``a`` (f = 0) to ``b`` (f = 1), shortest arc."""
    dot = float(np.dot(a, b))
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:
        q = a + f * (b - a)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - f) * theta) * a + math.sin(f * theta) * b) / math.sin(theta)


@dataclass(frozen=True)
class Transform:
    """A rigid transform: translation (m) and rotation quaternion (x, y, z, w)."""

    translation: np.ndarray
    rotation: np.ndarray

    @classmethod
    def identity(cls) -> Transform:
        return cls(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))

    @classmethod
    def planar(cls, x: float, y: float, yaw: float) -> Transform:
        return cls(np.array([x, y, 0.0]), quat_from_rpy(0.0, 0.0, yaw))

    def __matmul__(self, other: Transform) -> Transform:
        """Composition: ``(A @ B)`` maps B's child frame into A's parent."""
        return Transform(
            self.translation + quat_rotate(self.rotation, other.translation),
            quat_multiply(self.rotation, other.rotation),
        )

    def inverse(self) -> Transform:
        x, y, z, w = self.rotation.tolist()
        conj = np.array([-x, -y, -z, w])
        return Transform(-quat_rotate(conj, self.translation), conj)

    def matrix(self) -> np.ndarray:
        """The 3 × 3 rotation matrix of ``rotation``."""
        x, y, z, w = self.rotation
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map ``(n, 3)`` child-frame points into the parent frame."""
        return np.asarray(points) @ self.matrix().T + self.translation

    def interpolate(self, other: Transform, f: float) -> Transform:
        """Linear in translation, spherical in rotation, ``f`` in [0, 1]."""
        return Transform(
            self.translation + f * (other.translation - self.translation),
            slerp(self.rotation, other.rotation, f),
        )

    @property
    def yaw(self) -> float:
        return yaw_of(self.rotation)
