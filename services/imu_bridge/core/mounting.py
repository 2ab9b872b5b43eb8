"""The phone's mounting: rotation from phone axes to ``base_link``, and its uses."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mecanav.geometry import matrix_to_quat, quat_multiply, rpy_to_matrix

from .errors import MountingError

Preset = Literal["flat", "upright"]

# Columns are the phone's x, y, z axes written in base_link (x forward, y left,
# z up); Android phone axes are x right, y up the screen, z out of the screen.
_PRESETS: dict[str, np.ndarray] = {
    # Lying screen-up, top edge forward: x → −y, y → +x, z → +z (yaw −90°).
    "flat": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    # Standing in portrait, screen facing backwards (rear camera looking
    # forward), top edge up: x → −y, y → +z, z → −x.
    "upright": np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
}


@dataclass(frozen=True, slots=True)
class Mounting:
    """``rotation`` maps phone-axis vectors into ``base_link``: v_base = R · v_phone."""

    rotation: np.ndarray

    def __post_init__(self) -> None:
        r = np.asarray(self.rotation, dtype=np.float64)
        if r.shape != (3, 3):
            raise MountingError(
                f"mounting: expected a 3×3 rotation, got shape {r.shape}"
            )
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise MountingError(
                "mounting: expected a proper rotation (RᵀR = I, det +1), "
                f"got {r.tolist()}"
            )
        r = r.copy()
        r.flags.writeable = False
        object.__setattr__(self, "rotation", r)

    @classmethod
    def preset(cls, name: str) -> Mounting:
        """``flat`` (screen up, top forward) or ``upright`` (portrait, screen back)."""
        if name not in _PRESETS:
            raise MountingError(
                f"mounting preset: expected one of {sorted(_PRESETS)}, got {name!r}"
            )
        return cls(rotation=_PRESETS[name])

    @classmethod
    def from_rpy(cls, roll: float, pitch: float, yaw: float) -> Mounting:
        """The phone's axes as turned by roll, pitch, yaw (rad) from ``base_link``'s."""
        return cls(rotation=rpy_to_matrix(roll, pitch, yaw))

    def vector(self, v_phone: np.ndarray) -> np.ndarray:
        """A vector (angular velocity, acceleration) from phone axes to base_link."""
        return self.rotation @ np.asarray(v_phone, dtype=np.float64)

    def covariance(self, c_phone: np.ndarray) -> np.ndarray:
        """A 3 × 3 covariance from phone axes to base_link: R C Rᵀ."""
        return self.rotation @ np.asarray(c_phone, dtype=np.float64) @ self.rotation.T

    def orientation(self, q_world_phone: np.ndarray) -> np.ndarray:
        """Orientation (x, y, z, w) of base_link in the phone's world, from the phone's.

        R_world_base = R_world_phone · R_phone_base = R_world_phone · Rᵀ, so
        q_base = q_phone ⊗ conj(q_R).
        """
        conj = matrix_to_quat(self.rotation) * np.array([-1.0, -1.0, -1.0, 1.0])
        q = quat_multiply(np.asarray(q_world_phone, dtype=np.float64), conj)
        q = q / np.linalg.norm(q)
        return q if q[3] >= 0 else -q
