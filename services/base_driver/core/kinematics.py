"""Mecanum kinematics of the seed robot (thesis §2.2/§3.2); wheel order FL, FR, RL, RR.

Inverse:  v = J q,  J = [[1, -1, -(a+b)], [1, 1, a+b], [1, 1, -(a+b)], [1, -1, a+b]]
Forward:  q = J⁺ v,  J⁺ = (JᵀJ)⁻¹Jᵀ = ¼ [[1, 1, 1, 1], [-1, 1, 1, -1],
          [-1, 1, -1, 1]/(a+b)]  (the seed code's 3-row form, not the thesis's
          printed 4-row matrix). q = (vx, vy, ωz) in base_link; v in m/s.
The left null vector n = ½ (1, 1, -1, -1) (nᵀJ = 0) measures what no rigid
motion explains: the slip residual.
"""

from __future__ import annotations

import msgspec
import numpy as np

from services.base_driver.core.errors import GeometryError


class Twist2D(msgspec.Struct, frozen=True, kw_only=True):
    """Planar body twist in base_link: m/s and rad/s."""

    vx_mps: float = 0.0
    vy_mps: float = 0.0
    wz_rad_s: float = 0.0


class MecanumKinematics:
    """Maps body twists to wheel surface speeds and back for one geometry."""

    def __init__(self, half_wheelbase_m: float, half_track_m: float) -> None:
        if not (half_wheelbase_m > 0.0 and half_track_m > 0.0):
            raise GeometryError(
                "expected positive half wheelbase and half track, got "
                f"a={half_wheelbase_m} m, b={half_track_m} m"
            )
        k = half_wheelbase_m + half_track_m
        self.k_m = k
        self.jacobian = np.array(
            [[1.0, -1.0, -k], [1.0, 1.0, k], [1.0, 1.0, -k], [1.0, -1.0, k]]
        )
        self.pseudo_inverse = 0.25 * np.array(
            [
                [1.0, 1.0, 1.0, 1.0],
                [-1.0, 1.0, 1.0, -1.0],
                [-1 / k, 1 / k, -1 / k, 1 / k],
            ]
        )
        self.jacobian.setflags(write=False)
        self.pseudo_inverse.setflags(write=False)

    def inverse(self, twists: np.ndarray) -> np.ndarray:
        """Body twists ``(..., 3)`` [vx, vy, ωz] → wheel speeds ``(..., 4)``, m/s."""
        return np.asarray(twists, dtype=float) @ self.jacobian.T

    def forward(self, wheels: np.ndarray) -> np.ndarray:
        """Wheel speeds/travels ``(..., 4)`` → body twists/steps ``(..., 3)``."""
        return np.asarray(wheels, dtype=float) @ self.pseudo_inverse.T

    def slip_residual(self, wheels: np.ndarray) -> np.ndarray:
        """Component of ``(..., 4)`` wheel values off the rigid-motion subspace."""
        w = np.asarray(wheels, dtype=float)
        return 0.5 * (w[..., 0] + w[..., 1] - w[..., 2] - w[..., 3])

    def body_twist(self, wheels: np.ndarray) -> Twist2D:
        """The least-squares body twist for four wheel speeds, m/s."""
        w = np.asarray(wheels, dtype=float)
        return Twist2D(
            vx_mps=float(0.25 * (w[0] + w[1] + w[2] + w[3])),
            vy_mps=float(0.25 * (-w[0] + w[1] + w[2] - w[3])),
            wz_rad_s=float((-w[0] + w[1] - w[2] + w[3]) / (4.0 * self.k_m)),
        )
