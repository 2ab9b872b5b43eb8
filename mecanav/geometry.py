"""Rotations and rigid transforms shared by the runtime and the cores (numpy
only); the planar ones are in :mod:`mecanav.se2`.

A ``Transform`` maps points of a child frame into its parent:
``p_parent = R(q) · p_child + t``. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2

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


def yaw_of(q) -> float:
    """Heading about +z (the ZYX Euler yaw) of an (x, y, z, w) quaternion."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of an (x, y, z, w) unit quaternion (inverse of
    :func:`quat_from_rpy`)."""
    x, y, z, w = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return np.array([roll, pitch, yaw_of((x, y, z, w))])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """The 3 × 3 rotation matrix of an (x, y, z, w) unit quaternion."""
    x, y, z, w = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """The (x, y, z, w) unit quaternion, w ≥ 0, of a rotation matrix
    (Shepperd's method: divides by the largest of 4w², 4x², 4y², 4z² to stay
    well conditioned)."""
    trace = float(np.trace(r))
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        w, x = 0.25 * s, (r[2, 1] - r[1, 2]) / s
        y, z = (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w, x = (r[2, 1] - r[1, 2]) / s, 0.25 * s
        y, z = (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w, x = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s
        y, z = 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w, x = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s
        y, z = (r[1, 2] + r[2, 1]) / s, 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    """The (x, y, z, w) quaternion of the rotation by |v| radians about v."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.array([*(0.5 * np.asarray(v, dtype=float)), 1.0])
    axis = np.asarray(v, dtype=float) / angle
    return np.array([*(math.sin(angle / 2) * axis), math.cos(angle / 2)])


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The 3 × 3 rotation Rz(yaw) · Ry(pitch) · Rx(roll) (body to world)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(rotation: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of a rotation matrix (inverse of :func:`rpy_to_matrix`)."""
    pitch = math.asin(max(-1.0, min(1.0, -float(rotation[2, 0]))))
    roll = math.atan2(float(rotation[2, 1]), float(rotation[2, 2]))
    yaw = math.atan2(float(rotation[1, 0]), float(rotation[0, 0]))
    return np.array([roll, pitch, yaw])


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
        return quat_to_matrix(self.rotation)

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

    def pose2(self) -> Pose2:
        """The planar pose of this transform: x, y and the yaw."""
        return Pose2(float(self.translation[0]), float(self.translation[1]), self.yaw)
