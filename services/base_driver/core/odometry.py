"""Wheel odometry: cumulative encoder counts (+ MPU yaw) → pose in odom by exact SE(2).

Per packet the four wheel travels dᵢ give a body step (dx, dy) = J⁺ d (first two
rows) and a rotation φ, from the encoders (third row) or from the change of MPU
yaw. For a twist constant over the interval the exact SE(2) increment is
    Δp_odom = R(θ) V(φ) [dx, dy]ᵀ,  V(φ) = [[sin φ/φ, −(1−cos φ)/φ],
                                            [(1−cos φ)/φ, sin φ/φ]],
    θ ← θ + φ
(Lynch & Park, *Modern Robotics*, §13.4, odometry for omnidirectional bases);
the seed's ``x += Vx·dt`` skipped the rotation by θ.

Covariance: P ← F P Fᵀ + G Q Gᵀ, F = ∂(p ⊕ δ)/∂p = [[1, 0, −Δy], [0, 1, Δx],
[0, 0, 1]], G = diag(R(θ), 1), Q = diag(q_xy, q_xy, q_θ) in the body frame, with
q_xy growing with the mean wheel travel and with the slip estimate (both
linear, so the growth does not depend on the packet rate).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import msgspec
import numpy as np

from mecanav.se2 import wrap_angle
from services.base_driver.core.kinematics import MecanumKinematics
from services.base_driver.core.params import OdometryParams


def _count_delta(now: int, last: int) -> int:
    """Difference of two int32 counter readings, correct across wrap."""
    return ((now - last + 0x80000000) & 0xFFFFFFFF) - 0x80000000


class OdometryEstimate(msgspec.Struct, frozen=True, kw_only=True):
    """Pose of base_link in odom and body twist, with covariances.

    ``covariance`` is the 3×3 pose covariance over (x, y, yaw), m² and rad².
    """

    stamp_ns: int
    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    wz_rad_s: float
    covariance: np.ndarray
    distance_m: float
    slip_m: float
    heading_from_mpu: bool


class WheelOdometry:
    """Integrates telemetry packets; keeps pose, covariance and count baselines."""

    def __init__(
        self,
        params: OdometryParams,
        kinematics: MecanumKinematics,
        metres_per_count: float,
    ) -> None:
        self._p = params
        self._k = kinematics.k_m
        self._mpc = metres_per_count
        self._counts: tuple[int, ...] | None = None
        self._stamp_ns = 0
        self._yaw_prev: float | None = None
        self.counter_resets = 0
        self._pose_reset(0.0, 0.0, 0.0)

    def _pose_reset(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        self._x, self._y, self._yaw = x_m, y_m, yaw_rad
        self._cov = (0.0,) * 6  # upper triangle: xx, xy, xθ, yy, yθ, θθ
        self._distance = 0.0
        self._slip = 0.0
        self._twist = (0.0, 0.0, 0.0)
        self._from_mpu = False

    def reset(self, x_m: float = 0.0, y_m: float = 0.0, yaw_rad: float = 0.0) -> None:
        """Set the pose (zero covariance); counting continues from the last packet."""
        self._pose_reset(x_m, y_m, yaw_rad)

    def rebase(self) -> None:
        """Forget the count and yaw baselines (the firmware restarted): the next
        packet only sets new ones, the pose is kept."""
        self._counts = None
        self._yaw_prev = None

    def update(
        self,
        counts: Sequence[int],
        stamp_ns: int,
        mpu_yaw_rad: float | None = None,
    ) -> OdometryEstimate:
        """Advance by one packet of cumulative counts (FL, FR, RL, RR).

        Parameters
        ----------
        counts
            Cumulative int32 encoder counts from the firmware.
        stamp_ns
            Time of the counts, ns (the firmware clock, unwrapped, is best).
        mpu_yaw_rad
            MPU yaw (right-handed, any fixed offset) or None when not fresh; used
            as heading when ``heading_source`` is "mpu", else ignored.
        """
        counts = tuple(counts)
        use_mpu = self._p.heading_source == "mpu" and mpu_yaw_rad is not None
        last = self._counts
        dt_s = (stamp_ns - self._stamp_ns) * 1e-9
        self._counts = counts
        self._stamp_ns = stamp_ns
        yaw_prev = self._yaw_prev
        self._yaw_prev = mpu_yaw_rad if use_mpu else None
        if last is None or dt_s <= 0.0:
            return self.estimate()
        mpc = self._mpc
        d1, d2, d3, d4 = (
            _count_delta(c, b) * mpc for c, b in zip(counts, last, strict=True)
        )
        limit = self._p.max_wheel_speed_mps * dt_s
        if max(abs(d1), abs(d2), abs(d3), abs(d4)) > limit:
            # Counters jumped (firmware restart): keep the pose, re-baseline.
            self.counter_resets += 1
            return self.estimate()
        dx = 0.25 * (d1 + d2 + d3 + d4)
        dy = 0.25 * (-d1 + d2 + d3 - d4)
        phi_enc = (-d1 + d2 - d3 + d4) / (4.0 * self._k)
        slip = 0.5 * abs(d1 + d2 - d3 - d4)
        p = self._p
        travel = 0.25 * (abs(d1) + abs(d2) + abs(d3) + abs(d4))
        if use_mpu and yaw_prev is not None:
            assert mpu_yaw_rad is not None  # use_mpu says so
            phi = wrap_angle(mpu_yaw_rad - yaw_prev)
            slip += abs(phi_enc - phi) * self._k
            q_yaw = p.mpu_yaw_var_per_rad * abs(phi) + p.mpu_yaw_var_per_s * dt_s
            self._from_mpu = True
        else:
            phi = phi_enc
            q_yaw = (
                p.yaw_var_per_m * travel
                + p.yaw_var_per_rad * abs(phi)
                + p.slip_yaw_var_per_m * slip
            )
            self._from_mpu = False
        # Exact SE(2) step for a constant twist: body chord V(φ)[dx, dy].
        if abs(phi) > 1e-9:
            s, c = math.sin(phi) / phi, (1.0 - math.cos(phi)) / phi
        else:
            s, c = 1.0 - phi * phi / 6.0, 0.5 * phi
        bx = s * dx - c * dy
        by = c * dx + s * dy
        cos_t, sin_t = math.cos(self._yaw), math.sin(self._yaw)
        wx = cos_t * bx - sin_t * by
        wy = sin_t * bx + cos_t * by
        q_xy = p.xy_var_per_m * travel + p.slip_var_per_m * slip
        self._propagate(-wy, wx, q_xy, q_yaw)
        self._x += wx
        self._y += wy
        self._yaw = wrap_angle(self._yaw + phi)
        self._distance += math.hypot(bx, by)
        self._slip += slip
        self._twist = (dx / dt_s, dy / dt_s, phi / dt_s)
        return self.estimate()

    def _propagate(self, a: float, b: float, q_xy: float, q_yaw: float) -> None:
        """P ← F P Fᵀ + G Q Gᵀ with F = [[1, 0, a], [0, 1, b], [0, 0, 1]].

        Q is isotropic in x, y, so G Q Gᵀ = Q for any rotation G; written out
        on the six distinct entries of the symmetric P (3×3 numpy per packet
        would cost more than the rest of the update).
        """
        p00, p01, p02, p11, p12, p22 = self._cov
        r02 = p02 + a * p22
        r12 = p12 + b * p22
        self._cov = (
            p00 + a * p02 + a * r02 + q_xy,
            p01 + b * p02 + a * r12,
            r02,
            p11 + b * p12 + b * r12 + q_xy,
            r12,
            p22 + q_yaw,
        )

    def estimate(self) -> OdometryEstimate:
        """The current pose, twist and covariance (a copy)."""
        vx, vy, wz = self._twist
        c = self._cov
        return OdometryEstimate(
            stamp_ns=self._stamp_ns,
            x_m=self._x,
            y_m=self._y,
            yaw_rad=self._yaw,
            vx_mps=vx,
            vy_mps=vy,
            wz_rad_s=wz,
            covariance=np.array(
                ((c[0], c[1], c[2]), (c[1], c[3], c[4]), (c[2], c[4], c[5]))
            ),
            distance_m=self._distance,
            slip_m=self._slip,
            heading_from_mpu=self._from_mpu,
        )
